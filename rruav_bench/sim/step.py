"""`step`: one step of DESIGN §1 on any :class:`State`, as a pure function.

The same kernel as :class:`~rruav_bench.sim.simulator.Sim` (which adds the
episode bookkeeping and resets); this form is for tests, analysis and
planners that want to try a step on a constructed state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import kernels
from .config import SimConfig
from .observations import ObsLayout, write_path
from .rewards import goal_fields, uses_fields
from .state import State


@dataclass(frozen=True)
class StepEvents:
    """What happened in one step of E environments.

    Attributes:
        rewards: ``(E, N)`` float32, leader first.
        obs: ``(leader (E, d_l), aux (E, N-1, d_a))`` float32 of the new state.
        obstacle_contact: ``(E,)`` a module touches an obstacle.
        module_contact: ``(E,)`` two modules not docked together overlap.
        module_contact_deep: ``(E,)`` two modules not docked together overlap deeper
            than ``kernels.MODULE_CONTACT_DEPTH`` r_u (what ``module_contact_steps`` counts).
        module_penetration: ``(E,)`` the overlaps' depths summed over the pairs.
        released: ``(E,)`` at least one docked aux left the combination.
        docked: ``(E,)`` at least one aux docked.
        spread: ``(E,)`` RMS spread of the commands of the combination's members
            (0 when the leader is alone).
    """

    rewards: np.ndarray
    obs: tuple[np.ndarray, np.ndarray]
    obstacle_contact: np.ndarray
    module_contact: np.ndarray
    module_contact_deep: np.ndarray
    module_penetration: np.ndarray
    released: np.ndarray
    docked: np.ndarray
    spread: np.ndarray


def step(
    state: State, actions: np.ndarray, cfg: SimConfig, noise: np.ndarray | None = None
) -> tuple[State, StepEvents]:
    """Apply ``actions (E, N, 2)`` to a copy of ``state``.

    Args:
        state: the state before the step (not modified).
        actions: velocity commands, leader first; norms are clipped to 1.
        cfg: the model.
        noise: ``(E, 2)`` standard-normal draws for the switch-off
            disturbance; zeros when omitted.
    """
    if state.n_modules != cfg.n_modules:
        raise ValueError(
            f"State has {state.n_modules} modules but SimConfig.n_modules = {cfg.n_modules}"
        )
    e, n = state.num_envs, state.n_modules
    actions = np.ascontiguousarray(actions, dtype=np.float64)
    if actions.shape != (e, n, 2) or not np.isfinite(actions).all():
        raise ValueError(f"step: actions must be finite with shape {(e, n, 2)}, got {actions.shape}")
    noise = np.zeros((e, 2)) if noise is None else np.ascontiguousarray(noise, dtype=np.float64)
    new = state.copy()
    offsets, perms = kernels.model_arrays(cfg)
    layout = ObsLayout.of(cfg, state.n_obstacles)
    lead = np.empty((e, layout.leader_dim), dtype=np.float32)
    aux = np.empty((e, n - 1, layout.aux_dim), dtype=np.float32)
    rew = np.empty((e, n), dtype=np.float32)
    acc = np.zeros((e, kernels.N_ACC))
    acc[:, kernels.ACC_TIME_TO_GOAL] = -1.0
    acc[:, kernels.ACC_FIRST_CONTACT] = -1.0
    flags = np.zeros((e, kernels.N_FLAGS), dtype=np.int8)
    fields = goal_fields(state.obstacles, state.goal, cfg) if uses_fields(cfg) else None  # built once
    kernels.step_batch(kernels.StepArrays(
        pos=new.pos, vel=new.vel, slot_of=new.slot_of, armed=new.armed, t=new.t, obstacles=new.obstacles,
        goal=new.goal, actions=actions, noise=noise, offsets=offsets, perms=perms,
        fields=np.zeros((e, 0), dtype=np.float32) if fields is None else fields, acc=acc,
        ret=np.zeros((e, n)), tail=np.zeros(e, dtype=np.uint64), cmd=np.zeros((e, n, 2)),
        old=np.zeros((e, n, 2)), or_mod=np.zeros((e, n)), pr=np.zeros((e, n - 1)),
        dmat=np.zeros((e, n - 1, n - 1)), lead_obs=lead, aux_obs=aux, rew=rew, flags=flags,
    ), kernels.kernel_params(cfg))
    if layout.path:
        write_path(lead, aux, new.pos, new.obstacles, new.goal, cfg, layout, fields)
    events = StepEvents(
        rewards=rew,
        obs=(lead, aux),
        obstacle_contact=flags[:, kernels.FLAG_OBSTACLE_CONTACT].astype(bool),
        module_contact=flags[:, kernels.FLAG_MODULE_CONTACT].astype(bool),
        module_contact_deep=acc[:, kernels.ACC_MODULE_DEEP_STEPS] > 0,
        module_penetration=acc[:, kernels.ACC_MODULE_DEPTH].copy(),
        released=acc[:, kernels.ACC_SPLITS] > 0,
        docked=acc[:, kernels.ACC_MERGES] > 0,
        spread=acc[:, kernels.ACC_CONFLICT_SUM].copy(),
    )
    return new, events
