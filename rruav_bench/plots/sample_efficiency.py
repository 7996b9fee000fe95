"""The held-out learning curves: success on the validation layouts against joint
transitions, per task and learning method (``sample_efficiency.png``).

Data first, drawing second (BenchMARL's way): :func:`validation_curves` is the
long table of every run's ``validation.csv`` (``docs/results.md``), one row per
(task, method, seed, point) with the mean over the validation layouts;
:func:`sample_efficiency` draws it, one panel per task, one line per method (the
mean over seeds) with :func:`~rruav_bench.plots.figures.seed_band`'s band.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from rruav_bench.plots.canvas import DEFAULT_DPI, METHOD_ORDER, new_figure, ordered, save_png, seed_band
from rruav_bench.sim.layouts import TASKS
from rruav_bench.suite.results import VALIDATION_FILE, read_validation, require_runs

FILE = "sample_efficiency.png"


def validation_curves(root: str | Path, profile: str, metric: str = "success") -> pd.DataFrame:
    """``task, method, seed, transitions, <metric>, layouts``: per finished run with a
    ``validation.csv`` and per point of it, ``metric``'s mean over its validation layouts
    (``layouts`` of them). Raises ValueError where no run has a curve."""
    frames = []
    for key in require_runs(root, profile):
        run = key.path(root)
        if not (run / VALIDATION_FILE).is_file():
            continue
        curve = read_validation(run)
        if missing := [c for c in ("transitions", metric) if c not in curve]:
            raise ValueError(f"{run / VALIDATION_FILE}: no column {', '.join(missing)}")
        means = curve.groupby("transitions", sort=True)[metric].agg(["mean", "size"]).reset_index()
        frames.append(means.rename(columns={"mean": metric, "size": "layouts"})
                      .assign(task=key.task, method=key.method, seed=key.seed))
    if not frames:
        raise ValueError(f"{Path(root) / profile}: no run has a {VALIDATION_FILE} (its held-out learning "
                         "curve: a profile with validation_episodes, docs/results.md)")
    columns = ["task", "method", "seed", "transitions", metric, "layouts"]
    return pd.concat(frames, ignore_index=True)[columns]


def seed_matrix(curves: pd.DataFrame, metric: str = "success") -> tuple[np.ndarray, np.ndarray]:
    """``(transitions, values)`` of one task and method's curves: the points every seed
    reached (a run still training has fewer) and the (seeds, points) matrix of ``metric``."""
    table = curves.pivot(index="seed", columns="transitions", values=metric).dropna(axis=1)
    return table.columns.to_numpy(dtype=float), table.to_numpy(dtype=float)


def sample_efficiency(root: str | Path, profile: str, out_dir: str | Path, dpi: int = DEFAULT_DPI,
                      metric: str = "success") -> Path:
    """``sample_efficiency.png``: per task a panel of ``metric`` on the validation layouts
    against joint transitions, one line per learning method (mean over seeds, band over
    seeds). Raises ValueError where no run has a curve."""
    curves = validation_curves(root, profile, metric)
    tasks = ordered(curves["task"].astype(str), TASKS)
    methods = ordered(curves["method"].astype(str), METHOD_ORDER)
    fig, axes = new_figure((5.0 * len(tasks), 3.6), 1, len(tasks))
    colors = {m: f"C{i}" for i, m in enumerate(methods)}
    for ax, task in zip(axes[0], tasks, strict=True):
        part = curves[curves["task"] == task]
        bands = set()
        for method in ordered(part["method"].astype(str), METHOD_ORDER):
            x, values = seed_matrix(part[part["method"] == method], metric)
            if not len(x):
                continue
            mean, low, high, band = seed_band(values)
            seeds = f"{len(values)} seed" + "s" * (len(values) != 1)
            ax.plot(x, mean, color=colors[method], marker=".", label=f"{method} ({seeds})")
            ax.fill_between(x, low, high, color=colors[method], alpha=0.2, linewidth=0)
            bands.add(band.split(" over ")[0])
        layouts = int(part["layouts"].max())
        ax.set(title=f"{task}: {layouts} validation layouts", xlabel="joint transitions",
               ylabel=f"{metric} (held-out, deterministic)")
        if metric == "success":
            ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, title="; ".join(sorted(bands)), title_fontsize=7)
    fig.suptitle(f"Held-out learning curves ({profile}): validation layouts, none a test layout", fontsize=10)
    return save_png(fig, Path(out_dir) / FILE, dpi)


__all__ = ["FILE", "sample_efficiency", "seed_matrix", "validation_curves"]
