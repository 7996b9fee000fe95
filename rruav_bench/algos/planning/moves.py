"""Numba kernels of straight moves among the cylinders: whether a move of a footprint
is clear (:func:`segment_clear`), the farthest point of a route or of a cost-to-go
field's chain that a straight move reaches (:func:`furthest_visible`,
:func:`field_waypoint`), and the command filter of the aux and the leader
(:func:`fan_command`) with the switch's similarity test it uses (:func:`_similar`).
They stay in one module, with the constants they read, because they call each other
and numba's ``cache=True`` does not notice a change in a kernel (or a global) of
another module: a stale cache would give wrong results.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

NEAR_ZERO = 1e-12
"""Norms below this are treated as zero."""
SEARCH_CELLS = 3
"""A module off the free grid looks this many cells around for a way back."""
FAN_STEP_DEG = 10.0
"""Angular step of the candidate commands the move filter tries."""
FAN_SCALES = np.array([1.0, 0.5, 0.25])
"""Command norms (fractions of the desired) the move filter tries, after the rotations."""


@nb.njit(cache=True)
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


@nb.njit(cache=True)
def segment_clear(px, py, qx, qy, members, obstacles, rad):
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


@nb.njit(cache=True)
def furthest_visible(px, py, pts, i0, i1, members, obstacles, rad):
    """Largest index in ``[i0, i1]`` whose point a straight move reaches safely (−1: none)."""
    for i in range(i1, i0 - 1, -1):
        if segment_clear(px, py, pts[i, 0], pts[i, 1], members, obstacles, rad):
            return i
    return -1


@nb.njit(cache=True)
def field_waypoint(px, py, dist, nxt, x0, y0, h, nx, ny, n_look, obstacles, rad, tx, ty):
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
            elif not segment_clear(px, py, cx, cy, single, obstacles, rad):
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
        if segment_clear(px, py, chain[i, 0], chain[i, 1], single, obstacles, rad):
            return chain[i, 0], chain[i, 1], at_target and i == m - 1, value, True
    return chain[0, 0], chain[0, 1], False, value, True


@nb.njit(cache=True)
def _guard_distance(qx, qy, ax, ay, lx, ly, guard, rule):
    """Distance from ``q`` to the nearest guard slot if command a would be accepted
    there (similar to the leader's under the guard thresholds), else ``inf``."""
    if guard.shape[0] == 0 or not _similar(ax, ay, lx, ly, rule[0] > 0.5, rule[3], rule[4], rule[5]):
        return np.inf
    best = np.inf
    for g in range(guard.shape[0]):
        best = min(best, math.hypot(qx - guard[g, 0], qy - guard[g, 1]))
    return best


@nb.njit(cache=True)
def _crowding(px, py, qx, qy, blockers, sep):
    """How far a move p → q intrudes on the modules ``blockers`` (next positions): the
    sum over those it comes closer to, while inside ``sep``, of ``sep −`` the new distance."""
    total = 0.0
    for b in range(blockers.shape[0]):
        new = math.hypot(qx - blockers[b, 0], qy - blockers[b, 1])
        if new < sep and new < math.hypot(px - blockers[b, 0], py - blockers[b, 1]):
            total += sep - new
    return total


@nb.njit(cache=True)
def fan_command(px, py, cx, cy, step, members, obstacles, rad, lx, ly, leave, guard, rule, scales,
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
        if not segment_clear(px, py, qx, qy, members, obstacles, rad):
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
