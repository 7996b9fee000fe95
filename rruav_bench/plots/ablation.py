"""The ablation figures and table, functions of an ablation's results folder only.

A grid whose ``cells.json`` names its run folders (``default``, ``runs``: the grids of
policies that learned, issue 39) is drawn as each cell's paired difference from the default
(:mod:`rruav_bench.plots.ablation_differences`). The figures below are those of the grids
written before (the archived 60 k grid, results/archive/ablate-quick): they read
``results/<name>-<profile>/summary.csv`` (:mod:`rruav_bench.suite.stats`, one row per
task, cell and metric: mean over seeds and 95 % bootstrap CI) and
``cells.json`` (:func:`rruav_bench.suite.ablation.write_cells`: each cell's group,
grid point and alias), and write:

- ``ablation_terms.png``: success, obstacle-collision rate, formation ratio and
  docked fraction for the corrected model and each reward term removed, with CIs;
- ``ablation_lambda.png``: heat maps over the λ1 × λ3 grid of the collision
  rate, the formation ratio and the docked fraction (the paper's trade-off,
  §III.B.2);
- ``ablation_k.png``: the four metrics against the similarity threshold k;
- ``ablation_model.png``: the literal model and each DESIGN §1 correction
  reverted alone, and the switch off, against the corrected model.

A figure whose group is not in the file is skipped, in either format.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from rruav_bench.plots.ablation_differences import difference_figures
from rruav_bench.plots.canvas import DEFAULT_DPI, new_figure, ordered, save_png
from rruav_bench.plots.figures import read_summary
from rruav_bench.sim.layouts import TASKS
from rruav_bench.suite.ablation import read_cells
from rruav_bench.suite.ablation_stats import locates_runs, read_grid

BASELINE = "corrected"
PANELS = (("success", "success rate"), ("obstacle_collision_rate", "obstacle-collision rate (episodes)"),
          ("formation_ratio", "formation ratio"), ("docked_fraction", "docked fraction"))
"""The metrics drawn: the issue's three, and the docked fraction (the formation
ratio's precursor, which still moves when no cell assembles fully)."""
_COLORS = [f"C{i}" for i in (0, 1, 2, 3, 4, 5, 6, 8, 9)]  # no grey: that is the baseline's


def cell_table(root: str | Path, results_profile: str) -> pd.DataFrame:
    """Long table ``task, cell, group, metric, n_seeds, mean, ci_low, ci_high`` with
    every cell (an alias carries the numbers of the cell whose runs it shares)."""
    summary = read_summary(root, results_profile)
    cells = read_cells(root, results_profile)
    rows = []
    for cell in cells:
        source = cell["alias_of"] or cell["name"]
        part = summary[summary["method"].astype(str) == source]
        for rec in part.to_dict("records"):
            rows.append({**rec, "cell": cell["name"], "group": cell["group"], "source": source,
                         **{f"grid.{k}": v for k, v in cell["grid"].items()}})
    return pd.DataFrame(rows)


def _metric(table: pd.DataFrame, task: str, cells: list[str], metric: str) -> tuple[np.ndarray, ...]:
    part = (table[(table["task"] == task) & (table["metric"] == metric)]
            .drop_duplicates("cell").set_index("cell").reindex(cells))
    return tuple(part[c].to_numpy(float) for c in ("mean", "ci_low", "ci_high", "n_seeds"))


def _bars(table: pd.DataFrame, task: str, cells: list[str], title: str, path: Path, dpi: int) -> Path:
    fig, axes = new_figure((4.2 * len(PANELS), 3.6), 1, len(PANELS))
    x = np.arange(len(cells))
    for ax, (metric, label) in zip(axes[0], PANELS, strict=True):
        mean, lo, hi, n = _metric(table, task, cells, metric)
        err = np.clip(np.vstack([mean - lo, hi - mean]), 0.0, None)
        colors = ["0.45" if c == BASELINE else _COLORS[i % len(_COLORS)] for i, c in enumerate(cells)]
        ax.bar(x, np.nan_to_num(mean), yerr=np.nan_to_num(err), capsize=3, color=colors)
        ax.set_xticks(x, cells, rotation=60, ha="right", fontsize=7)
        ax.set_title(label, fontsize=9)
    seeds = int(np.nanmax(n)) if np.isfinite(n).any() else 0
    fig.suptitle(f"{title} ({task}; mean over {seeds} seed(s), 95 % bootstrap CI)", fontsize=10)
    return save_png(fig, path, dpi)


def ablation_terms(table: pd.DataFrame, task: str, out_dir: Path, dpi: int = DEFAULT_DPI) -> Path:
    cells = [BASELINE, *table.loc[table["group"] == "terms", "cell"].drop_duplicates()]
    return _bars(table, task, cells, "Reward terms removed", out_dir / "ablation_terms.png", dpi)


def ablation_model(table: pd.DataFrame, task: str, out_dir: Path, dpi: int = DEFAULT_DPI) -> Path:
    groups = table.loc[table["group"].isin(["model", "switch"]), "cell"].drop_duplicates().tolist()
    cells = [BASELINE, *[c for c in groups if c != BASELINE]]
    title = "Corrections reverted, literal model, switch"
    return _bars(table, task, cells, title, out_dir / "ablation_model.png", dpi)


