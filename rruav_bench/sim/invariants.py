"""Invariants of the model (DESIGN §1), checked over a whole batch at once.

Used by the property tests (``tests/sim/test_properties.py``) and the soak
(``bench/soak_invariants.py``). Each ``*_violations`` function returns one
string per (invariant, env) that fails, ``"<invariant>: env <e>: <detail>"``,
and an empty list when everything holds; ``check_*`` raise
:class:`InvariantError` naming the first ones. The tests are numpy
expressions over the batch axis; Python only loops over the failing envs to
write their messages.

State after a step (:func:`step_violations`):

- ``finite:<array>``: every float array of the state, the observations and
  the rewards is finite;
- ``arena``: every module centre lies in ``[-1 + r_u, 1 - r_u]^2`` (the walls
  are hard in both models);
- ``slot_range``: ``slot_of`` is −1 or a slot index;
- ``slot_unique``: no two aux of an env are docked in the same slot;
- ``docked_at_slot``: a docked aux sits exactly at leader + its slot's offset;
- ``docked_armed``: a docked aux's magnet is armed (a break-away disarms and
  releases together; docking needs an armed magnet);
- ``obstacle``: with ``hard_obstacles``, no centre is closer than
  ``r_o + r_u`` to a cylinder centre;
- ``speed``: an undocked aux moved at most ``aux_step`` (observed velocity norm
  <= 1); with the switch on, the leader (and so every member) moved at most
  ``leader_step`` (or the lone leader's step where that is larger; switch off,
  the combination's disturbance is unbounded);
- ``reward``: every reward is <= 0;
- ``step_count``: ``0 <= t <= max_steps``.

Episode metrics (:func:`metric_violations`, the columns of
:mod:`~rruav_bench.sim.metrics`; bounds derived from the accumulators in
:mod:`~rruav_bench.sim.kernels`):

- ``columns``: exactly :func:`~rruav_bench.sim.metrics.metric_names`, one row per episode;
- ``finite:<col>``: every column finite except ``time_to_goal`` (NaN when not reached);
- ``flag:<col>``: ``reached``, ``success``, ``assembled_at_goal`` are 0 or 1, with
  ``assembled_at_goal <= success <= reached``, and ``success`` whenever
  reached without any obstacle contact (``success_without_contact``);
- ``steps``: an integer in ``[1, max_steps]``, ``max_steps`` unless the episode was
  terminated by its first obstacle contact (``terminate_on_collision``: then
  ``obstacle_collisions`` is at most 1, and 1 for an early end);
- ``count:<col>``: ``obstacle_collisions``, ``module_collisions``,
  ``module_contact_steps``, ``splits``, ``merges`` are integers in ``[0, steps]``,
  and ``module_contact_steps <= module_collisions`` (``deep_le_any``: a deep overlap
  is an overlap);
- ``module_penetration``: ``>= 0``, 0 when ``module_collisions`` is, and at most
  ``module_collisions`` times ``N(N-1)/2 · 2 r_u`` (every pair at full depth);
- ``ratio:<col>``: ``formation_ratio``, ``formation_ratio_tail``,
  ``docked_fraction`` in ``[0, 1]``; ``formation_ratio <= docked_fraction``
  (a fully assembled step has every aux docked) and the tail's assembled steps
  ``<=`` the episode's (``tail_le_total``);
- ``time_to_goal``: NaN iff not reached, else an integer in ``[1, steps]`` (1-based);
- ``path_length``: ``>= 0``; with the switch on, at most the number of steps flown
  (``time_to_goal`` if reached, else ``steps``) times
  ``lead + (N-1)·max(lead, aux_step + dock_tolerance)``, ``lead`` the larger of
  ``leader_step`` and the lone leader's step (an aux's
  own move plus the docking snap);
- ``conflict``: in ``[0, 1]`` (the RMS spread of norm-clipped commands) and 0
  for an episode in which no aux was ever docked;
- ``return``: every ``return_<agent>`` and ``return`` <= 0, and ``return`` is
  their mean.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np

from .config import SimConfig
from .formation import slot_offsets
from .metrics import agent_names, metric_names
from .state import State

#: slack of comparisons of computed floating-point quantities against a bound
TOL = 1e-9
#: slack of the arena bound (the wall stop is exact up to rounding)
ARENA_TOL = 1e-12


class InvariantError(AssertionError):
    """An invariant of the model does not hold; the message lists the first violations."""


def _emit(
    out: list[str], name: str, bad: np.ndarray, detail: Callable[[int], str], envs: np.ndarray | None
) -> None:
    """Append ``"name: env e: detail(row)"`` for each row where ``bad`` is true."""
    for row in np.flatnonzero(bad):
        env = int(row) if envs is None else int(envs[row])
        out.append(f"{name}: env {env}: {detail(int(row))}")


def nonfinite_violations(
    arrays: Mapping[str, np.ndarray], envs: np.ndarray | None = None
) -> list[str]:
    """``finite:<name>`` for each row (leading axis) of each float array holding NaN or inf.

    Args:
        arrays: name -> array with the batch on axis 0 (non-float arrays are skipped).
        envs: env index of each row (default: the row index).
    """
    out: list[str] = []
    for name, arr in arrays.items():
        a = np.asarray(arr)
        if a.dtype.kind not in "fc" or a.shape[0] == 0:
            continue
        flat = a.reshape(a.shape[0], -1)
        finite = np.isfinite(flat)
        if finite.all():
            continue

        def detail(r: int, flat=flat, finite=finite, shape=a.shape[1:]) -> str:
            j = int(np.flatnonzero(~finite[r])[0])
            return f"{flat[r, j]} at index {np.unravel_index(j, shape) if shape else ()}"

        _emit(out, f"finite:{name}", ~finite.all(axis=1), detail, envs)
    return out


def step_violations(
    state: State,
    cfg: SimConfig,
    obs: Sequence[np.ndarray] | None = None,
    rewards: np.ndarray | None = None,
) -> list[str]:
    """Violated invariants of a batch state (and its observations and rewards).

    Args:
        state: the state after a step (``sim.state``).
        cfg: its model (``sim.cfg``).
        obs: the observations ``(leader (E, d_l), aux (E, N-1, d_a))``, if any.
        rewards: ``(E, N)`` rewards of the step, if any.
    """
    pos, vel, slot_of = state.pos, state.vel, state.slot_of
    n_aux = pos.shape[1] - 1
    arrays = {"pos": pos, "vel": vel, "obstacles": state.obstacles, "goal": state.goal}
    if obs is not None:
        arrays.update({f"obs[{i}]": o for i, o in enumerate(obs)})
    if rewards is not None:
        arrays["rewards"] = rewards
    out = nonfinite_violations(arrays)
    r_u = cfg.module_radius

    # walls
    lo, hi = -1.0 + r_u - ARENA_TOL, 1.0 - r_u + ARENA_TOL
    outside = ~((pos >= lo) & (pos <= hi)).all(axis=2)  # (E, N); NaN counts as outside
    _emit(out, "arena", outside.any(axis=1),
          lambda e: f"module {int(np.argmax(outside[e]))} at {pos[e, np.argmax(outside[e])].tolist()}", None)

    # slots
    bad_range = ((slot_of < -1) | (slot_of >= n_aux)).any(axis=1)
    _emit(out, "slot_range", bad_range, lambda e: f"slot_of={slot_of[e].tolist()}", None)
    srt = np.sort(slot_of, axis=1)
    dup = ((srt[:, 1:] == srt[:, :-1]) & (srt[:, 1:] >= 0)).any(axis=1)
    _emit(out, "slot_unique", dup, lambda e: f"slot_of={slot_of[e].tolist()}", None)
    docked = (slot_of >= 0) & (slot_of < n_aux)
    offsets = slot_offsets(cfg.formation, r_u)
    want = pos[:, :1] + offsets[np.where(docked, slot_of, 0)]  # (E, N-1, 2)
    off_slot = docked & (pos[:, 1:] != want).any(axis=2)
    _emit(out, "docked_at_slot", off_slot.any(axis=1), lambda e: _off_slot_detail(
        e, off_slot, pos, want, slot_of), None)
    unarmed = (slot_of >= 0) & ~state.armed
    _emit(out, "docked_armed", unarmed.any(axis=1),
          lambda e: f"slot_of={slot_of[e].tolist()} armed={state.armed[e].tolist()}", None)

    # cylinders
    if cfg.hard_obstacles and state.obstacles.shape[1]:
        d = np.linalg.norm(pos[:, :, None] - state.obstacles[:, None], axis=-1)  # (E, N, K)
        inside = d.reshape(len(d), -1).min(axis=1) < cfg.module_radius + cfg.obstacle_radius - TOL

        def cyl(e: int) -> str:
            m, k = np.unravel_index(int(np.argmin(d[e])), d[e].shape)
            return (f"module {m} at distance {d[e, m, k]:.12g} of obstacle {k} "
                    f"(contact at {cfg.module_radius + cfg.obstacle_radius:g})")

        _emit(out, "obstacle", inside, cyl, None)

    # speeds (observed velocity = last move / aux_step)
    speed = np.linalg.norm(vel, axis=-1)  # (E, N)
    fast = speed[:, 1:] > 1.0 + TOL
    if cfg.leader_switch:  # a docked aux moved with the leader, or by itself before its snap
        fast_lead = speed[:, 0] > max(cfg.leader_step, cfg.lone_leader_step) / cfg.aux_step + TOL
    else:  # only an aux that is undocked now moved by itself alone
        fast &= ~docked
        fast_lead = np.zeros(len(speed), dtype=bool)
    _emit(out, "speed", fast.any(axis=1) | fast_lead, lambda e: f"speeds={speed[e].round(6).tolist()}", None)

    if rewards is not None:
        pos_rew = (np.asarray(rewards) > 0).any(axis=1)
        _emit(out, "reward", pos_rew, lambda e: f"rewards={np.asarray(rewards)[e].tolist()}", None)
    bad_t = (state.t < 0) | (state.t > cfg.max_steps)
    _emit(out, "step_count", bad_t, lambda e: f"t={int(state.t[e])} (max_steps {cfg.max_steps})", None)
    return out


def _off_slot_detail(e: int, off: np.ndarray, pos: np.ndarray, want: np.ndarray, slot_of: np.ndarray) -> str:
    i = int(np.argmax(off[e]))
    return f"aux {i} in slot {int(slot_of[e, i])} at {pos[e, i + 1].tolist()}, slot at {want[e, i].tolist()}"


def metric_violations(
    metrics: Mapping[str, np.ndarray], cfg: SimConfig, envs: np.ndarray | None = None
) -> list[str]:
    """Violated invariants of finished episodes' metrics (``info["metrics"]``).

    Args:
        metrics: column -> ``(M,)`` array, one row per finished episode.
        cfg: the model the episodes ran under.
        envs: env index of each row (``info["done_envs"]``; default: the row index).
    """
    names = metric_names(cfg.n_modules)
    lengths = {len(np.asarray(v)) for v in metrics.values()}
    if set(metrics) != set(names) or len(lengths) > 1:
        missing = sorted(set(names) - set(metrics))
        extra = sorted(set(metrics) - set(names))
        return [f"columns: env -: missing {missing}, unexpected {extra}, row counts {sorted(lengths)}"]
    m = {k: np.asarray(v, dtype=np.float64) for k, v in metrics.items()}
    out = nonfinite_violations({k: v for k, v in m.items() if k != "time_to_goal"}, envs)

    def check(name: str, bad: np.ndarray, *cols: str) -> None:
        _emit(out, name, bad, lambda r: ", ".join(f"{c}={m[c][r]!r}" for c in cols), envs)

    def integer(x: np.ndarray) -> np.ndarray:
        return np.isfinite(x) & (x == np.round(x))

    steps = m["steps"]
    check("steps", ~integer(steps) | (steps < 1) | (steps > cfg.max_steps), "steps")
    obst = m["obstacle_collisions"]
    if cfg.terminate_on_collision:
        check("steps", (obst > 1) | ((steps < cfg.max_steps) & (obst != 1)), "steps", "obstacle_collisions")
    else:
        check("steps", steps != cfg.max_steps, "steps")
    for c in ("reached", "success", "assembled_at_goal"):
        check(f"flag:{c}", (m[c] != 0) & (m[c] != 1), c)
    check("flag:success", m["success"] > m["reached"], "success", "reached")
    check("flag:assembled_at_goal", m["assembled_at_goal"] > m["success"], "assembled_at_goal", "success")
    check("flag:success_without_contact", (m["reached"] == 1) & (obst == 0) & (m["success"] != 1),
          "reached", "obstacle_collisions", "success")
    for c in ("obstacle_collisions", "module_collisions", "module_contact_steps", "splits", "merges"):
        check(f"count:{c}", ~integer(m[c]) | (m[c] < 0) | (m[c] > steps), c, "steps")
    check("count:deep_le_any", m["module_contact_steps"] > m["module_collisions"], "module_contact_steps",
          "module_collisions")
    pairs = cfg.n_modules * (cfg.n_modules - 1) / 2
    depth, anyc = m["module_penetration"], m["module_collisions"]
    check("module_penetration", ~(depth >= 0) | ((anyc == 0) & (depth != 0))
          | (depth > anyc * pairs * 2 * cfg.module_radius + TOL), "module_penetration", "module_collisions")
    for c in ("formation_ratio", "formation_ratio_tail", "docked_fraction"):
        check(f"ratio:{c}", ~((m[c] >= 0) & (m[c] <= 1)), c)
    fr, frt = m["formation_ratio"], m["formation_ratio_tail"]
    check("ratio:formation_le_docked", fr > m["docked_fraction"] + TOL, "formation_ratio", "docked_fraction")
    tail_steps = frt * np.minimum(steps, cfg.tail_window)
    check("ratio:tail_le_total", tail_steps > fr * steps + 1e-6, "formation_ratio_tail", "formation_ratio",
          "steps")
    ttg, reached = m["time_to_goal"], m["reached"] == 1
    bad_ttg = np.where(reached, ~integer(ttg) | (ttg < 1) | (ttg > steps), ~np.isnan(ttg))
    check("time_to_goal", bad_ttg, "time_to_goal", "reached", "steps")
    path = m["path_length"]
    bad_path = ~(path >= 0)
    if cfg.leader_switch:
        lead = max(cfg.leader_step, cfg.lone_leader_step)
        per_step = lead + cfg.n_aux * max(lead, cfg.aux_step + cfg.dock_tolerance)
        flown = np.where(reached & np.isfinite(ttg), ttg, steps)
        bad_path |= path > flown * per_step * (1 + TOL)
    check("path_length", bad_path, "path_length", "steps", "time_to_goal")
    conf = m["conflict"]
    check("conflict", ~((conf >= 0) & (conf <= 1 + TOL)) | ((m["docked_fraction"] == 0) & (conf != 0)),
          "conflict", "docked_fraction")
    agent_ret = np.stack([m[f"return_{a}"] for a in agent_names(cfg.n_modules)], axis=1)
    for c in ("return", *(f"return_{a}" for a in agent_names(cfg.n_modules))):
        check(f"return:{c}", ~(m[c] <= 0), c)
    mean = agent_ret.mean(axis=1)
    check("return:mean", ~(np.abs(m["return"] - mean) <= TOL * (1 + np.abs(mean))), "return")
    return out


def _raise(violations: list[str], what: str, show: int) -> None:
    if violations:
        head = "\n  ".join(violations[:show])
        more = f"\n  ... and {len(violations) - show} more" if len(violations) > show else ""
        raise InvariantError(f"{len(violations)} {what} invariant violation(s):\n  {head}{more}")


def check_step(
    state: State,
    cfg: SimConfig,
    obs: Sequence[np.ndarray] | None = None,
    rewards: np.ndarray | None = None,
    show: int = 10,
) -> None:
    """Raise :class:`InvariantError` listing the first ``show`` of :func:`step_violations`."""
    _raise(step_violations(state, cfg, obs, rewards), "step", show)


def check_metrics(
    metrics: Mapping[str, np.ndarray], cfg: SimConfig, envs: np.ndarray | None = None, show: int = 10
) -> None:
    """Raise :class:`InvariantError` listing the first ``show`` of :func:`metric_violations`."""
    _raise(metric_violations(metrics, cfg, envs), "metric", show)
