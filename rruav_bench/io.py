"""Atomic file output: write to a temporary file beside the target, fsync it,
``os.replace`` it onto the target, fsync the folder — a reader never sees a
half-written result, and after a power loss a file is either the old one or
the new one. And the readers of the files it writes: a JSON object of a named
format, an ``.npz`` without pickles."""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

import numpy as np


def _umask_mode() -> int:
    """The mode a plain ``open()`` would give a new file (mkstemp makes them 0600)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def atomic_write(path: str | os.PathLike, write: Callable[[IO[Any]], None], binary: bool = False) -> Path:
    """Call ``write(fileobj)`` on a temporary file and move it to ``path``."""
    text_args: dict[str, Any] = {} if binary else {"newline": ""}
    with atomic_path(path) as tmp, open(tmp, "wb" if binary else "w", **text_args) as f:
        write(f)  # closed (flushed) before atomic_path fsyncs and moves it
    return Path(path)


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    return atomic_write(path, lambda f: f.write(text))


def atomic_write_csv(path: str | os.PathLike, frame: Any) -> Path:
    """Write a pandas DataFrame as CSV atomically."""
    return atomic_write(path, lambda f: frame.to_csv(f, index=False))


@contextmanager
def atomic_path(path: str | os.PathLike, suffix: str = ".tmp") -> Iterator[Path]:
    """A temporary path beside ``path`` for writers that want a file name (e.g.
    matplotlib's animation writers, which pick the format from ``suffix``); on
    success it is fsynced and moved to ``path``, on failure removed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.chmod(tmp, _umask_mode())
        os.replace(tmp, path)
        _fsync_dir(path.parent)  # the rename itself survives a power loss
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # a platform without directory file descriptors
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def read_format_json(file: str | os.PathLike, fmt: str, missing: str) -> dict[str, Any]:
    """The JSON object of ``file`` whose ``format`` is ``fmt``; a ``ValueError``
    ``missing`` when there is no file, else one that names the file when it is not
    valid JSON or of another format."""
    file = Path(file)
    try:
        meta = json.loads(file.read_text())
    except FileNotFoundError:
        raise ValueError(missing) from None
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise ValueError(f"{file}: not valid JSON ({err})") from None
    if not isinstance(meta, dict) or meta.get("format") != fmt:
        got = meta.get("format") if isinstance(meta, dict) else None
        raise ValueError(f"{file}: format {got!r}, expected {fmt!r}")
    return meta


def read_npz(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Every array of an ``.npz`` file, loaded (never a pickle)."""
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}
