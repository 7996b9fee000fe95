"""Ablation and sweep files (issue 5): the grid is data, checked before any run,
expanded into runs of the one learner, and summarised into the ablation figures."""

from __future__ import annotations

import json

import pandas as pd
import pytest
import yaml

from rruav_bench.cli import main
from rruav_bench.plots.ablation import make_ablation_figures
from rruav_bench.sim import SimConfig
from rruav_bench.suite.ablation import ABLATIONS_DIR, expand, load_sweep, read_cells, write_cells

#: the first grid, at 60 k transitions (results/archive/ablate-quick)
EARLY = ABLATIONS_DIR / "dmaddpg_60k.yaml"


def test_the_60k_grid_has_every_cell_its_issue_asked_for():
    sweep = load_sweep(EARLY)
    groups = {}
    for cell in sweep.cells:
        groups.setdefault(cell.group, []).append(cell.name)
    assert groups["model"][:2] == ["corrected", "literal"] and len(groups["model"]) == 10  # 8 reverts
    assert groups["switch"] == ["switch_off", "rule_cosine"]
    assert groups["terms"] == ["no_dr", "no_pr", "no_or_aux", "no_or_leader"]
    assert len(groups["lambda"]) == 9 and "lambda1_0.03-lambda3_2.0" in groups["lambda"]
    assert groups["k"] == ["k_0.0", "k_0.5", "k_0.8", "k_0.9", "k_0.97"]
    assert groups["levers"] == ["levers_on", "revert_geodesic", "revert_team_goal", "revert_contact_penalty",
                                "revert_contact_slide", "revert_observe_path", "revert_slot_distance",
                                "revert_leader_dr", "revert_lone_speed", "revert_start_assembled",
                                "revert_gap_penalty", "revert_gap_scope", "revert_apart_penalty"]


def test_cells_override_the_one_learner_and_env():
    sweep = load_sweep(EARLY)
    expansion = expand(sweep, "quick")
    runs, aliases = expansion.runs, expansion.aliases
    by_cell = {rc.key.method: rc for rc in runs if rc.key.seed == 0}
    assert all(rc.method == "dmaddpg" and rc.key.profile == "ablate-quick" for rc in runs)
    assert by_cell["switch_off"].sim_config.leader_switch is False  # the cell wins over dmaddpg's switch
    assert by_cell["no_pr"].sim_config.w_pr == 0.0 and by_cell["corrected"].sim_config.w_pr == 1.0
    literal = SimConfig.paper_literal().to_dict()
    got = by_cell["literal"].sim_config.to_dict()
    assert all(got[k] == literal[k] for k in ("dr_mode", "switch_rule", "hard_obstacles", "dock_tolerance"))
    assert by_cell["revert_hysteresis"].sim_config.release_threshold is None
    assert by_cell["lambda1_0.3-lambda3_0.2"].sim_config.lambda1 == 0.3
    # the same configuration is run once: the grid's default points are the corrected model
    assert aliases == {"rule_cosine": "revert_switch_distance", "lambda1_0.1-lambda3_0.7": "corrected",
                       "k_0.9": "corrected"}
    assert by_cell["revert_geodesic"].sim_config.goal_distance == "euclidean"
    assert by_cell["revert_team_goal"].sim_config.aux_goal_weight == 0.0
    assert by_cell["levers_on"].sim_config.contact_penalty == 0.3
    assert by_cell["revert_observe_path"].sim_config.observe_path is False
    assert by_cell["revert_slot_distance"].sim_config.slot_distance == "euclidean"
    assert by_cell["revert_contact_slide"].sim_config.contact_slide is False
    assert by_cell["levers_on"].sim_config.slot_distance == "path_bound"
    assert by_cell["levers_on"].sim_config.leader_dr_weight == 1.0
    assert by_cell["revert_leader_dr"].sim_config.leader_dr_weight == 0.0
    assert by_cell["levers_on"].sim_config.lone_leader_speed_ratio == 0.35
    assert by_cell["levers_on"].sim_config.start_assembled == 0.5
    assert by_cell["revert_lone_speed"].sim_config.lone_leader_speed_ratio is None
    assert by_cell["revert_lone_speed"].sim_config.start_assembled == 0.5
    assert by_cell["revert_start_assembled"].sim_config.start_assembled == 0.0
    assert by_cell["levers_on"].sim_config.gap_penalty == 0.3
    assert by_cell["revert_start_assembled"].sim_config.gap_penalty == 0.3
    assert by_cell["revert_gap_penalty"].sim_config.gap_penalty == 0.0
    assert by_cell["revert_gap_penalty"].sim_config.start_assembled == 0.5
    assert by_cell["levers_on"].sim_config.gap_penalty_scope == "whole"
    assert by_cell["revert_gap_scope"].sim_config.gap_penalty_scope == "docked"
    assert by_cell["revert_gap_scope"].sim_config.gap_penalty == 0.3
    assert by_cell["levers_on"].sim_config.apart_penalty == 0.05
    assert by_cell["revert_apart_penalty"].sim_config.apart_penalty == 0.0
    assert by_cell["revert_apart_penalty"].sim_config.gap_penalty_scope == "whole"
    # the `levers` group's all-on cell is the `assembled_release` profile's model
    from rruav_bench.algos.registry import profile_sim
    levers = profile_sim("dmaddpg", "assembled_release")
    assert {k: getattr(by_cell["levers_on"].sim_config, k) for k in levers} == levers
    assert len(runs) == (43 - 3) * 2 and all(rc.n_timesteps == 60_000 for rc in runs)


