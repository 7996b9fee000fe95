"""bench/learning_step.py: the timer it wraps ``learn``'s parts in, and a short run
whose parts add up to the step."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
import learning_step
from learning_step import timed


def test_timed_adds_each_call_and_keeps_results_and_errors(monkeypatch):
    clock = iter([1.0, 1.5, 10.0, 12.0])
    monkeypatch.setattr(learning_step.time, "perf_counter", lambda: next(clock))
    store = {"part": 0.25}

    def fn(x):
        if x < 0:
            raise ValueError("negative")
        return 2 * x

    wrapped = timed(store, "part", fn)
    assert wrapped(3) == 6
    assert store["part"] == pytest.approx(0.75)
    with pytest.raises(ValueError, match="negative"):
        wrapped(-1)
    assert store["part"] == pytest.approx(2.75)  # a call that raised still counts
    assert wrapped.__name__ == "fn"


def test_a_short_run_reports_every_part_and_their_shares_add_up(tmp_path, monkeypatch):
    out = tmp_path / "step.md"
    monkeypatch.setattr(sys, "argv", ["learning_step.py", "--task", "open", "--profile", "smoke",
                                      "--steps", "5", "--out", str(out)])
    assert learning_step.main() == 0
    text = out.read_text()
    rows = dict(re.findall(r"^\| (\w+) \| [\d.]+ \| ([\d.]+)% \|$", text, flags=re.M))
    assert set(rows) == {"update", "shield", "simulator", "acting", "rest"}
    assert sum(float(v) for v in rows.values()) == pytest.approx(100.0, abs=0.3)
    assert "- 5 timed steps (40 transitions, 5 updates)" in text
