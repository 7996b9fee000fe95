"""``marl_eval.json``: marl-eval's JSON format written from hand-built run folders, exactly;
``rruav-bench export`` and ``figs`` write it; id-marl-eval's own pipeline reads it back."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from rruav_bench.cli import main
from rruav_bench.suite.export import marl_eval_data, marl_eval_problems, write_marl_eval
from rruav_bench.suite.results import RunKey
from tests.run_folders import episodes_frame, write_run

LAYOUTS = [7, 8, 9]
METHODS = ("dmaddpg", "maddpg", "iddpg", "planner")
MARL_EVAL_INSTALL = "pip install colorama && pip install --no-deps id-marl-eval==0.0.4 (docs/results.md)"


def final(method: str, seed: int) -> pd.DataFrame:
    """The eval.csv of a run: the return tells the runs apart, ``time_to_goal`` has a NaN
    (it is not exported)."""
    offset = 10 * METHODS.index(method) + seed if method != "planner" else 0
    return episodes_frame(LAYOUTS, success=[1, 0, 1], formation_ratio=[0.5, 0.25, 0.75],
                          obstacle_collisions=[0, 3, 0], module_collisions=[2, 0, 0],
                          module_contact_steps=[1, 0, 0], module_penetration=[0.25, 0, 0],
                          path_length=[10, 11, 12], conflict=[0.1, 0.2, 0.3], time_to_goal=[5, np.nan, 6],
                          **{"return": [-1.5 - offset, -2.0, -0.5]})


def curve(timesteps: tuple[int, ...], per_transition: int = 1) -> pd.DataFrame:
    """A validation.csv: one evaluation of three validation layouts per point (``transitions``
    joint, ``timesteps`` the learner's), written out of order."""
    frames = [episodes_frame([70, 71, 72], success=[k % 2, 0, 1], **{"return": [-k, -k, -k]})
              for k in range(len(timesteps))]
    frames = [f.assign(timesteps=t, transitions=t // per_transition)[["transitions", "timesteps", *f.columns]]
              for f, t in zip(frames, timesteps, strict=True)]
    return pd.concat(frames[::-1], ignore_index=True)


@pytest.fixture
def results(tmp_path: Path) -> Path:
    """Profile ``p``: gate and open, every method, seeds 0 and 1, a learning curve of two
    evaluations (1000 and 2000 joint transitions: IDDPG counts 5 per joint transition)."""
    for task in ("gate", "open"):
        for method in METHODS:
            for seed in (0, 1):
                learns, per = method != "planner", 5 if method == "iddpg" else 1
                write_run(tmp_path, RunKey("p", task, method, seed), final(method, seed),
                          n_timesteps=2000 * per * learns,
                          validation=curve((1000 * per, 2000 * per), per) if learns else None)
    return tmp_path


def strict_json(text: str) -> object:
    def no_constant(name: str) -> None:
        raise AssertionError(f"not JSON: {name}")

    return json.loads(text, parse_constant=no_constant)


def test_the_format_exactly(results):
    data = marl_eval_data(results, "p")
    assert list(data) == ["rruav"] and sorted(data["rruav"]) == ["gate", "open"]
    for task in ("gate", "open"):  # the planner does not learn: left out
        assert sorted(data["rruav"][task]) == ["dmaddpg", "iddpg", "maddpg"]
        assert all(sorted(runs) == ["seed_0", "seed_1"] for runs in data["rruav"][task].values())
    absolute = {"success": [1.0, 0.0, 1.0], "return": [-22.5, -2.0, -0.5],
                "formation_ratio": [0.5, 0.25, 0.75], "obstacle_collision_rate": [0.0, 1.0, 0.0],
                "module_collision_rate": [1.0, 0.0, 0.0], "module_contact_steps": [1.0, 0.0, 0.0],
                "module_penetration": [0.25, 0.0, 0.0], "path_length": [10.0, 11.0, 12.0],
                "conflict": [0.1, 0.2, 0.3]}
    zeros = {"formation_ratio": [0.0] * 3, "obstacle_collision_rate": [0.0] * 3,
             "module_collision_rate": [0.0] * 3, "module_contact_steps": [0.0] * 3,
             "module_penetration": [0.0] * 3, "path_length": [0.0] * 3, "conflict": [0.0] * 3}
    assert data["rruav"]["gate"]["iddpg"]["seed_1"] == {
        "step_0": {"step_count": 1000, "success": [0.0, 0.0, 1.0], "return": [0.0, 0.0, 0.0], **zeros},
        "step_1": {"step_count": 2000, "success": [1.0, 0.0, 1.0], "return": [-1.0, -1.0, -1.0], **zeros},
        "absolute_metrics": absolute,
    }
    assert data["rruav"]["open"]["dmaddpg"]["seed_0"]["step_1"]["step_count"] == 2000
    assert marl_eval_problems(data) == []


def test_a_run_without_a_learning_curve_logs_its_final_evaluation(tmp_path):
    write_run(tmp_path, RunKey("p", "gate", "iddpg", 0), final("iddpg", 0), n_timesteps=5000)
    write_run(tmp_path, RunKey("p", "gate", "dmaddpg", 0), final("dmaddpg", 0), n_timesteps=1000,
              validation=curve((500, 1000)))
    data = marl_eval_data(tmp_path, "p")
    run = data["rruav"]["gate"]["iddpg"]["seed_0"]
    assert list(run) == ["step_0", "absolute_metrics"]
    assert run["step_0"] == {"step_count": 1000, **run["absolute_metrics"]}  # 5000 / 5 agents
    # a curve with the learner's count alone: IDDPG's divided by its 5 agents
    curve((5000, 10000), 5).drop(columns=["transitions"]).to_csv(
        tmp_path / "p" / "gate" / "iddpg" / "seed_0" / "validation.csv", index=False)
    steps = marl_eval_data(tmp_path, "p")["rruav"]["gate"]["iddpg"]["seed_0"]
    assert [steps[f"step_{k}"]["step_count"] for k in (0, 1)] == [1000, 2000]
    (tmp_path / "p" / "gate" / "iddpg" / "seed_0" / "validation.csv").unlink()
    problems = marl_eval_problems(data)
    assert problems == ["rruav: not the same logged steps everywhere: [2] in gate/dmaddpg/seed_0; "
                        "[1] in gate/iddpg/seed_0"]
    write_run(tmp_path, RunKey("p", "open", "dmaddpg", 0), final("dmaddpg", 0), validation=curve((500, 1000)))
    assert any("not the same algorithms everywhere: [dmaddpg, iddpg] in gate; [dmaddpg] in open" in p
               for p in marl_eval_problems(marl_eval_data(tmp_path, "p")))


def test_a_run_written_before_module_contact_by_depth_exports_without_it(tmp_path):
    old = final("dmaddpg", 0).drop(columns=["module_contact_steps", "module_penetration"])
    write_run(tmp_path, RunKey("p", "gate", "dmaddpg", 0), old)
    run = marl_eval_data(tmp_path, "p")["rruav"]["gate"]["dmaddpg"]["seed_0"]
    assert "module_contact_steps" not in run["absolute_metrics"]
    assert run["absolute_metrics"]["module_collision_rate"] == [1.0, 0.0, 0.0]


def test_bad_runs_are_one_clear_error(tmp_path):
    write_run(tmp_path, RunKey("p", "gate", "planner", 0), final("planner", 0), n_timesteps=0)
    with pytest.raises(ValueError, match="no finished run of a learning method"):
        marl_eval_data(tmp_path, "p")
    nan = final("dmaddpg", 0).assign(**{"return": [0.0, np.nan, 1.0]})
    run = write_run(tmp_path, RunKey("p", "gate", "dmaddpg", 0), nan)
    with pytest.raises(ValueError, match=r"eval\.csv: return has a missing value"):
        marl_eval_data(tmp_path, "p")
    nan.assign(**{"return": 0.0}).to_csv(run / "eval.csv", index=False)
    curve((10,)).drop(columns=["conflict"]).to_csv(run / "validation.csv", index=False)
    with pytest.raises(ValueError, match=r"validation\.csv: no column conflict"):
        marl_eval_data(tmp_path, "p")


def test_it_is_written_atomically_as_strict_json(results, capsys):
    assert main(["export", "--profile", "smoke", "--results", str(results)]) == 2  # no runs there
    assert "no finished runs" in capsys.readouterr().err
    path, problems = write_marl_eval(results, "p")
    assert path == results / "p" / "marl_eval.json" and problems == []
    assert strict_json(path.read_text()) == marl_eval_data(results, "p")
    assert not [p.name for p in path.parent.iterdir() if p.name.startswith(".")]  # no temporary left


@pytest.mark.filterwarnings("ignore:.*(skipping|skipped):UserWarning")  # figs without trajectories
def test_the_cli(tmp_path, capsys):
    for method in ("dmaddpg", "planner"):
        write_run(tmp_path, RunKey("smoke", "gate", method, 0), final(method, 0),
                  n_timesteps=1000 * (method != "planner"))
    out = tmp_path / "elsewhere" / "me.json"
    assert main(["export", "--profile", "smoke", "--results", str(tmp_path), "--out", str(out)]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    assert list(strict_json(out.read_text())["rruav"]["gate"]) == ["dmaddpg"]
    assert not (tmp_path / "smoke" / "marl_eval.json").exists()
    figs = ["figs", "--profile", "smoke", "--results", str(tmp_path), "--figs", str(tmp_path / "f")]
    assert main(figs) == 0
    assert strict_json((tmp_path / "smoke" / "marl_eval.json").read_text()) == strict_json(out.read_text())
    assert (tmp_path / "smoke" / "improvement.csv").is_file()


def test_id_marl_eval_reads_it(results):
    """The export through id-marl-eval's own processing: its pipeline, its format checks, and
    the (runs x tasks) matrices it hands to rliable."""
    processing = pytest.importorskip("marl_eval.utils.data_processing_utils",
                                     reason=f"id-marl-eval is not installed: {MARL_EVAL_INSTALL}")
    diagnose = pytest.importorskip("marl_eval.utils.diagnose_data_errors")
    path, _ = write_marl_eval(results, "p")
    raw = json.loads(path.read_text())
    checks = diagnose.DiagnoseData(raw).check_data()
    assert checks == {"rruav": {"valid_algorithms": True, "valid_algorithm_names": True, "valid_runs": True,
                                "valid_steps": True, "valid_metrics": True}}
    processed = processing.data_process_pipeline(raw_data=raw, metrics_to_normalize=["return"])
    assert "extra" in processed, "the pipeline gave its input back: it failed on the format"
    extra = processed["extra"]
    assert extra["environment_list"] == {"rruav": ["gate", "open"]}
    assert sorted(extra["algorithm_list"]) == ["dmaddpg", "iddpg", "maddpg"]
    assert (extra["number_of_runs"], extra["number_of_steps"]) == (2, 2)
    assert extra["evaluation_interval"] == {"rruav": 1000}  # IDDPG's counts are joint transitions too
    run = processed["rruav"]["gate"]["dmaddpg"]["seed_1"]["absolute_metrics"]
    assert run["mean_success"] == pytest.approx(2 / 3) and run["mean_return"] == pytest.approx(-5 / 3)
    scores, curves = processing.create_matrices_for_rliable(processed, "rruav", ["return"])
    assert scores["mean_success"]["maddpg"].shape == (2, 2)  # runs x tasks
    np.testing.assert_allclose(scores["mean_success"]["maddpg"], 2 / 3)
    np.testing.assert_allclose(scores["mean_path_length"]["iddpg"], 11.0)
    assert curves["mean_success"]["dmaddpg"].shape == (2, 2, 2)  # runs x tasks x logged steps
    np.testing.assert_allclose(curves["mean_success"]["dmaddpg"][..., 0], 1 / 3)
    np.testing.assert_allclose(curves["mean_success"]["dmaddpg"][..., 1], 2 / 3)
