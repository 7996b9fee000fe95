"""The planning grid: cells of size ``resolution`` over a box in the goal frame, the
cost-to-go field to one cell on the 8-connected grid (Dijkstra over a binary heap,
numba; the three kernels stay together for numba's cache) and the route points that
follow a field's next-cell chain.
"""

from __future__ import annotations

import dataclasses
import math

import numba as nb
import numpy as np

_DX = np.array([1, -1, 0, 0, 1, 1, -1, -1], dtype=np.int64)
_DY = np.array([0, 0, 1, -1, 1, -1, 1, -1], dtype=np.int64)


@dataclasses.dataclass(frozen=True)
class _Grid:
    """Cell centres ``(x0 + i h, y0 + j h)``, ``0 <= i < nx``, ``0 <= j < ny``; flat
    cell index ``j · nx + i``."""

    x0: float
    y0: float
    h: float
    nx: int
    ny: int

    @classmethod
    def over(cls, lo: np.ndarray, hi: np.ndarray, h: float) -> _Grid:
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


@nb.njit(cache=True)
def _heap_push(keys, vals, size, key, val):
    i = size
    keys[i] = key
    vals[i] = val
    while i > 0:
        parent = (i - 1) // 2
        if keys[parent] <= keys[i]:
            break
        keys[parent], keys[i] = keys[i], keys[parent]
        vals[parent], vals[i] = vals[i], vals[parent]
        i = parent
    return size + 1


@nb.njit(cache=True)
def _heap_pop(keys, vals, size):
    key, val = keys[0], vals[0]
    size -= 1
    keys[0], vals[0] = keys[size], vals[size]
    i = 0
    while True:
        left = 2 * i + 1
        if left >= size:
            break
        child = left
        if left + 1 < size and keys[left + 1] < keys[left]:
            child = left + 1
        if keys[i] <= keys[child]:
            break
        keys[child], keys[i] = keys[i], keys[child]
        vals[child], vals[i] = vals[i], vals[child]
        i = child
    return key, val, size


@nb.njit(cache=True)
def _dijkstra(cost, nx, ny, h, target, dx, dy):
    """Cost-to-go field to cell ``target`` on an 8-connected grid (row-major, row = y).

    An edge costs its length times the mean of its two cells' costs (``inf`` =
    blocked); a diagonal needs both cells it cuts past free. Returns
    ``(dist (n,), nxt (n,))``: cost to go and the next cell toward the target (−1
    at the target and where unreachable).
    """
    n = nx * ny
    dist = np.full(n, np.inf)
    nxt = np.full(n, -1, np.int64)
    done = np.zeros(n, np.bool_)
    if not np.isfinite(cost[target]):
        return dist, nxt
    keys = np.empty(8 * n + 1)
    vals = np.empty(8 * n + 1, np.int64)
    dist[target] = 0.0
    size = _heap_push(keys, vals, 0, 0.0, target)
    diag = math.sqrt(2.0) * h
    while size > 0:
        d, c, size = _heap_pop(keys, vals, size)
        if done[c]:
            continue
        done[c] = True
        cx, cy = c % nx, c // nx
        for k in range(8):
            x, y = cx + dx[k], cy + dy[k]
            if x < 0 or x >= nx or y < 0 or y >= ny:
                continue
            nb_ = y * nx + x
            if done[nb_] or not np.isfinite(cost[nb_]):
                continue
            step = h
            if dx[k] != 0 and dy[k] != 0:
                if not (np.isfinite(cost[cy * nx + x]) and np.isfinite(cost[y * nx + cx])):
                    continue
                step = diag
            nd = d + step * 0.5 * (cost[c] + cost[nb_])
            if nd < dist[nb_]:
                dist[nb_] = nd
                nxt[nb_] = c
                size = _heap_push(keys, vals, size, nd, nb_)
    return dist, nxt


def _route_points(start: np.ndarray, grid: _Grid, nxt: np.ndarray) -> np.ndarray:
    """``(P, 2)``: the start, the cell centres the field's chain visits, the goal (origin)."""
    cells = [grid.cell(start)]
    while nxt[cells[-1]] >= 0:
        cells.append(int(nxt[cells[-1]]))
    inner = np.array([grid.centre(c) for c in cells[1:-1]]).reshape(-1, 2)
    return np.vstack([start[None], inner, np.zeros((1, 2))])


def _arc(pts: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
