"""Property tests over random seeds and action sequences (hypothesis): the
invariants of DESIGN §1 (:mod:`rruav_bench.sim.invariants`) hold at every step
and in every finished episode's metrics, for every task and both models; and
the checker itself catches each kind of violation (deterministic tests)."""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rruav_bench.sim import (
    TASKS,
    ObsLayout,
    Sim,
    SimConfig,
    State,
    layouts,
    metric_names,
    observations,
    rewards,
    slot_offsets,
    task_config,
)
from rruav_bench.sim.heuristic import HomingPolicy
from rruav_bench.sim.invariants import (
    InvariantError,
    check_metrics,
    check_step,
    metric_violations,
    nonfinite_violations,
    step_violations,
)
from tests.conftest import make_state

PROFILE = settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
EPISODES = settings(PROFILE, max_examples=30)  # 7 dimensions; about 0.1 s an example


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


@EPISODES
@given(
    task=st.sampled_from(sorted(TASKS)),
    seed=st.integers(0, 2**31 - 1),
    literal=st.booleans(),
    switch=st.booleans(),
    noise=st.sampled_from([0.0, 0.3, 1.5]),
    autoreset=st.booleans(),
    policy=st.sampled_from(["nearest", "homing"]),
)
def test_invariants_hold_along_random_episodes(task, seed, literal, switch, noise, autoreset, policy):
    """Random layouts and actions: the aux fly to their nearest slot (leader
    random) or follow :class:`HomingPolicy` (which docks and stays docked), plus
    noise; every step's state and every finished episode's metrics are checked."""
    base = {"leader_switch": switch, "max_steps": 60}
    if literal:
        cfg = task_config(task, base=SimConfig.paper_literal(), **base)
    else:
        cfg = task_config(task, **base)
    sim = Sim(cfg, task=task, num_envs=4, seed=seed, autoreset=autoreset)
    obs, _ = sim.reset()
    check_step(sim.state, cfg, obs)
    rng = np.random.default_rng(seed)
    homing = HomingPolicy(cfg, sim.spec.n_obstacles)
    finished = 0
    for _ in range(130):  # crosses two episode ends
        if policy == "homing":
            acts = homing.act(obs) + noise * rng.normal(size=(sim.num_envs, cfg.n_modules, 2))
        else:
            acts = homing_actions(obs, sim.obs_layout, rng, noise)
        obs, rew, term, trunc, info = sim.step(acts)
        # without autoreset this is the episode's last state too
        check_step(sim.state, cfg, obs, rew)
        done = info["done_envs"]
        if len(done):
            final = info["final_obs"]
            assert not nonfinite_violations({"final_obs[0]": final[0], "final_obs[1]": final[1]}, done)
            check_metrics(info["metrics"], cfg, done)
            assert (info["metrics"]["steps"] == cfg.max_steps).all()
            finished += len(done)
            if not autoreset:
                obs, _ = sim.reset()
                check_step(sim.state, cfg, obs)
    assert finished == 2 * sim.num_envs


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


# ------------------------------------------------------------------------------------
# the checker catches each violation (a valid batch, one env broken at a time)
# ------------------------------------------------------------------------------------
OBSTACLE = (0.6, 0.6)


def valid_batch(cfg: SimConfig, n_envs: int = 3) -> tuple[State, tuple[np.ndarray, np.ndarray], np.ndarray]:
    """A valid "+" state repeated over ``n_envs`` envs: aux 0 and 1 docked in
    slots 0 (E) and 1 (N), aux 2 and 3 free; one obstacle; obs and rewards of it."""
    off = slot_offsets(cfg.formation, cfg.module_radius)
    lead = np.array([-0.2, -0.1])
    one = make_state(
        [lead, lead + off[0], lead + off[1], (0.5, -0.5), (-0.6, 0.4)],
        obstacles=[OBSTACLE], slot_of=[0, 1, -1, -1],
        vel=[(0.5, 0.0), (0.5, 0.0), (0.5, 0.0), (-1.0, 0.0), (0.0, 0.3)],
    )
    st = State(
        pos=np.repeat(one.pos, n_envs, 0), obstacles=np.repeat(one.obstacles, n_envs, 0),
        goal=np.repeat(one.goal, n_envs, 0), vel=np.repeat(one.vel, n_envs, 0),
        slot_of=np.repeat(one.slot_of, n_envs, 0),
    )
    return st, observations(st, cfg), rewards(st, cfg)


