"""Fused numba kernels of the R-UAV model: one step of E environments.

Every function here works on one environment (``*_env``) and is composed into
batch kernels that loop over the environments (with ``prange`` on all cores
for large batches, see :data:`PARALLEL_MIN_ENVS`); the public
pure functions in :mod:`rewards` and :mod:`observations` and the stateful
:class:`~rruav_bench.sim.simulator.Sim` all call these, so the model exists
once. One step of one env (:func:`_step_one`) is DESIGN §1's stages, a numba
function each: the commands norm-clipped (:func:`_clip_commands`), (1) the switch
(:func:`_switch`), (2) the executed command (:func:`_command`), (3) the move with
hard obstacles and walls (:func:`_move`), (4) docking and re-arming (:func:`_dock`,
:func:`_rearm`), (5) the new state's rewards, all of them in one place
(:func:`pay_env`: the paper's terms, their weights and the levers), its contacts
(:func:`contacts_env`) and observations (:func:`obs_env`), (6) the episode
statistics and flags (:func:`_record`).

Scalars come in a :class:`KernelParams` named tuple built from a
:class:`~rruav_bench.sim.config.SimConfig` by :func:`kernel_params`; no
constant of the model is written here. The step's arrays come in a
:class:`StepArrays` named tuple (:func:`step_batch`).
"""

from __future__ import annotations

import itertools
import math
from typing import NamedTuple

import numba as nb
import numpy as np

from .config import SimConfig
from .formation import slot_offsets
from .geodesic import grid_cells, path_length, slot_path_env

# --- accumulator layout of per-episode statistics (one float64 row per env) ----
ACC_REACHED = 0  # 1.0 once the leader has reached the goal
ACC_TIME_TO_GOAL = 1  # step (1-based) of the first reach, -1 before
ACC_FIRST_CONTACT = 2  # step of the first module-obstacle contact, -1 before
ACC_OBSTACLE_STEPS = 3  # steps with a module-obstacle contact
ACC_MODULE_STEPS = 4  # steps with an overlap of modules not docked together
ACC_ASSEMBLED_STEPS = 5  # steps fully assembled
ACC_DOCKED_SUM = 6  # sum over steps of docked aux / (N-1)
ACC_PATH = 7  # distance flown by all modules until the first reach
ACC_SPLITS = 8  # steps at which at least one docked aux was released
ACC_MERGES = 9  # steps at which at least one aux docked
ACC_CONFLICT_SUM = 10  # sum of the command spread inside the combination
ACC_CONFLICT_STEPS = 11  # steps with at least two members in the combination
ACC_MODULE_DEEP_STEPS = 12  # steps on which two modules not docked together overlap deeper than the tolerance
ACC_MODULE_DEPTH = 13  # summed penetration depth of modules not docked together, over pairs and steps
N_ACC = 14

#: the module-contact tolerance, as a fraction of r_u: two modules not docked
#: together are in contact on a step when they overlap deeper than this (centres
#: closer than ``(2 - MODULE_CONTACT_DEPTH) r_u``); shallower overlaps are grazes
#: (docs/results.md, "Module contact by depth"). A measure, not part of the model.
MODULE_CONTACT_DEPTH = 0.2

# --- flags written by the step kernel (int8 per env) ------------------------------
FLAG_TERMINATED = 0
FLAG_TRUNCATED = 1
FLAG_OBSTACLE_CONTACT = 2
FLAG_MODULE_CONTACT = 3
N_FLAGS = 4


class KernelParams(NamedTuple):
    """Scalars of the model in the form the kernels take (see SimConfig)."""

    n: int
    r_u: float
    r_o: float
    sigma: float
    lam1: float
    lam2: float
    lam3: float
    w_dr: float
    w_pr: float
    w_or_aux: float
    w_goal: float
    w_or_leader: float
    dr_assignment: bool
    pr_near_leader: bool
    leader_pays: bool
    aux_step: float
    leader_step: float
    lone_step: float
    hard: bool
    slide: bool
    contact_tol: float
    switch_on: bool
    cosine: bool
    dock_dist: float
    release_dist: float
    dock_cos: float
    release_cos: float
    hover_eps: float
    dock_tol: float
    conflict_gain: float
    magnet_hold: float
    goal_tol: float
    max_steps: int
    terminate_on_collision: bool
    tail_window: int
    arena_lo: float
    arena_hi: float
    aux_goal_weight: float
    contact_penalty: float
    leader_dr_weight: float
    gap_penalty: float
    gap_whole: bool
    apart_penalty: float
    contact_depth: float
    levers: bool  # pays_levers(cfg): the step adds extras_env to the rewards
    geodesic: bool  # goal_distance == "geodesic"
    path_bound: bool  # slot_distance == "path_bound"
    grid_n: int  # the goal fields' cells per side (geodesic.grid_cells)
    grid_h: float  # and their size


def kernel_params(cfg: SimConfig) -> KernelParams:
    """Returns the kernels' view of a config."""
    grid_n, grid_h = grid_cells()
    return KernelParams(
        n=cfg.n_modules,
        r_u=float(cfg.module_radius),
        r_o=float(cfg.obstacle_radius),
        sigma=float(cfg.sigma),
        lam1=float(cfg.lambda1),
        lam2=float(cfg.lambda2),
        lam3=float(cfg.lambda3),
        w_dr=float(cfg.w_dr),
        w_pr=float(cfg.w_pr),
        w_or_aux=float(cfg.w_or_aux),
        w_goal=float(cfg.w_goal),
        w_or_leader=float(cfg.w_or_leader),
        dr_assignment=cfg.dr_mode == "assignment",
        pr_near_leader=cfg.pr_cancel == "near_leader",
        leader_pays=bool(cfg.leader_pays_combination),
        aux_step=float(cfg.aux_step),
        leader_step=float(cfg.leader_step),
        lone_step=float(cfg.lone_leader_step),
        hard=bool(cfg.hard_obstacles),
        slide=bool(cfg.contact_slide) and bool(cfg.hard_obstacles),
        contact_tol=float(cfg.contact_tol),
        switch_on=bool(cfg.leader_switch),
        cosine=cfg.switch_rule == "cosine",
        dock_dist=float(cfg.dock_distance),
        release_dist=float(cfg.release_distance),
        dock_cos=float(cfg.k),
        release_cos=float(cfg.release_cosine),
        hover_eps=float(cfg.hover_eps),
        dock_tol=float(cfg.dock_tolerance),
        conflict_gain=float(cfg.conflict_gain),
        magnet_hold=float(cfg.magnet_hold),
        goal_tol=float(cfg.goal_tolerance),
        max_steps=int(cfg.max_steps),
        terminate_on_collision=bool(cfg.terminate_on_collision),
        tail_window=int(cfg.tail_window),
        arena_lo=-1.0 + float(cfg.module_radius),
        arena_hi=1.0 - float(cfg.module_radius),
        aux_goal_weight=float(cfg.aux_goal_weight),
        leader_dr_weight=float(cfg.leader_dr_weight),
        contact_penalty=float(cfg.contact_penalty),
        gap_penalty=float(cfg.gap_penalty),
        gap_whole=cfg.gap_penalty_scope == "whole",
        apart_penalty=float(cfg.apart_penalty),
        contact_depth=MODULE_CONTACT_DEPTH * float(cfg.module_radius),
        levers=pays_levers(cfg),
        geodesic=cfg.goal_distance == "geodesic",
        path_bound=cfg.slot_distance == "path_bound",
        grid_n=grid_n,
        grid_h=float(grid_h),
    )


