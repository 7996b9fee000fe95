"""Property tests over random seeds and action sequences (hypothesis): the
invariants of DESIGN §1 hold at every step of every task and both models."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rruav_bench.sim import TASKS, ObsLayout, Sim, layouts, slot_offsets, task_config

PROFILE = settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def homing_actions(obs, layout: ObsLayout, rng: np.random.Generator, noise: float) -> np.ndarray:
    """Leader random; each aux flies to its nearest slot, plus noise: docking,
    staying docked and releasing all happen."""
    lead, aux = obs
    e, n_aux = aux.shape[:2]
    rel = aux[..., layout.slots].reshape(e, n_aux, n_aux, 2)
    nearest = np.take_along_axis(
        rel, np.linalg.norm(rel, axis=-1).argmin(-1)[..., None, None], axis=2)[:, :, 0]
    cmd = -nearest / np.maximum(np.linalg.norm(nearest, axis=-1, keepdims=True), 0.02)
    acts = np.empty((e, n_aux + 1, 2))
    acts[:, 0] = rng.uniform(-1, 1, (e, 2))
    acts[:, 1:] = cmd + noise * rng.normal(size=cmd.shape)
    return acts


def check_invariants(sim: Sim, rew: np.ndarray, obs) -> None:
    s, cfg = sim.state, sim.cfg
    lo, hi = -1 + cfg.module_radius, 1 - cfg.module_radius
    assert np.isfinite(s.pos).all() and np.isfinite(s.vel).all()
    assert np.isfinite(obs[0]).all() and np.isfinite(obs[1]).all() and np.isfinite(rew).all()
    assert (s.pos >= lo - 1e-12).all() and (s.pos <= hi + 1e-12).all()
    assert (rew <= 0).all()
    offsets = slot_offsets(cfg.formation, cfg.module_radius)
    for e in range(sim.num_envs):
        slots = s.slot_of[e]
        docked = slots[slots >= 0]
        assert len(np.unique(docked)) == len(docked), "two aux in one slot"
        for i in np.flatnonzero(slots >= 0):
            np.testing.assert_array_equal(s.pos[e, i + 1], s.pos[e, 0] + offsets[slots[i]])
        if cfg.hard_obstacles and s.obstacles.shape[1]:
            d = np.linalg.norm(s.pos[e][:, None] - s.obstacles[e][None], axis=-1)
            assert d.min() >= cfg.module_radius + cfg.obstacle_radius - 1e-9, "inside a cylinder"


@PROFILE
@given(
    task=st.sampled_from(sorted(TASKS)),
    seed=st.integers(0, 2**31 - 1),
    literal=st.booleans(),
    switch=st.booleans(),
    noise=st.sampled_from([0.0, 0.3, 1.5]),
)
def test_invariants_hold_along_random_episodes(task, seed, literal, switch, noise):
    base = {"leader_switch": switch, "max_steps": 60}
    if literal:
        from rruav_bench.sim import SimConfig

        cfg = task_config(task, base=SimConfig.paper_literal(), **base)
    else:
        cfg = task_config(task, **base)
    sim = Sim(cfg, task=task, num_envs=4, seed=seed)
    obs, _ = sim.reset()
    rng = np.random.default_rng(seed)
    for _ in range(130):  # crosses two episode ends (autoreset)
        obs, rew, term, trunc, info = sim.step(homing_actions(obs, sim.obs_layout, rng, noise))
        check_invariants(sim, rew, obs)
        if len(info["done_envs"]):
            m = info["metrics"]
            for key in ("formation_ratio", "formation_ratio_tail", "docked_fraction", "reached",
                        "success", "assembled_at_goal"):
                assert ((m[key] >= 0) & (m[key] <= 1)).all(), key
            assert (m["success"] <= m["reached"]).all()
            assert (m["obstacle_collisions"] <= m["steps"]).all()
            assert (m["path_length"] >= 0).all() and (m["conflict"] >= 0).all()


@PROFILE
@given(task=st.sampled_from(sorted(TASKS)), seed=st.integers(0, 2**31 - 1))
def test_every_layout_is_feasible_and_collision_free_at_start(task, seed):
    cfg = task_config(task)
    lay = layouts.make_layout(task, seed, cfg)
    r_u, r_o, sig = cfg.module_radius, cfg.obstacle_radius, cfg.sigma
    assert lay.starts.shape == (cfg.n_modules, 2)
    assert lay.obstacles.shape == (TASKS[task].n_obstacles, 2)
    d = np.linalg.norm(lay.starts[:, None] - lay.starts[None], axis=-1)
    assert d[np.triu_indices(cfg.n_modules, 1)].min() >= 2 * r_u + sig - 1e-9
    if len(lay.obstacles):
        do = np.linalg.norm(lay.starts[:, None] - lay.obstacles[None], axis=-1)
        assert do.min() >= r_o + r_u + sig - 1e-9
    slots = lay.starts[0] + slot_offsets(cfg.formation, r_u)
    assert np.linalg.norm(lay.starts[1:, None] - slots[None], axis=-1).min() > cfg.dock_tolerance
    assert layouts.is_feasible(lay.obstacles, lay.starts[0], lay.goal, cfg)
