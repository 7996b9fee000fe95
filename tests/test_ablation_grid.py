"""The ablation grid on policies that learned (issue 39): its cells, one change each
from the comparison's setting, its budget per task, the comparison runs it reuses
instead of training them again, and what ``cells.json`` says about where each cell's
runs are."""

from __future__ import annotations

import json

import pytest
import yaml

from rruav_bench.algos.registry import load_profile, profile_sim
from rruav_bench.cli import main
from rruav_bench.suite.ablation import DEFAULT_ABLATION, expand, load_sweep, read_cells, write_cells
from rruav_bench.suite.results import RunKey
from rruav_bench.suite.runner import load_suite, resolve_config


@pytest.fixture(scope="module")
def grid():
    return load_sweep(DEFAULT_ABLATION)


@pytest.fixture(scope="module")
def quick(grid):
    return expand(grid, "quick")


def test_the_grid_has_every_cell_the_issue_asks_for(grid):
    groups: dict[str, list[str]] = {}
    for cell in grid.cells:
        groups.setdefault(cell.group, []).append(cell.name)
    assert groups["mechanism"] == ["default", "switch_off", "rule_cosine", "k_0.5", "k_0.97"]
    assert groups["terms"] == ["no_dr", "no_pr", "no_or"]
    assert groups["lambda"] == ["lambda1_0.3", "lambda3_2.0"]
    assert groups["additions"] == [
        "no_demos", "no_shield", "no_geodesic", "no_team_goal", "no_contact_penalty", "no_contact_slide",
        "no_observe_path", "no_slot_path_bound", "no_leader_dr", "no_lone_speed", "no_start_assembled",
        "no_gap_penalty", "gap_scope_docked", "no_apart_penalty", "switch_off_no_demos"]
    assert groups["shield"] == ["lambda1_0.3-no_shield", "lambda3_2.0-no_shield"]
    assert grid.cell_tasks(grid.cells[-1]) == ("paper",)
    assert grid.cell_tasks(grid.cells[0]) == ("gate", "paper")


def _by_cell(quick, task):
    return {rc.key.method: rc for rc in quick.runs if rc.key.task == task and rc.key.seed == 0}


def test_each_cell_is_the_comparisons_setting_with_one_change(quick):
    """On ``gate`` every cell is the comparison's DMADDPG run (``assembled_release``)
    but for the fields it names and the budget; the levers each go to the paper's value.
    Every cell runs on one torch thread, as the comparison's runs (the profiles'
    ``torch_threads``: how they run, two at a time, not what they compute)."""
    default = resolve_config(RunKey("quick", "gate", "dmaddpg", 0), load_suite("quick"))
    assert default.method_config.torch_threads == 1
    cells = _by_cell(quick, "gate")
    base_sim, base_learner = default.sim_config.to_dict(), default.method_config.to_dict()
    expected = {
        "switch_off": ({"leader_switch": False}, {}),
        "rule_cosine": ({"switch_rule": "cosine"}, {}),
        "k_0.5": ({"k": 0.5}, {}),
        "no_dr": ({"w_dr": 0.0, "leader_dr_weight": 0.0}, {}),
        "no_or": ({"w_or_aux": 0.0, "w_or_leader": 0.0}, {}),
        "lambda3_2.0": ({"lambda3": 2.0}, {}),
        "no_demos": ({}, {"demo_episodes": 0, "demo_bc": 0.0, "demo_pretrain_updates": 0}),
        "no_shield": ({}, {"shield_margin": None}),
        "no_geodesic": ({"goal_distance": "euclidean"}, {}),
        "no_lone_speed": ({"lone_leader_speed_ratio": None}, {}),
        "gap_scope_docked": ({"gap_penalty_scope": "docked"}, {}),
        "switch_off_no_demos": ({"leader_switch": False},
                                {"demo_episodes": 0, "demo_bc": 0.0, "demo_pretrain_updates": 0}),
    }
    for name, (sim, learner) in expected.items():
        rc = cells[name]
        got_sim = {k: v for k, v in rc.sim_config.to_dict().items() if base_sim[k] != v}
        got_learner = {k: v for k, v in rc.method_config.to_dict().items() if base_learner[k] != v}
        assert (got_sim, got_learner) == (sim, learner), name
        assert rc.n_timesteps == 2_080_000 and rc.eval == default.eval and rc.method == "dmaddpg"
    assert cells["default"].sim_config == default.sim_config
    assert cells["default"].method_config == default.method_config


def test_every_lever_the_default_turns_on_is_removed_by_one_cell(quick):
    """docs/model.md 29-40: each lever of the comparison's model that differs from the
    paper's has the cell that gives it its paper value back."""
    levers = set(profile_sim("dmaddpg", "assembled_release"))
    cells = _by_cell(quick, "gate")
    default = cells["default"].sim_config.to_dict()
    removed = set()
    for name, rc in cells.items():
        if name.startswith(("no_", "gap_scope")):
            removed |= {k for k, v in rc.sim_config.to_dict().items() if default[k] != v}
    assert levers <= removed


