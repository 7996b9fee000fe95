"""Observations of DESIGN §3 as pure functions of a :class:`State`, and
:class:`ObsLayout`, the named slices of each observation vector (planners,
tests and analysis read observations through it, never by hard-coded index).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import geodesic, kernels
from .config import SimConfig
from .geodesic import grid_cells
from .rewards import goal_fields
from .state import State


@dataclass(frozen=True)
class ObsLayout:
    """Where each part sits in the leader's and an aux's observation.

    Both start with the module's own velocity ``[0:2]``, then for every module
    j (leader first, self included) ``(A_self − A_j, v_j)``, then
    ``A_self − B_k`` for every obstacle; the leader ends with ``A_lead − T``
    (goal), an aux with ``A_i − R_f`` for every slot. With ``path``
    (``SimConfig.observe_path``) both end with three more: the module's path
    length to the goal and the unit direction of the path's first leg.
    """

    n_modules: int
    n_obstacles: int
    path: bool = False

    @classmethod
    def of(cls, cfg: SimConfig, n_obstacles: int) -> ObsLayout:
        """The layout of a model's observations on a task with ``n_obstacles`` cylinders."""
        return cls(cfg.n_modules, int(n_obstacles), cfg.observe_path)

    @property
    def n_path(self) -> int:
        """Columns of the path features (0 or 3)."""
        return 3 if self.path else 0

    @property
    def leader_dim(self) -> int:
        return 2 + 4 * self.n_modules + 2 * self.n_obstacles + 2 + self.n_path

    @property
    def aux_dim(self) -> int:
        return 2 + 4 * self.n_modules + 2 * self.n_obstacles + 2 * (self.n_modules - 1) + self.n_path

    def path_cols(self, leader: bool) -> slice:
        """``(path length, direction x, direction y)`` of the leader's
        (``leader=True``) or an aux's observation; empty without ``path``."""
        end = self.leader_dim if leader else self.aux_dim
        return slice(end - self.n_path, end)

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
    layout = ObsLayout.of(cfg, state.n_obstacles)
    e = state.num_envs
    lead = np.empty((e, layout.leader_dim), dtype=np.float32)
    aux = np.empty((e, state.n_modules - 1, layout.aux_dim), dtype=np.float32)
    offsets, _ = kernels.model_arrays(cfg)
    kernels.obs_batch(state.pos, state.vel, state.obstacles, state.goal, offsets, lead, aux)
    if layout.path:
        write_path(lead, aux, state.pos, state.obstacles, state.goal, cfg, layout)
    return lead, aux


def write_path(lead: np.ndarray, aux: np.ndarray, pos: np.ndarray, obstacles: np.ndarray,
               goal: np.ndarray, cfg: SimConfig, layout: ObsLayout, fields: np.ndarray | None = None,
               rows: np.ndarray | None = None) -> None:
    """Fill the path columns of ``lead (E, d_l)`` and ``aux (E, N-1, d_a)``
    (``observe_path``) from the layouts' goal fields (built here when ``fields`` is
    None); only the envs ``rows`` when given."""
    if rows is not None:
        pos, obstacles, goal = pos[rows], obstacles[rows], goal[rows]
        fields = None if fields is None else fields[rows]
    if fields is None:
        fields = goal_fields(obstacles, goal, cfg)
    n, h = grid_cells()
    feats = geodesic.path_features(fields, np.ascontiguousarray(pos, dtype=np.float64),
                                   np.ascontiguousarray(goal, dtype=np.float64),
                                   np.ascontiguousarray(obstacles, dtype=np.float64),
                                   cfg.obstacle_radius + cfg.module_radius, n, h,
                                   np.empty((*pos.shape[:2], 3)))
    where = slice(None) if rows is None else rows
    lead[where, layout.path_cols(True)] = feats[:, 0]
    aux[where, :, layout.path_cols(False)] = feats[:, 1:]
