"""Episode metrics of DESIGN §6, from the simulator's per-episode accumulators.

One row per finished episode:

- ``reached``: the leader came within ``goal_tolerance`` of the goal at some step.
- ``success``: reached, and no module touched an obstacle at or before that step.
- ``assembled_at_goal``: success and every aux docked at the episode's end.
- ``obstacle_collisions``: steps with at least one module-obstacle contact.
- ``module_collisions``: steps with an overlap of two modules not docked together,
  however shallow.
- ``module_contact_steps``: steps on which two modules not docked together overlap
  deeper than the tolerance (``kernels.MODULE_CONTACT_DEPTH`` r_u): grazes do not count.
- ``module_penetration``: their penetration depth (``2 r_u`` minus the centres'
  distance), summed over the overlapping pairs and the steps.
- ``formation_ratio``: fraction of steps fully assembled.
- ``formation_ratio_tail``: the same over the last ``tail_window`` steps.
- ``docked_fraction``: mean over steps of docked aux / (N−1).
- ``path_length``: distance flown by all modules until the leader first reaches
  the goal (the whole episode if it never does).
- ``time_to_goal``: step of the first reach (NaN if never reached).
- ``splits`` / ``merges``: steps at which at least one aux left / joined the
  combination.
- ``conflict``: mean spread (RMS distance to the mean) of the commands of the
  combination's members, over steps where it has at least two members
  (0 if never).
- ``return_<agent>`` and ``return``: undiscounted returns, per agent and mean.
- ``steps``: episode length.
"""

from __future__ import annotations

import numpy as np

from . import kernels

BASE_METRICS: tuple[str, ...] = (
    "reached",
    "success",
    "assembled_at_goal",
    "obstacle_collisions",
    "module_collisions",
    "module_contact_steps",
    "module_penetration",
    "formation_ratio",
    "formation_ratio_tail",
    "docked_fraction",
    "path_length",
    "time_to_goal",
    "splits",
    "merges",
    "conflict",
    "return",
    "steps",
)


def agent_names(n_modules: int) -> list[str]:
    """``["leader", "aux_0", ..., "aux_{N-2}"]``."""
    return ["leader"] + [f"aux_{i}" for i in range(n_modules - 1)]


def metric_names(n_modules: int) -> list[str]:
    """Every column of a metrics row, in order."""
    return [*BASE_METRICS, *(f"return_{a}" for a in agent_names(n_modules))]


def episode_metrics(
    acc: np.ndarray,
    ret: np.ndarray,
    tail: np.ndarray,
    steps: np.ndarray,
    slot_of: np.ndarray,
    tail_window: int,
) -> dict[str, np.ndarray]:
    """Metrics of finished episodes.

    Args:
        acc: ``(M, N_ACC)`` accumulators (see :mod:`kernels`).
        ret: ``(M, N)`` undiscounted returns, leader first.
        tail: ``(M,)`` uint64 bit history of fully-assembled steps (newest in bit 0).
        steps: ``(M,)`` episode lengths.
        slot_of: ``(M, N-1)`` final slot of each aux (−1 undocked).
        tail_window: window of ``formation_ratio_tail``.
    """
    steps_f = steps.astype(np.float64)
    reached = acc[:, kernels.ACC_REACHED] > 0
    ttg = acc[:, kernels.ACC_TIME_TO_GOAL]
    first_contact = acc[:, kernels.ACC_FIRST_CONTACT]
    success = reached & ((first_contact < 0) | (first_contact > ttg))
    all_docked = (slot_of >= 0).all(axis=1)
    tail_bits = np.array([bin(int(x)).count("1") for x in tail], dtype=np.float64)
    conflict_steps = acc[:, kernels.ACC_CONFLICT_STEPS]
    out: dict[str, np.ndarray] = {
        "reached": reached.astype(np.float64),
        "success": success.astype(np.float64),
        "assembled_at_goal": (success & all_docked).astype(np.float64),
        "obstacle_collisions": acc[:, kernels.ACC_OBSTACLE_STEPS].copy(),
        "module_collisions": acc[:, kernels.ACC_MODULE_STEPS].copy(),
        "module_contact_steps": acc[:, kernels.ACC_MODULE_DEEP_STEPS].copy(),
        "module_penetration": acc[:, kernels.ACC_MODULE_DEPTH].copy(),
        "formation_ratio": acc[:, kernels.ACC_ASSEMBLED_STEPS] / steps_f,
        "formation_ratio_tail": tail_bits / np.minimum(steps_f, tail_window),
        "docked_fraction": acc[:, kernels.ACC_DOCKED_SUM] / steps_f,
        "path_length": acc[:, kernels.ACC_PATH].copy(),
        "time_to_goal": np.where(reached, ttg, np.nan),
        "splits": acc[:, kernels.ACC_SPLITS].copy(),
        "merges": acc[:, kernels.ACC_MERGES].copy(),
        "conflict": np.divide(
            acc[:, kernels.ACC_CONFLICT_SUM],
            conflict_steps,
            out=np.zeros(len(acc)),
            where=conflict_steps > 0,
        ),
        "return": ret.mean(axis=1),
        "steps": steps_f,
    }
    for m, name in enumerate(agent_names(ret.shape[1])):
        out[f"return_{name}"] = ret[:, m].copy()
    return out