def pays_levers(cfg: SimConfig) -> bool:
    """Returns whether ``goal_distance``, ``aux_goal_weight``, ``slot_distance``,
    ``contact_penalty``, ``gap_penalty`` or ``apart_penalty`` change the rewards of
    :func:`combine_env` (what :func:`extras_env` adds; ``leader_dr_weight`` with the
    straight dr is paid by :func:`combine_env` itself)."""
    return (cfg.goal_distance != "euclidean" or cfg.aux_goal_weight > 0 or cfg.contact_penalty > 0
            or cfg.slot_distance != "euclidean" or cfg.gap_penalty > 0 or cfg.apart_penalty > 0)


def model_arrays(cfg: SimConfig) -> tuple[np.ndarray, np.ndarray]:
    """Returns the slot offsets ``(N-1, 2)`` and the table of all aux-to-slot permutations
    ``(P, N-1)`` used by the assignment form of dr."""
    offsets = slot_offsets(cfg.formation, cfg.module_radius)
    perms = np.array(list(itertools.permutations(range(cfg.n_aux))), dtype=np.int64)
    return offsets, perms


_JIT = dict(cache=True)
#: the stages of the step (one numba function each, for the reader) are inlined into
#: :func:`_step_one` at numba's IR level: as calls they made a step of 64 envs 25 %
#: slower (each call passes its arrays' structs and counts their references).
#: ``_step_one`` itself stays a call: inlined into the ``prange`` loop of
#: ``_step_parallel`` it gave other numbers than the serial kernel (numba 0.68)
_STAGE = dict(inline="always", **_JIT)


# ----------------------------------------------------------------------------------
# small helpers
# ----------------------------------------------------------------------------------
@nb.njit(inline="always", **_JIT)
def _clip0(x):
    """Returns ``max(x, 0)``."""
    return x if x > 0.0 else 0.0


@nb.njit(inline="always", **_JIT)
def _dist(ax, ay, bx, by):
    """Returns the distance of ``(ax, ay)`` and ``(bx, by)``."""
    return math.sqrt((ax - bx) ** 2 + (ay - by) ** 2)


@nb.njit(**_JIT)
def _similar(ax, ay, bx, by, cosine, dist_thr, cos_thr, hover_eps):
    """Returns whether command a passes the switch's obey test against the leader's
    command b."""
    if not cosine:
        return _dist(ax, ay, bx, by) <= dist_thr
    na = math.sqrt(ax * ax + ay * ay)
    nb_ = math.sqrt(bx * bx + by * by)
    a_hover = na < hover_eps
    b_hover = nb_ < hover_eps
    if a_hover and b_hover:
        return True
    if a_hover or b_hover:
        return False
    return (ax * bx + ay * by) / (na * nb_) > cos_thr


@nb.njit(**_JIT)
def stays_docked(cmd, lead, p, out):
    """The switch's stay-docked test (:func:`_similar` with the release thresholds) of
    docked aux commands ``cmd (M, 2)`` against their leaders' ``lead (M, 2)``, both
    norm-clipped, into ``out (M,)`` bool; returns ``out``."""
    for m in range(cmd.shape[0]):
        out[m] = _similar(cmd[m, 0], cmd[m, 1], lead[m, 0], lead[m, 1], p.cosine, p.release_dist,
                          p.release_cos, p.hover_eps)
    return out


@nb.njit(**_JIT)
def _arena_fraction(px, py, dx, dy, p):
    """Returns the largest t in [0, 1] such that p + t·d keeps the module inside the arena."""
    t = 1.0
    if dx > 0.0:
        t = min(t, (p.arena_hi - px) / dx)
    elif dx < 0.0:
        t = min(t, (p.arena_lo - px) / dx)
    if dy > 0.0:
        t = min(t, (p.arena_hi - py) / dy)
    elif dy < 0.0:
        t = min(t, (p.arena_lo - py) / dy)
    return t if t > 0.0 else 0.0


@nb.njit(**_JIT)
def _tangent(qx, qy, rx, ry, obstacles, p):
    """``contact_slide``: returns the displacement ``r`` of a module at ``q`` without its
    components into every cylinder it touches and into the arena edge it is on."""
    rc = p.r_o + p.r_u + p.contact_tol
    for k in range(obstacles.shape[0]):
        nx = qx - obstacles[k, 0]
        ny = qy - obstacles[k, 1]
        d2 = nx * nx + ny * ny
        if d2 > rc * rc or d2 == 0.0:
            continue
        d = math.sqrt(d2)
        nx /= d
        ny /= d
        dot = rx * nx + ry * ny
        if dot < 0.0:
            rx -= dot * nx
            ry -= dot * ny
    eps = p.contact_tol
    if (qx >= p.arena_hi - eps and rx > 0.0) or (qx <= p.arena_lo + eps and rx < 0.0):
        rx = 0.0
    if (qy >= p.arena_hi - eps and ry > 0.0) or (qy <= p.arena_lo + eps and ry < 0.0):
        ry = 0.0
    return rx, ry


@nb.njit(**_JIT)
def _move_fraction(px, py, dx, dy, obstacles, p):
    """Returns the largest t in [0, 1] such that p + t·d keeps the module inside the
    arena and (hard obstacles) no closer than r_o + r_u to any obstacle centre."""
    t = _arena_fraction(px, py, dx, dy, p)
    if not p.hard:
        return t
    rr = (p.r_o + p.r_u) ** 2
    a = dx * dx + dy * dy
    if a == 0.0:
        return t
    for k in range(obstacles.shape[0]):
        cx = px - obstacles[k, 0]
        cy = py - obstacles[k, 1]
        b = cx * dx + cy * dy
        if b >= 0.0:  # moving away from (or tangent to) this obstacle
            continue
        c = cx * cx + cy * cy - rr
        if c <= 0.0:  # already touching and moving inward
            return 0.0
        disc = b * b - a * c
        if disc <= 0.0:
            continue
        t0 = (-b - math.sqrt(disc)) / a
        if t0 < t:
            t = t0
    return t if t > 0.0 else 0.0


