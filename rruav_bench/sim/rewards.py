"""Rewards of DESIGN §2 as pure functions of a :class:`State`.

``rewards`` is what the simulator pays each step; ``reward_terms`` returns
the unweighted terms, for tests, analysis and logging. Both run the same
kernel as :class:`~rruav_bench.sim.simulator.Sim`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import geodesic, kernels
from .config import SimConfig
from .state import State


@dataclass(frozen=True)
class RewardTerms:
    """Unweighted reward terms of E environments.

    Attributes:
        dr: ``(E,)`` RPA term, the same for every aux (its distances as
            ``slot_distance`` measures them).
        pr: ``(E, N-1)`` pseudo-collision term of each aux.
        or_: ``(E, N)`` each module's own obstacle term, leader first (the
            leader's reward adds its docked aux's terms when
            ``leader_pays_combination``).
        goal_dist: ``(E,)`` leader-goal distance (as ``goal_distance`` measures it).
    """

    dr: np.ndarray
    pr: np.ndarray
    or_: np.ndarray
    goal_dist: np.ndarray


def _check(state: State, cfg: SimConfig) -> None:
    if state.n_modules != cfg.n_modules:
        raise ValueError(
            f"State has {state.n_modules} modules but SimConfig.n_modules = {cfg.n_modules}"
        )


def _compute(state: State, cfg: SimConfig) -> tuple[np.ndarray, RewardTerms]:
    _check(state, cfg)
    e, n = state.num_envs, state.n_modules
    offsets, perms = kernels.model_arrays(cfg)
    rew = np.empty((e, n), dtype=np.float64)
    dr = np.empty(e)
    goal_dist = np.empty(e)
    or_mod = np.empty((e, n))
    pr = np.empty((e, n - 1))
    kernels.rewards_batch(
        state.pos, state.slot_of, state.obstacles, state.goal, offsets, perms,
        kernels.kernel_params(cfg), rew, dr, goal_dist, or_mod, pr, np.empty((e, n - 1, n - 1)),
    )
    if extra_terms(cfg):
        fields = goal_fields(state.obstacles, state.goal, cfg) if uses_fields(cfg) else None
        extra, goal_dist = reward_extras(state.pos, state.slot_of, state.obstacles, state.goal, cfg, fields)
        rew += extra
        if cfg.slot_distance == "path_bound":
            dr = slot_path_dr(state.pos, state.obstacles, state.goal, cfg, fields)[0]
    return rew, RewardTerms(dr=dr, pr=pr, or_=or_mod, goal_dist=goal_dist)


def extra_terms(cfg: SimConfig) -> bool:
    """Whether ``goal_distance``, ``aux_goal_weight``, ``slot_distance``,
    ``contact_penalty``, ``gap_penalty`` or ``apart_penalty`` add to the rewards of the
    paper's terms (:func:`reward_extras`; :func:`~rruav_bench.sim.kernels.pays_levers`)."""
    return kernels.pays_levers(cfg)


def uses_fields(cfg: SimConfig) -> bool:
    """Whether the model needs each layout's goal field (:func:`goal_fields`)."""
    return cfg.goal_distance == "geodesic" or cfg.observe_path or cfg.slot_distance != "euclidean"


