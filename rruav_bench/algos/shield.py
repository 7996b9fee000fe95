"""A cylinder shield: commands filtered so that no module flies into a cylinder.

Shielded reinforcement learning (Alshiekh et al. 2018) and the safety layer of
Dalal et al. (2018) put a filter between a learned policy and the plant that
removes the part of an action that would violate a known constraint. Here the
constraint is DESIGN §6's success condition, no module touching a cylinder, and
the filter reads it off the observations (:class:`~rruav_bench.sim.ObsLayout`)
with the model's speeds: a *method* lever (``MaddpgConfig.shield_margin``), not a
change of the model; the env, its metrics and the other methods are untouched.

For every module that flies on its own command (the leader with every member
docked to it, and each free aux), the displacement the command asks for is cut,
cylinder by cylinder and member by member, of its component toward any cylinder
it would bring within ``r_o + r_u + margin`` of (three passes, so that a cut for
one cylinder that runs into another is cut again; a move still heading into one
after that, a module wedged between two, is dropped), and the command is what moves
by the rest. A docked aux's command is left as it is while the switch obeys it (it
only decides whether the aux stays docked, and a docked aux moves with the
leader's shielded command); one that the switch will release is filtered as a
free aux's.
With the switch off (vanilla MADDPG) a combination moves with the mean of the
commands of the members that stay (docs/model.md 8-9), and the shield filters that
mean: membership is the model's break-away test on the clipped commands, the stayers'
mean is cut as the leader's command is with the switch on, and every stayer's command
becomes the cut mean plus its own deviation from the old mean (shrunk by one common
factor only as far as the model's norm clip needs, so the clip leaves the new mean
exact). The members' disagreement, what the model's disturbance grows with, is kept;
the disturbance itself, a random draw, is not shielded (it is the conflict the leader
switch removes). An aux that breaks away is filtered as a free one. Membership is
judged before the filter: in a step where the filtered commands would change who
breaks away, the combination that flies is not the one the filter protected.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ..sim import kernels
from ..sim.config import SimConfig
from ..sim.formation import slot_offsets
from ..sim.observations import ObsLayout

#: an aux whose observation puts it this close to a slot is docked (the snap is exact)
DOCKED_EPS = 1e-5
#: passes over the cylinders (a cut along one may run into the next)
PASSES = 3
#: where the leader's frame puts a module that is not a member (out of every reach)
FAR = 1e3


@nb.njit(cache=True)
def cut_moves(move: np.ndarray, rel: np.ndarray, reach: float) -> np.ndarray:
    """``move (B, 2)`` of modules at ``rel (B, M, K, 2)`` (module minus cylinder, for M
    members and K cylinders) with every component toward a cylinder it would come
    within ``reach`` of removed: a new array. One row at a time, the cylinders in
    order, so a later cut sees the earlier ones (numba: the shield runs at every
    training step, and as numpy over the batch it cost a sixth of one)."""
    out = move.copy()
    for b in range(out.shape[0]):
        mx, my = out[b, 0], out[b, 1]
        for _ in range(PASSES):
            for m in range(rel.shape[1]):
                for k in range(rel.shape[2]):
                    rx, ry = rel[b, m, k, 0], rel[b, m, k, 1]
                    d = max(math.sqrt(rx * rx + ry * ry), 1e-12)
                    nx, ny = rx / d, ry / d
                    inward = mx * nx + my * ny
                    ax, ay = rx + mx, ry + my
                    if math.sqrt(ax * ax + ay * ay) < reach and inward < 0.0:
                        mx -= inward * nx
                        my -= inward * ny
        # what the passes left inward (a module wedged between cylinders) stops
        for m in range(rel.shape[1]):
            for k in range(rel.shape[2]):
                rx, ry = rel[b, m, k, 0], rel[b, m, k, 1]
                ax, ay = rx + mx, ry + my
                if math.sqrt(ax * ax + ay * ay) < reach and mx * rx + my * ry < -1e-12:
                    mx, my = 0.0, 0.0
        out[b, 0], out[b, 1] = mx, my
    return out


def shield_actions(obs: tuple[np.ndarray, np.ndarray], actions: np.ndarray, cfg: SimConfig,
                   layout: ObsLayout, margin: float) -> np.ndarray:
    """``actions (E, N, 2)`` filtered by the shield (module docstring), a new array."""
    lead, aux = (np.asarray(o, dtype=np.float64) for o in obs)
    e, n = actions.shape[:2]
    k = layout.n_obstacles
    out = np.array(actions, dtype=np.float64)
    norm = np.linalg.norm(out, axis=-1, keepdims=True)
    out = out / np.maximum(norm, 1.0)  # the model clips a command's norm to 1
    if k == 0:
        return out
    reach = cfg.obstacle_radius + cfg.module_radius + margin
    offsets = slot_offsets(cfg.formation, cfg.module_radius)
    # the leader's frame: module j at -(A_lead - A_j), cylinder k at -(A_lead - B_k)
    mods = -lead[:, np.r_[tuple(layout.module_rel(j) for j in range(n))]].reshape(e, n, 2)
    cyl = -lead[:, layout.obstacles].reshape(e, k, 2)
    docked = np.linalg.norm(mods[:, 1:, None] - offsets[None, None], axis=-1).min(-1) < DOCKED_EPS
    members = np.concatenate([np.ones((e, 1), dtype=bool), docked], axis=1)  # (E, N)
    rel = mods[:, :, None] - cyl[:, None]  # (E, N, K, 2)
    rel = np.where(members[:, :, None, None], rel, FAR)  # non-members never hit
    step = cfg.leader_step
    free = ~docked
    if cfg.leader_switch:
        out[:, 0] = cut_moves(out[:, 0] * step, rel, reach) / step
    else:
        free |= _breaks_away(out, members, cfg.magnet_hold)
        members[:, 1:] &= ~free
        rel = np.where(members[:, :, None, None], rel, FAR)
        out = _shield_mean(out, members, rel, reach, step)
    # each free aux in its own frame: cylinder k at -(A_i - B_k); and each docked aux
    # whose command the switch will not obey (released, it flies on its own)
    own = aux[..., layout.obstacles].reshape(e, n - 1, 1, k, 2)
    if cfg.leader_switch and docked.any():  # the simulator's own switch test decides
        lead = np.broadcast_to(out[:, :1], out[:, 1:].shape)[docked]
        kept = kernels.stays_docked(np.ascontiguousarray(out[:, 1:][docked]), np.ascontiguousarray(lead),
                                    kernels.kernel_params(cfg), np.empty(int(docked.sum()), dtype=np.bool_))
        free[docked] = ~kept
    if free.any():
        moves = out[:, 1:][free] * cfg.aux_step
        out[:, 1:][free] = cut_moves(moves, own[free], reach) / cfg.aux_step
    return out



def _breaks_away(cmd: np.ndarray, members: np.ndarray, hold: float) -> np.ndarray:
    """``(E, N-1)``: the docked aux that the switch-off model's break-away test
    (docs/model.md 8) releases, from the clipped commands ``cmd (E, N, 2)``."""
    w = members[..., None]
    mean = (cmd * w).sum(1) / members.sum(1)[:, None]
    return members[:, 1:] & (np.linalg.norm(cmd[:, 1:] - mean[:, None], axis=-1) > hold)


def _shield_mean(cmd: np.ndarray, stay: np.ndarray, rel: np.ndarray, reach: float,
                 step: float) -> np.ndarray:
    """Clipped commands ``cmd (E, N, 2)`` of which the stayers' (``stay (E, N)``)
    mean is cut by :func:`cut_moves` on ``rel`` (the stayers' rows only): each
    stayer's command is the cut mean plus its deviation from the old one, the
    deviations scaled by the largest common factor in [0, 1] that keeps every norm
    within 1 (so the model's clip changes nothing and the mean is the cut one)."""
    w = stay[..., None]
    mean = (cmd * w).sum(1) / stay.sum(1)[:, None]
    cut = cut_moves(mean * step, rel, reach) / step
    dev = np.where(w, cmd - mean[:, None], 0.0)
    # largest lam with |cut + lam dev_j| <= 1: the root of a quadratic per member
    a = (dev * dev).sum(-1)
    b = (dev * cut[:, None]).sum(-1)
    c = np.minimum((cut * cut).sum(-1), 1.0)[:, None] - 1.0
    root = (-b + np.sqrt(np.maximum(b * b - a * c, 0.0))) / np.where(a > 0, a, 1.0)
    lam = np.where(a > 0, np.minimum(root, 1.0), 1.0).min(1)
    out = cmd.copy()
    moved = np.where(w, cut[:, None] + lam[:, None, None] * dev, cmd)
    changed = np.any(cut != mean, axis=-1)
    out[changed] = moved[changed]
    return out