@nb.njit(**_JIT)
def _move_combination(pos, slot_of, dx, dy, obstacles, offsets, p):
    """Move the leader and its docked members rigidly by the largest fraction of
    ``d`` that every member can take (:func:`_move_fraction`); returns it."""
    t = _move_fraction(pos[0, 0], pos[0, 1], dx, dy, obstacles, p)
    for i in range(slot_of.shape[0]):
        if slot_of[i] >= 0:
            ti = _move_fraction(pos[i + 1, 0], pos[i + 1, 1], dx, dy, obstacles, p)
            if ti < t:
                t = ti
    pos[0, 0] += t * dx
    pos[0, 1] += t * dy
    for i in range(slot_of.shape[0]):
        f = slot_of[i]
        if f >= 0:
            pos[i + 1, 0] = pos[0, 0] + offsets[f, 0]
            pos[i + 1, 1] = pos[0, 1] + offsets[f, 1]
    return t


@nb.njit(**_JIT)
def _cut_by_cylinder(pos, slot_of, dx, dy, obstacles, p):
    """Returns whether a cylinder (not the arena edge) cuts the combination's move ``d`` short."""
    for m in range(pos.shape[0]):
        if m == 0 or slot_of[m - 1] >= 0:
            if _move_fraction(pos[m, 0], pos[m, 1], dx, dy, obstacles, p) < _arena_fraction(
                    pos[m, 0], pos[m, 1], dx, dy, p):
                return True
    return False


@nb.njit(**_JIT)
def _slot_valid(sx, sy, obstacles, p):
    """Returns whether a slot can take a module: inside the arena and (hard obstacles)
    clear of contact with every cylinder, so that a docking snap never creates a contact."""
    if sx < p.arena_lo or sx > p.arena_hi or sy < p.arena_lo or sy > p.arena_hi:
        return False
    if p.hard:
        r_c2 = (p.r_o + p.r_u + p.contact_tol) ** 2
        for k in range(obstacles.shape[0]):
            if (sx - obstacles[k, 0]) ** 2 + (sy - obstacles[k, 1]) ** 2 <= r_c2:
                return False
    return True


# ----------------------------------------------------------------------------------
# rewards (DESIGN §2), all of them: the terms, their weights, the levers; what the step
# pays is pay_env
# ----------------------------------------------------------------------------------
@nb.njit(**_JIT)
def dr_of(dmat, perms, assignment):
    """Returns dr from the aux-to-slot distances ``dmat[i, f]``: the minimum over the
    one-to-one assignments ``perms`` (``assignment``), else the literal
    Σ_slots min_aux."""
    n_aux = dmat.shape[0]
    if assignment:
        best = np.inf
        for q in range(perms.shape[0]):
            s = 0.0
            for i in range(n_aux):
                s += dmat[i, perms[q, i]]
            if s < best:
                best = s
        return best
    dr = 0.0
    for f in range(n_aux):
        m = np.inf
        for i in range(n_aux):
            if dmat[i, f] < m:
                m = dmat[i, f]
        dr += m
    return dr


@nb.njit(**_JIT)
def dr_batch(dmat, perms, assignment, out):
    """:func:`dr_of` of every env's ``dmat (E, N-1, N-1)`` into ``out (E,)``; returns ``out``."""
    for e in range(dmat.shape[0]):
        out[e] = dr_of(dmat[e], perms, assignment)
    return out


@nb.njit(**_JIT)
def terms_env(pos, slot_of, obstacles, goal, offsets, perms, p, or_out, pr_out, dmat):
    """Raw reward terms of one env.

    Writes ``or_out[m]`` (each module's own obstacle term, leader first) and
    ``pr_out[i]`` (aux i's pseudo-collision term); returns ``(dr, goal_dist)``.
    ``dmat (N-1, N-1)`` is scratch for the aux-to-slot distances.
    """
    n = pos.shape[0]
    n_aux = n - 1
    r_ob = p.r_o + p.r_u + p.sigma
    for m in range(n):
        s = 0.0
        for k in range(obstacles.shape[0]):
            d2 = (pos[m, 0] - obstacles[k, 0]) ** 2 + (pos[m, 1] - obstacles[k, 1]) ** 2
            if d2 < r_ob * r_ob:  # only then is the term non-zero
                s += r_ob - math.sqrt(d2)
        or_out[m] = s
    lx = pos[0, 0]
    ly = pos[0, 1]
    # dr from the aux-to-slot distances dmat[i, f]
    for i in range(n_aux):
        for f in range(n_aux):
            dmat[i, f] = _dist(pos[i + 1, 0], pos[i + 1, 1], lx + offsets[f, 0], ly + offsets[f, 1])
    dr = dr_of(dmat, perms, p.dr_assignment)
    # pr: pseudo-collision
    r_pc = 2.0 * p.r_u + p.sigma
    r_near = 4.0 * p.r_u + p.sigma
    for i in range(n_aux):
        xi = pos[i + 1, 0]
        yi = pos[i + 1, 1]
        d_lead = _dist(xi, yi, lx, ly)
        s = 0.0
        if p.pr_near_leader:
            if d_lead > r_near:
                for j in range(n_aux):
                    if j != i:
                        s += _clip0(r_pc - _dist(xi, yi, pos[j + 1, 0], pos[j + 1, 1]))
        else:
            for j in range(n_aux):
                if j != i and not (slot_of[i] >= 0 and slot_of[j] >= 0):
                    s += _clip0(r_pc - _dist(xi, yi, pos[j + 1, 0], pos[j + 1, 1]))
            if slot_of[i] < 0:
                s += _clip0(2.0 * p.r_u - d_lead)
        pr_out[i] = s
    return dr, _dist(lx, ly, goal[0], goal[1])


@nb.njit(**_JIT)
def combine_env(dr, goal_dist, or_mod, pr, slot_of, p, rew_out):
    """Weighted rewards of one env from its raw terms (eqs. 7-8, corrected), computed in
    float64 and stored into ``rew_out (N,)`` (float32 in the step: rounded there);
    returns nothing."""
    n_aux = slot_of.shape[0]
    comb = 0.0
    if p.leader_pays:
        for i in range(n_aux):
            if slot_of[i] >= 0:
                comb += or_mod[i + 1]
    rew_out[0] = -(p.lam1 * (p.w_goal * goal_dist + p.leader_dr_weight * dr)
                   + p.lam3 * p.w_or_leader * (or_mod[0] + comb))
    for i in range(n_aux):
        rew_out[i + 1] = -(
            p.lam1 * p.w_dr * dr + p.lam2 * p.w_pr * pr[i] + p.lam3 * p.w_or_aux * or_mod[i + 1]
        )


