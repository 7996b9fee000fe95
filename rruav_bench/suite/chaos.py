"""Kill a training run at random moments, resume it, and check that nothing was lost.

The harness behind ``tests/test_kill_resume.py`` and ``bench/kill_resume.py``
(issue 6: crash-safe long runs). One *trial* starts a run of the runner
(:func:`rruav_bench.suite.runner.run`) in a child process, kills it with ``SIGKILL``
one or more times, checks after every kill that every file of the run folder
is whole (:func:`check_folder_integrity`), resumes it until it finishes, and
compares what it wrote with an uninterrupted run of the same key
(:func:`compare_runs`: ``progress.csv``, ``eval.csv``, ``trajectories.npz``
byte for byte, the final weights exactly).

A kill lands either after a random delay (``"time"``) or inside the n-th
atomic file write (``"write"``): the child then announces each write as it
starts (temporary file created, nothing written) and when its content is
written (not yet fsynced and moved) and lingers there a moment, like a slow
disk, so that the kill hits a half-done write for sure. A run to be killed
after a delay is held before its last write (``run.json``, which marks it
finished): the delays come from the reference run's duration, and a run faster
than the reference would otherwise finish before a late kill. A run found held
is killed there at once — a crash point like any other, after everything but the
record that the run is done — and :attr:`Trial.held` counts those kills.

Children are forked from a ``forkserver`` that has imported the package once,
so a trial costs the run's time, not the imports'.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import signal
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rruav_bench.io import read_npz
from rruav_bench.suite.results import DONE_FILE, RunKey
from rruav_bench.suite.runner import DISCARDED

EVENTS_FILE = "write_events.log"
HELD = f" (held before {DONE_FILE})"
#: files a finished run must have written byte-identically to the uninterrupted one
COMPARED = ("progress.csv", "eval.csv", "trajectories.npz")


@dataclass
class Trial:
    """What happened to one run: the kills, the files checked, the outcome."""

    kills: list[str] = field(default_factory=list)
    """Where each kill landed: ``"time 1.23 s"`` or ``"write 7 (begin checkpoints/...)"``."""
    missed: int = 0
    """Planned kills that did not land: the run had finished first."""
    resumes: int = 0
    """Child processes started after the first one."""
    files_checked: int = 0
    """Files read back whole after the kills."""
    problems: list[str] = field(default_factory=list)
    """Anything truncated, unreadable, left over, or different from the reference."""
    finished: bool = False
    """The run reached ``run.json``."""
    held: int = 0
    """Kills after a delay that found the run held before its last write (``run.json``)
    and landed there, before the planned moment (the run was faster than the reference)."""


# --- the child ------------------------------------------------------------------------------
def _child(key: RunKey, root: str, suite: dict[str, Any], events: str | None, linger: float,
           hold: str | None) -> None:
    from rruav_bench import io
    from rruav_bench.suite.runner import SuiteProfile, run

    if events is not None:
        io.atomic_path = _announcing(io.atomic_path, Path(events), linger, hold)  # type: ignore[assignment]
    run(key, root, SuiteProfile.from_dict(suite))


def _announcing(atomic_path: Any, events: Path, linger: float, hold: str | None = None) -> Any:
    """``atomic_path`` that logs ``begin``/``written`` of every write to ``events``
    (one ``O_APPEND`` line each, so a kill never garbles the log) and lingers there;
    before a write of a file named ``hold`` it logs ``hold`` and waits to be killed."""

    def note(kind: str, path: Path) -> None:
        fd = os.open(events, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            os.write(fd, f"{kind} {path}\n".encode())
        finally:
            os.close(fd)
        time.sleep(linger)

    @contextmanager
    def wrapped(path: str | os.PathLike, suffix: str = ".tmp") -> Iterator[Path]:
        if hold is not None and Path(path).name == hold:
            note("hold", Path(path))
            while True:  # the parent kills it
                time.sleep(1.0)
        with atomic_path(path, suffix) as tmp:
            note("begin", Path(path))
            yield tmp
            note("written", Path(path))

    return wrapped


def _context() -> Any:
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(["rruav_bench.suite.chaos"])  # with the runner; children fork from it
    return ctx


def start(key: RunKey, root: Path, suite: dict[str, Any], events: Path | None = None,
          linger: float = 0.05, hold: str | None = None) -> Any:
    """Start the run in a child process (``events``: announce every file write there;
    ``hold``: the name of a file before whose write the child stops until it is killed)."""
    if hold is not None and events is None:
        raise ValueError("hold needs events: the parent learns from them that the child is held")
    proc = _context().Process(target=_child,
                              args=(key, str(root), suite, events and str(events), linger, hold))
    proc.start()
    return proc


def finish(key: RunKey, root: Path, suite: dict[str, Any], timeout: float = 600.0) -> int:
    """Run (or resume) the run to its end in a child process; its exit code."""
    proc = start(key, root, suite)
    proc.join(timeout)
    if proc.is_alive():
        proc.kill()
        proc.join()
        return -1
    return int(proc.exitcode)


def count_writes(key: RunKey, root: Path, suite: dict[str, Any]) -> tuple[int, float]:
    """Run once uninterrupted, announcing its writes: ``(writes, seconds)``."""
    events = root / EVENTS_FILE
    proc = start(key, root, suite, events, linger=0.0)
    while proc.is_alive() and not events.is_file():
        time.sleep(0.002)
    t0 = time.perf_counter()  # from its first write (config.json): the process start does not count
    proc.join()
    if proc.exitcode != 0:
        raise RuntimeError(f"the reference run of {key} failed (exit code {proc.exitcode})")
    return sum(1 for line in events.read_text().splitlines() if line.startswith("begin")), \
        time.perf_counter() - t0


# --- one trial ------------------------------------------------------------------------------
def trial(key: RunKey, root: Path, suite: dict[str, Any], reference: Path, kills: list[tuple[str, float]],
          linger: float = 0.02) -> Trial:
    """Kill the run as ``kills`` says — ``("time", seconds)`` after its start, or
    ``("write", n)`` at its n-th write event (``begin`` or ``written``) since the
    (re)start — resuming
    after each, then let it finish and compare it with the run under ``reference``."""
    out = Trial()
    run_dir = key.path(root)
    for i, (mode, at) in enumerate(kills):
        events = root / f"{EVENTS_FILE}.{i}"
        if mode == "time":  # held before run.json: a run faster than planned does not finish first
            proc = start(key, root, suite, events, 0.0, hold=DONE_FILE)
        else:
            proc = start(key, root, suite, events, linger)
        out.resumes += i > 0
        landed, held = _wait_and_kill(proc, mode, at, events)
        out.held += held
        if landed is None:  # a resumed run has fewer writes left than the plan's: it finishes first
            out.missed += 1
            if proc.exitcode != 0:
                out.problems.append(f"kill {i} ({mode} {at}): the run failed first (exit {proc.exitcode})")
            break
        out.kills.append(landed)
        problems, checked = check_folder_integrity(run_dir)
        out.files_checked += checked
        out.problems += [f"after kill {i} ({landed}): {p}" for p in problems]
    code = finish(key, root, suite)
    out.resumes += 1
    out.finished = code == 0 and (run_dir / "run.json").is_file()
    if not out.finished:
        out.problems.append(f"the resumed run did not finish (exit code {code})")
        return out
    problems, checked = check_folder_integrity(run_dir)
    out.files_checked += checked
    out.problems += problems + compare_runs(run_dir, key.path(reference))
    return out


def _wait_and_kill(proc: Any, mode: str, at: float, events: Path) -> tuple[str | None, bool]:
    """Kill ``proc`` at the moment ``mode``/``at`` names (seconds after its first
    write, or its ``at``-th write event): ``(where it landed, whether the child was
    held)``, where ``None`` when the process ended first. A child held before its last
    write is killed at once: it would only sleep there until the planned moment."""
    t0 = None  # the clock starts at the run's first write (config.json), not at the fork
    held = False
    while proc.is_alive():
        if t0 is None and events.is_file():
            t0 = time.perf_counter()
        if mode == "time" and t0 is not None:
            if time.perf_counter() - t0 >= at:
                where = f"time {time.perf_counter() - t0:.2f} s"
                break
            if _held(events):
                where, held = f"time {at:.2f} s{HELD}", True
                break
        if mode == "write" and events.is_file():
            lines = events.read_text().splitlines()
            if len(lines) >= at:
                where = f"write event {int(at)} ({lines[int(at) - 1]})"
                break
        time.sleep(0.002)
    else:
        proc.join()
        return None, False
    os.kill(proc.pid, signal.SIGKILL)
    proc.join()
    return where, held


def _held(events: Path) -> bool:
    """The child has announced that it is held (the last line of its events)."""
    lines = events.read_text().splitlines()
    return bool(lines) and lines[-1].startswith("hold ")


# --- checks ---------------------------------------------------------------------------------
def check_folder_integrity(run_dir: Path) -> tuple[list[str], int]:
    """Read back every file of a run folder: ``(problems, files read)``. A file
    the runner wrote must parse whole (JSON, CSV, ``.npz``, ``.pt``, markers);
    a checkpoint with its ``complete`` marker must load for resuming. Temporary
    files of interrupted writes are allowed (they are removed on resume) but
    never under a final name."""
    import pandas as pd
    import torch

    problems: list[str] = []
    checked = 0
    if not run_dir.is_dir():
        return problems, checked
    for path in sorted(p for p in run_dir.rglob("*") if p.is_file()):
        if path.name.startswith(".") and path.name.endswith(".tmp"):
            continue
        if any(part.startswith(DISCARDED) for part in path.relative_to(run_dir).parts):
            continue  # a checkpoint being deleted, already out of the step_* namespace
        rel = path.relative_to(run_dir)
        try:
            if path.suffix == ".json":
                json.loads(path.read_text())
            elif path.suffix == ".csv":
                pd.read_csv(path)
            elif path.suffix == ".npz":
                read_npz(path)
            elif path.suffix == ".pt":
                torch.load(path, map_location="cpu", weights_only=True)
            elif path.name == "complete":
                [int(v) for v in path.read_text().split()]
            checked += 1
        except Exception as err:
            problems.append(f"{rel}: unreadable ({type(err).__name__}: {err})")
    problems += _check_checkpoints(run_dir)
    return problems, checked


def _check_checkpoints(run_dir: Path) -> list[str]:
    from rruav_bench.algos.registry import get_method
    from rruav_bench.sim import SimConfig

    cfg_path = run_dir / "config.json"
    if not cfg_path.is_file():
        return []
    cfg = json.loads(cfg_path.read_text())
    spec = get_method(cfg["method"])
    if not spec.learns:
        return []
    problems = []
    for ckpt in sorted((run_dir / "checkpoints").glob("step_*")):
        if not (ckpt / "complete").is_file():
            continue
        try:
            spec.loader(ckpt, cfg["task"], SimConfig.from_dict(cfg["sim_config"]), resume=True)
        except Exception as err:
            problems.append(f"{ckpt.relative_to(run_dir)}: complete but cannot be resumed ({err})")
    return problems


def compare_runs(run_dir: Path, reference_dir: Path) -> list[str]:
    """Differences between a resumed run's results and the uninterrupted one's."""
    import torch

    problems = [f"{name} differs from the uninterrupted run's" for name in COMPARED
                if (reference_dir / name).is_file()
                and (run_dir / name).read_bytes() != (reference_dir / name).read_bytes()]
    a = torch.load(run_dir / "model" / "weights.pt", weights_only=True)
    b = torch.load(reference_dir / "model" / "weights.pt", weights_only=True)
    if not _same(a, b):
        problems.append("model/weights.pt differs from the uninterrupted run's")
    stale = [*run_dir.rglob(".*.tmp"), *run_dir.rglob(f"{DISCARDED}*")]
    leftovers = [str(p.relative_to(run_dir)) for p in stale]
    if leftovers:
        problems.append(f"temporary files left behind: {leftovers[:3]}")
    return problems


def _same(a: Any, b: Any) -> bool:
    import torch

    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    return isinstance(b, torch.Tensor) and torch.equal(a, b)


def plan_kills(rng: np.random.Generator, trials: int, kills_per_trial: int, writes: int,
               seconds: float) -> list[list[tuple[str, float]]]:
    """Random kill moments: alternate trials kill inside a random file write (one of
    the reference run's write events) and after a random delay (10-90 % of the
    reference run's duration; :func:`trial` holds such a run before its last write,
    so the kill lands even where the run is faster than the reference)."""
    plans = []
    for t in range(trials):
        plan: list[tuple[str, float]] = []
        for _ in range(kills_per_trial):
            if t % 2:
                plan.append(("write", float(rng.integers(1, 2 * writes))))  # begin/written events
            else:
                plan.append(("time", float(rng.uniform(0.1, 0.9) * seconds)))
        plans.append(plan)
    return plans


__all__ = ["Trial", "check_folder_integrity", "compare_runs", "count_writes", "finish", "plan_kills", "trial"]