def test_paper_trains_with_its_block_and_budget_and_reuses_the_comparison(quick):
    paper = _by_cell(quick, "paper")
    assert "default" not in paper and "switch_off" not in paper  # the comparison's runs are these cells
    assert quick.folders["default", "paper"] == "quick/paper/dmaddpg"
    assert quick.folders["switch_off", "paper"] == "quick/paper/maddpg"
    assert quick.reused == {("default", "paper"), ("switch_off", "paper")}
    assert quick.folders["default", "gate"] == "ablate-learned-quick/gate/default"  # gate's budget differs
    cfg, _ = load_profile("dmaddpg", "assembled", overrides={"torch_threads": 1})
    assert paper["no_pr"].n_timesteps == 2_600_000 and paper["no_pr"].method_config == cfg
    assert paper["no_pr"].sim_config.gap_penalty == 0.1
    assert _by_cell(quick, "gate")["no_pr"].sim_config.gap_penalty == 0.3
    assert {rc.key.method for rc in quick.runs if rc.key.task == "paper"} >= {"lambda1_0.3-no_shield"}
    assert "lambda1_0.3-no_shield" not in _by_cell(quick, "gate")
    assert len(quick.runs) == (25 * 2 + 2 - 2) * 3


def test_cells_json_says_where_each_cells_runs_are(grid, quick, tmp_path):
    write_cells(grid, "quick", tmp_path, quick)
    doc = json.loads((tmp_path / "ablate-learned-quick" / "cells.json").read_text())
    assert doc["default"] == "default" and doc["seeds"] == [0, 1, 2]
    assert doc["n_timesteps"] == {"gate": 2_080_000, "paper": 2_600_000}
    # the rule the budgets were chosen by (docs/ablations.md), which summary.md checks
    assert doc["targets"] == {"gate": {"success": 0.8, "split_rejoin": 0.7}, "paper": {"success": 0.7}}
    cells = {c["name"]: c for c in read_cells(tmp_path, "ablate-learned-quick")}
    assert cells["default"]["runs"] == {"gate": "ablate-learned-quick/gate/default",
                                        "paper": "quick/paper/dmaddpg"}
    assert cells["default"]["reused"] == ["paper"] and cells["no_pr"]["reused"] == []
    assert cells["lambda3_2.0-no_shield"]["tasks"] == ["paper"]
    assert list(cells["lambda3_2.0-no_shield"]["runs"]) == ["paper"]


SMOKE = {"seeds": [0], "n_timesteps": 600, "eval_episodes": 2, "checkpoint_every": 600}


def _file(tmp_path, **profile) -> str:
    doc = {"name": "g", "method": "dmaddpg", "tasks": ["open", "gate"],
           "profiles": {"smoke": {**SMOKE, **profile}},
           "groups": {"g": [{"name": "default"}, {"name": "no_pr", "sim": {"w_pr": 0.0}, "tasks": ["gate"]}]}}
    path = tmp_path / "grid.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return str(path)