@nb.njit(**_JIT)
def _formation_extent(offsets, ux, uy, r_u):
    """Returns the whole formation's extent along the unit direction ``(ux, uy)``: its
    discs' span, the leader at the origin and the aux at their slots."""
    lo = 0.0
    hi = 0.0
    for f in range(offsets.shape[0]):
        s = offsets[f, 0] * ux + offsets[f, 1] * uy
        lo = min(lo, s)
        hi = max(hi, s)
    return hi - lo + 2.0 * r_u


@nb.njit(**_JIT)
def gap_reach2(offsets, r_u, r_o):
    """Returns the squared distance beyond which a cylinder cannot bound a throat around
    a point: a narrow pair's centres are at most the formation's widest extent
    (2 max|offset| + 2 r_u) plus 2 r_o apart."""
    far = 0.0
    for f in range(offsets.shape[0]):
        far = max(far, math.sqrt(offsets[f, 0] ** 2 + offsets[f, 1] ** 2))
    return (2.0 * far + 2.0 * r_u + 2.0 * r_o) ** 2


@nb.njit(**_JIT)
def in_narrow_gap(x, y, obstacles, offsets, r_u, r_o, reach2):
    """Returns whether a module centred at ``(x, y)`` is in the throat of a gap the whole
    formation does not fit: between two cylinders (its projection strictly inside
    the segment of their centres, within ``r_u`` of it) whose surface-to-surface gap
    is narrower than the formation's extent along that segment (``gap_penalty``;
    ``reach2``: :func:`gap_reach2`)."""
    kk = obstacles.shape[0]
    for a in range(kk):
        ax = obstacles[a, 0]
        ay = obstacles[a, 1]
        if (x - ax) ** 2 + (y - ay) ** 2 > reach2:
            continue
        for b in range(a + 1, kk):
            bx = obstacles[b, 0] - ax
            by = obstacles[b, 1] - ay
            if (x - obstacles[b, 0]) ** 2 + (y - obstacles[b, 1]) ** 2 > reach2:
                continue
            d = math.sqrt(bx * bx + by * by)
            if d <= 0.0 or d - 2.0 * r_o >= _formation_extent(offsets, bx / d, by / d, r_u):
                continue
            along = ((x - ax) * bx + (y - ay) * by) / (d * d)
            if along <= 0.0 or along >= 1.0:
                continue
            if abs((x - ax) * by - (y - ay) * bx) / d < r_u:
                return True
    return False


@nb.njit(**_JIT)
def _penalties(pos, slot_of, obstacles, offsets, p, out):
    """Subtract ``contact_penalty``, ``gap_penalty`` and ``apart_penalty`` (those that
    are on, in this order) from one env's ``out (N,)``; returns nothing."""
    n = pos.shape[0]
    if p.contact_penalty > 0.0:
        rc2 = (p.r_o + p.r_u + p.contact_tol) ** 2
        for m in range(n):
            touch = False
            for k in range(obstacles.shape[0]):
                dx = pos[m, 0] - obstacles[k, 0]
                dy = pos[m, 1] - obstacles[k, 1]
                if dx * dx + dy * dy <= rc2:
                    touch = True
                    break
            if touch:
                out[m] -= p.contact_penalty
                if m > 0 and p.leader_pays and slot_of[m - 1] >= 0:
                    out[0] -= p.contact_penalty
    combined = False  # some aux docked (the leader heads a combination)
    whole = True  # every aux docked
    for m in range(1, n):
        combined = combined or slot_of[m - 1] >= 0
        whole = whole and slot_of[m - 1] >= 0
    if p.gap_penalty > 0.0:
        reach2 = gap_reach2(offsets, p.r_u, p.r_o)
        for m in range(n):
            if p.gap_whole:  # only the whole formation pays
                docked = whole
            else:
                docked = combined if m == 0 else slot_of[m - 1] >= 0
            if docked and in_narrow_gap(pos[m, 0], pos[m, 1], obstacles, offsets, p.r_u, p.r_o, reach2):
                out[m] -= p.gap_penalty
                if m > 0 and p.leader_pays:
                    out[0] -= p.gap_penalty
    if p.apart_penalty > 0.0 and not whole:  # every agent pays
        for m in range(n):
            out[m] -= p.apart_penalty


@nb.njit(**_JIT)
def _path_dr(field, pos, goal, obstacles, offsets, perms, p):
    """Returns ``(path, straight)``: one env's dr with ``slot_distance`` ``"path_bound"``
    (its goal ``field (n·n,)``, :func:`~rruav_bench.sim.geodesic.slot_path_env`) and
    the straight dr of the same pass."""
    na = pos.shape[0] - 1
    dmat = np.empty((na, na))
    straight = np.empty((na, na))
    slot_path_env(field, pos, goal, obstacles, offsets, p.r_o + p.r_u, p.grid_n, p.grid_h, dmat, straight,
                  np.empty(2), np.empty(na))
    return dr_of(dmat, perms, p.dr_assignment), dr_of(straight, perms, p.dr_assignment)


@nb.njit(**_JIT)
def extras_env(pos, slot_of, obstacles, goal, field, offsets, perms, p, out):
    """What the reward levers add to one env's :func:`combine_env` rewards (which pay
    the Euclidean goal distance and the straight dr), into ``out (N,)`` float64, in
    this order: ``goal_distance`` (the leader's goal term at the distance it measures)
    and ``aux_goal_weight``, the penalties (:func:`_penalties`), then ``slot_distance``
    ``"path_bound"`` (the aux's dr term and, with ``leader_dr_weight``, the leader's).
    ``field (n·n,)``: the env's goal field where the model uses one.

    Returns the leader's goal distance as ``goal_distance`` measures it."""
    n = pos.shape[0]
    euclid = _dist(pos[0, 0], pos[0, 1], goal[0], goal[1])
    used = euclid
    if p.geodesic:
        used = path_length(field, pos[0], goal, obstacles, p.r_o + p.r_u, p.grid_n, p.grid_h)
    out[0] = p.lam1 * p.w_goal * (euclid - used)
    for m in range(1, n):
        out[m] = -p.lam1 * p.aux_goal_weight * used
    _penalties(pos, slot_of, obstacles, offsets, p, out)
    if p.path_bound:
        path, straight = _path_dr(field, pos, goal, obstacles, offsets, perms, p)
        for m in range(1, n):
            out[m] -= p.lam1 * p.w_dr * (path - straight)
        out[0] -= p.lam1 * p.leader_dr_weight * (path - straight)
    return used


