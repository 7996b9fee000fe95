"""Many runs at once: on a local process pool (default) or as Ray tasks.

Every run is independent and seeded (:func:`rruav_bench.suite.runner.run_config`),
so the results do not depend on ``jobs``, on the backend or on the order runs
finish in. Finished runs are skipped, interrupted ones resume; a folder of
another configuration is refused before anything runs; a run that fails is
reported with its error (and recorded in ``results/<profile>/failed.json``)
and the others go on. While it works, the sweep prints a status line (each
running run's progress, the sweep's share done and its ETA) every
``status_every`` seconds and one line per finished run with its headline
metrics. The Ray backend (``docs/scale-out.md``) submits each run as a Ray
task, retried once if it fails or its worker dies.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import queue as queue_mod
import sys
import time
import traceback
from collections.abc import Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, TextIO

from rruav_bench.io import atomic_write_text
from rruav_bench.suite.results import FAILED_FILE, RunKey, read_failures
from rruav_bench.suite.runconfig import RunConfig
from rruav_bench.suite.runner import SuiteProfile, check_folder, resolve_config, run_config

BACKENDS = ("local", "ray")
Backend = Literal["local", "ray"]


@dataclass
class SweepResult:
    """What a sweep did: finished (or skipped) runs and failures with their errors."""

    finished: dict[RunKey, dict[str, Any]] = field(default_factory=dict)
    failed: dict[RunKey, str] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.failed


def _worker(rc: RunConfig, root: str, updates: Any) -> dict[str, Any]:
    import torch

    torch.set_num_threads(1)  # the same numbers at any --jobs (MADDPG sets its own count)

    def report(fraction: float, message: str) -> None:
        updates.put((rc.key, fraction, message))

    report(0.0, "started")
    return run_config(rc, root, report=report)


def sweep(keys: Sequence[RunKey], root: str | Path, suite: SuiteProfile, jobs: int = 1,
          out: TextIO | None = None, status_every: float = 15.0, backend: Backend = "local",
          ray_address: str | None = None) -> SweepResult:
    """Run the suite's ``keys`` (skipping finished ones); see :func:`sweep_runs`."""
    return sweep_runs([resolve_config(k, suite) for k in keys], root, jobs, out, status_every, backend,
                      ray_address)


def sweep_runs(runs: Sequence[RunConfig], root: str | Path, jobs: int = 1, out: TextIO | None = None,
               status_every: float = 15.0, backend: Backend = "local",
               ray_address: str | None = None) -> SweepResult:
    """Run ``runs`` (skipping finished ones) with ``jobs`` local processes or as
    Ray tasks; messages to ``out`` (stderr)."""
    out = out or sys.stderr
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"--jobs: expected an integer >= 1, got {jobs}")
    if backend not in BACKENDS:
        raise ValueError(f"--backend: {backend!r}; allowed: {', '.join(BACKENDS)}")
    if ray_address is not None and backend != "ray":
        raise ValueError("--ray-address needs --backend ray")
    root = str(root)
    result = SweepResult()
    pending = []
    for rc in runs:  # refuse a folder of another configuration before anything runs
        if check_folder(rc.key.path(root), rc.to_dict()):  # provenance is not compared
            result.finished[rc.key] = {"skipped": True}
            print(f"skip  {rc.key}  (finished)", file=out, flush=True)
        else:
            pending.append(rc)
    if pending:
        print(f"sweep: {len(pending)} run(s) to do, {len(result.finished)} finished already, "
              f"{jobs if backend == 'local' or ray_address is None else 'cluster'} "
              f"{'job(s)' if backend == 'local' else 'Ray CPU(s)'}", file=out, flush=True)
        if backend == "local":
            _local(pending, root, jobs, result, out, status_every)
        else:
            _ray(pending, root, jobs, ray_address, result, out, status_every)
    _record_failures(root, runs, result)
    return result


