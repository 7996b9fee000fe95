"""bench/benchmarl_open.py's bookkeeping: a diverged run is recorded, not a crash;
the JSON is written after each algorithm; a rerun skips what the file holds and
refuses a file of other settings. BenchMARL's training is replaced by its two
ways of ending (the deadline, a NaN action), so no learning runs here."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

pytest.importorskip("benchmarl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

import benchmarl_open

from rruav_bench.sim import NonFiniteActions


def _ends(monkeypatch, how: dict[str, Exception]) -> list[str]:
    """``Experiment.run`` ends at once, per algorithm as ``how`` says; the algorithms run."""
    ran = []

    def run(exp):
        name = type(exp.algorithm_config).__name__.removesuffix("Config").lower()
        ran.append(name)
        raise how[name]

    monkeypatch.setattr(benchmarl_open.Experiment, "run", run)
    return ran


def test_a_diverged_run_is_recorded_and_the_file_written_after_each_algorithm(monkeypatch, tmp_path):
    out = tmp_path / "r.json"
    ran = _ends(monkeypatch, {"mappo": NonFiniteActions("Sim.step: actions contain NaN"),
                              "ippo": benchmarl_open.Deadline()})
    argv = ["--minutes", "0.01", "--algorithms", "mappo", "ippo", "--episodes", "2", "--out", str(out),
            "--logs", str(tmp_path / "logs")]
    assert benchmarl_open.main(argv) == 0
    assert ran == ["mappo", "ippo"]
    saved = json.loads(out.read_text())
    assert saved["results"]["mappo"]["diverged"] == "Sim.step: actions contain NaN"
    assert "reached" not in saved["results"]["mappo"]  # no score for a diverged run
    ippo = saved["results"]["ippo"]
    assert "diverged" not in ippo and set(benchmarl_open.SCORES) <= set(ippo)
    assert ippo["frames"] == 0 and ippo["iterations"] == 0
    # a rerun with the same settings trains only what the file lacks: here nothing
    ran = _ends(monkeypatch, {})
    assert benchmarl_open.main(argv) == 0
    assert ran == [] and json.loads(out.read_text()) == saved


def test_a_file_of_other_settings_is_refused(tmp_path):
    out = tmp_path / "r.json"
    header = {"task": "open", "seed": 1, "episodes": 2, "minutes_each": 0.01}
    out.write_text(json.dumps({**header, "results": {}}))
    with pytest.raises(SystemExit, match="other settings"):
        benchmarl_open.main(["--minutes", "0.01", "--seed", "0", "--episodes", "2", "--out", str(out)])
