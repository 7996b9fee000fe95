"""The observations as the planner reads them: the batched relative vectors of
:class:`~rruav_bench.sim.Sim` turned into absolute positions in the goal frame (goal
at the origin), with the observed velocities, the cylinders, the slot offsets and
which aux is docked in which slot (:class:`Frames`, :func:`parse_observations`), and
one env's share of that (:class:`EnvFrame`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ...sim.observations import ObsLayout
from ..base import Obs

DOCKED_EPS = 1e-9
"""``|A_i − R_f|`` at most this: aux i is docked in slot f (docked modules sit exactly there)."""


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


@dataclasses.dataclass
class EnvFrame:
    """One env's observation in the goal frame (see :class:`Frames`)."""

    pos: np.ndarray
    vel: np.ndarray
    obstacles: np.ndarray
    offsets: np.ndarray
    slot_of: np.ndarray
