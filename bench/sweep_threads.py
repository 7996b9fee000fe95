"""Two one-thread runs at once, or one two-thread run at a time? (issue 39, point 6)

Trains the same ``--runs`` runs (seeds 0, 1, ... of one method, task and profile,
each cut to ``--timesteps`` transitions) twice through the suite's own sweep
(:func:`rruav_bench.suite.sweep.sweep_runs`), each time into a fresh temporary
folder, and prints the wall clock of each way:

- ``jobs 1``: one run at a time, ``torch_threads`` 2 and the simulator on both cores;
- ``jobs 2``: two runs at a time, ``torch_threads`` 1 and the simulator on one core each.

The runs are the profile's (demonstrations, validation points, checkpoints and the
100-layout evaluation included), only shorter, so the ratio is the one a sweep of
that profile sees. Run it alone on the machine: another job on the cores changes
both times, and not by the same factor.

    python bench/sweep_threads.py [--method dmaddpg] [--task gate] [--profile quick]
                                  [--runs 4] [--timesteps 150000] [--out FILE.md]
"""

from __future__ import annotations

import argparse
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
    seconds = {}
    for jobs, threads in WAYS:
        runs = runs_for(args.method, args.task, args.profile, args.runs, args.timesteps, threads)
        with tempfile.TemporaryDirectory(prefix="sweep_threads_") as tmp:
            t0 = time.perf_counter()
            result = sweep_runs(runs, tmp, jobs=jobs, status_every=120.0)
            seconds[jobs] = time.perf_counter() - t0
        if not result.ok:
            report(f"jobs {jobs}: failed runs {sorted(map(str, result.failed))}")
            report.write(args.out)
            return 1
        report(f"| {jobs} | {threads} | {seconds[jobs]:.0f} | {3600 * args.runs / seconds[jobs]:.2f} |")
    ratio = seconds[1] / seconds[2]
    report()
    faster = "two one-thread runs at once" if ratio > 1 else "one two-thread run at a time"
    report(f"jobs 1 / jobs 2 wall clock: **{ratio:.2f}** ({faster} finish the sweep sooner).")
    report.write(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
