"""Kill-and-resume soak: SIGKILL training runs at random moments, many times.

For each method, one uninterrupted reference run (smoke profile sizes, the
runner's real checkpointing), then ``--trials`` runs of the same key, each
killed ``--kills`` times in a row — half of the trials inside a random file
write (a checkpoint's or a result's), half after a random delay — and resumed
after every kill until it finishes. After every kill each file of the run
folder must read back whole and each complete checkpoint must resume; at the
end the run's ``progress.csv``, ``eval.csv``, ``trajectories.npz`` and final
weights must equal the reference's byte for byte (:mod:`rruav_bench.suite.chaos`).

    python bench/kill_resume.py [--methods dmaddpg iddpg] [--trials 10] [--kills 3] [--seed 0]

Exits 1 if any trial lost, corrupted or changed anything.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from rruav_bench.suite import chaos
from rruav_bench.suite.results import RunKey
from rruav_bench.suite.runner import SuiteProfile


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--methods", nargs="+", default=["dmaddpg", "iddpg"], help="learning methods")
    ap.add_argument("--task", default="open")
    ap.add_argument("--trials", type=int, default=10, help="runs per method")
    ap.add_argument("--kills", type=int, default=3, help="kills per run (in a row, resuming after each)")
    ap.add_argument("--checkpoint-every", type=int, default=500, help="timesteps between checkpoints")
    ap.add_argument("--seed", type=int, default=0, help="seeds the kill moments")
    args = ap.parse_args()

    rng = np.random.default_rng(args.seed)
    failed = False
    print(f"{'method':8s} {'trials':>6s} {'kills':>6s} {'missed':>6s} {'resumes':>7s} {'files read':>10s} "
          f"{'finished':>8s} {'identical':>9s} {'wall s':>7s}")
    for method in args.methods:
        suite = SuiteProfile(tasks=(args.task,), methods=(method,), eval_episodes=2, trajectory_episodes=1,
                             eval_num_envs=2, checkpoint_every=args.checkpoint_every).to_dict()
        key = RunKey("smoke", args.task, method, 0)
        t0 = time.perf_counter()
        with tempfile.TemporaryDirectory(prefix="kill_resume_") as tmp:
            root = Path(tmp)
            writes, seconds = chaos.count_writes(key, root / "reference", suite)
            plans = chaos.plan_kills(rng, args.trials, args.kills, writes, seconds)
            trials = [chaos.trial(key, root / f"trial_{i}", suite, root / "reference", plan)
                      for i, plan in enumerate(plans)]
        problems = [(i, p) for i, t in enumerate(trials) for p in t.problems]
        compared = [t for t in trials if t.finished]
        identical = sum(not t.problems for t in compared)
        print(f"{method:8s} {len(trials):6d} {sum(len(t.kills) for t in trials):6d} "
              f"{sum(t.missed for t in trials):6d} {sum(t.resumes for t in trials):7d} "
              f"{sum(t.files_checked for t in trials):10d} {len(compared):5d}/{len(trials):<2d} "
              f"{identical:6d}/{len(trials):<2d} {time.perf_counter() - t0:7.1f}", flush=True)
        for i, p in problems:
            print(f"  trial {i}: {p}")
        inside_writes = [k for t in trials for k in t.kills if k.startswith("write")]
        print(f"  {len(inside_writes)} kills inside a file write, "
              f"{sum('checkpoints/' in k for k in inside_writes)} of them a checkpoint's; "
              f"{sum(t.held for t in trials)} kills after a delay found the run held before run.json")
        failed |= bool(problems) or len(compared) < len(trials)
    print("FAILED" if failed else "OK: every killed run resumed to the uninterrupted result")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
