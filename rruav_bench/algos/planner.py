"""The scripted planner of DESIGN §5: a deterministic controller, no learning.

It acts through the same env and the same switch as the learners: ``predict``
maps the batched observations of :class:`~rruav_bench.sim.Sim` to actions
``(E, N, 2)`` and reads everything (positions, obstacles, goal, slots, docked
state) through :class:`~rruav_bench.sim.ObsLayout`; it never sees the
simulator's state. It is centralised: one call sees every agent's observation.

**Frame.** Observations hold relative vectors only. The planner works in the
*goal frame* (goal at the origin): the leader is at ``A_lead − T``, module j at
``(A_lead − T) − (A_lead − A_j)``, cylinder k at ``(A_lead − T) − (A_lead − B_k)``;
slot offsets are ``(A_i − A_lead) − (A_i − R_f)`` from the aux observations, and
an aux is docked in slot f when ``A_i − R_f`` is exactly zero (the simulator
places docked modules at ``leader + offset``). The arena edge is not observed:
every module, every cylinder and the assembled vehicle at the goal lie inside
the arena (layout guarantees), which bounds the unknown position of the goal;
the planner plans only in the region that is inside the arena for every
consistent goal position (at least the bounding box of what it sees), so it never
runs into the edge; if no route exists there it plans in the widest consistent
region, and if none exists at all it flies straight at the goal.

**Plan (once per episode, cached).** On a grid of cell size ``resolution`` the
leader's *route* is the cheapest 8-connected path from its start to the goal
(Dijkstra, numba) where a cell costs 1 if the whole combination fits there (every
member at leader + slot offset: the formation does not rotate), ``narrow_weight``
if only one module does, infinity otherwise, times a penalty near cylinders. So
the route is the combination's shortest path when one exists (unless it is much
longer), else a single module's. Route points where the combination does not fit
form *narrow runs* (a gate); the stretches between them are *stages*, flown
assembled. Each stage has a *rendezvous*, the first route point of the stage with
``rendezvous_clearance`` (first stage) or ``rejoin_clearance`` (behind a narrow
run, room for the aux to get round the waiting vehicle) around every member,
where the leader waits for the aux, and a *split point* ``split_backoff`` before
the next narrow run. When a stage begins each aux slot gets a cost-to-go field
(single-module footprint; cells where a module would touch the vehicle assembled
at the rendezvous cost :data:`FORMATION_COST` times more, so the aux go round
it), and the aux are assigned to slots with minimum total distance
(:func:`assign_slots`, :func:`scipy.optimize.linear_sum_assignment`): the
straight-line distance, as in the RPA term, where that move is clear of the
cylinders, else the field's cost to go (behind a wall).

**Control (every step).** The leader pursues its route (the farthest point within
``lookahead`` that a straight move of its whole current footprint reaches with
``safety_margin`` from every cylinder, never moving past it): to the rendezvous,
waits there until every aux is docked or time runs short, flies assembled to the
split point, releases the aux (the leader steps back along the route at full
speed while each docked aux sends a command more than the release threshold
from the leader's, toward its next target), flies alone through the narrow run
to the next rendezvous, and after the last stage flies to the goal and holds
there. A docked aux sends the leader's command, so it stays docked. A free aux
follows its field; within ``direct_radius`` of its live slot, with a clear line,
it flies straight at it and, when one step can land it within the capture radius
with a command the switch accepts (within √(2(1−k)) of the leader's, with
margin), sends that command and docks. Every free aux's command passes a filter
(:func:`_fan_command`): the move must be clear of the cylinders; unless the aux
means to dock, it must not end within the capture radius of a free slot with an
obeying command (so a released aux does not dock again); and it should not close
in on modules of higher priority (the leader and its combination, then free aux
nearer their targets), to which the aux also gives way by dropping the velocity
component toward them and sidestepping (velocity-obstacle-like). While the leader
crosses a narrow run alone, aux that are not ahead of it queue behind it.

**Switch off (vanilla model).** Docking happens on arrival and a member breaks
away when its command is more than ``magnet_hold`` from the mean of the
members' commands. The aux leave one per step while at least three others stay
(the rest keep the mean near the leader's command) and the last two together
(:meth:`_Episode._pair_release`): a single aux docked to the leader can never
break away (the largest difference from the mean of two unit commands is exactly
``magnet_hold`` = 1). Before a split one aux, the *escort*, does not dock and
flies to the last rendezvous on its own.

**New episodes.** The planner keeps a plan per env. It re-plans an env when
:meth:`Planner.reset` was called, when ``episode_start[e]`` is true, when the
batch size changes, after ``max_steps`` calls, or when the observation does not
continue the previous one: the cylinders moved in the goal frame (a new layout),
the leader's displacement differs from its observed velocity times ``aux_step``,
or an aux moved farther than the capture radius (the docking snap) from that.
Call ``predict`` once per env step.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from typing import ClassVar

import numba as nb
import numpy as np
from scipy.optimize import linear_sum_assignment

from ..sim.config import SimConfig
from ..sim.observations import ObsLayout
from .base import MethodConfig, Obs

__all__ = ["Frames", "Planner", "PlannerConfig", "assign_slots", "parse_observations"]

# --- observations ---------------------------------------------------------------------
DOCKED_EPS = 1e-9
"""``|A_i − R_f|`` at most this: aux i is docked in slot f (docked modules sit exactly there)."""
FRAME_TOL = 1e-4
"""Tolerance (float32 observations) of the continuity test of :class:`Planner`."""

# --- route and fields -------------------------------------------------------------------
UNREACHABLE_COST = 1e6
"""Assignment cost of a slot an aux cannot reach."""
SEARCH_CELLS = 3
"""A module off the free grid looks this many cells around for a way back."""
FORMATION_COST = 20.0
"""Cost factor, in an aux's field, of cells where it would touch the vehicle assembled
at the rendezvous (the leader and the other slots)."""
FORMATION_MARGIN = 0.01
"""Margin beyond touching of that region."""
_DX = np.array([1, -1, 0, 0, 1, 1, -1, -1], dtype=np.int64)
_DY = np.array([0, 0, 1, -1, 1, -1, 1, -1], dtype=np.int64)

# --- leader -----------------------------------------------------------------------------
ARRIVE_TOL = 1e-3
"""The leader is at a stop point of its route within this distance."""
PROGRESS_WINDOW = 40
"""Route points ahead of the last progress index searched for the leader's nearest point."""
BACKSTEP_POINTS = 10
"""The leader's back-step at a split aims at the route point this many points behind."""
LEADER_SCALES = (1.0, 0.5, 0.25, 0.1)
"""Fractions of the leader's command tried, in order, when its move is not clear."""

