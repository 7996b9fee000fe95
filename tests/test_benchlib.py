"""bench/benchlib.py, the throughput benches' shared statistics and report."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
from benchlib import Report, Samples, verdict, versions


def test_samples_statistics_by_hand():
    s = Samples([4.0, 1.0, 2.0, 3.0, 5.0])
    assert s.median == 3.0
    assert s.best == 1.0
    assert s.slowest_over_fastest == 5.0
    # inclusive quartiles of 1..5 are 2 and 4: half the IQR is 1, relative to the median 3
    assert s.half_iqr == pytest.approx(1.0 / 3.0)
    assert Samples([2.0]).half_iqr == 0.0


def test_verdict():
    assert verdict(20.0, 20.0) == "met"
    assert verdict(19.9, 20.0) == "missed"
    assert verdict(math.nan, 20.0) == "n/a"
    assert verdict(1.0, None) == ""


def test_report_echoes_and_writes(tmp_path):
    echoed: list[str] = []
    out = Report(echo=echoed.append)
    out("a")
    out.extend(["b", "c"])
    out.write(tmp_path / "sub" / "report.md")
    assert echoed == ["a", "b", "c"]
    assert (tmp_path / "sub" / "report.md").read_text() == "a\nb\nc\n"
    assert list((tmp_path / "sub").iterdir()) == [tmp_path / "sub" / "report.md"]  # no temporary left


def test_versions_names_a_missing_distribution():
    assert versions(["no-such-distribution-x"]).endswith("no-such-distribution-x (not installed)")