@pytest.mark.parametrize(("profile", "message"), [
    ({"n_timesteps": None, "budgets": [600]},
     "grid.yaml.profiles.smoke.budgets: [600]; expected one per task of the file (open, gate)"),
    ({"budgets": [600, 700]}, "SweepProfile.budgets: (600, 700) is out of range; allowed: empty where"),
    ({"method_profiles": ["quick"]}, "grid.yaml.profiles.smoke.method_profiles: ['quick']; expected one per"),
    ({"method_profiles": ["huge", "quick"]}, "SweepProfile.method_profiles: ('huge', 'quick')"),
    ({"reuse": "nosuch"}, "grid.yaml.profiles.smoke.reuse: "),
    ({"torch_threads": -1}, "SweepProfile.torch_threads: -1 is out of range; allowed: None or [0, inf)"),
    ({"target_success": [0.8]},
     "grid.yaml.profiles.smoke.target_success: [0.8]; expected one per task of the file (open, gate)"),
    ({"target_split_rejoin": [0.7, 1.5]},
     "SweepProfile.target_split_rejoin: (0.7, 1.5) is out of range; allowed: a list of numbers in [0, 1]"),
])
def test_a_bad_per_task_setting_is_refused_by_name(tmp_path, capsys, profile, message):
    path = _file(tmp_path, **profile)
    assert main(["sweep", path, "--profile", "smoke", "--results", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err


def test_per_task_budgets_and_blocks_and_cell_tasks(tmp_path):
    doc = yaml.safe_load(open(_file(tmp_path)).read())
    doc["profiles"]["smoke"] = {**SMOKE, "n_timesteps": None, "budgets": [500, 700],
                                "method_profiles": ["smoke", "quick"]}
    (tmp_path / "grid.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))
    runs = expand(load_sweep(tmp_path / "grid.yaml"), "smoke").runs
    got = {(rc.key.task, rc.key.method): rc for rc in runs}
    assert set(got) == {("open", "default"), ("gate", "default"), ("gate", "no_pr")}
    assert got["open", "default"].n_timesteps == 500 and got["gate", "no_pr"].n_timesteps == 700
    assert got["gate", "default"].method_config == load_profile("dmaddpg", "quick")[0]
    assert got["open", "default"].method_config == load_profile("dmaddpg", "smoke")[0]


def test_a_cell_equal_to_a_suite_run_is_that_run_and_an_unequal_one_trains(tmp_path):
    """``reuse: smoke``: the smoke suite's ``gate`` DMADDPG and MADDPG runs are the
    default and switch-off cells where budget and evaluation equal the suite's; a
    different budget or evaluation trains the cell."""
    suite = load_suite("smoke")
    same = {"seeds": [0], "eval_episodes": suite.eval_episodes,
            "trajectory_episodes": suite.trajectory_episodes,
            "validation_episodes": suite.validation_episodes, "validation_every": suite.validation_every,
            "checkpoint_every": suite.checkpoint_every, "reuse": "smoke"}
    doc = {"name": "g", "method": "dmaddpg", "tasks": ["gate"], "profiles": {"smoke": same},
           "groups": {"g": [{"name": "default"}, {"name": "switch_off", "sim": {"leader_switch": False}},
                            {"name": "no_pr", "sim": {"w_pr": 0.0}}]}}
    path = tmp_path / "grid.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    ex = expand(load_sweep(path), "smoke")
    assert [rc.key.method for rc in ex.runs] == ["no_pr"]
    assert ex.folders == {("default", "gate"): "smoke/gate/dmaddpg",
                          ("switch_off", "gate"): "smoke/gate/maddpg",
                          ("no_pr", "gate"): "g-smoke/gate/no_pr"}
    doc["profiles"]["smoke"] = {**same, "eval_episodes": suite.eval_episodes + 1}
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    assert len(expand(load_sweep(path), "smoke").runs) == 3 and not expand(load_sweep(path), "smoke").reused


def test_a_profiles_torch_threads_is_every_cells_and_leaves_reuse_as_it_is(tmp_path):
    """``torch_threads`` of a sweep profile goes into every cell's method config (and
    config.json); a cell that differs from a suite run only in it is still that run:
    the thread count is how a run executes, not what it computes."""
    suite = load_suite("smoke")
    threads = resolve_config(RunKey("smoke", "gate", "dmaddpg", 0), suite).method_config.torch_threads + 1
    doc = {"name": "g", "method": "dmaddpg", "tasks": ["gate"],
           "profiles": {"smoke": {"seeds": [0], "eval_episodes": suite.eval_episodes,
                                  "trajectory_episodes": suite.trajectory_episodes,
                                  "validation_episodes": suite.validation_episodes,
                                  "validation_every": suite.validation_every,
                                  "checkpoint_every": suite.checkpoint_every, "reuse": "smoke",
                                  "torch_threads": threads}},
           "groups": {"g": [{"name": "default"}, {"name": "no_pr", "sim": {"w_pr": 0.0}}]}}
    path = tmp_path / "grid.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    ex = expand(load_sweep(path), "smoke")
    assert [(rc.key.method, rc.method_config.torch_threads) for rc in ex.runs] == [("no_pr", threads)]
    assert ex.folders["default", "gate"] == "smoke/gate/dmaddpg" and ex.reused == {("default", "gate")}


def test_torch_threads_for_a_method_without_them_is_refused_by_name(tmp_path, capsys):
    doc = {"name": "g", "method": "iddpg", "tasks": ["gate"],
           "profiles": {"smoke": {**SMOKE, "torch_threads": 1}}, "groups": {"g": [{"name": "default"}]}}
    path = tmp_path / "grid.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    assert main(["sweep", str(path), "--profile", "smoke", "--results", str(tmp_path / "r")]) == 2
    assert ("grid.yaml.profiles.smoke.torch_threads: iddpg (IddpgConfig) has no torch_threads field"
            in capsys.readouterr().err)


def test_a_cell_on_a_task_outside_the_file_is_refused_by_name(tmp_path, capsys):
    doc = yaml.safe_load(open(_file(tmp_path)).read())
    doc["groups"]["g"][1]["tasks"] = ["paper"]
    (tmp_path / "grid.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))
    path = str(tmp_path / "grid.yaml")
    assert main(["sweep", path, "--profile", "smoke", "--results", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    message = "cell 'no_pr': tasks ['paper'] not in the file's tasks (open, gate)"
    assert len(err) == 1 and message in err[0], err


def test_cells_json_records_the_budget_an_override_gives(tmp_path):
    from rruav_bench.suite.runconfig import Overrides

    sweep = load_sweep(_file(tmp_path))
    over = Overrides(learner={"n_timesteps": 900})
    path = write_cells(sweep, "smoke", tmp_path / "r", expand(sweep, "smoke", overrides=over), over)
    assert json.loads(path.read_text())["n_timesteps"] == {"open": 900, "gate": 900}
