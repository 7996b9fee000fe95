"""Observations of DESIGN §3 as pure functions of a :class:`State`, and
:class:`ObsLayout`, the named slices of each observation vector (planners,
tests and analysis read observations through it, never by hard-coded index).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import kernels
from .config import SimConfig
from .state import State


@dataclass(frozen=True)
class ObsLayout:
    """Where each part sits in the leader's and an aux's observation.

    Both start with the module's own velocity ``[0:2]``, then for every module
    j (leader first, self included) ``(A_self − A_j, v_j)``, then
    ``A_self − B_k`` for every obstacle; the leader ends with ``A_lead − T``
    (goal), an aux with ``A_i − R_f`` for every slot.
    """

    n_modules: int
    n_obstacles: int

    @property
    def leader_dim(self) -> int:
        return 2 + 4 * self.n_modules + 2 * self.n_obstacles + 2

    @property
    def aux_dim(self) -> int:
        return 2 + 4 * self.n_modules + 2 * self.n_obstacles + 2 * (self.n_modules - 1)

    @property
    def own_vel(self) -> slice:
        return slice(0, 2)

    def module_rel(self, j: int) -> slice:
        """``A_self − A_j`` of module j (0 = leader)."""
        return slice(2 + 4 * j, 4 + 4 * j)

    def module_vel(self, j: int) -> slice:
        """``v_j`` of module j (0 = leader)."""
        return slice(4 + 4 * j, 6 + 4 * j)

    @property
    def obstacles(self) -> slice:
        """All ``A_self − B_k``, reshape to ``(K, 2)``."""
        start = 2 + 4 * self.n_modules
        return slice(start, start + 2 * self.n_obstacles)

    @property
    def goal(self) -> slice:
        """Leader only: ``A_lead − T``."""
        start = self.obstacles.stop
        return slice(start, start + 2)

    @property
    def slots(self) -> slice:
        """Aux only: all ``A_i − R_f``, reshape to ``(N-1, 2)``."""
        start = self.obstacles.stop
        return slice(start, start + 2 * (self.n_modules - 1))


def observations(state: State, cfg: SimConfig) -> tuple[np.ndarray, np.ndarray]:
    """``(leader (E, d_l), aux (E, N-1, d_a))`` float32 observations of a state."""
    if state.n_modules != cfg.n_modules:
        raise ValueError(
            f"State has {state.n_modules} modules but SimConfig.n_modules = {cfg.n_modules}"
        )
    layout = ObsLayout(state.n_modules, state.n_obstacles)
    e = state.num_envs
    lead = np.empty((e, layout.leader_dim), dtype=np.float32)
    aux = np.empty((e, state.n_modules - 1, layout.aux_dim), dtype=np.float32)
    offsets, _ = kernels.model_arrays(cfg)
    kernels.obs_batch(state.pos, state.vel, state.obstacles, state.goal, offsets, lead, aux)
    return lead, aux