def _local(pending: list[RunConfig], root: str, jobs: int, result: SweepResult, out: TextIO,
           status_every: float) -> None:
    ctx = mp.get_context("spawn")
    with ctx.Manager() as manager, ProcessPoolExecutor(max_workers=jobs, mp_context=ctx) as pool:
        updates = manager.Queue()
        futures: dict[Future, RunKey] = {pool.submit(_worker, rc, root, updates): rc.key for rc in pending}
        _watch(futures, updates, result, out, status_every, len(pending))


def _ray_task(rc: RunConfig, root: str) -> dict[str, Any]:
    import torch

    torch.set_num_threads(1)
    return run_config(rc, root)


#: each run is one task of one CPU; retried once if it raises or its worker (or node) dies
RAY_TASK_OPTIONS = {"num_cpus": 1, "max_retries": 1, "retry_exceptions": True}


def _ray(pending: list[RunConfig], root: str, jobs: int, address: str | None, result: SweepResult,
         out: TextIO, status_every: float) -> None:
    try:
        import ray
    except ImportError:
        raise ValueError("--backend ray needs Ray: pip install -e '.[ray]'") from None
    started_here = not ray.is_initialized()
    if started_here:  # a local instance of --jobs CPUs, or join the cluster at --ray-address
        ray.init(address=address, num_cpus=None if address else jobs, include_dashboard=False,
                 log_to_driver=False)
    try:
        task = ray.remote(**RAY_TASK_OPTIONS)(_ray_task)
        refs = {task.remote(rc, root): rc.key for rc in pending}
        t0 = last = time.perf_counter()
        while refs:
            ready, _ = ray.wait(list(refs), num_returns=1, timeout=1.0)
            for ref in ready:
                key = refs.pop(ref)
                try:
                    _finished(result, key, ray.get(ref), out)
                except ray.exceptions.RayTaskError as err:  # raised twice by the run: its own error
                    cause = getattr(err, "cause", None) or err
                    _failed(result, key, cause, out)
                except ray.exceptions.RayError as err:  # the worker died twice, the node was lost, ...
                    _failed(result, key, err, out)
            now = time.perf_counter()
            if now - last >= status_every and refs:
                last = now
                n_done = len(pending) - len(refs)
                eta = (now - t0) * len(refs) / n_done if n_done else float("nan")
                print(f"[{n_done}/{len(pending)} runs, {(now - t0) / 60:.1f} min, ETA {eta / 60:.1f} min] "
                      f"{len(refs)} Ray task(s) pending or running", file=out, flush=True)
    finally:
        if started_here:
            ray.shutdown()


def _finished(result: SweepResult, key: RunKey, done: dict[str, Any], out: TextIO) -> None:
    result.finished[key] = done
    minutes = done.get("wall_seconds", 0.0) / 60
    print(f"done  {key}  {minutes:5.1f} min  {headline(done)}", file=out, flush=True)


def _failed(result: SweepResult, key: RunKey, err: BaseException, out: TextIO) -> None:
    result.failed[key] = f"{type(err).__name__}: {err}".splitlines()[0]
    print(f"FAIL  {key}  {result.failed[key]}", file=out, flush=True)
    if not isinstance(err, ValueError):
        print("".join(traceback.format_exception(err)).rstrip(), file=out, flush=True)


def _record_failures(root: str, runs: Sequence[RunConfig], result: SweepResult) -> None:
    """``results/<profile>/failed.json``: the runs of each profile whose last
    attempt failed, with the error (a run that finishes later leaves it)."""
    for profile in sorted({rc.key.profile for rc in runs}):
        path = Path(root) / profile / FAILED_FILE
        failed = read_failures(root, profile)
        for rc in runs:
            if rc.key.profile == profile:
                failed.pop(str(rc.key), None)
        failed.update({str(k): err for k, err in result.failed.items() if k.profile == profile})
        if failed:
            atomic_write_text(path, json.dumps(failed, indent=2, sort_keys=True) + "\n")
        else:
            path.unlink(missing_ok=True)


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
                _failed(result, key, err, out)
                continue
            _finished(result, key, done, out)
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


__all__ = ["BACKENDS", "SweepResult", "headline", "sweep", "sweep_runs"]