def _nan_pos(st, obs, rew):
    st.pos[1, 2, 0] = np.nan


def _nan_obs(st, obs, rew):
    obs[1][1, 2, 5] = np.nan


def _inf_reward(st, obs, rew):
    rew[1, 0] = -np.inf


def _outside(st, obs, rew):
    st.pos[1, 3] = (0.97, 0.0)


def _slot_range(st, obs, rew):
    st.slot_of[1, 2] = 4


def _two_in_one_slot(st, obs, rew):  # aux 1 moved into aux 0's slot, with it
    st.slot_of[1, 1] = 0
    st.pos[1, 2] = st.pos[1, 1]


def _off_slot(st, obs, rew):
    st.pos[1, 1, 0] += 1e-9


def _unarmed(st, obs, rew):
    st.armed[1, 0] = False


def _in_cylinder(st, obs, rew):
    st.pos[1, 4] = np.add(OBSTACLE, (0.09, 0.0))  # contact at 0.10


def _fast_aux(st, obs, rew):
    st.vel[1, 3] = (0.9, 0.9)


def _positive_reward(st, obs, rew):
    rew[1, 2] = 1e-3


def _step_count(st, obs, rew):
    st.t[1] = 251


STEP_BREAKS = [
    (_nan_pos, "finite:pos"),
    (_nan_obs, "finite:obs[1]"),
    (_inf_reward, "finite:rewards"),
    (_outside, "arena"),
    (_slot_range, "slot_range"),
    (_two_in_one_slot, "slot_unique"),
    (_off_slot, "docked_at_slot"),
    (_unarmed, "docked_armed"),
    (_in_cylinder, "obstacle"),
    (_fast_aux, "speed"),
    (_positive_reward, "reward"),
    (_step_count, "step_count"),
]


@pytest.mark.parametrize("literal", [False, True])
def test_valid_batch_has_no_violation(literal):
    cfg = SimConfig.paper_literal() if literal else SimConfig()
    st, obs, rew = valid_batch(cfg)
    assert step_violations(st, cfg, obs, rew) == []
    check_step(st, cfg, obs, rew)


@pytest.mark.parametrize(("brk", "name"), STEP_BREAKS, ids=[n for _, n in STEP_BREAKS])
def test_step_checker_names_the_broken_invariant_and_env(brk, name):
    cfg = SimConfig()
    st, obs, rew = valid_batch(cfg)
    brk(st, obs, rew)
    found = step_violations(st, cfg, obs, rew)
    assert any(v.startswith(f"{name}: env 1: ") for v in found), found
    assert all(": env 1: " in v for v in found), found  # envs 0 and 2 are untouched
    with pytest.raises(InvariantError, match=re.escape(name)):
        check_step(st, cfg, obs, rew)


def test_obstacle_and_leader_speed_checks_follow_the_model():
    """Inside a cylinder is allowed with soft obstacles (the literal model); a
    leader faster than the combination speed only with the switch off."""
    soft = SimConfig.paper_literal()
    st, obs, rew = valid_batch(soft)
    _in_cylinder(st, obs, rew)
    assert step_violations(st, soft, obs, rew) == []
    for switch, bad in ((True, True), (False, False)):
        cfg = SimConfig(leader_switch=switch)
        st, obs, rew = valid_batch(cfg)
        st.vel[1, 0] = (0.8, 0.0)  # > leader_speed_ratio 0.7
        assert bool(step_violations(st, cfg)) is bad


def test_sim_state_corrupted_after_a_step_is_caught():
    sim = Sim(task="open", num_envs=3, seed=0)
    obs, _ = sim.reset()
    obs, rew, *_ = sim.step(np.zeros((3, 5, 2)))
    check_step(sim.state, sim.cfg, obs, rew)
    sim.state.pos[2, 0, 0] = 1.5
    with pytest.raises(InvariantError, match="arena: env 2"):
        check_step(sim.state, sim.cfg, obs, rew)


