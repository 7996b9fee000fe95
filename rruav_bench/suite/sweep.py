"""Many runs at once: on a local process pool (default) or as Ray tasks.

Every run is independent and seeded (:func:`rruav_bench.suite.runner.run_config`),
so the results do not depend on ``jobs``, on the backend or on the order runs
finish in. Finished runs are skipped, interrupted ones resume, and a run that
another live process is training (its claim, :mod:`rruav_bench.suite.claim`)
is left to it and reported ``busy``; a folder of
another configuration is refused before anything runs; a run that fails is
reported with its error (and recorded in ``results/<profile>/failed.json``)
and the others go on. A local worker whose sweep process is gone (killed by any
signal, ``SIGKILL`` included) stops within a second, as if it had been interrupted
with it: its run resumes from its last checkpoint, and no orphan trains on. While
it works, the sweep prints a status line (each running run's progress and phase,
the sweep's share done and its ETA from the runs' training rates) every
``status_every`` seconds (:class:`Progress`) and one
line per finished run with its headline metrics. The Ray backend
(``docs/scale-out.md``) submits each run as a Ray task, retried once if it fails or
its worker dies.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import queue as queue_mod
import signal
import sys
import threading
import time
import traceback
from collections.abc import Mapping, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass, field
from multiprocessing.managers import SyncManager
from pathlib import Path
from typing import Any, Literal, TextIO

from rruav_bench.io import atomic_write_text
from rruav_bench.suite.claim import RunBusy
from rruav_bench.suite.results import FAILED_FILE, RunKey, read_failures
from rruav_bench.suite.runconfig import RunConfig
from rruav_bench.suite.runner import (
    RESUMED,
    SuiteProfile,
    check_folder,
    phase_of,
    rate_measured,
    resolve_config,
    run_config,
)

BACKENDS = ("local", "ray")
Backend = Literal["local", "ray"]


@dataclass
class SweepResult:
    """What a sweep did: finished (or skipped) runs and failures with their errors."""

    finished: dict[RunKey, dict[str, Any]] = field(default_factory=dict)
    failed: dict[RunKey, str] = field(default_factory=dict)
    busy: dict[RunKey, str] = field(default_factory=dict)
    """Runs another live process was training (:mod:`rruav_bench.suite.claim`): left
    to it, neither failed nor finished here; a later sweep skips them once done."""

    @property
    def ok(self) -> bool:
        return not self.failed


def worker_threads(jobs: int, cores: int | None = None) -> int:
    """The simulator's numba threads in each of ``jobs`` workers sharing ``cores``
    (default: this machine's): the cores shared out, at least 1 and at most numba's
    own cap (``NUMBA_NUM_THREADS``). Without it every worker started one thread per
    core, ``jobs`` times too many. The numbers do not depend on it: each environment
    is one iteration of the parallel kernels (``tests/sim/test_threads.py``)."""
    import numba

    cores = cores or os.cpu_count() or 1
    return max(1, min(numba.config.NUMBA_NUM_THREADS, cores // jobs))


def run_worker(rc: RunConfig, root: str, updates: Any, tensorboard: str | None = None,
               numba_threads: int | None = None) -> dict[str, Any]:
    """One run in a worker (a pool process or a Ray task), its progress put on
    ``updates`` as ``(key, fraction, message)``; a run another process trains
    returns ``{"busy": why}``. ``numba_threads``: the simulator's threads
    (:func:`worker_threads`; default numba's, one per core)."""
    import numba
    import torch

    torch.set_num_threads(1)  # the same numbers at any --jobs (MADDPG sets its own count)
    if numba_threads is not None:
        numba.set_num_threads(numba_threads)

    def report(fraction: float, message: str) -> None:
        updates.put((rc.key, fraction, message))

    report(0.0, "started")
    try:
        return run_config(rc, root, report=report, tensorboard=tensorboard)
    except RunBusy as err:
        return {"run": str(rc.key), "busy": str(err)}


def sweep(keys: Sequence[RunKey], root: str | Path, suite: SuiteProfile, jobs: int = 1,
          out: TextIO | None = None, status_every: float = 15.0, backend: Backend = "local",
          ray_address: str | None = None, priors: Mapping[RunKey, float] | None = None,
          tensorboard: str | Path | None = None) -> SweepResult:
    """Run the suite's ``keys`` (skipping finished ones); see :func:`sweep_runs`."""
    return sweep_runs([resolve_config(k, suite) for k in keys], root, jobs, out, status_every, backend,
                      ray_address, priors, tensorboard)


def sweep_runs(runs: Sequence[RunConfig], root: str | Path, jobs: int = 1, out: TextIO | None = None,
               status_every: float = 15.0, backend: Backend = "local",
               ray_address: str | None = None, priors: Mapping[RunKey, float] | None = None,
               tensorboard: str | Path | None = None) -> SweepResult:
    """Run ``runs`` (skipping finished ones) with ``jobs`` local processes or as
    Ray tasks; messages to ``out`` (stderr). ``priors``: a run's expected seconds
    (``rruav-bench reproduce --estimate``'s probe), the ETA's guess for runs whose
    training rate is not measured yet; without them the ETA starts once a run's is
    (:class:`Progress`). ``tensorboard``: a folder for the learners' TensorBoard
    events (:func:`~rruav_bench.suite.runner.run_config`)."""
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
        progress = Progress([rc.key for rc in pending], jobs, priors or {})
        tb = None if tensorboard is None else str(tensorboard)
        if backend == "local":
            _local(pending, root, jobs, result, out, status_every, progress, tb)
        else:
            _ray(pending, root, jobs, ray_address, result, out, status_every, progress, tb)
    _record_failures(root, runs, result)
    return result


#: how often a local worker checks that its sweep process is still alive (seconds)
PARENT_POLL_SECONDS = 1.0


def exit_with_parent(parent: int, every: float = PARENT_POLL_SECONDS) -> None:
    """Pool initializer: a daemon thread that ends this worker with ``SIGTERM`` once
    its parent ``parent`` is gone (the worker is re-parented, so ``os.getppid()``
    changes). Without it a sweep killed alone, not with its process group, left its
    workers training in the background, holding their runs' claims."""
    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(every)
        os.kill(os.getpid(), signal.SIGTERM)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def _local(pending: list[RunConfig], root: str, jobs: int, result: SweepResult, out: TextIO,
           status_every: float, progress: Progress, tensorboard: str | None) -> None:
    ctx = mp.get_context("spawn")
    manager = SyncManager(ctx=ctx)  # the progress queue's server: it goes with the sweep too
    manager.start(exit_with_parent, (os.getpid(),))
    with manager, ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=exit_with_parent,
                                      initargs=(os.getpid(),)) as pool:
        updates = manager.Queue()
        futures: dict[Future, RunKey] = {
            pool.submit(run_worker, rc, root, updates, tensorboard, worker_threads(jobs)): rc.key
            for rc in pending}
        _watch(futures, updates, result, out, status_every, progress)


#: each run is one task of one CPU; retried once if it raises or its worker (or node) dies
RAY_TASK_OPTIONS = {"num_cpus": 1, "max_retries": 1, "retry_exceptions": True}


def _ray(pending: list[RunConfig], root: str, jobs: int, address: str | None, result: SweepResult,
         out: TextIO, status_every: float, progress: Progress, tensorboard: str | None) -> None:
    try:
        import ray
        from ray.util.queue import Empty, Queue
    except ImportError:
        raise ValueError("--backend ray needs Ray: pip install -e '.[ray]'") from None
    started_here = not ray.is_initialized()
    if started_here:  # a local instance of --jobs CPUs, or join the cluster at --ray-address
        ray.init(address=address, num_cpus=None if address else jobs, include_dashboard=False,
                 log_to_driver=False)
    try:
        updates = Queue()  # an actor: the tasks' progress reports, as the pool's manager queue
        task = ray.remote(**RAY_TASK_OPTIONS)(run_worker)
        threads = worker_threads(1, int(RAY_TASK_OPTIONS["num_cpus"]))  # a task's CPUs, on any node
        refs = {task.remote(rc, root, updates, tensorboard, threads): rc.key for rc in pending}
        last = time.perf_counter()
        while refs:
            ready, _ = ray.wait(list(refs), num_returns=1, timeout=0.5)
            _drain(updates, progress, empty=Empty)
            for ref in ready:
                key = refs.pop(ref)
                try:
                    _finished(result, key, ray.get(ref), out, progress)
                except ray.exceptions.RayTaskError as err:  # raised twice by the run: its own error
                    cause = getattr(err, "cause", None) or err
                    _failed(result, key, cause, out, progress)
                except ray.exceptions.RayError as err:  # the worker died twice, the node was lost, ...
                    _failed(result, key, err, out, progress)
            last = _status(progress, out, status_every, last, bool(refs))
    finally:
        if started_here:
            ray.shutdown()


def _finished(result: SweepResult, key: RunKey, done: dict[str, Any], out: TextIO,
              progress: Progress) -> None:
    trained = not done.get("skipped", True) and "busy" not in done  # its time says how long a run takes
    progress.finished(key, trained)
    if "busy" in done:
        result.busy[key] = done["busy"]
        print(f"busy  {key}  {done['busy']}", file=out, flush=True)
        return
    result.finished[key] = done
    minutes = done.get("wall_seconds", 0.0) / 60
    print(f"done  {key}  {minutes:5.1f} min  {headline(done)}", file=out, flush=True)


def _failed(result: SweepResult, key: RunKey, err: BaseException, out: TextIO, progress: Progress) -> None:
    progress.finished(key, trained=False)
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
           status_every: float, progress: Progress) -> None:
    last = time.perf_counter()
    remaining = dict(futures)
    while remaining:
        _drain(updates, progress, timeout=0.5)
        for fut in [f for f in remaining if f.done()]:
            key = remaining.pop(fut)
            try:
                done = fut.result()
            except Exception as err:  # reported, never dropped: the sweep goes on
                _failed(result, key, err, out, progress)
                continue
            _finished(result, key, done, out, progress)
        last = _status(progress, out, status_every, last, bool(remaining))