# --- aux --------------------------------------------------------------------------------
FAN_STEP_DEG = 10.0
"""Angular step of the candidate commands the move filter tries."""
FAN_SCALES = np.array([1.0, 0.5, 0.25])
"""Command norms (fractions of the desired) the move filter tries, after the rotations."""
OBEY_MARGIN = 0.02
"""Margin (command units) of the distance rule's thresholds: inside when docking,
outside when an aux must not dock."""
COS_MARGIN = 0.05
"""The same for the cosine rule's cosine thresholds."""
ANGLE_MARGIN = math.radians(3.0)
"""Margin inside the cosine rule's docking cone."""
AHEAD_MARGIN = 0.05
"""While the leader crosses a narrow run alone, an aux less than this far ahead of it
(along its move) queues behind it."""
SIDESTEP_GAIN = 0.5
"""An aux that gives way moves sideways by this fraction of the speed it gives up."""
BLOCK_MARGIN = 0.005
"""An aux keeps this much beyond touching from modules of higher priority, when it can."""
VANILLA_PAIR_MEMBERS = 3
"""Vanilla model: with this many members left (leader and two aux) both aux leave at once."""
PAIR_ANGLES = (math.radians(95.0), math.radians(90.0), math.radians(100.0))
"""Opening angles from the leader's command tried for those two (both break away
between about 88° and 108° for unit commands and a release margin of 0.05)."""

NEAR_ZERO = 1e-12
"""Norms below this are treated as zero."""
_NONE = np.zeros((0, 2))


# =====================================================================================
# Configuration
# =====================================================================================
@dataclasses.dataclass(frozen=True)
class PlannerConfig(MethodConfig):
    """Options of the scripted planner (lengths in arena units, times in steps)."""

    learns: ClassVar[bool] = False

    resolution: float = 0.01
    """Grid cell size of the route and of the aux fields (0.01 resolves the gate's
    narrowest gaps, 0.13 surface to surface)."""
    min_clearance: float = 0.003
    """A grid cell is free when its centre is at least this far from contact with
    every cylinder (more than ``safety_margin``)."""
    fit_clearance: float = 0.005
    """The combination passes a route point when every member has this clearance
    from contact (at least ``min_clearance``)."""
    rendezvous_clearance: float = 0.03
    """Clearance from contact of every member where the leader waits for the aux to
    assemble in the first stage (the first route point with it, else the clearest)."""
    rejoin_clearance: float = 0.12
    """The same behind a narrow run: room for an aux coming out of it to pass between
    the waiting vehicle and the cylinders to the far slots."""
    clearance_scale: float = 0.05
    """Cells closer than this to contact cost extra, linearly up to
    ``1 + clearance_weight`` at contact (keeps routes centred in gaps)."""
    clearance_weight: float = 2.0
    """Largest extra cost factor of a cell near a cylinder."""
    narrow_weight: float = 4.0
    """Cost factor of a route cell where only a single module fits (the combination
    must split there); 1 would ignore the combination's footprint."""
    min_combined_run: float = 0.3
    """Shortest route stretch flown assembled between two narrow runs (and before
    the first); a shorter one is merged into the narrow runs around it."""
    split_backoff: float = 0.05
    """The aux split off this far (route length) before a narrow run."""
    lookahead: float = 0.12
    """Pursuit lookahead along the route and the aux fields."""
    safety_margin: float = 0.002
    """Every straight move keeps this distance from contact with every cylinder."""
    direct_radius: float = 0.25
    """A free aux within this distance of its live slot, with a clear line, flies
    straight at it (and docks)."""
    avoid_radius: float = 0.16
    """Centre distance below which an aux gives way to a module of higher priority."""
    dock_margin: float = 0.005
    """Margin inside the capture radius when docking, and outside it when an aux
    must not dock."""
    release_margin: float = 0.05
    """A leaving aux's command is this much beyond the release threshold."""
    time_margin: int = 10
    """Spare steps the leader keeps when it decides to stop waiting for the aux."""
    rendezvous_allowance: int = 30
    """Steps reserved for every later rendezvous in that decision."""

    def _check_ranges(self) -> None:
        positive = "a number > 0"
        self._require("resolution", 0.001 <= self.resolution <= 0.05, "[0.001, 0.05]")
        self._require("safety_margin", 0.0 < self.safety_margin < 0.05, "(0, 0.05)")
        self._require(
            "min_clearance", self.safety_margin < self.min_clearance < 0.05, "(safety_margin, 0.05)"
        )
        self._require(
            "fit_clearance", self.min_clearance <= self.fit_clearance < 0.1, "[min_clearance, 0.1)"
        )
        for name in ("rendezvous_clearance", "rejoin_clearance"):
            self._require(name, self.fit_clearance <= getattr(self, name) < 0.3, "[fit_clearance, 0.3)")
        self._require("clearance_scale", self.clearance_scale > 0.0, positive)
        self._require("clearance_weight", self.clearance_weight >= 0.0, "a number >= 0")
        self._require("narrow_weight", self.narrow_weight >= 1.0, "a number >= 1")
        self._require("min_combined_run", self.min_combined_run >= 0.0, "a number >= 0")
        self._require("split_backoff", 0.0 <= self.split_backoff <= 0.5, "[0, 0.5]")
        self._require("lookahead", 0.0 < self.lookahead <= 1.0, "(0, 1]")
        self._require("direct_radius", self.direct_radius > 0.0, positive)
        self._require("avoid_radius", self.avoid_radius >= 0.0, "a number >= 0")
        self._require("dock_margin", 0.0 <= self.dock_margin < 0.02, "[0, 0.02)")
        self._require("release_margin", 0.0 <= self.release_margin < 0.5, "[0, 0.5)")
        self._require("time_margin", self.time_margin >= 0, "an integer >= 0")
        self._require("rendezvous_allowance", self.rendezvous_allowance >= 0, "an integer >= 0")


# =====================================================================================
# Observations in the goal frame; slot assignment
# =====================================================================================
@dataclasses.dataclass
class Frames:
    """A batch of observations in the goal frame (goal at the origin), float64.

    Attributes:
        pos: ``(E, N, 2)`` module centres, leader first.
        vel: ``(E, N, 2)`` observed velocities (last move / aux_step).
        obstacles: ``(E, K, 2)`` cylinder centres.
        offsets: ``(E, N-1, 2)`` slot offsets from the leader.
        slot_of: ``(E, N-1)`` slot of each aux, −1 when free.
    """

    pos: np.ndarray
    vel: np.ndarray
    obstacles: np.ndarray
    offsets: np.ndarray
    slot_of: np.ndarray


def parse_observations(obs: Obs, layout: ObsLayout) -> Frames:
    """The batched observations ``(leader (E, d_l), aux (E, N-1, d_a))`` in the goal frame.

    Raises:
        ValueError: the arrays do not have the layout's shapes.
    """
    lead = np.asarray(obs[0], dtype=np.float64)
    aux = np.asarray(obs[1], dtype=np.float64)
    e, n, k = lead.shape[0] if lead.ndim == 2 else -1, layout.n_modules, layout.n_obstacles
    if lead.shape != (e, layout.leader_dim) or aux.shape != (e, n - 1, layout.aux_dim):
        raise ValueError(
            f"Planner: observations must have shapes (E, {layout.leader_dim}) and "
            f"(E, {n - 1}, {layout.aux_dim}) for N={n}, K={k}; got {lead.shape} and {aux.shape}"
        )
    q_lead = lead[:, layout.goal]
    rel = np.stack([lead[:, layout.module_rel(j)] for j in range(n)], axis=1)
    vel = np.stack([lead[:, layout.module_vel(j)] for j in range(n)], axis=1)
    obstacles = q_lead[:, None, :] - lead[:, layout.obstacles].reshape(e, k, 2)
    to_slot = aux[:, :, layout.slots].reshape(e, n - 1, n - 1, 2)  # A_i − R_f
    from_lead = aux[:, :, layout.module_rel(0)]  # A_i − A_lead
    offsets = (from_lead[:, :, None, :] - to_slot).mean(axis=1)
    at_slot = np.abs(to_slot).max(axis=-1) <= DOCKED_EPS  # (E, aux, slot)
    slot_of = np.where(at_slot.any(axis=-1), at_slot.argmax(axis=-1), -1)
    return Frames(q_lead[:, None, :] - rel, vel, obstacles, offsets, slot_of)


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


