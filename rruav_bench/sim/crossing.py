"""The `gate` task's split-and-rejoin event (``split_rejoin``, docs/results.md).

An episode *splits and rejoins* at the wall when all of these hold, with the
wall the line through the first and the last cylinder (the `gate` layout lists
them bottom to top along a straight wall) and a module's side the sign of its
centre's signed distance to that line, positive on the leader's start side:

1. the leader crosses the wall line at some step ``t_c`` (its first step on
   the goal side);
2. the combination was fully assembled and then released at some step
   ``t_r ≤ t_c`` (fully assembled at ``t_r − 1``, not at ``t_r``); of such
   steps the last one counts;
3. at ``t_r − 1`` every module was on the start side (assembled *before* the wall);
4. at ``t_r`` the leader was within :data:`NEAR_WALL` of the wall line (released
   *at* the wall, not somewhere on the way);
5. at some step ``t ≥ t_c`` the combination was fully assembled with every
   module on the goal side (every module crossed and it reassembled *after*
   the wall).

The event is read from the observations alone (positions relative to the
leader and the cylinders, the docking snap), as :func:`evaluate
<rruav_bench.suite.evaluation.evaluate>` sees them, or from recorded positions and
slots (``trajectories.npz``); both go through :func:`split_rejoin_from_sides`.
Tasks without a wall (``K < 2``, or a task other than `gate`) have no such
event: callers write NaN.
"""

from __future__ import annotations

import numpy as np

from .observations import ObsLayout

#: the leader's largest distance from the wall line at a release that counts as "at the wall"
#: (the planner releases 0.05-0.2 from it: its split point backs off from the gap's entry)
NEAR_WALL = 0.25
#: an aux this close to a slot in its observation is docked (docking snaps it exactly)
DOCKED_EPS = 1e-6


#: the event's conditions, in the order an episode meets them (:func:`split_rejoin_stages`)
STAGES: tuple[str, ...] = ("wall_crossed", "assembled_before_wall", "released_at_wall", "rejoined_after_wall")


def split_rejoin_stages(dist: np.ndarray, assembled: np.ndarray, near: float = NEAR_WALL) -> dict[str, bool]:
    """Which conditions of the event one episode meets, from per-step signed wall
    distances ``(T+1, N)`` (leader first, positive on the start side) and the
    fully-assembled flag ``(T+1,)``, steps ``0..T``: ``wall_crossed`` (1),
    ``assembled_before_wall`` (fully assembled at some step before ``t_c`` with every
    module on the start side), ``released_at_wall`` (2-4) and ``rejoined_after_wall``
    (5). The event is all four (:func:`split_rejoin_from_sides`); the stages say
    where an episode without it falls short."""
    dist = np.asarray(dist, dtype=np.float64)
    assembled = np.asarray(assembled, dtype=bool)
    if dist.ndim != 2 or assembled.shape != dist.shape[:1]:
        raise ValueError(f"split_rejoin_stages: dist (T+1, N) and assembled (T+1,), got "
                         f"{dist.shape} and {assembled.shape}")
    out = dict.fromkeys(STAGES, False)
    t_c, t_r = crossing_times(dist, assembled)
    if t_c is None:
        return out
    out["wall_crossed"] = True
    out["assembled_before_wall"] = bool((assembled[:t_c] & (dist[:t_c] > 0.0).all(axis=1)).any())
    if t_r is not None:
        out["released_at_wall"] = bool((dist[t_r - 1] > 0.0).all()) and bool(dist[t_r, 0] <= near)
    out["rejoined_after_wall"] = bool((assembled[t_c:] & (dist[t_c:] < 0.0).all(axis=1)).any())
    return out