def _drain(updates: Any, progress: Progress, timeout: float = 0.0,
           empty: type[Exception] = queue_mod.Empty) -> None:
    """Every queued report, waiting at most ``timeout`` seconds for the first
    (``empty``: what the queue raises when it is, Ray's queue has its own)."""
    try:
        item = updates.get(timeout=timeout) if timeout else updates.get_nowait()
        while True:
            progress.report(*item)
            item = updates.get_nowait()
    except empty:
        pass


def _status(progress: Progress, out: TextIO, every: float, last: float, running: bool) -> float:
    now = time.perf_counter()
    if now - last < every or not running:
        return last
    print(progress.line(now), file=out, flush=True)
    return now


@dataclass
class _Running:
    """What the sweep knows of a running run: when it started (or resumed) here, its
    last report (when, fraction, phase), and the training it has timed: the seconds
    and the fraction of its budget between each report in the ``training`` phase and
    the report after it."""

    start: float
    at: float
    fraction: float
    phase: str | None = None
    train_seconds: float = 0.0
    train_fraction: float = 0.0


class Progress:
    """The sweep's progress line: runs done, the share of the work done, the phase of
    each running run, and an ETA.

    A run's time left comes from its training rate alone: the fraction of its budget
    done between each of its ``training`` reports (:func:`~rruav_bench.suite.runner.phase_of`)
    and its next report, over the seconds between them, so the demonstrations, the
    pretraining, the warm-up, the validation points and the checkpoints (each reported
    as it begins) count in neither; once that rate is measured
    (:func:`~rruav_bench.suite.runner.rate_measured`: 1 % of the budget or 30 s of
    training), the run is expected to take what it has taken plus the rest of its
    budget at that rate. Before that it is expected to take its prior (``priors``:
    the probe's seconds, ``reproduce``'s), or the mean of the runs measured or
    finished here (finished ones: start to end), or nothing is known yet (no ETA). A
    resumed run is timed from its :data:`~rruav_bench.suite.runner.RESUMED` report.
    The remaining work is divided by ``jobs`` (the runs going at once, for Ray).
    """

    def __init__(self, keys: Sequence[RunKey], jobs: int, priors: Mapping[RunKey, float],
                 clock: Any = time.perf_counter) -> None:
        self.keys, self.jobs, self.priors, self.clock = list(keys), jobs, dict(priors), clock
        self.t0 = clock()
        self.running: dict[RunKey, _Running] = {}
        self.done: set[RunKey] = set()
        self.durations: list[float] = []  # of the runs trained here, start to end

    def report(self, key: RunKey, fraction: float, message: str) -> None:
        if key in self.done:  # a late report of a finished run
            return
        now = self.clock()
        run = self.running.get(key)
        if run is None or message.startswith(RESUMED):  # the work a checkpoint restored took no time here
            run = self.running[key] = _Running(start=now, at=now, fraction=fraction)
        elif run.phase == "training":  # the time since its last report was spent training
            run.train_seconds += now - run.at
            run.train_fraction += fraction - run.fraction
        run.at, run.fraction, run.phase = now, fraction, phase_of(message)

    def finished(self, key: RunKey, trained: bool) -> None:
        """``trained``: it ran to the end here (not skipped, busy or failed), so its
        duration tells how long a run takes."""
        run = self.running.pop(key, None)
        self.done.add(key)
        if trained and run is not None:
            self.durations.append(self.clock() - run.start)

    def expected_total(self, key: RunKey, now: float) -> float | None:
        """Seconds the run takes here in all, from its training rate: the time it has
        run plus the rest of its budget at that rate; None until the rate is measured
        (a rate over its first moments, or one timed from its start through the
        demonstrations, once extrapolated to 100 000 minutes)."""
        run = self.running.get(key)
        if run is None or not rate_measured(run.train_fraction, run.train_seconds):
            return None
        left = max(1.0 - run.fraction, 0.0) * run.train_seconds / run.train_fraction
        return (now - run.start) + left

    def eta_seconds(self, now: float) -> float:
        """Seconds until the last run finishes; NaN while nothing is known."""
        seen = [t for k in self.running if (t := self.expected_total(k, now)) is not None]
        seen += self.durations
        typical = sum(seen) / len(seen) if seen else None
        work = 0.0
        for key in self.keys:
            if key in self.done:
                continue
            total = self.expected_total(key, now)
            guess = total if total is not None else self.priors.get(key, typical)
            if guess is None:
                return float("nan")
            start = self.running[key].start if key in self.running else now
            work += max(guess - (now - start), 0.0)
        slots = min(self.jobs, max(len(self.keys) - len(self.done), 1))
        return work / slots

    def share(self) -> float:
        """Fraction of the runs' work done (finished runs count 1)."""
        return (len(self.done) + sum(r.fraction for r in self.running.values())) / max(len(self.keys), 1)

    def line(self, now: float | None = None) -> str:
        now = self.clock() if now is None else now
        eta = self.eta_seconds(now)
        eta_text = f"ETA {eta / 60:.1f} min" if eta == eta else "ETA once a run's training rate is timed"
        running = "; ".join(f"{k.task}/{k.method}/{k.seed} {r.fraction:4.0%}"
                            + (f" {r.phase}" if r.phase not in (None, "training") else "")
                            for k, r in self.running.items())
        return (f"[{len(self.done)}/{len(self.keys)} runs, {self.share():4.0%}, "
                f"{(now - self.t0) / 60:.1f} min, {eta_text}] {running}")


def headline(done: dict[str, Any]) -> str:
    h = done.get("headline", {})
    names = {"success": "success", "reached": "reached", "formation_ratio": "formation",
             "obstacle_collisions": "obst.contacts", "splits": "splits", "return": "return"}
    return "  ".join(f"{label} {h[k]:.2f}" for k, label in names.items() if k in h)


__all__ = ["BACKENDS", "Progress", "SweepResult", "headline", "sweep", "sweep_runs"]
