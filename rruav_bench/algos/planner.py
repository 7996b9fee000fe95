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
(:func:`fan_command`): the move must be clear of the cylinders; unless the aux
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
(:meth:`Episode._pair_release`): a single aux docked to the leader can never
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

**Code.** This module holds the configuration and the batched policy; one env's plan
and control is :class:`~rruav_bench.algos.planning.episode.Episode`, and the pieces
it uses live in :mod:`rruav_bench.algos.planning` (observations in the goal frame,
geometry, the grid and Dijkstra, the route and fields, the numba move kernels and
command filter, the switch helpers).
"""

from __future__ import annotations

import numpy as np

from ..sim.config import SimConfig
from ..sim.observations import ObsLayout
from .base import Obs
from .planning.config import PlannerConfig
from .planning.episode import Episode
from .planning.frames import EnvFrame, Frames, parse_observations
from .planning.model import Model
from .planning.route import assign_slots

__all__ = ["Frames", "Planner", "PlannerConfig", "assign_slots", "parse_observations"]

FRAME_TOL = 1e-4
"""Tolerance (float32 observations) of the continuity test of :class:`Planner`."""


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
        self.layout = ObsLayout.of(cfg, n_obstacles)
        self.model = Model.of(cfg)
        self._episodes: list[Episode] = []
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
            f = EnvFrame(frames.pos[k], frames.vel[k], frames.obstacles[k], frames.offsets[k],
                          frames.slot_of[k])
            if k >= len(self._episodes):
                self._episodes.append(Episode(f, self.model, self.config))
                self._plans[k] += 1
            elif new[k]:
                self._episodes[k] = Episode(f, self.model, self.config)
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