def crossing_times(dist: np.ndarray, assembled: np.ndarray) -> tuple[int | None, int | None]:
    """The event's two steps of one episode (arguments as :func:`split_rejoin_stages`):
    ``t_c``, the leader's first step on the goal side, and ``t_r``, the last release
    at or before it (fully assembled at ``t_r − 1``, not at ``t_r``); ``None`` where
    the leader never crosses, or the combination is never released before it does."""
    across = np.flatnonzero(np.asarray(dist)[:, 0] < 0.0)
    if not len(across):
        return None, None
    t_c = int(across[0])
    released = np.flatnonzero(assembled[:t_c] & ~assembled[1 : t_c + 1]) + 1
    return t_c, (int(released[-1]) if len(released) else None)


def split_rejoin_from_sides(dist: np.ndarray, assembled: np.ndarray, near: float = NEAR_WALL) -> bool:
    """The event from per-step signed wall distances ``(T+1, N)`` (leader first,
    positive on the start side) and the fully-assembled flag ``(T+1,)``, steps
    ``0..T`` of one episode: every stage of :func:`split_rejoin_stages`."""
    return all(split_rejoin_stages(dist, assembled, near).values())


def wall_distances(pos: np.ndarray, obstacles: np.ndarray) -> np.ndarray:
    """Signed distances ``(..., N)`` of module centres ``pos (..., N, 2)`` to the
    line through the first and the last of ``obstacles (K, 2)``, positive on the
    side where the leader starts (``pos[0, 0]``)."""
    pos, obstacles = np.asarray(pos, dtype=np.float64), np.asarray(obstacles, dtype=np.float64)
    d = _signed(pos - obstacles[0], obstacles[-1] - obstacles[0])
    first = d.reshape(-1, d.shape[-1])[0, 0]
    return d if first >= 0 else -d


def split_rejoin(pos: np.ndarray, slot_of: np.ndarray, obstacles: np.ndarray, length: int | None = None,
                 near: float = NEAR_WALL) -> bool:
    """The event of one recorded episode: ``pos (T+1, N, 2)``, ``slot_of (T+1, N−1)``
    (−1 undocked), ``obstacles (K, 2)``, the first ``length + 1`` steps (default all)."""
    return all(recorded_stages(pos, slot_of, obstacles, length, near).values())


def recorded_stages(pos: np.ndarray, slot_of: np.ndarray, obstacles: np.ndarray, length: int | None = None,
                    near: float = NEAR_WALL) -> dict[str, bool]:
    """:func:`split_rejoin_stages` of one recorded episode (arguments as :func:`split_rejoin`)."""
    return split_rejoin_stages(*_recorded_sides(pos, slot_of, obstacles, length), near)


def _recorded_sides(pos: np.ndarray, slot_of: np.ndarray, obstacles: np.ndarray,
                    length: int | None) -> tuple[np.ndarray, np.ndarray]:
    """The signed wall distances ``(T+1, N)`` and the fully-assembled flag ``(T+1,)``
    of one recorded episode's first ``length + 1`` steps (default all)."""
    end = len(pos) if length is None else int(length) + 1
    return wall_distances(pos[:end], obstacles), (np.asarray(slot_of)[:end] >= 0).all(axis=1)


def wall_events(pos: np.ndarray, slot_of: np.ndarray, obstacles: np.ndarray,
                length: int | None = None, near: float = NEAR_WALL) -> dict[str, int] | None:
    """The steps of the event in one recorded episode (arguments as
    :func:`split_rejoin`), or None where the episode does not split and rejoin:
    ``start`` (0); ``assembled``, the first step of the full assembly that the
    release at the wall ends; ``split``, that release (``t_r``); ``reassembled``, the
    first step at or after the leader's crossing (``t_c``) fully assembled with every
    module on the goal side. Fig. 6 of a `gate` episode shows these four, so that a
    release and re-dock on the way to the wall is not drawn as the split."""
    dist, assembled = _recorded_sides(pos, slot_of, obstacles, length)
    if not split_rejoin_from_sides(dist, assembled, near):
        return None
    t_c, t_r = crossing_times(dist, assembled)
    assert t_c is not None and t_r is not None  # the event holds
    first = t_r - 1
    while first > 0 and assembled[first - 1]:
        first -= 1
    behind = np.flatnonzero(assembled[t_c:] & (dist[t_c:] < 0.0).all(axis=1))
    return {"start": 0, "assembled": first, "split": t_r, "reassembled": t_c + int(behind[0])}


