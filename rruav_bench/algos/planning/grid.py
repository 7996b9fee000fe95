"""The planning grid: cells of size ``resolution`` over a box in the goal frame and
the route points that follow a field's next-cell chain (the cost-to-go fields come
from :func:`rruav_bench.sim.geodesic.dijkstra` on the 8-connected grid).
"""

from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class Grid:
    """Cell centres ``(x0 + i h, y0 + j h)``, ``0 <= i < nx``, ``0 <= j < ny``; flat
    cell index ``j · nx + i``."""

    x0: float
    y0: float
    h: float
    nx: int
    ny: int

    @classmethod
    def over(cls, lo: np.ndarray, hi: np.ndarray, h: float) -> Grid:
        """Cells of size ``h`` centred in the box ``[lo, hi]``, every centre inside it."""
        n = np.floor(np.maximum(hi - lo, 0.0) / h + 1e-9).astype(int) + 1
        start = 0.5 * (lo + hi) - 0.5 * (n - 1) * h
        return cls(float(start[0]), float(start[1]), float(h), int(n[0]), int(n[1]))

    def centres(self) -> np.ndarray:
        """``(ny·nx, 2)`` cell centres in flat-index order."""
        gx, gy = np.meshgrid(self.x0 + self.h * np.arange(self.nx), self.y0 + self.h * np.arange(self.ny))
        return np.stack([gx.ravel(), gy.ravel()], axis=1)

    def cell(self, p: np.ndarray) -> int:
        """The cell whose centre is nearest ``p`` (clamped to the grid)."""
        ix = min(self.nx - 1, max(0, round((p[0] - self.x0) / self.h)))
        iy = min(self.ny - 1, max(0, round((p[1] - self.y0) / self.h)))
        return int(iy * self.nx + ix)

    def centre(self, c: int) -> np.ndarray:
        return np.array([self.x0 + (c % self.nx) * self.h, self.y0 + (c // self.nx) * self.h])


def route_points(start: np.ndarray, grid: Grid, nxt: np.ndarray) -> np.ndarray:
    """``(P, 2)``: the start, the cell centres the field's chain visits, the goal (origin)."""
    cells = [grid.cell(start)]
    while nxt[cells[-1]] >= 0:
        cells.append(int(nxt[cells[-1]]))
    inner = np.array([grid.centre(c) for c in cells[1:-1]]).reshape(-1, 2)
    return np.vstack([start[None], inner, np.zeros((1, 2))])


def arc_length(pts: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