def reward_extras(pos: np.ndarray, slot_of: np.ndarray, obstacles: np.ndarray, goal: np.ndarray,
                  cfg: SimConfig, fields: np.ndarray | None = None,
                  params: kernels.KernelParams | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(extra (E, N), goal_dist (E,))``: what ``goal_distance``, ``aux_goal_weight``,
    ``slot_distance`` (for the aux's and, with ``leader_dr_weight``, the leader's dr)
    ``contact_penalty``, ``gap_penalty`` and ``apart_penalty`` add to the rewards of the
    paper's terms (which pay the Euclidean goal distance and the straight dr), and the
    leader's goal distance as ``goal_distance`` measures it (``fields``: the layouts'
    :func:`goal_fields`, built here when not given; ``params``: ``kernel_params(cfg)``
    when the caller has it). The step kernel pays the same
    (:func:`~rruav_bench.sim.kernels.extras_env`, one env of the batch
    :func:`~rruav_bench.sim.kernels.extras_batch` run here)."""
    if uses_fields(cfg) and fields is None:
        fields = goal_fields(obstacles, goal, cfg)
    e = len(pos)
    if fields is None:
        fields = np.zeros((e, 0), dtype=np.float32)
    offsets, perms = kernels.model_arrays(cfg)
    out, used = np.empty((e, cfg.n_modules)), np.empty(e)
    kernels.extras_batch(np.ascontiguousarray(pos, dtype=np.float64), np.ascontiguousarray(slot_of),
                         np.ascontiguousarray(obstacles, dtype=np.float64),
                         np.ascontiguousarray(goal, dtype=np.float64), fields, offsets, perms,
                         kernels.kernel_params(cfg) if params is None else params, out, used)
    return out, used


def slot_path_dr(pos: np.ndarray, obstacles: np.ndarray, goal: np.ndarray, cfg: SimConfig,
                 fields: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(path (E,), straight (E,))``: dr with ``slot_distance`` ``"path_bound"`` (the
    layouts' goal ``fields``) and the paper's dr from the same pass, as the kernel
    pays it."""
    offsets, perms = kernels.model_arrays(cfg)
    n, h = geodesic.grid_cells()
    e, na = len(pos), cfg.n_aux
    dmat, straight = np.empty((e, na, na)), np.empty((e, na, na))
    geodesic.slot_path_distances(fields, np.ascontiguousarray(pos, dtype=np.float64),
                                 np.ascontiguousarray(goal, dtype=np.float64),
                                 np.ascontiguousarray(obstacles, dtype=np.float64), offsets,
                                 cfg.obstacle_radius + cfg.module_radius, n, h, dmat, straight)
    assignment = cfg.dr_mode == "assignment"
    return (kernels.dr_batch(dmat, perms, assignment, np.empty(e)),
            kernels.dr_batch(straight, perms, assignment, np.empty(e)))


def goal_fields(obstacles: np.ndarray, goal: np.ndarray, cfg: SimConfig) -> np.ndarray:
    """``(E, n·n)`` float32 goal fields (:func:`~rruav_bench.sim.geodesic.goal_field`)
    of E layouts: obstacles ``(E, K, 2)``, goals ``(E, 2)``, built on all cores."""
    contact, lim = cfg.obstacle_radius + cfg.module_radius, 1.0 - cfg.module_radius
    n, h = geodesic.grid_cells()
    obstacles = np.ascontiguousarray(obstacles, dtype=np.float64)
    out = np.empty((len(obstacles), n * n), dtype=np.float32)
    return geodesic.goal_fields_batch(obstacles, np.ascontiguousarray(goal, dtype=np.float64), contact, lim,
                                      n, h, out)


def geodesic_goal_distance(lead: np.ndarray, goal: np.ndarray, obstacles: np.ndarray, cfg: SimConfig,
                           fields: np.ndarray) -> np.ndarray:
    """``(E,)`` the leader's goal distance along one module's path, from the layouts'
    :func:`goal_fields`."""
    n, h = geodesic.grid_cells()
    out = np.empty(len(lead))
    return geodesic.field_distances(fields, np.ascontiguousarray(lead), np.ascontiguousarray(goal),
                                    np.ascontiguousarray(obstacles), cfg.obstacle_radius + cfg.module_radius,
                                    n, h, out)


def rewards(state: State, cfg: SimConfig) -> np.ndarray:
    """Per-agent rewards ``(E, N)`` float32, leader first (paper eqs. 7-8 as
    corrected in DESIGN §2)."""
    return _compute(state, cfg)[0].astype(np.float32)


def reward_terms(state: State, cfg: SimConfig) -> RewardTerms:
    """The unweighted terms behind :func:`rewards`."""
    return _compute(state, cfg)[1]