@nb.njit(**_JIT)
def extras_batch(pos, slot_of, obstacles, goal, fields, offsets, perms, p, out, used):
    """:func:`extras_env` of every env: ``out (E, N)`` and the leader's goal distances
    ``used (E,)`` (``fields (E, n·n)``, or ``(E, 0)`` where the model uses none);
    returns nothing."""
    for e in range(pos.shape[0]):
        used[e] = extras_env(pos[e], slot_of[e], obstacles[e], goal[e], fields[e], offsets, perms, p, out[e])


@nb.njit(**_STAGE)
def pay_env(pos, slot_of, obstacles, goal, field, offsets, perms, p, or_mod, pr, dmat, rew, ret):
    """Stage 5, the rewards of one env's new state: what the step pays, into ``rew (N,)``
    float32, added to the returns ``ret (N,)`` float64. Scratch: ``or_mod (N,)``,
    ``pr (N-1,)``, ``dmat (N-1, N-1)``; ``field (n·n,)``: the goal field where the model
    uses one.

    The order of operations, on which the recorded numbers depend:

    1. the raw terms (:func:`terms_env`) and their weighted sum (:func:`combine_env`)
       in float64, rounded to float32 into ``rew``; the returns add it;
    2. with a lever on (:func:`pays_levers`), what the levers add
       (:func:`extras_env`) in float64, rounded to float32 on its own and added to
       ``rew`` in float32; the returns add the difference of the two float32 rewards
       (computed in float64), so that they sum the rewards paid.

    Returns the leader's Euclidean goal distance (the reach test's)."""
    dr, goal_dist = terms_env(pos, slot_of, obstacles, goal, offsets, perms, p, or_mod, pr, dmat)
    combine_env(dr, goal_dist, or_mod, pr, slot_of, p, rew)
    n = pos.shape[0]
    for m in range(n):
        ret[m] += rew[m]
    if p.levers:
        extra = np.empty(n)
        extras_env(pos, slot_of, obstacles, goal, field, offsets, perms, p, extra)
        for m in range(n):
            paid = rew[m]
            rew[m] = paid + np.float32(extra[m])
            ret[m] += np.float64(rew[m]) - np.float64(paid)
    return goal_dist


@nb.njit(**_JIT)
def rewards_batch(pos, slot_of, obstacles, goal, offsets, perms, p, rew, dr, goal_dist, or_mod, pr, dmat):
    """Rewards ``rew (E, N)`` without the levers, and terms, of every env, in float64
    (pure: reads state only; :func:`~rruav_bench.sim.rewards.rewards` adds the levers
    in float64 and rounds once, the step rounds the two parts apiece,
    :func:`pay_env`); returns nothing."""
    for e in range(pos.shape[0]):
        d, g = terms_env(
            pos[e], slot_of[e], obstacles[e], goal[e], offsets, perms, p, or_mod[e], pr[e], dmat[e]
        )
        dr[e] = d
        goal_dist[e] = g
        combine_env(d, g, or_mod[e], pr[e], slot_of[e], p, rew[e])


# ----------------------------------------------------------------------------------
# observations (DESIGN §3)
# ----------------------------------------------------------------------------------
@nb.njit(**_JIT)
def obs_env(pos, vel, obstacles, goal, offsets, lead_out, aux_out):
    """The leader observation ``(2+4N+2K+2,)`` into ``lead_out`` and the aux observations
    ``(N-1, 2+4N+2K+2(N-1))`` into ``aux_out`` of one env, float32; returns nothing."""
    n = pos.shape[0]
    kk = obstacles.shape[0]
    lx = pos[0, 0]
    ly = pos[0, 1]
    for a in range(n):  # a = observing module (0: leader)
        out = lead_out if a == 0 else aux_out[a - 1]
        ax = pos[a, 0]
        ay = pos[a, 1]
        out[0] = vel[a, 0]
        out[1] = vel[a, 1]
        c = 2
        for j in range(n):
            out[c] = ax - pos[j, 0]
            out[c + 1] = ay - pos[j, 1]
            out[c + 2] = vel[j, 0]
            out[c + 3] = vel[j, 1]
            c += 4
        for k in range(kk):
            out[c] = ax - obstacles[k, 0]
            out[c + 1] = ay - obstacles[k, 1]
            c += 2
        if a == 0:
            out[c] = ax - goal[0]
            out[c + 1] = ay - goal[1]
        else:
            for f in range(offsets.shape[0]):
                out[c] = ax - (lx + offsets[f, 0])
                out[c + 1] = ay - (ly + offsets[f, 1])
                c += 2


@nb.njit(**_JIT)
def obs_batch(pos, vel, obstacles, goal, offsets, lead_obs, aux_obs):
    """:func:`obs_env` of every env; returns nothing."""
    for e in range(pos.shape[0]):
        obs_env(pos[e], vel[e], obstacles[e], goal[e], offsets, lead_obs[e], aux_obs[e])


@nb.njit(**_JIT)
def obs_rows(rows, pos, vel, obstacles, goal, offsets, lead_obs, aux_obs):
    """:func:`obs_env` of the envs listed in ``rows`` only (after a partial reset);
    returns nothing."""
    for r in range(rows.shape[0]):
        e = rows[r]
        obs_env(pos[e], vel[e], obstacles[e], goal[e], offsets, lead_obs[e], aux_obs[e])


# ----------------------------------------------------------------------------------
# collisions
# ----------------------------------------------------------------------------------
@nb.njit(**_JIT)
def contacts_env(pos, slot_of, obstacles, p):
    """Returns the contacts of one env's state: ``(obstacle, module, deep, depth)``.

    ``obstacle``: a module touches a cylinder. For every pair of modules not
    docked together whose centres are closer than ``2 r_u - contact_tol``, the
    overlap ``2 r_u - distance`` is that pair's penetration depth: ``module``
    says some pair overlaps at all, ``deep`` that some pair overlaps deeper than
    ``p.contact_depth`` (a graze does not count), ``depth`` is the sum over the pairs.
    """
    n = pos.shape[0]
    r_c2 = (p.r_o + p.r_u + p.contact_tol) ** 2
    obstacle = False
    for m in range(n):
        for k in range(obstacles.shape[0]):
            if (pos[m, 0] - obstacles[k, 0]) ** 2 + (pos[m, 1] - obstacles[k, 1]) ** 2 <= r_c2:
                obstacle = True
    r_m2 = (2.0 * p.r_u - p.contact_tol) ** 2
    module = False
    deep = False
    depth = 0.0
    for a in range(n):
        for b in range(a + 1, n):
            together = slot_of[b - 1] >= 0 and (a == 0 or slot_of[a - 1] >= 0)
            d2 = (pos[a, 0] - pos[b, 0]) ** 2 + (pos[a, 1] - pos[b, 1]) ** 2
            if not together and d2 < r_m2:
                module = True
                overlap = 2.0 * p.r_u - math.sqrt(d2)
                depth += overlap
                if overlap > p.contact_depth:
                    deep = True
    return obstacle, module, deep, depth


