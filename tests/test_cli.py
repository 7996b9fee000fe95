"""The command line: each subcommand works, and bad input is one line on
stderr with exit status 2, never a traceback."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from rruav_bench.cli import main


def test_list(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for word in ("gate", "lab", "dmaddpg", "planner", "smoke"):
        assert word in out
    assert "assembled_release" in out
    assert "profile aliases: apart = assembled, release = assembled_release" in out


@pytest.mark.parametrize(("given", "profile"), [("release", "assembled_release"), ("apart", "assembled"),
                                                ("split", "split")])
def test_a_profile_s_old_name_reads_as_the_profile(given, profile):
    from rruav_bench.cli import build_parser

    assert build_parser().parse_args(["reproduce", "--profile", given]).profile == profile
    assert build_parser().parse_args(["train", "--method", "dmaddpg", "--task", "gate",
                                      "--profile", given]).profile == profile


def test_rollout_writes_metrics(tmp_path, capsys):
    out = tmp_path / "r.csv"
    assert main(["rollout", "--task", "open", "--episodes", "3", "--num-envs", "2", "--heldout",
                 "--set", "max_steps=30", "--out", str(out)]) == 0
    rows = pd.read_csv(out)
    assert len(rows) == 3 and (rows["steps"] == 30).all()
    assert "formation_ratio" in capsys.readouterr().out


def test_render_writes_png(tmp_path):
    out = tmp_path / "g.png"
    assert main(["render", "--task", "gate", "--steps", "5", "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["rollout", "--task", "maze"], "unknown task 'maze'"),
        (["rollout", "--set", "k=3"], "SimConfig.k: 3 is out of range"),
        (["rollout", "--set", "n_modulez=4"], "unknown key(s) 'n_modulez'"),
        (["rollout", "--set", "novalue"], "expected KEY=VALUE"),
        (["rollout", "--episodes", "0"], "--episodes"),
        (["render", "--steps", "999", "--out", "x.png"], "--steps must be in [0, 250]"),
    ],
)
def test_bad_input_is_one_line(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("load", [0.2, 3.5])
def test_the_estimate_says_when_other_processes_share_the_cpu(load, tmp_path, monkeypatch, capsys):
    import os

    from rruav_bench.suite import runner

    monkeypatch.setattr(os, "getloadavg", lambda: (load, load, load))
    monkeypatch.setattr(runner, "estimate_seconds", lambda key, suite=None: 1800.0)
    argv = ["reproduce", "--profile", "smoke", "--tasks", "gate", "--methods", "dmaddpg", "--jobs", "1",
            "--estimate", "--results", str(tmp_path)]
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert "gate/dmaddpg: 0.50 h per run" in err and "about 0.5 h of training at --jobs 1" in err
    assert ("load average 3.5 on" in err and "share the CPU" in err) == (load > 1)
    assert not any(tmp_path.iterdir())  # nothing trained


def test_the_estimate_counts_the_runs_finished_already_apart(tmp_path, monkeypatch, capsys):
    from rruav_bench.suite import runner
    from rruav_bench.suite.results import RunKey

    runner.run(RunKey("smoke", "gate", "planner", 0), tmp_path)  # finished: reproduce skips it
    wall = json.loads((tmp_path / "smoke/gate/planner/seed_0/run.json").read_text())["wall_seconds"]
    monkeypatch.setattr(runner, "estimate_seconds", lambda key, suite=None: 1800.0)
    argv = ["reproduce", "--profile", "smoke", "--tasks", "gate", "--methods", "dmaddpg", "planner",
            "--jobs", "1", "--estimate", "--results", str(tmp_path)]
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert "about 1.0 h of training at --jobs 1 for its 2 run(s)" in err  # the whole sweep
    assert f"1 finished already ({wall / 3600:.2f} h in their run.json" in err
    assert "1 left: about 0.5 h" in err
    assert not (tmp_path / "smoke/gate/dmaddpg").exists()  # nothing trained
