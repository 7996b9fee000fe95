"""Rewards of DESIGN §2 as pure functions of a :class:`State`.

``rewards`` is what the simulator pays each step; ``reward_terms`` returns
the unweighted terms, for tests, analysis and logging. Both run the same
kernel as :class:`~rruav_bench.sim.simulator.Sim`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import kernels
from .config import SimConfig
from .state import State


@dataclass(frozen=True)
class RewardTerms:
    """Unweighted reward terms of E environments.

    Attributes:
        dr: ``(E,)`` RPA term, the same for every aux.
        pr: ``(E, N-1)`` pseudo-collision term of each aux.
        or_: ``(E, N)`` each module's own obstacle term, leader first (the
            leader's reward adds its docked aux's terms when
            ``leader_pays_combination``).
        goal_dist: ``(E,)`` leader-goal distance.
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
    return rew, RewardTerms(dr=dr, pr=pr, or_=or_mod, goal_dist=goal_dist)


def rewards(state: State, cfg: SimConfig) -> np.ndarray:
    """Per-agent rewards ``(E, N)`` float32, leader first (paper eqs. 7-8 as
    corrected in DESIGN §2)."""
    return _compute(state, cfg)[0].astype(np.float32)


def reward_terms(state: State, cfg: SimConfig) -> RewardTerms:
    """The unweighted terms behind :func:`rewards`."""
    return _compute(state, cfg)[1]
