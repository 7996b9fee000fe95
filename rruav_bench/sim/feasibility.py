"""Reachability geometry of a layout: :func:`is_feasible` and :func:`crossing_blocked`.

Both work in the configuration space of the leader's centre. Footprint ``"module"``:
one module; ``"formation"``: every member at ``leader + footprint_offsets(formation,
r_u)``, translating only (the formation does not rotate). Obstacle ``o`` and member
offset ``d`` give the forbidden closed disc of radius ``R = r_o + r_u`` around
``o − d``; the leader's centre must stay in the rectangle that keeps every member
centre inside ``[-1 + r_u, 1 - r_u]^2`` (the edge is hard).

* :func:`is_feasible` decides whether a module, or the assembled vehicle, can fly from
  a start to a goal, by grid search. It is **sound**: True means a collision-free
  polyline exists, with clearance at least :data:`CLEARANCE_SLACK` from every disc. A
  cell of the grid (``n = ceil(2 / h)`` cells per axis over ``[-1, 1]``, cell size
  ``h' = 2 / n <= h``) is free when its centre lies in the rectangle and farther than
  ``R + m`` from every disc centre, with the margin ``m = sqrt(R² + h'²/4) − R +
  CLEARANCE_SLACK`` (the chord sagitta plus slack). A segment of length ``h'`` whose
  ends are both at least ``ρ = R + m`` from a point stays at least ``sqrt(ρ² − h'²/4)
  > R + slack`` from it, so the straight moves between 4-adjacent free cell centres
  are collision-free, and they stay in the (convex) rectangle; the two connecting
  segments, start → start-cell centre and goal-cell centre → goal, are checked
  exactly. A False answer may be a passage narrower than the grid resolves; refine
  the grid. :mod:`~rruav_bench.sim.layouts` runs the same search on every drawn
  layout: a single module can fly from the leader's start to the goal **and to every
  aux start** (so no aux is walled in).
* :func:`crossing_blocked` decides **exactly** whether the vehicle cannot get from
  the left side of the arena to the right: iff discs that touch or overlap one
  another chain the rectangle's bottom edge to its top edge (union-find; touching
  counts as blocking, as touching an obstacle is a collision). Exact when no disc
  reaches the rectangle's left or right edge (true for the gate's wall).

The geometry both modules derive from a :class:`~rruav_bench.sim.config.SimConfig`
(:class:`Geometry`, cached per geometry) lives here too.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numba
import numpy as np

from .config import SimConfig
from .formation import footprint_offsets, slot_offsets

__all__ = [
    "CLEARANCE_SLACK",
    "FEASIBILITY_RESOLUTIONS",
    "FOOTPRINTS",
    "crossing_blocked",
    "is_feasible",
]

# --- feasibility ---------------------------------------------------------------------
FEASIBILITY_RESOLUTIONS = (0.02, 0.01, 0.005)
""":func:`is_feasible` with ``resolution=None`` tries these grids in turn."""
CLEARANCE_SLACK = 1e-5
"""Extra clearance of every certified path (above the simulator's contact tolerance 1e-6)."""

FOOTPRINTS = ("module", "formation")


# =====================================================================================
# Configuration geometry
# =====================================================================================
class Geometry(NamedTuple):
    """Everything a layout depends on, derived once per geometry."""

    r_u: float
    r_o: float
    sigma: float
    dock_tol: float
    goal_tol: float
    slots: np.ndarray  # (N-1, 2)
    footprint: np.ndarray  # (N, 2)
    module_rect: np.ndarray  # (4,) xlo, xhi, ylo, yhi of a module centre
    formation_rect: np.ndarray  # (4,) the same for the leader of the assembled vehicle
    contact: float  # r_o + r_u: obstacle-centre distance of contact
    clear: float  # r_o + r_u + σ: start and goal clearance from obstacles
    sep: float  # 2 r_u + σ: start separation
    params: np.ndarray  # (6,) lim, clear, sep, dock_tol, goal_tol, contact for the kernels


def geometry_of(cfg: SimConfig) -> Geometry:
    if not isinstance(cfg, SimConfig):
        raise TypeError(f"expected a SimConfig, got {type(cfg).__name__}")
    return _geometry_of(
        cfg.formation, cfg.module_radius, cfg.obstacle_radius, cfg.sigma,
        cfg.dock_tolerance, cfg.goal_tolerance,
    )


@functools.lru_cache(maxsize=64)
def _geometry_of(
    formation: str, r_u: float, r_o: float, sigma: float, dock_tol: float, goal_tol: float
) -> Geometry:
    foot = footprint_offsets(formation, r_u)
    lim = 1.0 - r_u
    module_rect = np.array([-lim, lim, -lim, lim])
    formation_rect = np.array(
        [-lim - foot[:, 0].min(), lim - foot[:, 0].max(),
         -lim - foot[:, 1].min(), lim - foot[:, 1].max()]
    )
    slots = slot_offsets(formation, r_u)
    contact, clear, sep = r_o + r_u, r_o + r_u + sigma, 2.0 * r_u + sigma
    params = np.array([lim, clear, sep, dock_tol, goal_tol, contact])
    for a in (slots, foot, module_rect, formation_rect, params):
        a.setflags(write=False)
    return Geometry(
        r_u, r_o, sigma, dock_tol, goal_tol, slots, foot, module_rect, formation_rect,
        contact, clear, sep, params,
    )


# =====================================================================================
# Feasibility
# =====================================================================================
def _check_footprint(footprint: str) -> None:
    if footprint not in FOOTPRINTS:
        allowed = ", ".join(FOOTPRINTS)
        raise ValueError(f"footprint {footprint!r} is not allowed; allowed: {allowed}")


def _cspace(
    obstacles: np.ndarray, geom: Geometry, footprint: str
) -> tuple[np.ndarray, np.ndarray]:
    """Configuration-space discs of the leader's centre and its allowed rectangle.

    Returns:
        ``(centres (K·M, 2), rect (4,))``: every obstacle minus every member offset
        (M = 1 for a module, N for the formation), and ``xlo, xhi, ylo, yhi``.
    """
    _check_footprint(footprint)
    # a fresh writable copy: the kernels then see one array type (no read-only variants)
    obstacles = np.array(obstacles, dtype=np.float64, order="C").reshape(-1, 2)
    if footprint == "module":
        return obstacles, geom.module_rect
    discs = (obstacles[:, None, :] - geom.footprint[None, :, :]).reshape(-1, 2)
    return discs, geom.formation_rect


def _connected(
    obstacles: np.ndarray,
    start: np.ndarray,
    targets: np.ndarray,
    geom: Geometry,
    footprint: str,
    resolution: float,
) -> bool:
    """Sound grid search from ``start`` (2,) to every row of ``targets`` (T, 2)."""
    discs, rect = _cspace(obstacles, geom, footprint)
    start = np.array(start, dtype=np.float64, order="C").reshape(2)
    targets = np.array(targets, dtype=np.float64, order="C").reshape(-1, 2)
    if discs.shape[0] == 0:  # the rectangle is convex: straight lines
        pts = np.vstack((start[None], targets))
        return bool(_all_inside(pts, rect))
    return bool(grid_connected(discs, geom.contact, rect, grid_size(resolution), start, targets))


def grid_size(resolution: float) -> int:
    """Cells per axis over ``[-1, 1]`` for a cell size of at most ``resolution``."""
    return max(1, math.ceil(2.0 / resolution - 1e-9))


def is_feasible(
    obstacles: np.ndarray,
    start: np.ndarray,
    goal: np.ndarray,
    cfg: SimConfig,
    footprint: str = "module",
    resolution: float | None = None,
) -> bool:
    """Whether a module, or the assembled vehicle, can fly from ``start`` to ``goal``.

    Grid search in the configuration space of the leader's centre. Footprint
    ``"module"``: one module; ``"formation"``: every member at ``leader +
    footprint_offsets(cfg.formation, r_u)``, translating only (the formation does not
    rotate). Obstacle ``o`` and member offset ``d`` give the forbidden disc of radius
    ``R = r_o + r_u`` around ``o − d``; the leader's centre must stay in the rectangle
    that keeps every member centre inside ``[-1 + r_u, 1 - r_u]^2`` (the edge is hard).

    The test is **sound**: True means a collision-free polyline exists, with clearance
    at least :data:`CLEARANCE_SLACK` from every disc. The grid has ``n = ceil(2 / h)``
    cells per axis over ``[-1, 1]`` (cell size ``h' = 2 / n <= h``); a cell is free
    when its centre lies in the rectangle and farther than ``R + m`` from every disc
    centre, with the margin ``m = sqrt(R² + h'²/4) − R + CLEARANCE_SLACK`` (the chord
    sagitta plus slack). A segment of length ``h'`` whose ends are both at least
    ``ρ = R + m`` from a point stays at least ``sqrt(ρ² − h'²/4) > R + slack`` from it,
    so the straight moves between 4-adjacent free cell centres are collision-free, and
    they stay in the (convex) rectangle. The search is a breadth-first flood fill from
    the start cell with early exit at the goal cell; the two connecting segments,
    start → start-cell centre and goal-cell centre → goal, are checked exactly. A
    False answer may be a passage narrower than the grid resolves; refine the grid.

    Args:
        obstacles: Cylinder centres, ``(K, 2)``.
        start: Leader centre at the start, ``(2,)``.
        goal: Leader centre at the goal, ``(2,)``.
        cfg: Geometry (``module_radius``, ``obstacle_radius``, ``formation``).
        footprint: ``"module"`` or ``"formation"``.
        resolution: Grid cell size ``h``; None tries :data:`FEASIBILITY_RESOLUTIONS`
            from coarse to fine and answers True at the first grid that finds a path.

    Returns:
        True if a path was found (and therefore exists).

    Raises:
        ValueError: unknown footprint or a non-positive resolution.
    """
    geom = geometry_of(cfg)
    _check_footprint(footprint)
    if resolution is None:
        grids = FEASIBILITY_RESOLUTIONS
    else:
        if isinstance(resolution, bool) or not (
            isinstance(resolution, (int, float, np.integer, np.floating))
            and math.isfinite(resolution) and resolution > 0
        ):
            raise ValueError(f"resolution must be a positive number, got {resolution!r}")
        grids = (float(resolution),)
    goal = np.asarray(goal, dtype=np.float64).reshape(1, 2)
    return any(_connected(obstacles, start, goal, geom, footprint, h) for h in grids)


def crossing_blocked(obstacles: np.ndarray, cfg: SimConfig, footprint: str = "formation") -> bool:
    """Exact test: can the vehicle not get from the left side of the arena to the right?

    In the configuration space of the leader's centre each obstacle ``o`` is the union
    of the closed discs of radius ``r_o + r_u`` around ``o − d`` for every member offset
    ``d`` (just ``o`` for ``footprint="module"``); the leader's centre ranges over the
    rectangle that keeps every member inside ``[-1 + r_u, 1 - r_u]^2``. Crossing from
    the left edge of that rectangle to the right edge is impossible iff discs that
    touch or overlap one another form a chain from its bottom edge to its top edge
    (union-find over the discs and the two edges; a disc meets an edge when it
    reaches the edge's line). Touching counts as blocking, as touching an obstacle
    is a collision. The answer is exact when no disc reaches the rectangle's left or
    right edge (true for the gate's wall); True also when the vehicle does not fit
    in the arena at all.

    Args:
        obstacles: Cylinder centres, ``(K, 2)``.
        cfg: Geometry (``module_radius``, ``obstacle_radius``, ``formation``).
        footprint: ``"formation"`` (default) or ``"module"``.

    Returns:
        True if the crossing is blocked.
    """
    return blocked_for(obstacles, geometry_of(cfg), footprint)


def blocked_for(obstacles: np.ndarray, geom: Geometry, footprint: str) -> bool:
    discs, rect = _cspace(obstacles, geom, footprint)
    if rect[0] > rect[1] or rect[2] > rect[3]:
        return True
    return bool(_chain_blocked(discs, geom.contact, rect[2], rect[3]))



# =====================================================================================
# Numba kernels
# =====================================================================================
@numba.njit(cache=True)
def _all_inside(pts: np.ndarray, rect: np.ndarray) -> bool:
    for i in range(pts.shape[0]):
        x, y = pts[i, 0], pts[i, 1]
        if x < rect[0] or x > rect[1] or y < rect[2] or y > rect[3]:
            return False
    return True


@numba.njit(cache=True)
def _segment_clear(
    px: float, py: float, qx: float, qy: float, discs: np.ndarray, clear: float
) -> bool:
    """Whether segment p-q stays farther than ``clear`` from every disc centre."""
    ux, uy = qx - px, qy - py
    uu = ux * ux + uy * uy
    c2 = clear * clear
    for k in range(discs.shape[0]):
        wx, wy = discs[k, 0] - px, discs[k, 1] - py
        t = 0.0 if uu == 0.0 else min(1.0, max(0.0, (wx * ux + wy * uy) / uu))
        dx, dy = wx - t * ux, wy - t * uy
        if dx * dx + dy * dy <= c2:
            return False
    return True


@numba.njit(cache=True)
def _cell(v: float, n: int, h: float) -> int:
    return min(n - 1, max(0, math.floor((v + 1.0) / h)))


@numba.njit(cache=True)
def _index_range(lo: float, hi: float, n: int, h: float) -> tuple[int, int]:
    """Cells ``i`` of ``[0, n)`` whose centre ``-1 + (i + 0.5) h`` lies in ``[lo, hi]``."""
    i0 = max(0, math.ceil((lo + 1.0) / h - 0.5))
    while i0 > 0 and -1.0 + (i0 - 0.5) * h >= lo:
        i0 -= 1
    while i0 < n and -1.0 + (i0 + 0.5) * h < lo:
        i0 += 1
    i1 = min(n - 1, math.floor((hi + 1.0) / h - 0.5))
    while i1 < n - 1 and -1.0 + (i1 + 1.5) * h <= hi:
        i1 += 1
    while i1 >= 0 and -1.0 + (i1 + 0.5) * h > hi:
        i1 -= 1
    return i0, i1


@numba.njit(cache=True)
def _free_grid(discs: np.ndarray, rho: float, rect: np.ndarray, n: int, h: float) -> np.ndarray:
    """Padded ``(n + 2, n + 2)`` grid, 0 = free cell centre, 1 = blocked (row = y)."""
    grid = np.ones((n + 2, n + 2), np.uint8)
    ix0, ix1 = _index_range(rect[0], rect[1], n, h)
    iy0, iy1 = _index_range(rect[2], rect[3], n, h)
    if ix0 > ix1 or iy0 > iy1:
        return grid
    for iy in range(iy0 + 1, iy1 + 2):
        for ix in range(ix0 + 1, ix1 + 2):
            grid[iy, ix] = 0
    r2 = rho * rho
    for d in range(discs.shape[0]):
        cx, cy = discs[d, 0], discs[d, 1]
        jx0, jx1 = _index_range(cx - rho, cx + rho, n, h)
        jy0, jy1 = _index_range(cy - rho, cy + rho, n, h)
        for iy in range(jy0, jy1 + 1):
            dy = -1.0 + (iy + 0.5) * h - cy
            for ix in range(jx0, jx1 + 1):
                dx = -1.0 + (ix + 0.5) * h - cx
                if dx * dx + dy * dy <= r2:
                    grid[iy + 1, ix + 1] = 1
    return grid


@numba.njit(cache=True)
def grid_connected(
    discs: np.ndarray,
    radius: float,
    rect: np.ndarray,
    n: int,
    start: np.ndarray,
    targets: np.ndarray,
) -> bool:
    """Sound 4-connected flood fill from ``start`` until every target is reached."""
    h = 2.0 / n
    rho = math.sqrt(radius * radius + 0.25 * h * h) + CLEARANCE_SLACK
    clear = radius + CLEARANCE_SLACK
    pts = np.empty((targets.shape[0] + 1, 2))  # (no slice assignment: slow to compile)
    pts[0, 0], pts[0, 1] = start[0], start[1]
    for i in range(targets.shape[0]):
        pts[i + 1, 0], pts[i + 1, 1] = targets[i, 0], targets[i, 1]
    if not _all_inside(pts, rect):
        return False
    cells = np.empty(pts.shape[0], np.int64)
    width = n + 2
    for i in range(pts.shape[0]):
        ix, iy = _cell(pts[i, 0], n, h), _cell(pts[i, 1], n, h)
        cx, cy = -1.0 + (ix + 0.5) * h, -1.0 + (iy + 0.5) * h
        if not _segment_clear(pts[i, 0], pts[i, 1], cx, cy, discs, clear):
            return False
        cells[i] = (iy + 1) * width + ix + 1
    flat = _free_grid(discs, rho, rect, n, h).ravel()
    return _flood(flat, width, cells)


@numba.njit(cache=True)
def _flood(flat: np.ndarray, width: int, cells: np.ndarray) -> bool:
    """Search the padded flat grid (0 free, 1 blocked) from ``cells[0]`` to each of ``cells[1:]``.

    A flood fill whose stack pops the neighbour towards the current target first, so an
    open field is crossed in about one path length; marked cells stay marked (value 2)
    from one target to the next, so the whole search visits each cell at most once.
    """
    for i in range(cells.shape[0]):
        if flat[cells[i]] == 1:
            return False
    stack = np.empty(flat.shape[0], np.int32)
    stack[0] = cells[0]
    flat[cells[0]] = 2
    top = 1
    for t in range(1, cells.shape[0]):
        tx, ty = cells[t] % width, cells[t] // width
        while flat[cells[t]] != 2:
            if top == 0:
                return False
            top -= 1
            c = stack[top]
            dx, dy = tx - c % width, ty - c // width
            ex = 1 if dx >= 0 else -1
            ey = width if dy >= 0 else -width
            order = (-ex, -ey, ey, ex) if abs(dx) >= abs(dy) else (-ey, -ex, ex, ey)
            for k in range(4):
                nb = c + order[k]
                if flat[nb] == 0:
                    flat[nb] = 2
                    stack[top] = nb
                    top += 1
    return True


@numba.njit(cache=True)
def _find(parent: np.ndarray, i: int) -> int:
    while parent[i] != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


@numba.njit(cache=True)
def _chain_blocked(discs: np.ndarray, radius: float, ylo: float, yhi: float) -> bool:
    """Union-find: do touching discs (radius) chain the line y = ylo to y = yhi?"""
    m = discs.shape[0]
    parent = np.arange(m + 2)
    bottom, top = m, m + 1
    for i in range(m):
        if discs[i, 1] - radius <= ylo:
            parent[_find(parent, i)] = _find(parent, bottom)
        if discs[i, 1] + radius >= yhi:
            parent[_find(parent, i)] = _find(parent, top)
    d2 = 4.0 * radius * radius
    for i in range(m):
        for j in range(i + 1, m):
            dx = discs[i, 0] - discs[j, 0]
            dy = discs[i, 1] - discs[j, 1]
            if dx * dx + dy * dy <= d2:
                parent[_find(parent, i)] = _find(parent, j)
    return _find(parent, bottom) == _find(parent, top)