# =====================================================================================
# Numba kernels: clearance, shortest paths, straight moves, the command filter
# =====================================================================================
_JIT = dict(cache=True)


@nb.njit(**_JIT)
def _similar(ax, ay, bx, by, cosine, dist_thr, cos_thr, hover_eps):
    """The switch's test of command a against the leader's command b (as the simulator's)."""
    if not cosine:
        return math.hypot(ax - bx, ay - by) <= dist_thr
    na = math.hypot(ax, ay)
    nb_ = math.hypot(bx, by)
    if na < hover_eps and nb_ < hover_eps:
        return True
    if na < hover_eps or nb_ < hover_eps:
        return False
    return (ax * bx + ay * by) / (na * nb_) > cos_thr


@nb.njit(**_JIT)
def _clearance_points(pts, discs, radius):
    """Distance from each point ``(M, 2)`` to contact (``radius``) with the nearest disc."""
    out = np.full(pts.shape[0], np.inf)
    for i in range(pts.shape[0]):
        for d in range(discs.shape[0]):
            v = math.hypot(pts[i, 0] - discs[d, 0], pts[i, 1] - discs[d, 1]) - radius
            if v < out[i]:
                out[i] = v
    return out


@nb.njit(**_JIT)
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


@nb.njit(**_JIT)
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


@nb.njit(**_JIT)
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


@nb.njit(**_JIT)
def _segment_clear(px, py, qx, qy, members, obstacles, rad):
    """Whether moving the footprint (``members`` offsets ``(M, 2)``) from p to q keeps
    every member centre farther than ``rad`` from every obstacle centre."""
    ux, uy = qx - px, qy - py
    uu = ux * ux + uy * uy
    r2 = rad * rad
    for m in range(members.shape[0]):
        ax, ay = px + members[m, 0], py + members[m, 1]
        for k in range(obstacles.shape[0]):
            wx, wy = obstacles[k, 0] - ax, obstacles[k, 1] - ay
            t = 0.0 if uu == 0.0 else min(1.0, max(0.0, (wx * ux + wy * uy) / uu))
            ex, ey = wx - t * ux, wy - t * uy
            if ex * ex + ey * ey <= r2:
                return False
    return True


@nb.njit(**_JIT)
def _furthest_visible(px, py, pts, i0, i1, members, obstacles, rad):
    """Largest index in ``[i0, i1]`` whose point a straight move reaches safely (−1: none)."""
    for i in range(i1, i0 - 1, -1):
        if _segment_clear(px, py, pts[i, 0], pts[i, 1], members, obstacles, rad):
            return i
    return -1


