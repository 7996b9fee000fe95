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
    monkeypatch.setattr(runner, "estimate_seconds", lambda key, suite=None, rc=None: 1800.0)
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
    monkeypatch.setattr(runner, "estimate_seconds", lambda key, suite=None, rc=None: 1800.0)
    argv = ["reproduce", "--profile", "smoke", "--tasks", "gate", "--methods", "dmaddpg", "planner",
            "--jobs", "1", "--estimate", "--results", str(tmp_path)]
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert "about 1.0 h of training at --jobs 1 for its 2 run(s)" in err  # the whole sweep
    assert f"1 finished already ({wall / 3600:.2f} h in their run.json" in err
    assert "1 left: about 0.5 h" in err
    assert not (tmp_path / "smoke/gate/dmaddpg").exists()  # nothing trained


# --- overrides of the commands that train: --set (learner), --sim (model) ----------------------------
OVERRIDDEN = "smoke+lr_actor=0.0003+n_timesteps=500+sim.gap_penalty=0.2"


def test_a_number_in_exponent_form_is_a_number():
    from rruav_bench.cli import parse_overrides

    assert parse_overrides(["lr_actor=3e-4", "a=1E5", "b=-2.5e+1", "c=0.001", "d=true", "e=[64, 64]",
                             "f=geodesic", "g=null", "h=3"]) == {
        "lr_actor": 3e-4, "a": 1e5, "b": -25.0, "c": 0.001, "d": True, "e": [64, 64], "f": "geodesic",
        "g": None, "h": 3}


def test_the_folder_of_an_overridden_run_is_readable_or_a_hash():
    from rruav_bench.suite.runconfig import Overrides, split_overridden

    o = Overrides({"n_timesteps": 500, "lr_actor": 3e-4}, {"gap_penalty": 0.2})
    assert o.folder("smoke") == OVERRIDDEN  # learner keys sorted, then the model's as sim.<key>
    assert Overrides({"lr_actor": 3e-4}, {"gap_penalty": 0.2}).folder("quick") == \
        "quick+lr_actor=0.0003+sim.gap_penalty=0.2"
    assert Overrides({"hidden": [64, 64], "demo_q_filter": False}).folder("quick") == \
        "quick+demo_q_filter=false+hidden=64,64"
    assert Overrides().folder("quick") == "quick"
    hashed = Overrides({"device": "cuda:0/1"}).folder("quick")  # '/' and ':' are not for a folder name
    assert hashed.startswith("quick~") and len(hashed) == len("quick~") + 10
    assert Overrides({"device": "cuda:0/1"}).folder("quick") == hashed  # stable
    long = Overrides({f"k{i}": 0.123456789 for i in range(10)}).folder("quick")
    assert long.startswith("quick~")
    assert split_overridden(OVERRIDDEN) == ("smoke", OVERRIDDEN[len("smoke"):])
    assert split_overridden(hashed) == ("quick", hashed[len("quick"):])
    assert split_overridden("quick") is None and split_overridden("quick+a/b") is None


def _train_dmaddpg(root, *extra: str) -> list[str]:
    return ["train", "--method", "dmaddpg", "--task", "open", "--profile", "smoke", "--results", str(root),
            *extra]


def test_train_takes_overrides_into_a_folder_of_their_own(tmp_path, capsys):
    argv = _train_dmaddpg(tmp_path, "--set", "n_timesteps=500", "lr_actor=3e-4", "--sim", "gap_penalty=0.2")
    assert main(argv) == 0
    folder = tmp_path / OVERRIDDEN / "open" / "dmaddpg" / "seed_0"
    assert [p.name for p in tmp_path.iterdir()] == [OVERRIDDEN]  # never the profile's own folder
    cfg = json.loads((folder / "config.json").read_text())
    assert cfg["profile"] == OVERRIDDEN and cfg["n_timesteps"] == 500
    assert cfg["overrides"] == {"base": "smoke", "set": {"lr_actor": 0.0003, "n_timesteps": 500},
                                "sim": {"gap_penalty": 0.2}}
    assert cfg["method_config"]["lr_actor"] == 0.0003 and cfg["sim_config"]["gap_penalty"] == 0.2
    assert cfg["method_config"]["hidden"] == [32, 32]  # the rest is the profile's
    assert f"results in {folder}" in capsys.readouterr().out
    # the same overrides, spelled and ordered otherwise: the same run, finished
    again = _train_dmaddpg(tmp_path, "--sim", "gap_penalty=0.20", "--set", "lr_actor=0.0003",
                           "--set", "n_timesteps=500")
    assert main(again) == 0 and "already finished" in capsys.readouterr().out
    # its config.json alone reruns it, to the same place
    assert main(["train", "--from-config", str(folder / "config.json"), "--results", str(tmp_path)]) == 0
    assert "already finished" in capsys.readouterr().out
    # another configuration in the folder (the profile edited since): refused, untouched
    before = (folder / "config.json").read_bytes()
    edited = json.loads(before)
    edited["method_config"]["tau"] = 0.5
    (folder / "config.json").write_text(json.dumps(edited))
    assert main(argv) == 2
    assert "holds a run with a different configuration (method_config.tau" in capsys.readouterr().err
    # another thread count is the same run (it changes no number: EXECUTION_FIELD)
    edited = json.loads(before)
    edited["method_config"]["torch_threads"] += 1
    (folder / "config.json").write_text(json.dumps(edited))
    assert main(argv) == 0 and "already finished" in capsys.readouterr().out
    (folder / "config.json").write_bytes(before)
    # the commands that read results/ take the overridden folder as the profile
    args = ["--method", "dmaddpg", "--task", "open", "--profile", OVERRIDDEN, "--results", str(tmp_path)]
    assert main(["eval", *args, "--episodes", "1", "--sim", "max_steps=5"]) == 0
    assert "the model changed: max_steps=5" in capsys.readouterr().out
    assert main(["eval", *args, "--episodes", "1", "--sim", "max_steps=5", "--set", "max_steps=5"]) == 2
    assert "--sim max_steps and --set max_steps: given twice" in capsys.readouterr().err
    assert main(["replay", *args, "--out", str(tmp_path / "r.gif")]) == 0


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--set", "lr_actorr=0.1"], "--set: unknown key(s) 'lr_actorr' for dmaddpg (MaddpgConfig); "
                                     "allowed: n_timesteps, action_l2_docked"),
        (["--set", "lr_actor=fast"], "--set: MaddpgConfig.lr_actor: expected a number, got 'fast'"),
        (["--set", "batch_size=0"], "--set: MaddpgConfig.batch_size: 0 is out of range"),
        (["--set", "n_timesteps=-5"], "--set n_timesteps: -5; expected an integer in [1, inf)"),
        (["--set", "lr_actor=1", "lr_actor=2"], "--set lr_actor: given twice"),
        (["--sim", "gap_penaltyy=0.2"], "--sim: SimConfig: unknown key(s) 'gap_penaltyy'; allowed: "),
        (["--sim", "gap_penalty=-1"], "--sim: SimConfig.gap_penalty: -1 is out of range"),
        (["--sim", "leader_switch=false"], "--sim leader_switch: fixed by the method dmaddpg"),
        (["--sim", "n_modules=4"], "--sim n_modules: fixed by the task open"),
        (["--sim", "novalue"], "--sim: expected KEY=VALUE, got 'novalue'"),
    ],
)
def test_bad_overrides_are_one_line_naming_the_key(extra, message, tmp_path, capsys):
    assert main(_train_dmaddpg(tmp_path, *extra)) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not any(tmp_path.iterdir())


