"""`rruav-bench reproduce --profile smoke` end to end, and the suite commands' bad input."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import matplotlib.image as mpimg
import pandas as pd
import pytest

from rruav_bench.cli import main
from rruav_bench.sim.metrics import metric_names
from rruav_bench.suite.results import RunKey
from rruav_bench.suite.runner import load_suite

PNG = b"\x89PNG\r\n\x1a\n"
RUN_FILES = {"config.json", "progress.csv", "eval.csv", "trajectories.npz", "run.json"}
FIGURES = {"fig5_reward_curves.png", "fig5_reward_curves_methods.png", "fig6_trajectories.png",
           "fig6_trajectories_maddpg.png", "fig6_trajectories_iddpg.png", "fig6_trajectories_planner.png",
           "comparison.png", "sample_efficiency.png"}


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    root = tmp_path_factory.mktemp("suite")
    code = main(["reproduce", "--profile", "smoke", "--results", str(root / "results"),
                 "--figs", str(root / "figs"), "--jobs", "2"])
    return code, root


def test_smoke_profile_writes_every_file_and_figure(smoke):
    code, root = smoke
    assert code == 0
    suite = load_suite("smoke")
    for key in suite.keys("smoke"):
        folder = key.path(root / "results")
        assert RUN_FILES <= {p.name for p in folder.iterdir()}, key
        ev = pd.read_csv(folder / "eval.csv")
        assert len(ev) == suite.eval_episodes
        assert list(ev.columns) == ["layout_seed", *metric_names(5), "split_rejoin"]
        assert json.loads((folder / "run.json").read_text())["finished"] is True
        if key.method != "planner":  # the kept policy and the held-out curve (2 layouts every 1000)
            assert {p.name for p in (folder / "policy").iterdir()} == {"actor.pt", "policy.json"}
            curve = pd.read_csv(folder / "validation.csv")
            assert curve["transitions"].iloc[0] == 0 and len(curve) % suite.validation_episodes == 0
    summary = pd.read_csv(root / "results" / "smoke" / "summary.csv")
    assert set(summary["method"]) == set(suite.methods) and set(summary["task"]) == set(suite.tasks)
    summary_md = (root / "results" / "smoke" / "summary.md").read_text()
    assert summary_md.startswith("### gate") and "### The paper's claims" in summary_md
    claims = pd.read_csv(root / "results" / "smoke" / "claims.csv")
    assert set(claims["claim"]) == {"a", "b", "c", "d"}  # smoke has every method on gate
    assert set(claims["verdict"]) <= {"shown", "not shown", "refuted"}
    assert (root / "results" / "smoke" / "improvement.csv").is_file()
    assert (root / "results" / "smoke" / "marl_eval.json").is_file()
    assert {p.name for p in (root / "figs").iterdir()} == FIGURES
    for name in FIGURES:
        path = root / "figs" / name
        assert path.read_bytes()[:8] == PNG and path.stat().st_size > 5000, name
        h, w, _ = mpimg.imread(path).shape
        assert h > 200 and w > 200


def test_rerun_skips_finished_runs_and_figs_needs_only_results(smoke, capsys):
    _, root = smoke
    before = (RunKey("smoke", "gate", "dmaddpg", 0).path(root / "results") / "eval.csv").read_bytes()
    assert main(["reproduce", "--profile", "smoke", "--results", str(root / "results"),
                 "--figs", str(root / "figs2"), "--jobs", "1"]) == 0
    err = capsys.readouterr().err
    assert err.count("skip  smoke/gate/") == 4 and "sweep:" not in err
    assert (RunKey("smoke", "gate", "dmaddpg", 0).path(root / "results") / "eval.csv").read_bytes() == before
    assert main(["reproduce", "--profile", "smoke", "--results", str(root / "results"), "--methods",
                 "planner", "--seeds", "0", "--figs", str(root / "figs2"), "--jobs", "1"]) == 0  # a slice
    err = capsys.readouterr().err
    assert err.count("skip  ") == 1 and "skip  smoke/gate/planner/seed_0  (finished)" in err
    assert main(["figs", "--profile", "smoke", "--results", str(root / "results"),
                 "--figs", str(root / "figs3")]) == 0
    assert {p.name for p in (root / "figs3").iterdir()} == FIGURES


def test_replay_and_eval_of_a_finished_run(smoke, tmp_path, capsys):
    _, root = smoke
    gif = tmp_path / "ep.gif"
    args = ["--method", "planner", "--task", "gate", "--seed", "0", "--profile", "smoke",
            "--results", str(root / "results")]
    assert main(["replay", *args, "--out", str(gif)]) == 0
    assert gif.read_bytes()[:6] == b"GIF89a"
    out = tmp_path / "ev.csv"
    assert main(["eval", *args, "--out", str(out)]) == 0
    saved = pd.read_csv(RunKey("smoke", "gate", "planner", 0).path(root / "results") / "eval.csv")
    pd.testing.assert_frame_equal(pd.read_csv(out), saved)
    # under a changed model: the planner that may not leave the start reaches nothing
    short = tmp_path / "short.csv"
    assert main(["eval", *args, "--set", "max_steps=1", "--out", str(short)]) == 0
    assert "the model changed: max_steps=1" in capsys.readouterr().out
    assert (pd.read_csv(short)["steps"] == 1).all() and (pd.read_csv(short)["reached"] == 0).all()
    args[1] = "dmaddpg"
    assert main(["eval", *args, "--episodes", "2"]) == 0
    assert "2 held-out layouts" in capsys.readouterr().out


@pytest.mark.parametrize("argv, message", [
    (["figs", "--profile", "smoke", "--results", "{tmp}/none"], "no finished runs"),
    (["eval", "--method", "dmaddpg", "--task", "gate", "--profile", "smoke", "--results", "{tmp}/none"],
     "config.json: missing"),
    (["replay", "--method", "planner", "--task", "gate", "--profile", "smoke", "--results", "{tmp}/none"],
     "none"),
    (["reproduce", "--profile", "smoke", "--results", "{tmp}/bad", "--jobs", "0"], "--jobs"),
])
def test_bad_suite_input_is_one_line_and_exit_2(argv, message, tmp_path, capsys):
    assert main([a.format(tmp=tmp_path) for a in argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err and "Traceback" not in err


@pytest.mark.parametrize("argv", [
    ["train", "--method", "ppo", "--task", "gate"],
    ["train", "--method", "dmaddpg", "--task", "moon"],
    ["reproduce", "--profile", "huge"],
])
def test_unknown_method_task_or_profile_is_refused_by_the_parser(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert "invalid choice" in capsys.readouterr().err


def test_a_results_folder_of_another_configuration_is_refused_untouched(smoke, tmp_path, capsys):
    _, root = smoke
    folder = RunKey("smoke", "gate", "planner", 0).path(tmp_path)
    folder.mkdir(parents=True)
    source = RunKey("smoke", "gate", "planner", 0).path(root / "results") / "config.json"
    cfg = json.loads(source.read_text())
    cfg["sim_config"]["k"] = 0.5
    (folder / "config.json").write_text(json.dumps(cfg))
    before = (folder / "config.json").read_bytes()
    code = main(["train", "--method", "planner", "--task", "gate", "--profile", "smoke",
                 "--results", str(tmp_path)])
    assert code == 2
    err = capsys.readouterr().err
    assert "different configuration (sim_config.k: 0.5 there, 0.9 now)" in err
    assert (folder / "config.json").read_bytes() == before and len(list(folder.iterdir())) == 1


WRITERS_CHECK = textwrap.dedent("""
    import sys
    import rruav_bench.suite.sweep as sweep_module
    WRITERS = ("rruav_bench.suite.summary", "rruav_bench.plots.figures")

    def loaded():
        return " ".join(m for m in WRITERS if m in sys.modules) or "none"

    def stand_in(*args, **kwargs):  # where the hours of training would start
        print("at the sweep:", loaded())
        raise SystemExit(0)

    sweep_module.sweep_runs = stand_in  # what reproduce calls with its resolved runs
    from rruav_bench.cli import main
    print("before:", loaded())
    main(["reproduce", "--profile", "smoke", "--results", sys.argv[1]])
""")


def test_a_sweep_imports_its_writers_before_it_trains(tmp_path):
    # a sweep of hours must not import the summary and figure code from a checkout edited meanwhile
    out = subprocess.run([sys.executable, "-c", WRITERS_CHECK, str(tmp_path)], capture_output=True, text=True,
                         check=True).stdout.splitlines()
    assert out == ["before: none", "at the sweep: rruav_bench.suite.summary rruav_bench.plots.figures"]

