"""Plane geometry of the planner in the goal frame: small vector helpers, the
clearance of points from a set of discs (numba) and the region where a module centre
is certainly, or possibly, inside the arena (whose edge the observations do not show).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numba as nb
import numpy as np

from .moves import NEAR_ZERO

if TYPE_CHECKING:
    from .model import Model


def unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > NEAR_ZERO else np.zeros(2)


def rotate(v: np.ndarray, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def clip_norm(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 1.0 else np.asarray(v, dtype=np.float64)


@nb.njit(cache=True)
def clearance_points(pts, discs, radius):
    """Distance from each point ``(M, 2)`` to contact (``radius``) with the nearest disc."""
    out = np.full(pts.shape[0], np.inf)
    for i in range(pts.shape[0]):
        for d in range(discs.shape[0]):
            v = math.hypot(pts[i, 0] - discs[d, 0], pts[i, 1] - discs[d, 1]) - radius
            if v < out[i]:
                out[i] = v
    return out


def regions(pos: np.ndarray, obstacles: np.ndarray, offsets: np.ndarray, model: Model):
    """Where a module centre is inside the arena, in the goal frame.

    The goal's arena position g is unknown; every module (|coordinate| ≤ lim),
    every cylinder (≤ lim_obstacle) and the assembled vehicle at the goal lie inside.

    Args:
        pos: ``(N, 2)`` module centres; obstacles ``(K, 2)``; offsets ``(N-1, 2)``.

    Returns:
        ``(certain_lo, certain_hi, possible_lo, possible_hi)``, each ``(2,)``: the box
        inside the arena for every consistent g, and the box inside it for some g.
    """
    foot = np.vstack([np.zeros((1, 2)), offsets])
    g_lo = np.maximum(-model.lim - pos.min(axis=0), -model.lim - foot.min(axis=0))
    g_hi = np.minimum(model.lim - pos.max(axis=0), model.lim - foot.max(axis=0))
    if len(obstacles):
        g_lo = np.maximum(g_lo, -model.lim_obstacle - obstacles.min(axis=0))
        g_hi = np.minimum(g_hi, model.lim_obstacle - obstacles.max(axis=0))
    return -model.lim - g_lo, model.lim - g_hi, -model.lim - g_hi, model.lim - g_lo