def write(tmp_path, doc) -> str:
    path = tmp_path / "grid.yaml"
    path.write_text(doc if isinstance(doc, str) else yaml.safe_dump(doc, sort_keys=False))
    return str(path)


SMOKE = {"seeds": [0], "n_timesteps": 600, "eval_episodes": 2, "checkpoint_every": 600}
BASE = {"name": "g", "method": "dmaddpg", "tasks": ["open"], "profiles": {"smoke": SMOKE},
        "groups": {"terms": [{"name": "corrected"}, {"name": "no_pr", "sim": {"w_pr": 0.0}}]}}


def edited(path: str, value):
    doc = json.loads(json.dumps(BASE))
    *parents, last = path.split(".")
    node = doc
    for p in parents:
        node = node[int(p)] if isinstance(node, list) else node[p]
    node[last] = value
    return doc


@pytest.mark.parametrize(("doc", "message"), [
    (edited("colour", 1), "grid.yaml: unknown key(s) 'colour'"),
    (edited("groups.terms.1.sim", {"w_pr": -1.0}), "cell 'no_pr': SimConfig.w_pr: -1.0 is out of range"),
    (edited("groups.terms.1.sim", {"w_prr": 0.0}), "cell 'no_pr': SimConfig: unknown key(s) 'w_prr'"),
    (edited("groups.terms.1.method", {"batch_size": 0}), "MaddpgConfig.batch_size: 0 is out of range"),
    (edited("groups.terms.1.method", {"hiddenn": [4]}), "cell 'no_pr': dmaddpg.yaml[smoke]: unknown key(s)"),
    (edited("groups.terms.1.extra", 1), "grid.yaml.groups.terms[1]: unknown key(s) 'extra'"),
    (edited("groups.terms.1.name", "corrected"), "two cells are named 'corrected'"),
    (edited("groups.k", [{"grid": {"k": [0.5, 1.5]}}]), "cell 'k_1.5': SimConfig.k: 1.5 is out of range"),
    (edited("method", "planner"), "grid.yaml.method: 'planner'; expected a learning method"),
    (edited("tasks", ["maze"]), "grid.yaml.tasks: ['maze']"),
    (edited("profiles.smoke.seeds", [0, 0]), "SweepProfile.seeds: (0, 0) is out of range"),
    (edited("profiles.huge", {}), "grid.yaml.profiles: unknown profile 'huge'"),
    ("name: g\nname: h\n", "duplicate key 'name'"),
    ("name: g\n\tmethod: dmaddpg\n", "grid.yaml: line 2"),
])
def test_a_bad_file_is_refused_before_any_run_naming_the_cell_and_key(tmp_path, capsys, doc, message):
    path = write(tmp_path, doc)
    assert main(["sweep", path, "--profile", "smoke", "--results", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert not (tmp_path / "r").exists()


def test_a_smoke_sweep_runs_summarises_and_draws(tmp_path, capsys):
    doc = edited("groups.lambda", [{"grid": {"lambda1": [0.1, 0.3], "lambda3": [0.7, 2.0]}}])
    doc["groups"]["k"] = [{"grid": {"k": [0.5, 0.9]}}]
    doc["groups"]["model"] = [{"name": "literal", "base": "literal"}]
    path = write(tmp_path, doc)
    figs = tmp_path / "figs"
    # --report before any run: the tables say nothing has finished, and nothing trains
    assert main(["sweep", path, "--profile", "smoke", "--results", str(tmp_path / "r"), "--report",
                 "--figs", str(figs)]) == 0
    assert "No cell has a finished run" in (tmp_path / "r" / "g-smoke" / "summary.md").read_text()
    assert not list((tmp_path / "r").glob("g-smoke/*/*/seed_*")) and not figs.exists()
    assert main(["sweep", path, "--profile", "smoke", "--results", str(tmp_path / "r"), "--jobs", "2",
                 "--figs", str(figs)]) == 0
    cells = read_cells(tmp_path / "r", "g-smoke")
    assert {c["name"]: c["alias_of"] for c in cells}["k_0.9"] == "corrected"
    diffs = pd.read_csv(tmp_path / "r" / "g-smoke" / "differences.csv")
    assert set(diffs["cell"]) == {c["name"] for c in cells} - {"corrected"}  # each against the first cell
    assert set(diffs.loc[diffs["cell"] == "k_0.9", "diff"].dropna()) == {0.0}  # the alias: the same runs
    for name in ("ablation_terms.png", "ablation_lambda.png", "ablation_k.png", "ablation_model.png"):
        assert (figs / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    summary = (tmp_path / "r" / "g-smoke" / "summary.md").read_text()
    assert "no_pr" in summary
    # the grid's own runs, timed per cell, with the CPU hours they measured
    assert "| task   | cell " in summary and "CPU time:" in summary
    capsys.readouterr()
    # a rerun skips every run
    assert main(["sweep", path, "--profile", "smoke", "--results", str(tmp_path / "r"), "--figs",
                 str(figs)]) == 0
    rerun = capsys.readouterr().err
    assert "skip  g-smoke/open/no_pr/seed_0  (finished)" in rerun and "run(s) to do" not in rerun
    # --report on the finished grid writes the end-of-sweep tables again, value for value
    written = {name: (tmp_path / "r" / "g-smoke" / name).read_bytes()
               for name in ("summary.md", "differences.csv", "claims.csv", "scores.csv", "cells.json")}
    assert main(["sweep", path, "--profile", "smoke", "--results", str(tmp_path / "r"), "--report",
                 "--figs", str(figs)]) == 0
    assert {name: (tmp_path / "r" / "g-smoke" / name).read_bytes() for name in written} == written
    assert make_ablation_figures(tmp_path / "r", "g-smoke", figs)


def test_write_cells_records_groups_and_aliases(tmp_path):
    sweep = load_sweep(EARLY)
    write_cells(sweep, "smoke", tmp_path, expand(sweep, "smoke"))
    cells = {c["name"]: c for c in read_cells(tmp_path, "ablate-smoke")}
    assert cells["k_0.9"]["alias_of"] == "corrected" and cells["k_0.9"]["grid"] == {"k": 0.9}
    assert cells["literal"]["base"] == "literal" and cells["no_dr"]["group"] == "terms"
