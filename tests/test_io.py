"""Atomic writes: a reader sees the old file or the new one, never a part, and no temporary is left."""

from __future__ import annotations

import os

import pytest

from rruav_bench.io import atomic_path, atomic_write, atomic_write_text


def test_atomic_write_replaces_and_fails_cleanly(tmp_path):
    target = tmp_path / "sub" / "result.csv"
    atomic_write_text(target, "old\n")
    assert target.read_text() == "old\n"

    def half_then_crash(f):
        f.write("new, but only ha")
        raise RuntimeError("killed")

    with pytest.raises(RuntimeError, match="killed"):
        atomic_write(target, half_then_crash)
    assert target.read_text() == "old\n"
    assert sorted(p.name for p in target.parent.iterdir()) == ["result.csv"]


def test_file_mode_follows_the_umask_not_mkstemp(tmp_path):
    old = os.umask(0o022)
    try:
        path = atomic_write_text(tmp_path / "a.json", "{}")
        with atomic_path(tmp_path / "b.gif", suffix=".gif") as tmp:
            assert tmp.suffix == ".gif" and tmp.parent == tmp_path
            tmp.write_bytes(b"GIF89a")
    finally:
        os.umask(old)
    assert oct(path.stat().st_mode & 0o777) == "0o644"
    gif = tmp_path / "b.gif"
    assert gif.read_bytes() == b"GIF89a" and oct(gif.stat().st_mode & 0o777) == "0o644"