def _signed(rel: np.ndarray, along: np.ndarray) -> np.ndarray:
    """Cross product ``along × rel / |along|`` over the last axis."""
    along = along / np.linalg.norm(along, axis=-1, keepdims=True)
    if along.ndim < rel.ndim:
        along = np.expand_dims(along, axis=tuple(range(along.ndim - 1, rel.ndim - 1)))
    return along[..., 0] * rel[..., 1] - along[..., 1] * rel[..., 0]


class CrossingTracker:
    """Follows E envs' episodes through their observations and scores each
    finished one with :func:`split_rejoin_from_sides`.

    Call :meth:`observe` with the observations every episode starts from and
    every step returns (for a finished env, its final observation instead of
    the next episode's first), then :meth:`finish` for the envs whose episode
    ended; it returns their events and starts them afresh.
    """

    def __init__(self, layout: ObsLayout, num_envs: int, near: float = NEAR_WALL) -> None:
        if layout.n_obstacles < 2:
            raise ValueError("CrossingTracker: the event needs a wall of at least two cylinders")
        self.layout, self.near = layout, near
        self._dist: list[list[np.ndarray]] = [[] for _ in range(num_envs)]
        self._assembled: list[list[bool]] = [[] for _ in range(num_envs)]
        self._sign = np.ones(num_envs)

    def observe(self, lead: np.ndarray, aux: np.ndarray, envs: np.ndarray | None = None) -> None:
        """Record one step of ``envs`` (default all) from their observations
        ``lead (M, d_l)`` and ``aux (M, N−1, d_a)``."""
        lay = self.layout
        envs = np.arange(len(self._dist)) if envs is None else np.asarray(envs)
        if not len(envs):
            return
        n = lay.n_modules
        obst = lead[:, lay.obstacles].reshape(len(lead), lay.n_obstacles, 2).astype(np.float64)  # A_lead − B
        mods = np.stack([lead[:, lay.module_rel(j)] for j in range(n)], axis=1).astype(np.float64)
        rel = obst[:, :1] - mods  # A_j − B_0 = (A_lead − B_0) − (A_lead − A_j)
        d = _signed(rel, obst[:, 0] - obst[:, -1])  # along B_{K−1} − B_0
        slots = aux[:, :, lay.slots].reshape(*aux.shape[:2], n - 1, 2)
        assembled = (np.linalg.norm(slots, axis=-1).min(axis=-1) < DOCKED_EPS).all(axis=1)
        for row, e in enumerate(envs):
            if not self._dist[e]:
                self._sign[e] = 1.0 if d[row, 0] >= 0 else -1.0
            self._dist[e].append(d[row] * self._sign[e])
            self._assembled[e].append(bool(assembled[row]))

    def finish(self, envs: np.ndarray) -> np.ndarray:
        """The events ``(M,)`` float (1 / 0) of the episodes of ``envs`` just
        ended (their final observation already observed); they start afresh."""
        return self.finish_stages(envs)[:, -1]

    def finish_stages(self, envs: np.ndarray) -> np.ndarray:
        """As :meth:`finish`, with the stages: ``(M, len(STAGES) + 1)`` float (1 / 0),
        the columns :data:`STAGES` and then the event."""
        out = np.zeros((len(envs), len(STAGES) + 1))
        for row, e in enumerate(envs):
            stages = split_rejoin_stages(np.array(self._dist[e]), np.array(self._assembled[e]), self.near)
            out[row, :-1] = [stages[k] for k in STAGES]
            out[row, -1] = all(stages.values())
            self._dist[e], self._assembled[e] = [], []
        return out


#: tasks whose layout is a wall the event is defined for
WALL_TASKS: tuple[str, ...] = ("gate",)
