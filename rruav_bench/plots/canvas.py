"""What every figure of :mod:`rruav_bench.plots` draws with: a figure on an Agg canvas
(no pyplot state), its atomic PNG, the order of tasks and methods, the band over seeds."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from rruav_bench.io import atomic_write

METHOD_ORDER: tuple[str, ...] = ("dmaddpg", "maddpg", "iddpg", "planner")
DEFAULT_DPI = 150


def new_figure(figsize: tuple[float, float], nrows: int = 1, ncols: int = 1, **kw: Any):
    """A matplotlib Figure on an Agg canvas (no pyplot state) and its axes array."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False, **kw)
    return fig, axes


def save_png(fig: Any, path: Path, dpi: int) -> Path:
    """Write ``fig`` as PNG atomically."""
    return atomic_write(path, lambda f: fig.savefig(f, format="png", dpi=dpi), binary=True)


def ordered(names: Iterable[str], reference: Iterable[str]) -> list[str]:
    """``names`` without duplicates, those of ``reference`` first in its order, then sorted."""
    names, ref = set(names), list(reference)
    return [n for n in ref if n in names] + sorted(names - set(ref))


def seed_band(curves: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
    """Mean over seeds (axis 0) and a band: 95 % normal CI of the mean (mean ± 1.96·sem)
    with 3 seeds or more, min/max with 2, none with 1. Returns (mean, low, high, label)."""
    n = curves.shape[0]
    mean = curves.mean(axis=0)
    if n >= 3:
        half = 1.96 * curves.std(axis=0, ddof=1) / np.sqrt(n)
        return mean, mean - half, mean + half, f"band: mean ± 1.96·sem over {n} seeds"
    if n == 2:
        return mean, curves.min(axis=0), curves.max(axis=0), "band: min/max over 2 seeds"
    return mean, mean, mean, "1 seed: no band"


__all__ = ["DEFAULT_DPI", "METHOD_ORDER", "new_figure", "ordered", "save_png", "seed_band"]
