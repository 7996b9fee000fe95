"""Distances along the shortest obstacle-free path of one module (``goal_distance``
``"geodesic"``, docs/model.md), and the grid Dijkstra the planner shares.

**Field.** Over the arena, cells of size :data:`GEODESIC_RESOLUTION` (centres
``−1 + h/2 + i h``); a cell is free when a module centred there is inside the
arena (``|x|, |y| ≤ 1 − r_u``) and touches no cylinder (centre distance above
``r_o + r_u``). A free cell with a clear straight line to the goal has its
Euclidean distance; from those, :func:`dijkstra_from` on the 16-connected grid
(the 8 neighbours and the 8 knight moves; a move needs the cells it cuts through
free) gives every other free cell its path length. 16 moves keep the grid metric
within about 3 % of the Euclidean one (8 moves: 8 %), and that error only
accrues in the goal's shadow.

**Lookup.** A module at ``p`` is :func:`field_distances`' ``min_c (D_c + |p − c|)``
over the four cell centres ``c`` around ``p`` that are free (the path goes to a
neighbouring cell first; the 16 or 36 around it where those four are blocked),
and exactly ``|p − goal|`` where the straight segment
to the goal keeps clear of every cylinder (then nothing is shorter). Cells are
resolved finely enough for the `gate`'s narrowest gap (0.13 surface to surface:
0.03 of free width for a module's centre, three cells).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

#: cell size of the goal field (arena units)
GEODESIC_RESOLUTION = 0.01

#: the 8-connected moves (the planner's grid)
MOVES_8 = (np.array([1, -1, 0, 0, 1, 1, -1, -1], dtype=np.int64),
           np.array([0, 0, 1, -1, 1, -1, 1, -1], dtype=np.int64))
#: the 16-connected moves: the 8 neighbours and the knight moves
MOVES_16 = (np.concatenate([MOVES_8[0], np.array([2, 2, -2, -2, 1, 1, -1, -1], dtype=np.int64)]),
            np.concatenate([MOVES_8[1], np.array([1, -1, 1, -1, 2, -2, 2, -2], dtype=np.int64)]))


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
def _cut_free(cost, nx, cx, cy, dx, dy):
    """Whether the cells a move from ``(cx, cy)`` by ``(dx, dy)`` cuts through are free."""
    if abs(dx) == 2:
        a, b = (cy * nx + cx + dx // 2), ((cy + dy) * nx + cx + dx // 2)
    elif abs(dy) == 2:
        a, b = ((cy + dy // 2) * nx + cx), ((cy + dy // 2) * nx + cx + dx)
    elif dx != 0 and dy != 0:
        a, b = (cy * nx + cx + dx), ((cy + dy) * nx + cx)
    else:
        return True
    return np.isfinite(cost[a]) and np.isfinite(cost[b])


@nb.njit(cache=True)
def dijkstra(cost, nx, ny, h, target, dx, dy):
    """Cost-to-go field to cell ``target`` on a grid (row-major, row = y) with the
    moves ``(dx, dy)`` (:data:`MOVES_8`, :data:`MOVES_16`).

    A move costs its length times the mean of its two cells' costs (``inf`` =
    blocked); a diagonal or knight move needs the cells it cuts through free.
    Returns ``(dist (n,), nxt (n,))``: cost to go and the next cell toward the
    target (−1 at the target and where unreachable).
    """
    dist = np.full(nx * ny, np.inf)
    if np.isfinite(cost[target]):
        dist[target] = 0.0
    return dijkstra_from(cost, nx, ny, h, dist, dx, dy)


@nb.njit(cache=True)
def dijkstra_from(cost, nx, ny, h, dist, dx, dy):
    """:func:`dijkstra` from every cell whose ``dist`` is finite (its cost to go
    given; ``dist`` is updated in place and returned with ``nxt``)."""
    return _dijkstra(cost, nx, ny, h, dist, dx, dy, np.zeros(nx * ny, np.bool_))


@nb.njit(cache=True)
def _open_neighbour(cost, final, nx, ny, c, dx, dy):
    """Whether a move from cell ``c`` reaches a free cell that is not ``final``."""
    cx, cy = c % nx, c // nx
    for k in range(len(dx)):
        x, y = cx + dx[k], cy + dy[k]
        if 0 <= x < nx and 0 <= y < ny and np.isfinite(cost[y * nx + x]) and not final[y * nx + x]:
            return True
    return False


@nb.njit(cache=True)
def _dijkstra(cost, nx, ny, h, dist, dx, dy, final):
    """:func:`dijkstra_from` where the cells of ``final`` hold their cost to go
    already: no move improves them, and of them only those with a free neighbour
    that is not final seed the heap (a path from any other one passes one of those)."""
    n = nx * ny
    nxt = np.full(n, -1, np.int64)
    done = np.zeros(n, np.bool_)
    keys = np.empty(len(dx) * n + n + 1)
    vals = np.empty(len(dx) * n + n + 1, np.int64)
    size = 0
    for c in range(n):
        if np.isfinite(dist[c]) and (not final[c] or _open_neighbour(cost, final, nx, ny, c, dx, dy)):
            size = _heap_push(keys, vals, size, dist[c], c)
    while size > 0:
        d, c, size = _heap_pop(keys, vals, size)
        if done[c]:
            continue
        done[c] = True
        cx, cy = c % nx, c // nx
        for k in range(len(dx)):
            x, y = cx + dx[k], cy + dy[k]
            if x < 0 or x >= nx or y < 0 or y >= ny:
                continue
            nb_ = y * nx + x
            if done[nb_] or final[nb_] or not np.isfinite(cost[nb_]):
                continue
            if not _cut_free(cost, nx, cx, cy, dx[k], dy[k]):
                continue
            step = h * math.sqrt(dx[k] * dx[k] + dy[k] * dy[k])
            nd = d + step * 0.5 * (cost[c] + cost[nb_])
            if nd < dist[nb_]:
                dist[nb_] = nd
                nxt[nb_] = c
                size = _heap_push(keys, vals, size, nd, nb_)
    return dist, nxt


def grid_cells(resolution: float = GEODESIC_RESOLUTION) -> tuple[int, float]:
    """``(n, h)``: cells per axis over ``[−1, 1]`` and their size (``h ≤ resolution``)."""
    n = math.ceil(2.0 / resolution - 1e-9)
    return n, 2.0 / n


@nb.njit(cache=True)
def free_cost(obstacles, contact, lim, n, h):
    """``(n·n,)``: 1 where a module centred on the cell is inside and touches nothing, else inf."""
    cost = np.full(n * n, np.inf)
    for j in range(n):
        y = -1.0 + (j + 0.5) * h
        for i in range(n):
            x = -1.0 + (i + 0.5) * h
            if abs(x) > lim or abs(y) > lim:
                continue
            ok = True
            for k in range(len(obstacles)):
                ox, oy = x - obstacles[k, 0], y - obstacles[k, 1]
                if ox * ox + oy * oy <= contact * contact:
                    ok = False
                    break
            if ok:
                cost[j * n + i] = 1.0
    return cost


def goal_field(obstacles: np.ndarray, goal: np.ndarray, contact: float, lim: float,
               resolution: float = GEODESIC_RESOLUTION) -> np.ndarray:
    """``(n·n,)`` float32 path lengths to ``goal`` of a module on each cell (inf where
    blocked or cut off): obstacles ``(K, 2)``, contact distance ``r_o + r_u``, the
    largest ``|x|``, ``|y|`` of a module centre ``lim``. A cell that sees the goal
    (a straight move clear of the cylinders) has its Euclidean distance; the
    others get theirs from the 16-connected grid Dijkstra (:func:`_shadow_fill`)."""
    n, h = grid_cells(resolution)
    obstacles = np.ascontiguousarray(obstacles, dtype=np.float64).reshape(-1, 2)
    return _goal_field(obstacles, np.asarray(goal, dtype=np.float64), contact, lim, n, h)


@nb.njit(cache=True)
def _goal_field(obstacles, goal, contact, lim, n, h):
    cost = free_cost(obstacles, contact, lim, n, h)
    dist = visible_distances(cost, obstacles, goal, contact, n, h)
    return _shadow_fill(cost, n, h, dist, MOVES_16[0], MOVES_16[1]).astype(np.float32)


@nb.njit(parallel=True, cache=True)
def goal_fields_batch(obstacles, goals, contact, lim, n, h, out):
    """:func:`goal_field` of E layouts into ``out (E, n·n)`` float32 (obstacles
    ``(E, K, 2)``, goals ``(E, 2)``), the layouts spread over the cores."""
    for e in nb.prange(obstacles.shape[0]):
        out[e] = _goal_field(obstacles[e], goals[e], contact, lim, n, h)
    return out


@nb.njit(cache=True)
def _shadow_fill(cost, n, h, dist, dx, dy):
    """:func:`dijkstra_from` for a goal field: the cells that see the goal hold their
    Euclidean distance, which no grid path beats (the triangle inequality), so
    they are final from the start and only the border of the goal's shadow seeds
    the heap. The same distances, with the heap holding the shadow alone."""
    return _dijkstra(cost, n, n, h, dist, dx, dy, np.isfinite(dist))[0]


@nb.njit(cache=True)
def visible_distances(cost, obstacles, goal, contact, n, h):
    """Euclidean distance to the goal of every free cell with a clear line to it, inf elsewhere."""
    dist = np.full(n * n, np.inf)
    p = np.empty(2)
    for c in range(n * n):
        if not np.isfinite(cost[c]):
            continue
        p[0], p[1] = -1.0 + (c % n + 0.5) * h, -1.0 + (c // n + 0.5) * h
        if _segment_clear(p, goal, obstacles, contact):
            dist[c] = math.hypot(p[0] - goal[0], p[1] - goal[1])
    return dist


@nb.njit(cache=True)
def _segment_clear(p, q, obstacles, contact):
    dx, dy = q[0] - p[0], q[1] - p[1]
    ll = dx * dx + dy * dy
    for k in range(len(obstacles)):
        ox, oy = obstacles[k, 0] - p[0], obstacles[k, 1] - p[1]
        t = 0.0 if ll == 0.0 else min(1.0, max(0.0, (ox * dx + oy * dy) / ll))
        ex, ey = ox - t * dx, oy - t * dy
        if ex * ex + ey * ey <= contact * contact:
            return False
    return True


@nb.njit(cache=True)
def path_length(field, p, goal, obstacles, contact, n, h):
    """Returns the path length of the point ``p (2,)`` to ``goal`` from one env's
    ``field (n·n,)`` (the module docstring's lookup)."""
    if _segment_clear(p, goal, obstacles, contact):
        return math.hypot(p[0] - goal[0], p[1] - goal[1])
    fx, fy = (p[0] + 1.0) / h - 0.5, (p[1] + 1.0) / h - 0.5
    i0, j0 = int(np.floor(fx)), int(np.floor(fy))
    best = np.inf
    for r in range(1, 4):  # the four cells around p; wider where they are all blocked
        for j in range(j0 + 1 - r, j0 + 1 + r):
            for i in range(i0 + 1 - r, i0 + 1 + r):
                if i < 0 or i >= n or j < 0 or j >= n:
                    continue
                d = field[j * n + i]
                if not np.isfinite(d):
                    continue
                cx, cy = -1.0 + (i + 0.5) * h, -1.0 + (j + 0.5) * h
                d += math.hypot(p[0] - cx, p[1] - cy)
                if d < best:
                    best = d
        if np.isfinite(best):
            break
    return best if np.isfinite(best) else math.hypot(p[0] - goal[0], p[1] - goal[1])


@nb.njit(cache=True)
def field_distances(fields, pos, goal, obstacles, contact, n, h, out):
    """Path lengths ``out (E,)`` of points ``pos (E, 2)`` to ``goal (E, 2)`` from each
    env's field ``fields (E, n·n)`` (the module docstring's lookup)."""
    for e in range(len(pos)):
        out[e] = path_length(fields[e], pos[e], goal[e], obstacles[e], contact, n, h)
    return out


#: half the step of :func:`path_features`' central differences (half a cell)
PATH_DIFF = 0.5 * GEODESIC_RESOLUTION


@nb.njit(cache=True)
def path_features(fields, pos, goal, obstacles, contact, n, h, out):
    """``out (E, M, 3)``: for every module ``pos (E, M, 2)`` its path length to the
    goal and the unit direction of the path's first leg (``observe_path``,
    docs/model.md): straight at the goal where the segment is clear, else the
    descent of the field (central differences of the lookup, :data:`PATH_DIFF`
    each side); ``(0, 0)`` on the goal itself or on a flat field."""
    q = np.empty(2)
    for e in range(pos.shape[0]):
        field, g, obs = fields[e], goal[e], obstacles[e]
        for m in range(pos.shape[1]):
            p = pos[e, m]
            out[e, m, 0] = path_length(field, p, g, obs, contact, n, h)
            if _segment_clear(p, g, obs, contact):
                dx, dy = g[0] - p[0], g[1] - p[1]
            else:
                d = PATH_DIFF
                q[0], q[1] = p[0] + d, p[1]
                fxp = path_length(field, q, g, obs, contact, n, h)
                q[0] = p[0] - d
                fxm = path_length(field, q, g, obs, contact, n, h)
                q[0], q[1] = p[0], p[1] + d
                fyp = path_length(field, q, g, obs, contact, n, h)
                q[1] = p[1] - d
                fym = path_length(field, q, g, obs, contact, n, h)
                dx, dy = fxm - fxp, fym - fyp
            norm = math.hypot(dx, dy)
            if norm > 1e-12:
                out[e, m, 1], out[e, m, 2] = dx / norm, dy / norm
            else:
                out[e, m, 1], out[e, m, 2] = 0.0, 0.0
    return out


@nb.njit(cache=True)
def slot_path_distances(fields, pos, goal, obstacles, offsets, contact, n, h, out, straight_out):
    """``out (E, N-1, N-1)``: aux i's distance to slot f (``slot_distance``
    ``"path_bound"``, docs/model.md): the larger of the straight distance and the
    difference of the two points' path lengths to the goal, both lower bounds of
    the path between them; where the slot lies ahead on the aux's path to the goal
    (behind a wall) the second is the larger. ``straight_out`` gets the straight
    distances (the paper's). ``pos (E, N, 2)`` leader first, the slots at leader +
    ``offsets (N-1, 2)``. Returns ``out`` (:func:`slot_path_env` of every env)."""
    q = np.empty(2)
    slot_len = np.empty(pos.shape[1] - 1)
    for e in range(pos.shape[0]):
        slot_path_env(fields[e], pos[e], goal[e], obstacles[e], offsets, contact, n, h, out[e],
                      straight_out[e], q, slot_len)
    return out


@nb.njit(cache=True)
def slot_path_env(field, pos, goal, obstacles, offsets, contact, n, h, out, straight_out, q, slot_len):
    """:func:`slot_path_distances` of one env (``pos (N, 2)``, ``field (n·n,)``) into
    ``out (N-1, N-1)`` and ``straight_out (N-1, N-1)``, with scratch ``q (2,)`` and
    ``slot_len (N-1,)``; returns nothing."""
    na = pos.shape[0] - 1
    for f in range(na):
        q[0], q[1] = pos[0, 0] + offsets[f, 0], pos[0, 1] + offsets[f, 1]
        slot_len[f] = path_length(field, q, goal, obstacles, contact, n, h)
    for i in range(na):
        own = path_length(field, pos[i + 1], goal, obstacles, contact, n, h)
        for f in range(na):
            straight = math.hypot(pos[i + 1, 0] - pos[0, 0] - offsets[f, 0],
                                  pos[i + 1, 1] - pos[0, 1] - offsets[f, 1])
            straight_out[i, f] = straight
            out[i, f] = max(straight, abs(own - slot_len[f]))
