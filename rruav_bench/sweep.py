"""Many runs at once: methods x tasks x seeds on a local process pool.

Every run is independent and seeded (:func:`rruav_bench.runner.run`), so the
results do not depend on ``jobs`` or on the order runs finish in. Finished
runs are skipped, interrupted ones resume; a run that fails is reported with
its error and the others go on. While it works, the sweep prints a status
line (each running run's progress, the sweep's share done and its ETA) every
``status_every`` seconds and one line per finished run with its headline
metrics.
"""

from __future__ import annotations

import multiprocessing as mp
import queue as queue_mod
import sys
import time
import traceback
from collections.abc import Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from rruav_bench.results import RunKey
from rruav_bench.runner import SuiteProfile, check_folder, resolve, run


@dataclass
class SweepResult:
    """What a sweep did: finished (or skipped) runs and failures with their errors."""

    finished: dict[RunKey, dict[str, Any]] = field(default_factory=dict)
    failed: dict[RunKey, str] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.failed


def _worker(key: RunKey, root: str, suite: SuiteProfile, updates: Any) -> dict[str, Any]:
    import torch

    torch.set_num_threads(1)  # the same numbers at any --jobs (MADDPG sets its own count)

    def report(fraction: float, message: str) -> None:
        updates.put((key, fraction, message))

    report(0.0, "started")
    return run(key, root, suite, report=report)


def sweep(keys: Sequence[RunKey], root: str | Path, suite: SuiteProfile, jobs: int = 1,
          out: TextIO | None = None, status_every: float = 15.0) -> SweepResult:
    """Run ``keys`` (skipping finished ones) with ``jobs`` processes; messages to ``out`` (stderr)."""
    out = out or sys.stderr
    if jobs < 1:
        raise ValueError(f"--jobs: expected an integer >= 1, got {jobs}")
    root = str(root)
    result = SweepResult()
    pending = []
    for key in keys:  # refuse a folder of another configuration before anything runs
        if check_folder(key.path(root), resolve(key, suite)):
            result.finished[key] = {"skipped": True}
            print(f"skip  {key}  (finished)", file=out, flush=True)
        else:
            pending.append(key)
    if not pending:
        return result
    print(f"sweep: {len(pending)} run(s) to do, {len(result.finished)} finished already, "
          f"{jobs} job(s)", file=out, flush=True)
    ctx = mp.get_context("spawn")
    with ctx.Manager() as manager, ProcessPoolExecutor(max_workers=jobs, mp_context=ctx) as pool:
        updates = manager.Queue()
        futures: dict[Future, RunKey] = {pool.submit(_worker, k, root, suite, updates): k for k in pending}
        _watch(futures, updates, result, out, status_every, len(pending))
    return result


def _watch(futures: dict[Future, RunKey], updates: Any, result: SweepResult, out: TextIO,
           status_every: float, total: int) -> None:
    t0 = last = time.perf_counter()
    progress: dict[RunKey, tuple[float, str, float]] = {}  # fraction, message, start time
    remaining = dict(futures)
    while remaining:
        try:  # drain every queued report, waiting at most half a second for the first
            item = updates.get(timeout=0.5)
            while True:
                key, fraction, message = item
                if key in remaining.values():  # a late report of a finished run is dropped
                    start = progress.get(key, (0.0, "", time.perf_counter()))[2]
                    progress[key] = (fraction, message, start)
                item = updates.get_nowait()
        except queue_mod.Empty:
            pass
        for fut in [f for f in remaining if f.done()]:
            key = remaining.pop(fut)
            progress.pop(key, None)
            try:
                done = fut.result()
            except Exception as err:  # reported, never dropped: the sweep goes on
                result.failed[key] = f"{type(err).__name__}: {err}"
                print(f"FAIL  {key}  {result.failed[key]}", file=out, flush=True)
                if not isinstance(err, ValueError):
                    print("".join(traceback.format_exception(err)).rstrip(), file=out, flush=True)
                continue
            result.finished[key] = done
            print(f"done  {key}  {done.get('wall_seconds', 0.0) / 60:5.1f} min  "
                  f"{headline(done)}", file=out, flush=True)
        now = time.perf_counter()
        if now - last >= status_every and remaining:
            last = now
            n_done = total - len(remaining)
            share = (n_done + sum(p[0] for p in progress.values())) / total
            eta = (now - t0) * (1 - share) / share if share > 0 else float("nan")
            running = "; ".join(f"{k.task}/{k.method}/{k.seed} {p[0]:4.0%}" for k, p in progress.items())
            print(f"[{n_done}/{total} runs, {share:4.0%}, {(now - t0) / 60:.1f} min, "
                  f"ETA {eta / 60:.1f} min] {running}", file=out, flush=True)


def headline(done: dict[str, Any]) -> str:
    h = done.get("headline", {})
    names = {"success": "success", "reached": "reached", "formation_ratio": "formation",
             "obstacle_collisions": "obst.contacts", "splits": "splits", "return": "return"}
    return "  ".join(f"{label} {h[k]:.2f}" for k, label in names.items() if k in h)


__all__ = ["SweepResult", "headline", "sweep"]
