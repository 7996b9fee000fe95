"""The ablation figures (issue 39): one per group of a grid that names its run folders, each
cell's paired difference from the default; the old figures still drawn for a grid written
before (results/archive/ablate-quick, copied)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pandas as pd
import pytest

from rruav_bench.plots.ablation import make_ablation_figures
from rruav_bench.plots.ablation_differences import figure_groups, second_metric
from tests.ablation_grids import PROFILE, cell, flat, write_grid

PNG = b"\x89PNG\r\n\x1a\n"
OLD_GRID = Path(__file__).resolve().parents[1] / "results" / "archive" / "ablate-quick"


def episodes(task: str, name: str, seed: int) -> pd.DataFrame:
    frame = flat(task, name, seed, success=float(name != "no_dr"), formation_ratio=0.5 + 0.05 * seed)
    if task == "gate":
        frame["split_rejoin"] = [1.0, 0.0, 1.0, float(seed % 2)]
    return frame


def grid(root: Path) -> Path:
    both = ["gate", "paper"]
    cells = [cell("default", "mechanism", both), cell("switch_off", "mechanism", both),
             cell("no_dr", "terms", both), cell("lambda1_0.3-no_shield", "shield", ["paper"])]
    return write_grid(root, cells, episodes)


def test_one_figure_per_group_present_and_none_for_groups_absent(tmp_path):
    grid(tmp_path / "r")
    out = tmp_path / "figs"
    paths = make_ablation_figures(tmp_path / "r", PROFILE, out)
    assert sorted(p.name for p in paths) == ["ablation_lambda.png", "ablation_mechanism.png",
                                             "ablation_terms.png"]  # shield draws in lambda's
    assert all(p.read_bytes()[:8] == PNG for p in paths)
    assert not (out / "ablation_additions.png").exists() and not (out / "ablation_shield.png").exists()


def test_one_task_draws_only_the_groups_it_has(tmp_path):
    grid(tmp_path / "r")
    paths = make_ablation_figures(tmp_path / "r", PROFILE, tmp_path / "figs", task="gate")
    assert sorted(p.name for p in paths) == ["ablation_mechanism.png", "ablation_terms.png"]


def test_a_grid_with_only_the_default_finished_says_so(tmp_path):
    base = grid(tmp_path / "r")
    for name in ("switch_off", "no_dr", "lambda1_0.3-no_shield"):
        for done in base.glob(f"*/{name}/seed_*/run.json"):
            done.unlink()
    with pytest.raises(ValueError, match="no cell has a finished run beside 'default'"):
        make_ablation_figures(tmp_path / "r", PROFILE, tmp_path / "figs")


def test_the_figures_groups_and_second_panel():
    assert figure_groups(["mechanism", "terms", "lambda", "shield", "additions", "terms"]) == {
        "mechanism": ["mechanism"], "terms": ["terms"], "lambda": ["lambda", "shield"],
        "additions": ["additions"]}
    assert figure_groups(["shield"]) == {"lambda": ["shield"]}
    assert second_metric("gate") == "split_rejoin" and second_metric("paper") == "formation_ratio"


def test_a_grid_written_before_still_draws_its_figures(tmp_path):
    old = tmp_path / "r" / "ablate-quick"
    old.mkdir(parents=True)
    for name in ("cells.json", "summary.csv"):
        shutil.copy(OLD_GRID / name, old / name)
    paths = make_ablation_figures(tmp_path / "r", "ablate-quick", tmp_path / "figs")
    assert sorted(p.name for p in paths) == ["ablation_k.png", "ablation_lambda.png", "ablation_model.png",
                                             "ablation_terms.png"]
    assert all(p.read_bytes()[:8] == PNG for p in paths)