@nb.njit(inline="always", **_JIT)
def _member_mean(cmd, slot_of, lead_x, lead_y):
    """Returns ``(mx, my, count)``: the mean command of the leader (``lead_x, lead_y``)
    and the docked aux, and their number."""
    mx = lead_x
    my = lead_y
    cnt = 1
    for i in range(slot_of.shape[0]):
        if slot_of[i] >= 0:
            mx += cmd[i + 1, 0]
            my += cmd[i + 1, 1]
            cnt += 1
    return mx / cnt, my / cnt, cnt


# ----------------------------------------------------------------------------------
# one step: the stages of DESIGN §1 on one env, in place
# ----------------------------------------------------------------------------------
@nb.njit(**_STAGE)
def _clip_commands(action, cmd):
    """The commands ``action (N, 2)`` with each norm clipped to 1, into ``cmd (N, 2)``;
    returns nothing."""
    for m in range(action.shape[0]):
        ax = action[m, 0]
        ay = action[m, 1]
        nrm = math.sqrt(ax * ax + ay * ay)
        s = 1.0 / nrm if nrm > 1.0 else 1.0
        cmd[m, 0] = ax * s
        cmd[m, 1] = ay * s


@nb.njit(**_STAGE)
def _switch(cmd, slot_of, armed, p):
    """Stage 1, the switch (``leader_switch``) or the magnets (switch off): the docked aux
    that leave the combination, in place in ``slot_of``. Switch on, an aux whose command
    fails the stay-docked test against the leader's (:func:`_similar`, release
    thresholds); off, one whose command is farther than ``magnet_hold`` from the
    members' mean command, and it is disarmed (``armed``): it cannot dock again until
    it is clear of every slot (:func:`_rearm`), else it would be snapped straight back
    (docs/model.md). Returns whether any aux was released."""
    lead_x = cmd[0, 0]
    lead_y = cmd[0, 1]
    released = False
    if p.switch_on:
        for i in range(slot_of.shape[0]):
            if slot_of[i] >= 0 and not _similar(
                cmd[i + 1, 0], cmd[i + 1, 1], lead_x, lead_y, p.cosine, p.release_dist, p.release_cos,
                p.hover_eps,
            ):
                slot_of[i] = -1
                released = True
    else:
        mx, my, _ = _member_mean(cmd, slot_of, lead_x, lead_y)
        for i in range(slot_of.shape[0]):
            if slot_of[i] >= 0 and _dist(cmd[i + 1, 0], cmd[i + 1, 1], mx, my) > p.magnet_hold:
                slot_of[i] = -1
                armed[i] = False
                released = True
    return released


@nb.njit(**_STAGE)
def _command(cmd, slot_of, noise, p):
    """Stage 2, the executed command of the combination (the leader and the aux still
    docked), at the speed of its size (``lone_leader_speed_ratio``; every size at
    ``leader_step`` without it): switch on, the leader's command; off, the members'
    mean command plus a disturbance of std ``conflict_gain · spread · aux_step`` per
    axis (``noise (2,)``: standard normal draws).

    Returns ``(dx, dy, members, spread)``: the combination's displacement, its number
    of members (leader included) and the RMS spread of their commands."""
    n_aux = slot_of.shape[0]
    lead_x = cmd[0, 0]
    lead_y = cmd[0, 1]
    mx, my, cnt = _member_mean(cmd, slot_of, lead_x, lead_y)
    var = (lead_x - mx) ** 2 + (lead_y - my) ** 2
    for i in range(n_aux):
        if slot_of[i] >= 0:
            var += (cmd[i + 1, 0] - mx) ** 2 + (cmd[i + 1, 1] - my) ** 2
    spread = math.sqrt(var / cnt)
    step = p.lone_step + (p.leader_step - p.lone_step) * (cnt - 1) / n_aux
    if p.switch_on:
        return step * lead_x, step * lead_y, cnt, spread
    sd = p.conflict_gain * spread * p.aux_step
    return step * mx + sd * noise[0], step * my + sd * noise[1], cnt, spread


@nb.njit(**_STAGE)
def _fly_combination(pos, slot_of, dx, dy, obstacles, offsets, p):
    """Move the combination rigidly by ``(dx, dy)``, as far as every member can go
    (:func:`_move_combination`); with ``contact_slide`` the rest of the move goes on
    along the contacts (:func:`_tangent`, once). Returns whether a cylinder cut the
    move short (``contact_slide`` only; false without it)."""
    touched = False
    if p.slide:
        touched = _cut_by_cylinder(pos, slot_of, dx, dy, obstacles, p)
    t = _move_combination(pos, slot_of, dx, dy, obstacles, offsets, p)
    if p.slide and t < 1.0:
        rx, ry = (1.0 - t) * dx, (1.0 - t) * dy
        rx, ry = _tangent(pos[0, 0], pos[0, 1], rx, ry, obstacles, p)
        for i in range(slot_of.shape[0]):
            if slot_of[i] >= 0:
                rx, ry = _tangent(pos[i + 1, 0], pos[i + 1, 1], rx, ry, obstacles, p)
        _move_combination(pos, slot_of, rx, ry, obstacles, offsets, p)
    return touched


@nb.njit(**_STAGE)
def _fly_free(pos, slot_of, cmd, obstacles, p):
    """Move each free aux by ``aux_step`` times its command, as far as it can go
    (:func:`_move_fraction`); with ``contact_slide`` the rest goes on along the contact.
    Returns whether a cylinder (not the arena edge) cut one of these moves short
    (``contact_slide`` only; false without it)."""
    touched = False
    for i in range(slot_of.shape[0]):
        if slot_of[i] < 0:
            ax = p.aux_step * cmd[i + 1, 0]
            ay = p.aux_step * cmd[i + 1, 1]
            ti = _move_fraction(pos[i + 1, 0], pos[i + 1, 1], ax, ay, obstacles, p)
            if p.slide and ti < 1.0:
                touched = touched or ti < _arena_fraction(pos[i + 1, 0], pos[i + 1, 1], ax, ay, p)
            pos[i + 1, 0] += ti * ax
            pos[i + 1, 1] += ti * ay
            if p.slide and ti < 1.0:
                rx, ry = (1.0 - ti) * ax, (1.0 - ti) * ay
                rx, ry = _tangent(pos[i + 1, 0], pos[i + 1, 1], rx, ry, obstacles, p)
                t2 = _move_fraction(pos[i + 1, 0], pos[i + 1, 1], rx, ry, obstacles, p)
                pos[i + 1, 0] += t2 * rx
                pos[i + 1, 1] += t2 * ry
    return touched


