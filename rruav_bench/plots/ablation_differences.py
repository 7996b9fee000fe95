"""The ablation figures of a grid whose ``cells.json`` names its run folders: each cell's
difference from the default, paired by seed and layout
(:func:`rruav_bench.suite.ablation_stats.cell_differences`).

One figure per group of the file, ``ablation_<group>.png`` (the ``shield`` cells join the
``lambda`` figure: they are λ cells with the shield off). Each task is a row of two panels,
the cells on the y axis: the difference on **success**, and on a second metric, as a point
with its 95 % interval as an error bar, each seed's own difference as a small dot, and a line
at zero (the default).

The second panel is :data:`SECOND_METRIC`: ``split_rejoin`` on ``gate``, where it is the
task's target (Fig. 6: split at the wall, reassemble behind it) and which exists only on a
task with a wall, and ``formation_ratio`` elsewhere (``paper``, ``open``), which measures
holding the "+" where no wall asks the combination to split.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from rruav_bench.plots.canvas import DEFAULT_DPI, new_figure, ordered, save_png
from rruav_bench.sim.layouts import TASKS
from rruav_bench.suite.ablation_stats import cell_differences, cell_episodes, read_grid

#: groups drawn in another group's figure
FIGURE_OF_GROUP: dict[str, str] = {"shield": "lambda"}
#: the second panel's metric per task (``formation_ratio`` where a task is not named)
SECOND_METRIC: dict[str, str] = {"gate": "split_rejoin"}
LABELS: dict[str, str] = {"success": "success", "split_rejoin": "split and rejoin (of the successes)",
                          "formation_ratio": "formation ratio"}


def second_metric(task: str) -> str:
    """The metric of a task's second panel (:data:`SECOND_METRIC`)."""
    return SECOND_METRIC.get(task, "formation_ratio")


def figure_groups(groups: list[str]) -> dict[str, list[str]]:
    """``figure -> the groups it draws``, in the order the groups first appear."""
    out: dict[str, list[str]] = {}
    for group in dict.fromkeys(groups):
        out.setdefault(FIGURE_OF_GROUP.get(group, group), []).append(group)
    return out


def _panel(ax: Any, rows: pd.DataFrame, cells: list[str], title: str) -> None:
    rows = rows.set_index("cell").reindex(cells)
    y = np.arange(len(cells))
    diff, low, high = (rows[c].to_numpy(float) for c in ("diff", "ci_low", "ci_high"))
    err = np.clip(np.vstack([diff - low, high - diff]), 0.0, None)
    ax.axvline(0.0, color="0.5", lw=0.8)
    ax.errorbar(diff, y, xerr=np.nan_to_num(err), fmt="o", color="C0", ms=4, capsize=2, zorder=3)
    for i, per_seed in enumerate(rows["per_seed"]):
        seeds = [float(x) for x in per_seed.split(";")] if isinstance(per_seed, str) and per_seed else []
        ax.scatter(seeds, np.full(len(seeds), i + 0.18), s=7, color="0.3", alpha=0.7, zorder=2)
    ax.set_yticks(y, cells, fontsize=7)
    ax.tick_params(axis="x", labelsize=7)
    ax.set_ylim(len(cells) - 0.5, -0.5)
    ax.set_title(title, fontsize=9)


def _draw(diffs: pd.DataFrame, groups: list[str], tasks: list[str], against: str, path: Path,
          dpi: int) -> Path:
    part = diffs[diffs["group"].isin(groups)]
    tasks = [t for t in tasks if t in set(part["task"])]
    cells = {t: list(pd.unique(part.loc[part["task"] == t, "cell"])) for t in tasks}
    heights = [0.28 * len(cells[t]) + 1.0 for t in tasks]
    fig, axes = new_figure((10.0, sum(heights) + 0.6), len(tasks), 2, gridspec_kw={"height_ratios": heights})
    for row, task in zip(axes, tasks, strict=True):
        mine = part[part["task"] == task]
        for ax, metric in zip(row, ("success", second_metric(task)), strict=True):
            _panel(ax, mine[mine["metric"] == metric], cells[task],
                   f"{task}: {LABELS.get(metric, metric)}, cell − {against}")
    fig.suptitle(f"Ablation, {' and '.join(groups)}: difference from `{against}` (paired by seed and layout; "
                 "95 % two-level bootstrap interval; dots: seeds)", fontsize=9)
    return save_png(fig, path, dpi)


def difference_figures(root: str | Path, results_profile: str, out_dir: str | Path, task: str | None = None,
                       dpi: int = DEFAULT_DPI) -> list[Path]:
    """``ablation_<figure>.png`` for each figure (:func:`figure_groups`) whose groups have a cell
    with a finished run beside the default's: every task, or ``task`` alone."""
    default = str(read_grid(root, results_profile)["default"])
    eps = cell_episodes(root, results_profile)
    if task is not None:
        eps = eps[eps["task"] == task]
    metrics = ("success", *dict.fromkeys(second_metric(t) for t in eps["task"].unique()))
    diffs = cell_differences(eps, default, metrics)
    if diffs.empty:
        where = f" on {task}" if task else ""
        raise ValueError(f"{Path(root) / results_profile}: no cell has a finished run beside "
                         f"{default!r}'s{where}")
    tasks = ordered(diffs["task"].astype(str), TASKS)
    figures = figure_groups(list(diffs["group"]))
    return [_draw(diffs, groups, tasks, default, Path(out_dir) / f"ablation_{name}.png", dpi)
            for name, groups in figures.items()]


__all__ = ["FIGURE_OF_GROUP", "SECOND_METRIC", "difference_figures", "figure_groups", "second_metric"]
