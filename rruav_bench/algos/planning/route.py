"""What the planner plans once per episode: the grid's cell costs, the leader's route
from its start to the goal with its stages (rendezvous, split points, narrow runs),
per stage the aux's cost-to-go fields to the slots of the vehicle assembled at the
rendezvous, and the minimum-total-cost assignment of the aux to those slots.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np
from scipy.optimize import linear_sum_assignment

from ...sim.geodesic import MOVES_8, dijkstra
from .geometry import clearance_points, regions
from .grid import Grid, arc_length, route_points

if TYPE_CHECKING:
    from .config import PlannerConfig
    from .model import Model

FORMATION_COST = 20.0
"""Cost factor, in an aux's field, of cells where it would touch the vehicle assembled
at the rendezvous (the leader and the other slots)."""
FORMATION_MARGIN = 0.01
"""Margin beyond touching of that region."""


def _cell_cost(clear: np.ndarray, pc: PlannerConfig) -> np.ndarray:
    """Clearance penalty factor ``1 + w · max(0, 1 − clear / scale)``."""
    return 1.0 + pc.clearance_weight * np.clip(1.0 - clear / pc.clearance_scale, 0.0, None)


@dataclasses.dataclass
class _Route:
    """The leader's route and its stages.

    Attributes:
        points: ``(P, 2)`` from the leader's start to the goal.
        arc: ``(P,)`` route length from the start.
        rendezvous: route index where the leader waits, per stage.
        splits: route index where the aux split off after each stage (−1: none, the
            last stage flies to the goal).
        narrow_end: last route index of the narrow run before each stage's
            rendezvous (−1: none, the route starts where the combination fits).
    """

    points: np.ndarray
    arc: np.ndarray
    rendezvous: list[int]
    splits: list[int]
    narrow_end: list[int]


def _false_runs(flags: np.ndarray) -> list[list[int]]:
    """Maximal runs ``[a, b]`` (inclusive) of False in a boolean array."""
    runs: list[list[int]] = []
    for i, f in enumerate(flags):
        if f:
            continue
        if runs and runs[-1][1] == i - 1:
            runs[-1][1] = i
        else:
            runs.append([i, i])
    return runs


def _narrow_runs(fit: np.ndarray, arc: np.ndarray, min_run: float) -> list[list[int]]:
    """Narrow runs of a route, merged across fit stretches shorter than ``min_run``
    (a short first stretch joins the first run, which then starts at 0)."""
    merged: list[list[int]] = []
    for a, b in _false_runs(fit):
        if merged and arc[a] - arc[merged[-1][1]] < min_run:
            merged[-1][1] = b
        elif not merged and 0 < a and arc[a] < min_run:
            merged.append([0, b])
        else:
            merged.append([a, b])
    return merged


def _first_good(clear: np.ndarray, lo: int, hi: int, need: float) -> int:
    """First index in ``[lo, hi]`` with ``clear >= need``, else the clearest."""
    seg = clear[lo : hi + 1]
    good = np.flatnonzero(seg >= need)
    return lo + int(good[0] if len(good) else seg.argmax())


def _stages(
    clear: np.ndarray, arc: np.ndarray, pc: PlannerConfig
) -> tuple[list[int], list[int], list[int]]:
    """Rendezvous, split and narrow-run-end indices (see :class:`_Route`) of a route
    from the combination's clearance along it, ``clear (P,)``.

    A route that starts where the combination fits has a first stage before the
    first narrow run; every narrow run is followed by a stage. Stage s splits
    before the next narrow run (−1 after the last one).
    """
    last = len(clear) - 1
    runs = _narrow_runs(clear >= pc.fit_clearance, arc, pc.min_combined_run)
    starts_fit = not runs or runs[0][0] > 0
    rendezvous: list[int] = []
    narrow_end: list[int] = []
    if starts_fit:
        end = runs[0][0] - 1 if runs else last
        rendezvous.append(_first_good(clear, 0, end, pc.rendezvous_clearance))
        narrow_end.append(-1)
    for j, (_, b) in enumerate(runs):
        end = runs[j + 1][0] - 1 if j + 1 < len(runs) else last
        rendezvous.append(_first_good(clear, min(b + 1, last), end, pc.rejoin_clearance))
        narrow_end.append(b)
    splits: list[int] = []
    for s, r in enumerate(rendezvous):
        j = s if starts_fit else s + 1  # the narrow run after stage s
        if j >= len(runs):
            splits.append(-1)
            continue
        a = runs[j][0]
        before = np.flatnonzero(arc[:a] <= arc[a] - pc.split_backoff)
        splits.append(max(r, int(before[-1])) if len(before) else r)
    return rendezvous, splits, narrow_end


def plan_route(
    pos: np.ndarray, obstacles: np.ndarray, offsets: np.ndarray, members: np.ndarray, model: Model,
    pc: PlannerConfig,
):
    """Grid, region, aux cell costs and the leader's route from ``pos[0]``.

    Plans in the certain region, else in the possible one (:func:`regions`),
    else flies straight at the goal.

    Args:
        pos: ``(N, 2)`` module centres; obstacles ``(K, 2)``; offsets ``(N-1, 2)``;
            members ``(N, 2)``: the leader (origin) and the offsets.

    Returns:
        ``(grid, (lo, hi), aux_cost (cells,), route)``.
    """
    m = model
    start = pos[0]
    lo, hi, plo, phi = regions(pos, obstacles, offsets, m)
    for region in ((lo, hi), (plo, phi)):
        grid = Grid.over(*region, pc.resolution)
        centres = grid.centres()
        cm = clearance_points(centres, obstacles, m.contact)
        aux_cost = np.where(cm >= pc.min_clearance, _cell_cost(cm, pc), np.inf)
        cp = _plus_clearance(centres, region, obstacles, members, m.contact)
        lead_cost = np.where(cp >= pc.fit_clearance, _cell_cost(cp, pc), pc.narrow_weight * aux_cost)
        lead_cost = np.where(cm >= pc.min_clearance, lead_cost, np.inf)
        dist, nxt = dijkstra(lead_cost, grid.nx, grid.ny, grid.h, grid.cell(np.zeros(2)), *MOVES_8)
        if np.isfinite(dist[grid.cell(start)]):
            pts = route_points(start, grid, nxt)
            arc = arc_length(pts)
            clear = _plus_clearance(pts, region, obstacles, members, m.contact)
            route = _Route(pts, arc, *_stages(clear, arc, pc))
            return grid, region, aux_cost, route
    pts = np.vstack([start[None], np.zeros((1, 2))])
    return grid, region, aux_cost, _Route(pts, arc_length(pts), [0], [-1], [-1])


def _plus_clearance(
    pts: np.ndarray, region: tuple[np.ndarray, np.ndarray], obstacles: np.ndarray, members: np.ndarray,
    contact: float,
) -> np.ndarray:
    """The assembled vehicle's (``members`` offsets) clearance from contact with its
    leader at each of ``pts (M, 2)``; −inf where a member leaves ``region``."""
    pts = np.ascontiguousarray(pts, dtype=np.float64)
    discs = (obstacles[:, None, :] - members[None, :, :]).reshape(-1, 2)
    clear = clearance_points(pts, discs, contact)
    lo, hi = region
    inside = np.ones(len(pts), dtype=bool)
    for off in members:
        q = pts + off
        inside &= np.all((q >= lo - 1e-12) & (q <= hi + 1e-12), axis=1)
    return np.where(inside, clear, -np.inf)


@dataclasses.dataclass
class Field:
    """Cost-to-go fields of one stage, one per slot target (flat grid arrays)."""

    targets: np.ndarray  # (F, 2)
    dist: list[np.ndarray]
    nxt: list[np.ndarray]


def formation_fields(
    grid: Grid, rdv: np.ndarray, members: np.ndarray, offsets: np.ndarray, aux_cost: np.ndarray,
    module_radius: float,
) -> Field:
    """Per-slot cost-to-go fields of a stage whose vehicle assembles with its leader
    at ``rdv``.

    The field of slot f routes around the assembled vehicle at the rendezvous:
    cells where a module would touch the leader or another slot's module cost
    :data:`FORMATION_COST` times more (finite: passable, just avoided).
    """
    g = grid
    near = np.linalg.norm(g.centres()[:, None, :] - (rdv + members)[None], axis=-1)
    near = near < 2.0 * module_radius + FORMATION_MARGIN  # (cells, N)
    targets = rdv + offsets
    dist, nxt = [], []
    for f, t in enumerate(targets):
        others = np.delete(near, f + 1, axis=1).any(axis=1)
        cost = np.where(others, FORMATION_COST * aux_cost, aux_cost)
        d, n = dijkstra(cost, g.nx, g.ny, g.h, g.cell(t), *MOVES_8)
        dist.append(d)
        nxt.append(n)
    return Field(targets, dist, nxt)


def assign_slots(cost: np.ndarray) -> np.ndarray:
    """Slot of each aux under the minimum-total-cost one-to-one assignment.

    Args:
        cost: ``(A, F)`` cost of aux i taking slot f (A ≤ F).

    Returns:
        ``(A,)`` int64 slot index per aux (Hungarian method; ties as SciPy breaks them).
    """
    cost = np.asarray(cost, dtype=np.float64)
    rows, cols = linear_sum_assignment(cost)
    out = np.full(cost.shape[0], -1, dtype=np.int64)
    out[rows] = cols
    return out
