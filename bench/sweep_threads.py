"""Two one-thread runs at once, or one two-thread run at a time? (issue 39, point 6)

Trains the same ``--runs`` runs (seeds 0, 1, ... of one method, task and profile,
each cut to ``--timesteps`` transitions) twice through the suite's own sweep
(:func:`rruav_bench.suite.sweep.sweep_runs`), each time into a fresh temporary
folder, and prints the wall clock of each way:

- ``jobs 1``: one run at a time, ``torch_threads`` 2 and the simulator on both cores;
- ``jobs 2``: two runs at a time, ``torch_threads`` 1 and the simulator on one core each.

It also says whether the two ways wrote the same numbers: for each seed, whether
``eval.csv``, ``progress.csv``, ``validation.csv``, ``trajectories.npz`` and the kept
policy's weights are byte-identical between the two (the thread count is part of a
run's configuration, ``torch_threads``, so a reader needs to know whether it changes
the results).

The runs are the profile's (demonstrations, validation points, checkpoints and the
100-layout evaluation included), only shorter, so the ratio is the one a sweep of
that profile sees. Run it alone on the machine: another job on the cores changes
both times, and not by the same factor.

    python bench/sweep_threads.py [--method dmaddpg] [--task gate] [--profile quick]
                                  [--runs 4] [--timesteps 150000] [--out FILE.md]
"""

from __future__ import annotations

import argparse
import hashlib
import sys
import tempfile
import time
from pathlib import Path

import benchlib

from rruav_bench.suite.results import RunKey
from rruav_bench.suite.runconfig import Overrides, RunConfig
from rruav_bench.suite.runner import load_suite, resolve_config
from rruav_bench.suite.sweep import sweep_runs

#: (jobs, torch threads per run): the two ways of filling 2 cores
WAYS = ((1, 2), (2, 1))
#: what a run writes that carries its numbers (config.json, run.json and the policy's
#: policy.json, which records the configuration, differ by design)
COMPARED = ("eval.csv", "progress.csv", "validation.csv", "trajectories.npz", "policy")
NOT_COMPARED = {"policy.json"}


def digests(run_dir: Path) -> dict[str, str]:
    """SHA-256 of each :data:`COMPARED` file of a run folder (a folder's files one by one)."""
    out = {}
    for name in COMPARED:
        path = run_dir / name
        for f in sorted(path.rglob("*")) if path.is_dir() else [path]:
            if f.is_file() and f.name not in NOT_COMPARED:
                out[f.relative_to(run_dir).as_posix()] = hashlib.sha256(f.read_bytes()).hexdigest()
    return out


def runs_for(method: str, task: str, profile: str, n_runs: int, timesteps: int,
             torch_threads: int) -> list[RunConfig]:
    """Seeds ``0 .. n_runs - 1`` of the profile's run, cut to ``timesteps``, with
    ``torch_threads`` threads."""
    suite = load_suite(profile)
    change = Overrides({"n_timesteps": timesteps, "torch_threads": torch_threads})
    return [change.apply(resolve_config(RunKey(profile, task, method, seed), suite))
            for seed in range(n_runs)]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--method", default="dmaddpg", help="a learning method of the registry")
    ap.add_argument("--task", default="gate")
    ap.add_argument("--profile", default="quick")
    ap.add_argument("--runs", type=int, default=4, help="runs in each sweep (an even number)")
    ap.add_argument("--timesteps", type=int, default=150_000, help="transitions per run")
    ap.add_argument("--out", type=Path, default=None, help="also write the report here (Markdown)")
    args = ap.parse_args()
    if args.runs < 2 or args.runs % 2:
        ap.error(f"--runs: {args.runs}; expected an even number >= 2 (two at a time)")

    report = benchlib.Report()
    report("# Sweep threads: two one-thread runs at once against one two-thread run")
    report()
    report.header([f"- versions: {benchlib.versions(['torch', 'numba', 'numpy'])}"])
    report()
    report(f"{args.runs} runs of `{args.profile}/{args.task}/{args.method}`, seeds 0-{args.runs - 1}, "
                f"{args.timesteps} transitions each; one sweep per way, each into a fresh folder.")
    report()
    report("| jobs | torch threads per run | wall s | runs per hour |")
    report("|---:|---:|---:|---:|")
    seconds, files = {}, {}
    with tempfile.TemporaryDirectory(prefix="sweep_threads_") as tmp:
        for jobs, threads in WAYS:
            runs = runs_for(args.method, args.task, args.profile, args.runs, args.timesteps, threads)
            t0 = time.perf_counter()
            result = sweep_runs(runs, Path(tmp) / f"jobs_{jobs}", jobs=jobs, status_every=120.0)
            seconds[jobs] = time.perf_counter() - t0
            if not result.ok:
                report(f"jobs {jobs}: failed runs {sorted(map(str, result.failed))}")
                report.write(args.out)
                return 1
            files[jobs] = [digests(rc.key.path(Path(tmp) / f"jobs_{jobs}")) for rc in runs]
            report(f"| {jobs} | {threads} | {seconds[jobs]:.0f} | {3600 * args.runs / seconds[jobs]:.2f} |")
    ratio = seconds[1] / seconds[2]
    report()
    faster = "two one-thread runs at once" if ratio > 1 else "one two-thread run at a time"
    report(f"jobs 1 / jobs 2 wall clock: **{ratio:.2f}** ({faster} finish the sweep sooner).")
    report()
    for seed, (a, b) in enumerate(zip(files[1], files[2], strict=True)):
        differ = sorted(k for k in a.keys() | b.keys() if a.get(k) != b.get(k))
        report(f"- seed {seed}: {len(a)} files compared, "
               + (f"**different**: {', '.join(differ)}" if differ else "all byte-identical"))
    report.write(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
