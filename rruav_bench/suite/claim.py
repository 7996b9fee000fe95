"""One process at a time per run folder: a claim that dies with its process.

Two sweeps started on the same results folder (a user twice, a Ray retry beside a
task that is still alive) must never train the same run at once: both would write
the same checkpoints. :func:`claim` takes an exclusive ``flock`` on
``<run folder>/.claim`` for as long as the run trains; the kernel drops the lock
when its process exits, however it exits (``SIGKILL`` included), so a claim never
outlives its holder and there is nothing stale to clean up. A second claimant gets
:class:`RunBusy` at once, naming the holder.

The lock is the operating system's (``fcntl.flock``): exclusive on a local disk
and on NFS mounts whose client maps ``flock`` onto NFS locks (Linux since 2.6.12).
Where ``fcntl`` does not exist (Windows) claims are not taken and a warning says so.
"""

from __future__ import annotations

import os
import socket
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

CLAIM_FILE = ".claim"
"""The lock file in a run folder; it holds ``pid host`` of the holder, for the message."""

__all__ = ["CLAIM_FILE", "RunBusy", "claim"]


class RunBusy(ValueError):
    """Another live process holds the run's claim."""


def holder(path: Path) -> str:
    """Who holds the claim, as written there (``pid 123 on host``)."""
    try:
        pid, _, host = path.read_text().strip().partition(" ")
    except OSError:
        return "another process"
    return f"pid {pid} on {host}" if pid else "another process"


@contextmanager
def claim(run_dir: Path) -> Iterator[None]:
    """Hold ``run_dir``'s claim for the ``with`` block; :class:`RunBusy` if a live
    process holds it. The claim file is removed on a normal exit (while still
    locked, so no claimant can lock a file that is being removed)."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    path = run_dir / CLAIM_FILE
    if fcntl is None:  # pragma: no cover - Windows
        warnings.warn("no fcntl on this platform: runs are not claimed; do not start two sweeps "
                      "on one results folder", RuntimeWarning, stacklevel=3)
        yield
        return
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise RunBusy(f"{run_dir}: {holder(path)} is training this run; wait for it to finish "
                          "(a rerun then skips it) or use another --results folder") from None
        try:  # the holder before us may have removed the file between our open and lock
            current = os.stat(path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            current = False
        if current:
            break
        os.close(fd)
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()} {socket.gethostname()}\n".encode())
        yield
    finally:
        path.unlink(missing_ok=True)
        os.close(fd)