def ablation_lambda(table: pd.DataFrame, task: str, out_dir: Path, dpi: int = DEFAULT_DPI) -> Path:
    part = table[(table["group"] == "lambda") & (table["task"] == task)]
    l1 = sorted(part["grid.lambda1"].dropna().unique())
    l3 = sorted(part["grid.lambda3"].dropna().unique())
    fig, axes = new_figure((15.0, 4.0), 1, 3)
    for ax, (metric, label) in zip(axes[0], PANELS[1:], strict=True):
        grid = np.full((len(l1), len(l3)), np.nan)
        text = np.full((len(l1), len(l3)), "", dtype=object)
        for rec in part[part["metric"] == metric].to_dict("records"):
            i, j = l1.index(rec["grid.lambda1"]), l3.index(rec["grid.lambda3"])
            grid[i, j] = rec["mean"]
            text[i, j] = f"{rec['mean']:.2f}\n[{rec['ci_low']:.2f}, {rec['ci_high']:.2f}]"
        image = ax.imshow(grid, origin="lower", cmap="viridis", aspect="auto")
        fig.colorbar(image, ax=ax, shrink=0.85)
        for i in range(len(l1)):
            for j in range(len(l3)):
                ax.text(j, i, text[i, j], ha="center", va="center", fontsize=7, color="w")
        ax.set_xticks(range(len(l3)), [f"{v:g}" for v in l3])
        ax.set_yticks(range(len(l1)), [f"{v:g}" for v in l1])
        ax.set_xlabel("λ3 (obstacle term weight)")
        ax.set_ylabel("λ1 (assembly term weight)")
        ax.set_title(label, fontsize=9)
    fig.suptitle(f"λ1 × λ3 ({task}, λ2 = 0.4): mean over seeds [95 % bootstrap CI]", fontsize=10)
    return save_png(fig, out_dir / "ablation_lambda.png", dpi)


def ablation_k(table: pd.DataFrame, task: str, out_dir: Path, dpi: int = DEFAULT_DPI) -> Path:
    part = table[(table["group"] == "k") & (table["task"] == task)]
    fig, axes = new_figure((4.2 * len(PANELS), 3.4), 1, len(PANELS))
    for ax, (metric, label) in zip(axes[0], PANELS, strict=True):
        rows = part[part["metric"] == metric].sort_values("grid.k")
        k = rows["grid.k"].to_numpy(float)
        ax.plot(k, rows["mean"], marker="o")
        ax.fill_between(k, rows["ci_low"].to_numpy(float), rows["ci_high"].to_numpy(float), alpha=0.25)
        ax.set_xlabel("similarity threshold k")
        ax.set_title(label, fontsize=9)
    fig.suptitle(f"Switch threshold k ({task}): mean over seeds, 95 % bootstrap CI band", fontsize=10)
    return save_png(fig, out_dir / "ablation_k.png", dpi)


FIGURES = {"terms": ablation_terms, "model": ablation_model, "lambda": ablation_lambda, "k": ablation_k}


def make_ablation_figures(root: str | Path, results_profile: str, out_dir: str | Path,
                          task: str | None = None, dpi: int = DEFAULT_DPI) -> list[Path]:
    """Every ablation figure whose group the results hold. A grid that names its run folders:
    the differences from the default on every task, or ``task`` alone
    (:func:`~rruav_bench.plots.ablation_differences.difference_figures`); one written before:
    the figures above, for ``task`` (default: the first)."""
    if locates_runs(read_grid(root, results_profile)):
        return difference_figures(root, results_profile, out_dir, task=task, dpi=dpi)
    table = cell_table(root, results_profile)
    if table.empty:
        raise ValueError(f"{Path(root) / results_profile}: no finished runs of its cells")
    task = task or ordered(table["task"].astype(str), TASKS)[0]
    groups = set(table["group"])
    return [draw(table, task, Path(out_dir), dpi) for group, draw in FIGURES.items() if group in groups]


def markdown_table(table: pd.DataFrame, task: str, metrics: tuple[str, ...] = (
        "success", "obstacle_collision_rate", "module_contact_steps", "formation_ratio", "splits")) -> str:
    """One row per cell, ``mean [ci_low, ci_high]`` per metric (for the README)."""
    part = table[table["task"] == task]
    out: dict[str, dict[str, Any]] = {}
    for rec in part[part["metric"].isin(metrics)].to_dict("records"):
        row = out.setdefault(rec["cell"], {"group": rec["group"], "seeds": int(rec["n_seeds"])})
        row[rec["metric"]] = f"{rec['mean']:.2f} [{rec['ci_low']:.2f}, {rec['ci_high']:.2f}]"
    frame = pd.DataFrame.from_dict(out, orient="index")[["group", "seeds", *metrics]]
    frame.index.name = "cell"
    return frame.to_markdown()


__all__ = ["ablation_k", "ablation_lambda", "ablation_model", "ablation_terms", "cell_table",
           "make_ablation_figures", "markdown_table"]