@nb.njit(**_JIT)
def _field_waypoint(px, py, dist, nxt, x0, y0, h, nx, ny, n_look, obstacles, rad, tx, ty):
    """Pursuit point along a cost-to-go field.

    Follows the field's next-cell chain from the module's cell for ``n_look``
    cells (the exact target ``(tx, ty)`` replaces the target cell) and returns the
    farthest chain point a straight move reaches safely. Off the free grid, the
    start is the reachable cell within :data:`SEARCH_CELLS` of lowest cost.

    Returns:
        ``(wx, wy, at_target, value, ok)``: the point, whether it is the target,
        the module's cost to go, and whether a start cell was found.
    """
    single = np.zeros((1, 2))
    ix = min(nx - 1, max(0, round((px - x0) / h)))
    iy = min(ny - 1, max(0, round((py - y0) / h)))
    start = -1
    best = np.inf
    for oy in range(-SEARCH_CELLS, SEARCH_CELLS + 1):
        for ox in range(-SEARCH_CELLS, SEARCH_CELLS + 1):
            x, y = ix + ox, iy + oy
            if x < 0 or x >= nx or y < 0 or y >= ny:
                continue
            c = y * nx + x
            if not np.isfinite(dist[c]):
                continue
            cx, cy = x0 + x * h, y0 + y * h
            v = dist[c] + math.hypot(px - cx, py - cy)
            if ox == 0 and oy == 0:
                v -= 1.0  # the own cell first when it is free
            elif not _segment_clear(px, py, cx, cy, single, obstacles, rad):
                continue
            if v < best:
                best, start = v, c
    if start < 0:
        return px, py, False, np.inf, False
    value = dist[start] + math.hypot(px - (x0 + (start % nx) * h), py - (y0 + (start // nx) * h))
    chain = np.empty((n_look + 1, 2))
    c = start
    m = 0
    at_target = False
    for _ in range(n_look + 1):
        if nxt[c] < 0:  # the target cell: aim at the exact target
            chain[m, 0], chain[m, 1] = tx, ty
            m += 1
            at_target = True
            break
        chain[m, 0], chain[m, 1] = x0 + (c % nx) * h, y0 + (c // nx) * h
        m += 1
        c = nxt[c]
    for i in range(m - 1, -1, -1):
        if _segment_clear(px, py, chain[i, 0], chain[i, 1], single, obstacles, rad):
            return chain[i, 0], chain[i, 1], at_target and i == m - 1, value, True
    return chain[0, 0], chain[0, 1], False, value, True


@nb.njit(**_JIT)
def _guard_distance(qx, qy, ax, ay, lx, ly, guard, rule):
    """Distance from ``q`` to the nearest guard slot if command a would be accepted
    there (similar to the leader's under the guard thresholds), else ``inf``."""
    if guard.shape[0] == 0 or not _similar(ax, ay, lx, ly, rule[0] > 0.5, rule[3], rule[4], rule[5]):
        return np.inf
    best = np.inf
    for g in range(guard.shape[0]):
        best = min(best, math.hypot(qx - guard[g, 0], qy - guard[g, 1]))
    return best


@nb.njit(**_JIT)
def _crowding(px, py, qx, qy, blockers, sep):
    """How far a move p → q intrudes on the modules ``blockers`` (next positions): the
    sum over those it comes closer to, while inside ``sep``, of ``sep −`` the new distance."""
    total = 0.0
    for b in range(blockers.shape[0]):
        new = math.hypot(qx - blockers[b, 0], qy - blockers[b, 1])
        if new < sep and new < math.hypot(px - blockers[b, 0], py - blockers[b, 1]):
            total += sep - new
    return total


@nb.njit(**_JIT)
def _fan_command(px, py, cx, cy, step, members, obstacles, rad, lx, ly, leave, guard, rule, scales,
                 blockers, sep):
    """The admissible command nearest the desired ``(cx, cy)``.

    Tries the desired command rotated by 0, ±10°, ±20°, … ±180°, then the same at
    the shorter norms ``scales`` (fractions of the desired), then at full speed,
    then hovering. A candidate must move the footprint clear of the cylinders
    (hard) and, if ``leave``, not be similar to the leader's command ``(lx, ly)``
    under the leave thresholds (hard); it should (c) not end within the guard
    radius of any ``guard`` slot (next positions, ``(G, 2)``) while similar to the
    leader's under the guard thresholds, and (d) not close in on ``blockers`` (next
    positions of modules of higher priority) within ``sep``. Returns the first
    candidate meeting all; else the one that best meets (c) (ending farthest from the
    guard slots), then (d); hovering if none is clear. ``rule``: ``[cosine,
    leave_dist, leave_cos, guard_dist, guard_cos, hover_eps, guard_radius]``.
    """
    norm = math.hypot(cx, cy)
    n_rot = round(180.0 / FAN_STEP_DEG)
    cosine = rule[0] > 0.5
    base = math.atan2(cy, cx)
    best_x, best_y = 0.0, 0.0
    best_bad, best_crowd, best_d = 2, np.inf, -np.inf
    n_cand = (scales.shape[0] + 1) * 2 * n_rot if norm >= NEAR_ZERO else 0
    for j in range(n_cand + 1):
        if j < n_cand:
            s, k = j // (2 * n_rot), j % (2 * n_rot)
            r = norm * scales[s] if s < scales.shape[0] else 1.0
            sign = 1.0 if k % 2 == 0 else -1.0
            ang = base + sign * ((k + 1) // 2) * math.radians(FAN_STEP_DEG)
            ax, ay = r * math.cos(ang), r * math.sin(ang)
        else:
            ax, ay = 0.0, 0.0
        if leave and _similar(ax, ay, lx, ly, cosine, rule[1], rule[2], rule[5]):
            continue
        qx, qy = px + step * ax, py + step * ay
        if not _segment_clear(px, py, qx, qy, members, obstacles, rad):
            continue
        d = _guard_distance(qx, qy, ax, ay, lx, ly, guard, rule)
        bad = 0 if d > rule[6] else 1
        crowd = _crowding(px, py, qx, qy, blockers, sep)
        if bad == 0 and crowd == 0.0:
            return ax, ay
        # escaping a capture radius first (farthest), then the least crowding
        key = (bad, -d if bad else 0.0, crowd)
        if key < (best_bad, -best_d if best_bad == 1 else 0.0, best_crowd):
            best_x, best_y, best_bad, best_crowd, best_d = ax, ay, bad, crowd, d
    return best_x, best_y


# =====================================================================================
# The model as the planner sees it
# =====================================================================================
@dataclasses.dataclass(frozen=True)
class _Model:
    """Constants of the simulator's model the planner uses (from the SimConfig)."""

    n_aux: int
    module_radius: float
    contact: float  # r_o + r_u
    lim: float  # 1 − r_u: largest |coordinate| of a module centre
    lim_obstacle: float  # 1 − r_o: largest |coordinate| of a cylinder centre (layouts)
    aux_step: float
    leader_step: float
    capture: float
    switch: bool
    cosine: bool
    dock_dist: float
    dock_cos: float
    release_dist: float
    release_cos: float
    hover_eps: float
    magnet_hold: float
    max_steps: int

    @classmethod
    def of(cls, cfg: SimConfig) -> _Model:
        return cls(
            n_aux=cfg.n_aux,
            module_radius=cfg.module_radius,
            contact=cfg.obstacle_radius + cfg.module_radius,
            lim=1.0 - cfg.module_radius,
            lim_obstacle=1.0 - cfg.obstacle_radius,
            aux_step=cfg.aux_step,
            leader_step=cfg.leader_step,
            capture=cfg.dock_tolerance,
            switch=cfg.leader_switch,
            cosine=cfg.switch_rule == "cosine",
            dock_dist=cfg.dock_distance,
            dock_cos=cfg.k,
            release_dist=cfg.release_distance,
            release_cos=cfg.release_cosine,
            hover_eps=cfg.hover_eps,
            magnet_hold=cfg.magnet_hold,
            max_steps=cfg.max_steps,
        )


# =====================================================================================
# Planning: region, grid, route, stages
# =====================================================================================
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


def _regions(pos: np.ndarray, obstacles: np.ndarray, offsets: np.ndarray, model: _Model):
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


def _route_points(start: np.ndarray, grid: _Grid, nxt: np.ndarray) -> np.ndarray:
    """``(P, 2)``: the start, the cell centres the field's chain visits, the goal (origin)."""
    cells = [grid.cell(start)]
    while nxt[cells[-1]] >= 0:
        cells.append(int(nxt[cells[-1]]))
    inner = np.array([grid.centre(c) for c in cells[1:-1]]).reshape(-1, 2)
    return np.vstack([start[None], inner, np.zeros((1, 2))])


def _arc(pts: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])


# =====================================================================================
# One env's episode: plan and control
# =====================================================================================
class _Mode(enum.IntEnum):
    """The leader's phase."""

    GOTO = 0  # to the stage's rendezvous
    WAIT = 1  # at the rendezvous until the aux are docked
    FLY = 2  # (assembled) to the stage's split point, or the goal
    SPLIT = 3  # release the docked aux
    HOLD = 4  # at the goal


@dataclasses.dataclass
class _EnvFrame:
    """One env's observation in the goal frame (see :class:`Frames`)."""

    pos: np.ndarray
    vel: np.ndarray
    obstacles: np.ndarray
    offsets: np.ndarray
    slot_of: np.ndarray


@dataclasses.dataclass
class _Field:
    """Cost-to-go fields of one stage, one per slot target (flat grid arrays)."""

    targets: np.ndarray  # (F, 2)
    dist: list[np.ndarray]
    nxt: list[np.ndarray]


@dataclasses.dataclass
class _Desire:
    """What a free aux wants this step."""

    command: np.ndarray
    direct: bool  # flies straight at its live slot
    cost: float  # cost to go (ranks the aux: lower goes first)
    docks: bool  # the command docks it this step


class _Episode:
    """Plan and state of one env for one episode."""

    def __init__(self, f: _EnvFrame, model: _Model, pc: PlannerConfig) -> None:
        self.model, self.pc = model, pc
        self.obstacles = np.ascontiguousarray(f.obstacles, dtype=np.float64).reshape(-1, 2)
        self.offsets = f.offsets.copy()
        self.members = np.vstack([np.zeros((1, 2)), self.offsets])
        self.single = np.zeros((1, 2))
        self.rad = model.contact + pc.safety_margin
        self.grid, self.region, self.aux_cost, self.route = self._plan(f.pos)
        self.last = len(self.route.points) - 1
        self.n_look = max(1, round(pc.lookahead / self.grid.h))
        self.stage, self.prog, self.mode = 0, 0, _Mode.GOTO
        self.fields: dict[int, _Field] = {}
        self.escort = -1
        self.final_assign: np.ndarray | None = None
        self.pair_commands: dict[int, np.ndarray] = {}
        self.assign = self._assign(0, f)
        # the no-docking guard: switch on, an aux docks only while obeying; off, on arrival
        # (then a slot may also close in on the aux by one leader step)
        guard_dist = model.dock_dist + OBEY_MARGIN if model.switch else np.inf
        guard_radius = model.capture + pc.dock_margin + (0.0 if model.switch else model.leader_step)
        cosine = float(model.cosine and model.switch)
        self.rule_guard = np.array(
            [cosine, 0.0, 0.0, guard_dist, model.dock_cos - COS_MARGIN, model.hover_eps, guard_radius]
        )

    # --- planning -------------------------------------------------------------------
    def _plan(self, pos: np.ndarray):
        """Grid, region, aux cell costs and the leader's route from ``pos[0]``.

        Plans in the certain region, else in the possible one (:func:`_regions`),
        else flies straight at the goal.

        Returns:
            ``(grid, (lo, hi), aux_cost (cells,), route)``.
        """
        m, pc = self.model, self.pc
        start = pos[0]
        lo, hi, plo, phi = _regions(pos, self.obstacles, self.offsets, m)
        for region in ((lo, hi), (plo, phi)):
            grid = _Grid.over(*region, pc.resolution)
            centres = grid.centres()
            cm = _clearance_points(centres, self.obstacles, m.contact)
            aux_cost = np.where(cm >= pc.min_clearance, _cell_cost(cm, pc), np.inf)
            cp = self._plus_clearance(centres, region)
            lead_cost = np.where(cp >= pc.fit_clearance, _cell_cost(cp, pc), pc.narrow_weight * aux_cost)
            lead_cost = np.where(cm >= pc.min_clearance, lead_cost, np.inf)
            dist, nxt = _dijkstra(lead_cost, grid.nx, grid.ny, grid.h, grid.cell(np.zeros(2)), _DX, _DY)
            if np.isfinite(dist[grid.cell(start)]):
                pts = _route_points(start, grid, nxt)
                arc = _arc(pts)
                route = _Route(pts, arc, *_stages(self._plus_clearance(pts, region), arc, pc))
                return grid, region, aux_cost, route
        pts = np.vstack([start[None], np.zeros((1, 2))])
        return grid, region, aux_cost, _Route(pts, _arc(pts), [0], [-1], [-1])

    def _plus_clearance(self, pts: np.ndarray, region: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
        """The assembled vehicle's clearance from contact with its leader at each of
        ``pts (M, 2)``; −inf where a member leaves ``region``."""
        pts = np.ascontiguousarray(pts, dtype=np.float64)
        discs = (self.obstacles[:, None, :] - self.members[None, :, :]).reshape(-1, 2)
        clear = _clearance_points(pts, discs, self.model.contact)
        lo, hi = region
        inside = np.ones(len(pts), dtype=bool)
        for off in self.members:
            q = pts + off
            inside &= np.all((q >= lo - 1e-12) & (q <= hi + 1e-12), axis=1)
        return np.where(inside, clear, -np.inf)

    def _field(self, stage: int) -> _Field:
        """The stage's per-slot cost-to-go fields (computed once, on first use).

        The field of slot f routes around the assembled vehicle at the rendezvous:
        cells where a module would touch the leader or another slot's module cost
        :data:`FORMATION_COST` times more (finite: passable, just avoided).
        """
        if stage not in self.fields:
            g = self.grid
            rdv = self.route.points[self.route.rendezvous[stage]]
            near = np.linalg.norm(g.centres()[:, None, :] - (rdv + self.members)[None], axis=-1)
            near = near < 2.0 * self.model.module_radius + FORMATION_MARGIN  # (cells, N)
            targets = rdv + self.offsets
            dist, nxt = [], []
            for f, t in enumerate(targets):
                others = np.delete(near, f + 1, axis=1).any(axis=1)
                cost = np.where(others, FORMATION_COST * self.aux_cost, self.aux_cost)
                d, n = _dijkstra(cost, g.nx, g.ny, g.h, g.cell(t), _DX, _DY)
                dist.append(d)
                nxt.append(n)
            self.fields[stage] = _Field(targets, dist, nxt)
        return self.fields[stage]

    def _slot_distance(self, fld: _Field, slot: int, p: np.ndarray) -> float:
        """Distance from ``p`` to a slot target: straight if that move is clear of the
        cylinders, else the field's cost to go (:data:`UNREACHABLE_COST` if none)."""
        t = fld.targets[slot]
        if _segment_clear(p[0], p[1], t[0], t[1], self.single, self.obstacles, self.rad):
            return float(np.linalg.norm(t - p))
        c = self.grid.cell(p)
        v = fld.dist[slot][c]
        return float(v + np.linalg.norm(p - self.grid.centre(c))) if np.isfinite(v) else UNREACHABLE_COST

    def _assign(self, stage: int, f: _EnvFrame) -> np.ndarray:
        """Hungarian assignment of the aux to the stage's slots (minimum total
        :meth:`_slot_distance`); in the vanilla model, before a split, the aux with
        the longest assigned distance becomes the escort."""
        fld = self._field(stage)
        aux = f.pos[1:]
        cost = np.array([[self._slot_distance(fld, s, p) for s in range(len(fld.targets))] for p in aux])
        assign = assign_slots(cost)
        self.escort = -1
        if not self.model.switch and self.route.splits[stage] >= 0 and len(aux) > 1:
            self.escort = int(np.argmax(cost[np.arange(len(aux)), assign]))
        return assign

    # --- one step -------------------------------------------------------------------
    def act(self, f: _EnvFrame, t: int) -> np.ndarray:
        """Actions ``(N, 2)`` for this env's observation at step ``t`` of the episode."""
        self._sync_assignment(f.slot_of)
        self._advance(f, t)
        a_lead = self._leader_command(f)
        out = np.zeros((self.model.n_aux + 1, 2))
        out[0] = a_lead
        out[1:] = self._aux_commands(f, a_lead)
        return out

    def _sync_assignment(self, slot_of: np.ndarray) -> None:
        """A docked aux owns its slot; the free aux that was assigned it takes the docked one's."""
        for j, s in enumerate(slot_of):
            if s >= 0 and self.assign[j] != s:
                other = np.flatnonzero(self.assign == s)
                if len(other):
                    self.assign[other[0]] = self.assign[j]
                self.assign[j] = s

    def _at(self, p: np.ndarray, idx: int) -> bool:
        return bool(np.linalg.norm(p - self.route.points[idx]) <= ARRIVE_TOL)

    def _stop(self) -> int:
        """Where the leader's assembled flight of this stage ends (split point or goal)."""
        s = self.route.splits[self.stage]
        return self.last if s < 0 else s

    def _advance(self, f: _EnvFrame, t: int) -> None:
        """Mode transitions of the leader (several may happen in one step)."""
        p, docked = f.pos[0], f.slot_of >= 0
        if self.mode == _Mode.GOTO and self._at(p, self.route.rendezvous[self.stage]):
            self.mode, self.prog = _Mode.WAIT, self.route.rendezvous[self.stage]
        if self.mode == _Mode.WAIT:
            needed = np.ones(len(docked), dtype=bool)
            if self.escort >= 0:
                needed[self.escort] = False
            if docked[needed].all() or self._time_short(t):
                self.mode = _Mode.FLY
        if self.mode == _Mode.FLY and self._at(p, self._stop()):
            if self.route.splits[self.stage] < 0:
                self.mode = _Mode.HOLD
            else:
                self.mode = _Mode.SPLIT
                self.stage += 1
                self.assign = self._assign(self.stage, f)
        if self.mode == _Mode.SPLIT and not docked.any():
            self.mode = _Mode.GOTO

    def _time_short(self, t: int) -> bool:
        """Whether the leader must leave now to reach the goal in time."""
        r = self.route
        later = len(r.rendezvous) - 1 - self.stage
        need = (r.arc[-1] - r.arc[self.prog]) / self.model.leader_step
        need += later * self.pc.rendezvous_allowance + self.pc.time_margin
        return self.model.max_steps - t <= need

    def _crossing(self) -> bool:
        """Whether the leader flies alone through the narrow run before its rendezvous."""
        return self.mode == _Mode.GOTO and self.prog <= self.route.narrow_end[self.stage]

    # --- leader ---------------------------------------------------------------------
    def _footprint(self, slot_of: np.ndarray) -> np.ndarray:
        """Member offsets of the leader's current combination (leader first)."""
        return np.vstack([np.zeros((1, 2)), self.offsets[slot_of[slot_of >= 0]]])

    def _leader_command(self, f: _EnvFrame) -> np.ndarray:
        """The leader's command for its mode, shortened if its move is not clear."""
        members = self._footprint(f.slot_of)
        a = self._leader_mode_command(f, members)
        p, step = f.pos[0], self.model.leader_step
        for scale in LEADER_SCALES:
            q = p + step * scale * a
            if _segment_clear(p[0], p[1], q[0], q[1], members, self.obstacles, self.rad):
                return scale * a
        return np.zeros(2)

    def _leader_mode_command(self, f: _EnvFrame, members: np.ndarray) -> np.ndarray:
        p = f.pos[0]
        if self.mode == _Mode.GOTO:
            return self._pursue(p, self.route.rendezvous[self.stage], members)
        if self.mode == _Mode.FLY:
            return self._pursue(p, self._stop(), members)
        if self.mode == _Mode.SPLIT:
            if not self.model.switch and len(members) == VANILLA_PAIR_MEMBERS:
                return self._pair_release(f, members)
            return self._backstep(p, members)
        if self.mode == _Mode.HOLD:
            return _clip_norm(-p / self.model.leader_step)
        return np.zeros(2)  # WAIT

    def _pursue(self, p: np.ndarray, stop: int, members: np.ndarray) -> np.ndarray:
        """Pure pursuit of the route up to the route index ``stop`` (stopping there)."""
        r = self.route
        hi = max(self.prog, min(stop, self.prog + PROGRESS_WINDOW))
        self.prog += int(np.linalg.norm(r.points[self.prog : hi + 1] - p, axis=1).argmin())
        i1 = int(np.searchsorted(r.arc, r.arc[self.prog] + self.pc.lookahead, side="right")) - 1
        i1 = max(self.prog, min(stop, i1))
        j = _furthest_visible(p[0], p[1], r.points, self.prog, i1, members, self.obstacles, self.rad)
        if j < 0:
            return np.zeros(2)
        w = r.points[j] - p
        d = float(np.linalg.norm(w))
        if d < NEAR_ZERO:
            return np.zeros(2)
        return w / d * min(1.0, d / self.model.leader_step)  # never past the checked point

    def _backstep_direction(self, p: np.ndarray) -> np.ndarray:
        """Unit vector back along the route from the leader's position."""
        r = self.route
        back = r.points[max(0, self.prog - BACKSTEP_POINTS)] - p
        if np.linalg.norm(back) < NEAR_ZERO:
            back = p - r.points[min(self.last, self.prog + 1)]
        return _unit(back)

    def _backstep(self, p: np.ndarray, members: np.ndarray) -> np.ndarray:
        """The leader's command while the aux split off: back along the route at full
        speed (or the nearest clear direction)."""
        c = self._backstep_direction(p)
        cx, cy = _fan_command(
            p[0], p[1], c[0], c[1], self.model.leader_step, members, self.obstacles, self.rad,
            0.0, 0.0, False, _NONE, self.rule_guard, FAN_SCALES[:1], _NONE, 0.0,
        )
        return np.array([cx, cy])

    def _pair_release(self, f: _EnvFrame, members: np.ndarray) -> np.ndarray:
        """Vanilla model, leader and two docked aux: a leader command and two leaving
        commands (stored in ``pair_commands``) such that both aux break away (each more
        than ``magnet_hold`` + ``release_margin`` from the mean of the three) and every
        move is clear. The leader's direction is searched around its back-step, the
        aux open at ±:data:`PAIR_ANGLES` from it; nobody leaves if none is found."""
        m = self.model
        p = f.pos[0]
        docked = [int(i) for i in np.flatnonzero(f.slot_of >= 0)]
        base = math.atan2(*self._backstep_direction(p)[::-1])
        self.pair_commands = {}
        for k in range(2 * round(180.0 / FAN_STEP_DEG)):
            ang = base + (1 if k % 2 == 0 else -1) * ((k + 1) // 2) * math.radians(FAN_STEP_DEG)
            a = np.array([math.cos(ang), math.sin(ang)])
            q = p + m.leader_step * a
            if not _segment_clear(p[0], p[1], q[0], q[1], members, self.obstacles, self.rad):
                continue
            for phi in PAIR_ANGLES:
                for first, second in (docked, docked[::-1]):
                    cmds = {first: _rotate(a, phi), second: _rotate(a, -phi)}
                    if self._pair_breaks(f, a, cmds):
                        self.pair_commands = cmds
                        return a
        return self._backstep(p, members)

    def _pair_breaks(self, f: _EnvFrame, a: np.ndarray, cmds: dict[int, np.ndarray]) -> bool:
        m = self.model
        mean = (a + sum(cmds.values())) / VANILLA_PAIR_MEMBERS
        for i, c in cmds.items():
            if np.linalg.norm(c - mean) <= m.magnet_hold + self.pc.release_margin:
                return False
            p = f.pos[i + 1]
            q = p + m.aux_step * c
            if not _segment_clear(p[0], p[1], q[0], q[1], self.single, self.obstacles, self.rad):
                return False
        return True

    # --- aux ------------------------------------------------------------------------
    def _aux_commands(self, f: _EnvFrame, a_lead: np.ndarray) -> np.ndarray:
        """``(N-1, 2)``: docked aux send the leader's command (or leave, at a split);
        free aux, in order of priority, their filtered desired commands."""
        m = self.model
        out = np.tile(a_lead, (m.n_aux, 1))
        lead_next = f.pos[0] + m.leader_step * a_lead
        docked = f.slot_of >= 0
        if self.mode == _Mode.SPLIT:
            self._leaving_commands(f, a_lead, out)
        desires = {int(i): self._desire(int(i), f, a_lead, lead_next) for i in np.flatnonzero(~docked)}
        order = sorted(desires, key=lambda i: (desires[i].cost, i))
        moves = {int(j): m.aux_step * out[j] for j in np.flatnonzero(docked)}
        lead_move = lead_next - f.pos[0]
        occupied = set(f.slot_of[docked].tolist())
        free_slots = [s for s in range(m.n_aux) if s not in occupied]
        guard_all = (lead_next + self.offsets[free_slots]).reshape(-1, 2)
        for rank, i in enumerate(order):
            want = desires[i]
            c = want.command
            if not want.docks:
                others = self._higher(f, order[:rank], moves, lead_move, want.direct)
                c = self._give_way(i, c, f, others)
                guard = _NONE if want.direct else guard_all
                blockers = np.array([q + u for q, u, _ in others]).reshape(-1, 2)
                p = f.pos[i + 1]
                cx, cy = _fan_command(
                    p[0], p[1], c[0], c[1], m.aux_step, self.single, self.obstacles, self.rad,
                    a_lead[0], a_lead[1], False, guard, self.rule_guard, FAN_SCALES,
                    blockers, 2.0 * m.module_radius + BLOCK_MARGIN,
                )
                c = np.array([cx, cy])
            out[i] = c
            moves[i] = m.aux_step * c
        return out

    def _may_dock(self, i: int) -> bool:
        """Aux dock only while the leader waits, flies assembled or holds at the goal."""
        return self.mode in (_Mode.WAIT, _Mode.FLY, _Mode.HOLD) and i != self.escort

    def _desire(self, i: int, f: _EnvFrame, a_lead: np.ndarray, lead_next: np.ndarray) -> _Desire:
        """What free aux i wants: dock now, fly straight at its live slot, or follow its field."""
        m = self.model
        p = f.pos[i + 1]
        stage = self._target_stage(i)
        fld = self._field(stage)
        slot = self._slot_for(i, stage)
        live = f.pos[0] + self.offsets[slot]
        live_next = lead_next + self.offsets[slot]
        if self._may_dock(i) and np.linalg.norm(live - p) <= self.pc.direct_radius and _segment_clear(
            p[0], p[1], live_next[0], live_next[1], self.single, self.obstacles, self.rad
        ):
            cost = float(np.linalg.norm(live - p))
            c = self._dock_command(p, live_next, a_lead)
            if c is not None:
                return _Desire(c, True, cost, True)
            return _Desire(_clip_norm((live_next - p) / m.aux_step), True, cost, False)
        g = self.grid
        wx, wy, at_target, cost, ok = _field_waypoint(
            p[0], p[1], fld.dist[slot], fld.nxt[slot], g.x0, g.y0, g.h, g.nx, g.ny, self.n_look,
            self.obstacles, self.rad, fld.targets[slot, 0], fld.targets[slot, 1],
        )
        if not ok:
            return _Desire(np.zeros(2), False, UNREACHABLE_COST, False)
        w = np.array([wx, wy]) - p
        c = _clip_norm(w / m.aux_step) if at_target else _unit(w)
        return _Desire(c, False, float(cost), False)

    def _target_stage(self, i: int) -> int:
        """The stage whose rendezvous aux i flies to (the escort: the last one)."""
        return len(self.route.rendezvous) - 1 if i == self.escort else self.stage

    def _slot_for(self, i: int, stage: int) -> int:
        """Aux i's slot at ``stage`` (a later stage, for the escort: its current one)."""
        if stage == self.stage:
            return int(self.assign[i])
        if self.final_assign is None:
            self.final_assign = self.assign.copy()
        return int(self.final_assign[i])

    def _dock_command(self, p: np.ndarray, slot_next: np.ndarray, a_lead: np.ndarray) -> np.ndarray | None:
        """A command that lands the aux at ``p`` within the capture radius (less
        ``dock_margin``) of its slot's next position and that the switch accepts;
        None if one step cannot do it."""
        m = self.model
        want = (slot_next - p) / m.aux_step
        c = self._obeying(want, a_lead) if m.switch else _clip_norm(want)
        land = p + m.aux_step * c
        if np.linalg.norm(land - slot_next) > m.capture - self.pc.dock_margin:
            return None
        if not _segment_clear(p[0], p[1], land[0], land[1], self.single, self.obstacles, self.rad):
            return None
        return c

    def _obeying(self, want: np.ndarray, a_lead: np.ndarray) -> np.ndarray:
        """The command nearest ``want`` that passes the switch's docking test (with margin)."""
        m = self.model
        if m.cosine:
            half = math.acos(max(-1.0, min(1.0, m.dock_cos))) - ANGLE_MARGIN
            return _in_cone(want, a_lead, half, m.hover_eps)
        rho = m.dock_dist - OBEY_MARGIN
        d = want - a_lead
        nd = float(np.linalg.norm(d))
        c = want if nd <= rho else a_lead + d * (rho / nd)
        if np.linalg.norm(c) > 1.0:  # back toward a_lead until inside the unit disc
            c = a_lead + _to_unit_circle(a_lead, c - a_lead) * (c - a_lead)
        return c

    def _higher(self, f, higher, moves, lead_move, direct) -> list[tuple[np.ndarray, np.ndarray, bool]]:
        """Modules an aux gives way to: ``(position, planned move, is the leader)`` of the
        leader and the docked aux (unless the aux flies straight at its slot) and of the
        free aux ranked before it (``higher``)."""
        out: list[tuple[np.ndarray, np.ndarray, bool]] = []
        if not direct:
            out.append((f.pos[0], lead_move, True))
            out += [(f.pos[j + 1], moves[int(j)], False) for j in np.flatnonzero(f.slot_of >= 0)]
        out += [(f.pos[j + 1], moves[j], False) for j in higher]
        return out

    def _give_way(self, i, c, f, others) -> np.ndarray:
        """Drop the part of aux i's velocity, relative to each module in ``others``, that
        closes in on it within ``avoid_radius`` (fully at contact) and sidestep instead;
        while the leader crosses a narrow run, an aux behind it just waits."""
        m, pc = self.model, self.pc
        p = f.pos[i + 1]
        v = m.aux_step * np.asarray(c, dtype=np.float64)
        contact = 2.0 * m.module_radius
        queue = bool(others) and others[0][2] and self._queues_behind(p, f.pos[0], others[0][1])
        for q, u, is_leader in others:
            rel = q - p
            d = float(np.linalg.norm(rel))
            if d >= pc.avoid_radius or d < NEAR_ZERO:
                continue
            n = rel / d
            rn = float((v - u) @ n)
            if rn <= 0.0:
                continue
            if queue and is_leader:  # wait behind the leader: no closing, no sidestep
                v = v - rn * n
                continue
            w = min(1.0, (pc.avoid_radius - d) / max(pc.avoid_radius - contact, NEAR_ZERO))
            v = v - w * rn * n + SIDESTEP_GAIN * w * rn * np.array([n[1], -n[0]])
        return _clip_norm(v / m.aux_step)

    def _queues_behind(self, p: np.ndarray, lead: np.ndarray, lead_move: np.ndarray) -> bool:
        """Whether an aux at ``p`` waits behind the leader: the leader crosses a narrow
        run alone and the aux is not clearly ahead of it (along its move)."""
        if not self._crossing() or np.linalg.norm(lead_move) < NEAR_ZERO:
            return False
        return float((p - lead) @ _unit(lead_move)) < AHEAD_MARGIN

    def _leaving_commands(self, f: _EnvFrame, a_lead: np.ndarray, out: np.ndarray) -> None:
        """Commands of the docked aux that split off this step (in place in ``out``)."""
        m = self.model
        docked = np.flatnonzero(f.slot_of >= 0)
        if m.switch:
            rule = np.array([float(m.cosine), m.release_dist + self.pc.release_margin,
                             m.release_cos - COS_MARGIN, 0.0, 0.0, m.hover_eps, 0.0])
            for i in docked:
                out[i] = self._leave_one(int(i), f, a_lead, rule)
            return
        members = len(docked) + 1
        if members > VANILLA_PAIR_MEMBERS:  # one at a time; the others keep the mean near a_lead
            thr = m.magnet_hold * members / (members - 1) + self.pc.release_margin
            rule = np.array([0.0, thr, 0.0, 0.0, 0.0, m.hover_eps, 0.0])
            out[docked[0]] = self._leave_one(int(docked[0]), f, a_lead, rule)
        elif members == VANILLA_PAIR_MEMBERS:  # the last two together (see _pair_release)
            for i, c in self.pair_commands.items():
                out[i] = c

    def _leave_one(self, i: int, f: _EnvFrame, a_lead: np.ndarray, rule: np.ndarray) -> np.ndarray:
        """A leaving command for docked aux i, toward its next target, that passes the
        release test ``rule`` and moves clear; the leader's command (stay) if none."""
        want = self._desire(i, f, a_lead, f.pos[0] + self.model.leader_step * a_lead).command
        c = _unit(want) if np.linalg.norm(want) > NEAR_ZERO else -_unit(a_lead)
        p = f.pos[i + 1]
        cx, cy = _fan_command(
            p[0], p[1], c[0], c[1], self.model.aux_step, self.single, self.obstacles, self.rad,
            a_lead[0], a_lead[1], True, _NONE, rule, FAN_SCALES[:1], _NONE, 0.0,
        )
        if cx == 0.0 and cy == 0.0:
            return a_lead.copy()
        return np.array([cx, cy])


# =====================================================================================
# Small vector helpers
# =====================================================================================
def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > NEAR_ZERO else np.zeros(2)


def _rotate(v: np.ndarray, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def _clip_norm(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 1.0 else np.asarray(v, dtype=np.float64)


def _to_unit_circle(a: np.ndarray, d: np.ndarray) -> float:
    """Largest λ in [0, 1] with ``|a + λ d| <= 1`` (``|a| <= 1``), a hair inside."""
    qa, qb, qc = float(d @ d), 2.0 * float(a @ d), float(a @ a) - 1.0
    if qa < NEAR_ZERO:
        return 0.0
    lam = (-qb + math.sqrt(max(qb * qb - 4.0 * qa * qc, 0.0))) / (2.0 * qa)
    return max(0.0, min(1.0, lam * (1.0 - 1e-9)))


def _in_cone(want: np.ndarray, a_lead: np.ndarray, half_angle: float, hover_eps: float) -> np.ndarray:
    """Cosine rule: the command nearest ``want`` within ``half_angle`` of the leader's
    direction, not hovering (both hovering when the leader hovers)."""
    nl = float(np.linalg.norm(a_lead))
    nw = float(np.linalg.norm(want))
    if nl < hover_eps:
        return want * min(1.0, 0.9 * hover_eps / max(nw, NEAR_ZERO))
    base = math.atan2(a_lead[1], a_lead[0])
    ang = (math.atan2(want[1], want[0]) - base + math.pi) % (2.0 * math.pi) - math.pi
    ang = max(-half_angle, min(half_angle, ang))
    r = min(1.0, max(nw, 1.1 * hover_eps))
    return r * np.array([math.cos(base + ang), math.sin(base + ang)])


# =====================================================================================
# The batched policy
# =====================================================================================
class Planner:
    """The scripted planner: ``predict(obs) -> actions (E, N, 2)``, deterministic.

    Args:
        cfg: The model the env runs (speeds, radii, switch); the layout comes from
            the observations only.
        n_obstacles: K of the task (fixes the observation layout).
        **options: :class:`PlannerConfig` fields.

    Raises:
        ValueError: ``cfg`` is not a SimConfig, or an option is unknown, mistyped or
            out of range (the message names it).

    Keeps one plan per env (see the module docstring for when it re-plans).
    """

    def __init__(self, cfg: SimConfig, n_obstacles: int, **options: object) -> None:
        if not isinstance(cfg, SimConfig):
            raise ValueError(f"Planner.cfg: expected a SimConfig, got {type(cfg).__name__}")
        if isinstance(n_obstacles, bool) or not isinstance(n_obstacles, (int, np.integer)) or n_obstacles < 0:
            raise ValueError(f"Planner.n_obstacles: expected an integer >= 0, got {n_obstacles!r}")
        self.cfg = cfg
        self.config = PlannerConfig.from_dict(options)
        self.layout = ObsLayout(cfg.n_modules, int(n_obstacles))
        self.model = _Model.of(cfg)
        self._episodes: list[_Episode] = []
        self._t = np.zeros(0, dtype=np.int64)
        self._plans = np.zeros(0, dtype=np.int64)
        self._prev: Frames | None = None

    def reset(self) -> None:
        """Forget every plan: the next ``predict`` re-plans every env."""
        self._episodes, self._prev = [], None

    @property
    def plan_counts(self) -> np.ndarray:
        """``(E,)`` plans made per env since the batch size was last set (one per episode)."""
        return self._plans.copy()

    def slot_assignment(self) -> np.ndarray:
        """``(E, N-1)`` the slot each aux currently flies to (or is docked in), per env."""
        return np.array([ep.assign for ep in self._episodes], dtype=np.int64).reshape(-1, self.model.n_aux)

    def predict(
        self, obs: Obs, deterministic: bool = True, episode_start: np.ndarray | None = None
    ) -> np.ndarray:
        """Actions for a batch of observations.

        Args:
            obs: ``(leader (E, d_l), aux (E, N-1, d_a))`` as :class:`~rruav_bench.sim.Sim`
                returns them.
            deterministic: ignored (the planner is deterministic).
            episode_start: ``(E,)`` bool, envs whose episode begins with this observation
                (optional: new episodes are also detected, see the module docstring).

        Returns:
            ``(E, N, 2)`` float64 commands, leader first, norms at most 1.
        """
        frames = parse_observations(obs, self.layout)
        e = frames.pos.shape[0]
        new = self._new_episodes(frames, episode_start)
        if len(self._episodes) != e:
            self._episodes = []
            self._t = np.zeros(e, dtype=np.int64)
            if len(self._plans) != e:
                self._plans = np.zeros(e, dtype=np.int64)
        actions = np.zeros((e, self.cfg.n_modules, 2))
        for k in range(e):
            f = _EnvFrame(frames.pos[k], frames.vel[k], frames.obstacles[k], frames.offsets[k],
                          frames.slot_of[k])
            if k >= len(self._episodes):
                self._episodes.append(_Episode(f, self.model, self.config))
                self._plans[k] += 1
            elif new[k]:
                self._episodes[k] = _Episode(f, self.model, self.config)
                self._t[k] = 0
                self._plans[k] += 1
            actions[k] = self._episodes[k].act(f, int(self._t[k]))
            self._t[k] += 1
        self._prev = frames
        return actions

    def _new_episodes(self, f: Frames, episode_start: np.ndarray | None) -> np.ndarray:
        """Envs whose observation does not continue the previous one (module docstring)."""
        e = f.pos.shape[0]
        prev = self._prev
        if prev is None or prev.pos.shape[0] != e or len(self._episodes) != e:
            return np.ones(e, dtype=bool)
        new = self._t >= self.model.max_steps
        if episode_start is not None:
            new |= np.asarray(episode_start, dtype=bool).reshape(e)
        if f.obstacles.shape[1]:
            new |= np.abs(f.obstacles - prev.obstacles).max(axis=(1, 2)) > FRAME_TOL
        jump = np.linalg.norm(f.pos - prev.pos - f.vel * self.model.aux_step, axis=-1)
        new |= jump[:, 0] > FRAME_TOL
        new |= (jump[:, 1:] > self.model.capture + FRAME_TOL).any(axis=1)
        return new