def test_overrides_are_refused_where_they_do_not_apply(tmp_path, capsys):
    assert main(["train", "--from-config", str(tmp_path / "config.json"), "--set", "lr_actor=0.1",
                 "--results", str(tmp_path)]) == 2
    assert "--from-config takes the run from the file; drop --set" in capsys.readouterr().err
    # every method of the selection must have the field: IDDPG's rate is learning_rate, the planner has none
    assert main(["reproduce", "--profile", "smoke", "--set", "lr_actor=0.1", "--results", str(tmp_path)]) == 2
    assert "--set: unknown key(s) 'lr_actor' for iddpg (IddpgConfig)" in capsys.readouterr().err
    assert main(["reproduce", "--profile", "smoke", "--methods", "dmaddpg", "planner",
                 "--set", "lr_actor=0.1", "--results", str(tmp_path)]) == 2
    assert "--set: unknown key(s) 'lr_actor' for planner (PlannerConfig)" in capsys.readouterr().err
    assert main(["reproduce", "--profile", "smoke", "--methods", "planner", "--set", "n_timesteps=10",
                 "--results", str(tmp_path)]) == 2
    assert "--set n_timesteps: planner does not learn" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_reproduce_and_sweep_take_overrides(tmp_path, capsys):
    assert main(["reproduce", "--profile", "smoke", "--methods", "planner", "--sim", "max_steps=60",
                 "--results", str(tmp_path / "r"), "--figs", str(tmp_path / "figs"), "--jobs", "1"]) == 0
    err = capsys.readouterr().err
    assert f"smoke with --sim max_steps=60: its runs go to {tmp_path / 'r' / 'smoke+sim.max_steps=60'}" in err
    run = tmp_path / "r" / "smoke+sim.max_steps=60" / "gate" / "planner" / "seed_0"
    assert json.loads((run / "config.json").read_text())["sim_config"]["max_steps"] == 60
    assert (run.parents[2] / "summary.csv").is_file() and not (tmp_path / "r" / "smoke").exists()
    assert main(["figs", "--profile", "smoke+sim.max_steps=60", "--results", str(tmp_path / "r"),
                 "--figs", str(tmp_path / "figs2")]) == 0
    grid = tmp_path / "tiny.yaml"
    grid.write_text("name: tiny\nmethod: dmaddpg\ntasks: [open]\nprofiles:\n  smoke:\n    seeds: [0]\n"
                    "    n_timesteps: 300\n    eval_episodes: 1\n    trajectory_episodes: 0\n"
                    "    checkpoint_every: 300\ngroups:\n  g:\n    - {name: a}\n"
                    "    - {name: b, method: {lr_actor: 0.01}}\n")
    sweep = ["sweep", str(grid), "--profile", "smoke", "--results", str(tmp_path / "s"), "--jobs", "1",
             "--figs", str(tmp_path / "sfigs")]
    assert main([*sweep, "--set", "lr_actor=0.001"]) == 2  # a cell sets it: the override would undo the cell
    assert "--set lr_actor: cell 'b' of" in capsys.readouterr().err and not (tmp_path / "s").exists()
    assert main([*sweep, "--set", "batch_size=32"]) == 0
    folder = tmp_path / "s" / "tiny-smoke+batch_size=32"
    assert sorted(p.name for p in (folder / "open").iterdir()) == ["a", "b"]
    cells = json.loads((folder / "cells.json").read_text())
    assert cells["overrides"] == {"set": {"batch_size": 32}, "sim": {}}
    b = json.loads((folder / "open" / "b" / "seed_0" / "config.json").read_text())
    assert b["method_config"]["lr_actor"] == 0.01 and b["method_config"]["batch_size"] == 32
    assert b["variant"] == {"name": "b", "group": "g"} and b["overrides"]["base"] == "tiny-smoke"