def valid_metrics(cfg: SimConfig) -> dict[str, np.ndarray]:
    """Two hand-made valid rows for the default 250-step model: row 0 reached
    the goal at step 100 assembled; row 1 never reached it and never docked."""
    rows = {
        "reached": (1, 0), "success": (1, 0), "assembled_at_goal": (1, 0),
        "obstacle_collisions": (0, 3), "module_collisions": (2, 0),
        "module_contact_steps": (1, 0), "module_penetration": (0.03, 0.0),
        "formation_ratio": (0.5, 0), "formation_ratio_tail": (0.8, 0), "docked_fraction": (0.7, 0),
        "path_length": (3.0, 10.0), "time_to_goal": (100, np.nan), "splits": (1, 0), "merges": (2, 0),
        "conflict": (0.3, 0), "return": (-3.0, -2.0), "steps": (250, 250),
        "return_leader": (-4.0, -2.0), "return_aux_0": (-1.0, -2.0), "return_aux_1": (-2.0, -2.0),
        "return_aux_2": (-3.0, -2.0), "return_aux_3": (-5.0, -2.0),
    }
    assert sorted(rows) == sorted(metric_names(cfg.n_modules))
    return {k: np.array(v, dtype=np.float64) for k, v in rows.items()}


METRIC_BREAKS = [  # (column, row, bad value, invariant)
    ("module_contact_steps", 0, 3.0, "count:deep_le_any"),
    ("module_contact_steps", 0, 0.5, "count:module_contact_steps"),
    ("module_penetration", 1, 0.01, "module_penetration"),
    ("module_penetration", 0, -0.01, "module_penetration"),
    ("reached", 1, 0.5, "flag:reached"),
    ("success", 1, 1.0, "flag:success"),
    ("assembled_at_goal", 1, 1.0, "flag:assembled_at_goal"),
    ("success", 0, 0.0, "flag:success_without_contact"),
    ("obstacle_collisions", 1, 2.5, "count:obstacle_collisions"),
    ("module_collisions", 0, -1.0, "count:module_collisions"),
    ("splits", 0, 251.0, "count:splits"),
    ("merges", 1, 1.5, "count:merges"),
    ("formation_ratio", 0, 1.2, "ratio:formation_ratio"),
    ("formation_ratio_tail", 1, -0.1, "ratio:formation_ratio_tail"),
    ("docked_fraction", 0, 0.4, "ratio:formation_le_docked"),
    ("formation_ratio_tail", 1, 0.5, "ratio:tail_le_total"),
    ("time_to_goal", 0, np.nan, "time_to_goal"),
    ("time_to_goal", 0, 0.0, "time_to_goal"),
    ("time_to_goal", 0, 251.0, "time_to_goal"),
    ("time_to_goal", 1, 5.0, "time_to_goal"),
    ("path_length", 1, -0.5, "path_length"),
    ("path_length", 0, 30.0, "path_length"),  # > 100 steps x 0.254 (switch on)
    ("path_length", 1, np.inf, "finite:path_length"),
    ("conflict", 0, 1.5, "conflict"),
    ("conflict", 1, 0.2, "conflict"),  # never docked
    ("return_aux_2", 0, 0.5, "return:return_aux_2"),
    ("return", 1, -2.5, "return:mean"),
    ("return_leader", 1, np.nan, "finite:return_leader"),
    ("steps", 0, 249.0, "steps"),
    ("steps", 1, 251.0, "steps"),
    ("steps", 1, 249.5, "steps"),
]


def test_valid_metrics_have_no_violation():
    cfg = task_config("paper")
    assert metric_violations(valid_metrics(cfg), cfg) == []
    check_metrics(valid_metrics(cfg), cfg, np.array([7, 3]))


@pytest.mark.parametrize(("col", "row", "value", "name"), METRIC_BREAKS,
                         ids=[f"{c}={v}" for c, _, v, _ in METRIC_BREAKS])
def test_metric_checker_names_the_broken_invariant_and_env(col, row, value, name):
    cfg = task_config("paper")
    m = valid_metrics(cfg)
    m[col][row] = value
    envs = np.array([7, 3])
    found = metric_violations(m, cfg, envs)
    assert any(v.startswith(f"{name}: env {envs[row]}: ") for v in found), found
    assert all(f": env {envs[row]}: " in v for v in found), found
    with pytest.raises(InvariantError, match=re.escape(name)):
        check_metrics(m, cfg, envs)


def test_metric_checker_columns_and_early_termination():
    cfg = task_config("paper")
    m = valid_metrics(cfg)
    del m["merges"]
    assert metric_violations(m, cfg)[0].startswith("columns:")
    # terminate_on_collision: an early end needs exactly one contact
    term = cfg.replace(terminate_on_collision=True)
    m = valid_metrics(term)
    m["steps"][1], m["obstacle_collisions"][1] = 40.0, 1.0
    assert metric_violations(m, term) == []
    m["obstacle_collisions"][1] = 0.0
    assert [v.split(":")[0] for v in metric_violations(m, term)] == ["steps"]