@nb.njit(**_STAGE)
def _move(pos, vel, old, slot_of, cmd, dx, dy, obstacles, offsets, p):
    """Stage 3, the move with hard obstacles and walls: the combination as a whole by
    ``(dx, dy)`` (:func:`_fly_combination`), then each free aux (:func:`_fly_free`);
    the positions before it into ``old (N, 2)``, the observed velocities (the move
    over ``aux_step``) into ``vel (N, 2)``. Returns whether a cylinder cut a move short
    (``contact_slide``: that module touched it, wherever the slide ends)."""
    n = pos.shape[0]
    for m in range(n):
        old[m, 0] = pos[m, 0]
        old[m, 1] = pos[m, 1]
    touched = _fly_combination(pos, slot_of, dx, dy, obstacles, offsets, p)
    touched_free = _fly_free(pos, slot_of, cmd, obstacles, p)
    for m in range(n):
        vel[m, 0] = (pos[m, 0] - old[m, 0]) / p.aux_step
        vel[m, 1] = (pos[m, 1] - old[m, 1]) / p.aux_step
    return touched or touched_free


@nb.njit(**_STAGE)
def _closest_capture(pos, slot_of, armed, cmd, obstacles, offsets, p):
    """The free armed aux and the free slot of :func:`_dock`'s next snap: the closest
    pair within ``dock_tolerance`` whose slot is valid (:func:`_slot_valid`), the aux
    passing the docking test against the leader's command when the switch is on; ties
    go to the lowest aux, then the lowest slot. Returns ``(aux, slot)``, ``(-1, -1)``
    when there is none."""
    n_aux = slot_of.shape[0]
    best_d = np.inf
    best_i = -1
    best_f = -1
    for i in range(n_aux):
        if slot_of[i] >= 0 or not armed[i]:
            continue
        if p.switch_on and not _similar(
            cmd[i + 1, 0], cmd[i + 1, 1], cmd[0, 0], cmd[0, 1], p.cosine, p.dock_dist, p.dock_cos,
            p.hover_eps,
        ):
            continue
        for f in range(n_aux):
            taken = False
            for j in range(n_aux):
                if slot_of[j] == f:
                    taken = True
            if taken:
                continue
            sx = pos[0, 0] + offsets[f, 0]
            sy = pos[0, 1] + offsets[f, 1]
            d = _dist(pos[i + 1, 0], pos[i + 1, 1], sx, sy)
            if d <= p.dock_tol and d < best_d and _slot_valid(sx, sy, obstacles, p):
                best_d = d
                best_i = i
                best_f = f
    return best_i, best_f


@nb.njit(**_STAGE)
def _dock(pos, slot_of, armed, cmd, obstacles, offsets, p):
    """Stage 4, dock: snap aux into free slots one at a time, the closest pair first
    (:func:`_closest_capture`), each aux onto its slot at the leader's position plus
    the slot offset. Returns whether any aux docked."""
    docked = False
    while True:
        i, f = _closest_capture(pos, slot_of, armed, cmd, obstacles, offsets, p)
        if i < 0:
            return docked
        slot_of[i] = f
        pos[i + 1, 0] = pos[0, 0] + offsets[f, 0]
        pos[i + 1, 1] = pos[0, 1] + offsets[f, 1]
        docked = True


@nb.njit(**_STAGE)
def _rearm(pos, armed, offsets, p):
    """Stage 4, re-arm: the magnet of every disarmed aux that is clear of every slot
    (farther than ``dock_tolerance`` from each) is armed again; returns nothing."""
    n_aux = armed.shape[0]
    for i in range(n_aux):
        if not armed[i]:
            clear = True
            for f in range(n_aux):
                sx = pos[0, 0] + offsets[f, 0]
                sy = pos[0, 1] + offsets[f, 1]
                if _dist(pos[i + 1, 0], pos[i + 1, 1], sx, sy) <= p.dock_tol:
                    clear = False
            armed[i] = clear


@nb.njit(**_STAGE)
def _step_env(pos, vel, slot_of, armed, obstacles, action, noise, offsets, cmd, old, p):
    """Stages (1)-(4) of DESIGN §1 for one env, in place: the commands ``action``
    norm-clipped into ``cmd`` (:func:`_clip_commands`), then :func:`_switch`,
    :func:`_command`, :func:`_move`, :func:`_dock` and :func:`_rearm`.

    Returns ``(released, docked, spread, members, touched)``: whether any aux was
    released / docked this step, the spread of the commands of the members that
    stayed in the combination and their number (leader included), and whether a
    cylinder cut a move short (``contact_slide``; a contact of this step).
    """
    _clip_commands(action, cmd)
    released = _switch(cmd, slot_of, armed, p)
    dx, dy, members, spread = _command(cmd, slot_of, noise, p)
    touched = _move(pos, vel, old, slot_of, cmd, dx, dy, obstacles, offsets, p)
    docked = _dock(pos, slot_of, armed, cmd, obstacles, offsets, p)
    _rearm(pos, armed, offsets, p)
    return released, docked, spread, members, touched


#: below this many environments the step runs on one thread: starting the
#: threads costs more than it saves, and a small batch shares the cores with
#: the learner (measured: numba's and torch's thread pools fighting for two
#: cores made one MADDPG update 35x slower)
PARALLEL_MIN_ENVS = 256


class StepArrays(NamedTuple):
    """The arrays of one step of E environments (:func:`step_batch`), by name: the
    kernel's argument list, written once. Float arrays are float64 unless noted; every
    array is C-contiguous."""

    # the state (a State's arrays), advanced in place
    pos: np.ndarray  # (E, N, 2) module centres, leader first
    vel: np.ndarray  # (E, N, 2) observed velocities
    slot_of: np.ndarray  # (E, N-1) int64 slot of each aux, -1 undocked
    armed: np.ndarray  # (E, N-1) bool magnets that may dock
    t: np.ndarray  # (E,) int64 steps taken in the episode
    obstacles: np.ndarray  # (E, K, 2) read only
    goal: np.ndarray  # (E, 2) read only
    # this step's input
    actions: np.ndarray  # (E, N, 2) commands (norms clipped to 1 here)
    noise: np.ndarray  # (E, 2) standard normal draws of the switch-off disturbance
    # the model (model_arrays) and the layouts' goal fields
    offsets: np.ndarray  # (N-1, 2) slot offsets
    perms: np.ndarray  # (P, N-1) int64 aux-to-slot permutations
    fields: np.ndarray  # (E, n·n) float32 goal fields (rewards.goal_fields); (E, 0): the model uses none
    # the episode statistics, added to
    acc: np.ndarray  # (E, N_ACC) the ACC_* layout
    ret: np.ndarray  # (E, N) undiscounted returns
    tail: np.ndarray  # (E,) uint64 assembled-or-not bits of the last tail_window steps
    # scratch
    cmd: np.ndarray  # (E, N, 2) the clipped commands
    old: np.ndarray  # (E, N, 2) the positions before the move
    or_mod: np.ndarray  # (E, N) obstacle terms
    pr: np.ndarray  # (E, N-1) pseudo-collision terms
    dmat: np.ndarray  # (E, N-1, N-1) aux-to-slot distances
    # this step's outputs, written
    lead_obs: np.ndarray  # (E, d_l) float32
    aux_obs: np.ndarray  # (E, N-1, d_a) float32
    rew: np.ndarray  # (E, N) float32, leader first
    flags: np.ndarray  # (E, N_FLAGS) int8, the FLAG_* layout


@nb.njit(**_STAGE)
def _record(e, a, p, goal_dist, released, docked, spread, members, hit_obstacle, hit_module, deep_module,
            module_depth):
    """Stage 6 of env ``e``: this step's events added to its episode statistics
    (``a.acc``, the ``ACC_*`` layout, and the assembled bits ``a.tail``) and its flags
    (``a.flags``, the ``FLAG_*`` layout); returns nothing."""
    n = a.pos.shape[1]
    n_aux = n - 1
    step = a.t[e]
    acc = a.acc[e]
    if acc[ACC_REACHED] == 0.0:
        for m in range(n):
            acc[ACC_PATH] += _dist(a.pos[e, m, 0], a.pos[e, m, 1], a.old[e, m, 0], a.old[e, m, 1])
        if goal_dist <= p.goal_tol:
            acc[ACC_REACHED] = 1.0
            acc[ACC_TIME_TO_GOAL] = step
    if hit_obstacle:
        acc[ACC_OBSTACLE_STEPS] += 1.0
        if acc[ACC_FIRST_CONTACT] < 0.0:
            acc[ACC_FIRST_CONTACT] = step
    if hit_module:
        acc[ACC_MODULE_STEPS] += 1.0
    if deep_module:
        acc[ACC_MODULE_DEEP_STEPS] += 1.0
    acc[ACC_MODULE_DEPTH] += module_depth
    n_docked = 0
    for i in range(n_aux):
        if a.slot_of[e, i] >= 0:
            n_docked += 1
    acc[ACC_DOCKED_SUM] += n_docked / n_aux
    full = n_docked == n_aux
    if full:
        acc[ACC_ASSEMBLED_STEPS] += 1.0
    tail_mask = np.uint64(0xFFFFFFFFFFFFFFFF) >> np.uint64(64 - min(p.tail_window, 64))
    a.tail[e] = ((a.tail[e] << np.uint64(1)) | np.uint64(1 if full else 0)) & tail_mask
    if released:
        acc[ACC_SPLITS] += 1.0
    if docked:
        acc[ACC_MERGES] += 1.0
    if members >= 2:
        acc[ACC_CONFLICT_SUM] += spread
        acc[ACC_CONFLICT_STEPS] += 1.0
    flags = a.flags[e]
    flags[FLAG_OBSTACLE_CONTACT] = hit_obstacle
    flags[FLAG_MODULE_CONTACT] = hit_module
    flags[FLAG_TERMINATED] = p.terminate_on_collision and hit_obstacle
    flags[FLAG_TRUNCATED] = (step >= p.max_steps) and not flags[FLAG_TERMINATED]


@nb.njit(**_JIT)
def _step_one(e, a, p):
    """One step of env ``e`` of the batch ``a`` (:class:`StepArrays`), in place: stages
    (1)-(4) (:func:`_step_env`), (5) the new state's rewards (:func:`pay_env`), contacts
    (:func:`contacts_env`) and observations (:func:`obs_env`), (6) the episode
    statistics and flags (:func:`_record`). Returns nothing."""
    pos, slot_of, obstacles, goal = a.pos[e], a.slot_of[e], a.obstacles[e], a.goal[e]
    released, docked, spread, members, touched = _step_env(
        pos, a.vel[e], slot_of, a.armed[e], obstacles, a.actions[e], a.noise[e], a.offsets, a.cmd[e],
        a.old[e], p,
    )
    a.t[e] += 1
    goal_dist = pay_env(pos, slot_of, obstacles, goal, a.fields[e], a.offsets, a.perms, p, a.or_mod[e],
                        a.pr[e], a.dmat[e], a.rew[e], a.ret[e])
    hit_obstacle, hit_module, deep_module, module_depth = contacts_env(pos, slot_of, obstacles, p)
    obs_env(pos, a.vel[e], obstacles, goal, a.offsets, a.lead_obs[e], a.aux_obs[e])
    _record(e, a, p, goal_dist, released, docked, spread, members, hit_obstacle or touched, hit_module,
            deep_module, module_depth)


# The entry kernels take the parameters as a plain tuple and the arrays as separate
# arguments and build the named tuples inside: numba types plain arrays and a tuple of
# scalars on its fast path in C, a named tuple through Python (measured: about 3 us a
# call for KernelParams, 2 us more for StepArrays, on a 14 us step of one env).
@nb.njit(parallel=True, **_JIT)
def _step_parallel(params, *arrays):
    """:func:`_step_one` of every env, on all threads; returns nothing."""
    p = KernelParams(*params)
    a = StepArrays(*arrays)
    for e in nb.prange(a.pos.shape[0]):
        _step_one(e, a, p)


@nb.njit(**_JIT)
def _step_serial(params, *arrays):
    """:func:`_step_one` of every env, on one thread; returns nothing."""
    p = KernelParams(*params)
    a = StepArrays(*arrays)
    for e in range(a.pos.shape[0]):
        _step_one(e, a, p)


def step_batch(a: StepArrays, p: KernelParams) -> None:
    """One step of every env of ``a``: the state in place, the outputs into its
    preallocated arrays, the episode statistics added to; returns nothing. Runs on all
    threads from :data:`PARALLEL_MIN_ENVS` environments on, else on one."""
    kernel = _step_parallel if a.pos.shape[0] >= PARALLEL_MIN_ENVS else _step_serial
    kernel(tuple(p), *a)
