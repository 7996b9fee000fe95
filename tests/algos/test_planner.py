"""The scripted planner (DESIGN §5): exact pieces on constructed observations,
determinism, episode bookkeeping, and behaviour on small held-out sets.

Full-set reference (bench/planner_eval.py, 100 held-out layouts per task, switch
on; docs/performance.md): success 1.00 on gate, paper, open, forest and lab; on
gate every episode splits, docks again after the split and is re-assembled;
assembled_at_goal 1.00 everywhere. With the switch off: success 1.00 on every
task too. The thresholds below are a bit under those numbers.
"""

from __future__ import annotations

import functools
import itertools
from dataclasses import dataclass

import numpy as np
import pytest

from rruav_bench.algos.planner import Planner, PlannerConfig, assign_slots, parse_observations
from rruav_bench.sim import ObsLayout, Sim, State, heldout_seeds, observations, slot_offsets, task_config
from tests.conftest import planner_actions

# held-out layouts per behaviour test and the success the test asks for (full sets: 1.00)
N_GATE, N_PAPER, N_OPEN, N_OTHER = 16, 16, 8, 6
MIN_SUCCESS = 0.9  # gate and paper, 16 layouts each: at most one failure
MIN_SPLIT_REJOIN = 0.9  # gate: share of episodes that split, re-dock and re-assemble
MIN_SUCCESS_OTHER = 0.8  # forest, lab, vanilla gate (6 layouts): at most one failure
NORM_TOL = 1e-12


@dataclass
class Run:
    """One episode on each of the first n held-out layouts of a task."""

    metrics: dict[str, np.ndarray]
    docked: np.ndarray  # (T + 1, E, N-1) bool, from the observations, t = 0 first
    actions: np.ndarray  # (T, E, N, 2)
    cfg: object


def rollout(task: str, n: int, **sim_overrides) -> Run:
    cfg = task_config(task, **sim_overrides)
    sim = Sim(cfg, task=task, num_envs=n, layout_seeds=heldout_seeds(task, n))
    planner = Planner(cfg, sim.spec.n_obstacles)
    layout = ObsLayout(cfg.n_modules, sim.spec.n_obstacles)
    obs, _ = sim.reset()
    docked, actions = [parse_observations(obs, layout).slot_of >= 0], []
    for _ in range(cfg.max_steps):
        a = planner.predict(obs)
        actions.append(a)
        obs, _, _, _, info = sim.step(a)
        seen = info["final_obs"] if len(info["done_envs"]) == n else obs
        docked.append(parse_observations(seen, layout).slot_of >= 0)
    assert len(info["done_envs"]) == n
    return Run(info["metrics"], np.array(docked), np.array(actions), cfg)


@functools.cache
def cached_rollout(task: str, n: int, leader_switch: bool = True) -> Run:
    return rollout(task, n, leader_switch=leader_switch)


# ---------------------------------------------------------------------------------
# configuration
# ---------------------------------------------------------------------------------
def test_config_is_a_frozen_method_config_that_does_not_learn():
    pc = PlannerConfig()
    assert PlannerConfig.learns is False
    assert PlannerConfig.from_dict(pc.to_dict()) == pc
    with pytest.raises(AttributeError):
        pc.resolution = 0.02  # type: ignore[misc]


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("resolution", 0.0),
        ("resolution", 0.2),
        ("safety_margin", 0.0),
        ("min_clearance", 0.001),  # not above safety_margin (0.002)
        ("fit_clearance", 0.001),  # below min_clearance
        ("rejoin_clearance", 0.5),
        ("narrow_weight", 0.5),
        ("lookahead", 0.0),
        ("dock_margin", 0.05),
        ("time_margin", -1),
        ("rendezvous_allowance", -3),
    ],
)
def test_bad_config_values_raise_naming_the_field(field, value):
    with pytest.raises(ValueError, match=rf"PlannerConfig\.{field}: .* out of range"):
        PlannerConfig(**{field: value})
    with pytest.raises(ValueError, match=rf"PlannerConfig\.{field}\b"):
        Planner(task_config("gate"), 12, **{field: value})


def test_bad_options_and_arguments_raise():
    with pytest.raises(ValueError, match=r"unknown key.*'speed'"):
        Planner(task_config("gate"), 12, speed=1.0)
    with pytest.raises(ValueError, match=r"PlannerConfig\.resolution: expected a number"):
        Planner(task_config("gate"), 12, resolution="fine")
    with pytest.raises(ValueError, match=r"Planner\.cfg"):
        Planner("gate", 12)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"Planner\.n_obstacles"):
        Planner(task_config("gate"), -1)
    obs, _ = Sim(task_config("gate"), task="gate").reset()
    with pytest.raises(ValueError, match="observations must have shapes"):
        Planner(task_config("gate"), 11).predict(obs)  # wrong K


# ---------------------------------------------------------------------------------
# exact pieces on constructed observations
# ---------------------------------------------------------------------------------
LEADER = (0.1, 0.2)
# aux offsets from the leader; min-total assignment S, N, W, E (1.212, next best 1.273),
# while taking the nearest (aux, slot) pair first would give S, W, N, E (1.326)
AUX_OFFSETS = ((-0.14, -0.27), (-0.29, 0.21), (-0.34, -0.31), (0.31, 0.2))
OPTIMAL = [3, 1, 2, 0]
GREEDY = [3, 2, 1, 0]


def constructed_obs(cfg, obstacles=(), slot_of=None, goal=(0.7, -0.1)):
    pos = np.array([LEADER, *(np.add(LEADER, d) for d in AUX_OFFSETS)])
    if slot_of is not None:  # docked aux sit exactly at their slot
        for i, f in enumerate(slot_of):
            if f >= 0:
                pos[i + 1] = pos[0] + slot_offsets(cfg.formation, cfg.module_radius)[f]
    state = State(
        pos=pos[None], obstacles=np.asarray(obstacles, float).reshape(1, -1, 2), goal=np.array([goal]),
        slot_of=None if slot_of is None else np.array([slot_of]),
    )
    return observations(state, cfg), pos


def test_assign_slots_is_the_minimum_total_assignment():
    cost = np.array([[1.0, 2.0], [1.1, 10.0]])  # nearest first would give [0, 1] (total 11)
    assert assign_slots(cost).tolist() == [1, 0]
    rng = np.random.default_rng(0)
    for _ in range(20):
        c = rng.random((4, 4))
        best = min(itertools.permutations(range(4)), key=lambda p: sum(c[i, p[i]] for i in range(4)))
        assert assign_slots(c).tolist() == list(best)


def test_hungarian_assignment_on_a_constructed_observation():
    cfg = task_config("open")
    obs, pos = constructed_obs(cfg)
    slots = pos[0] + slot_offsets("plus", cfg.module_radius)
    cost = np.linalg.norm(pos[1:, None] - slots[None], axis=-1)
    assert assign_slots(cost).tolist() == OPTIMAL != GREEDY
    planner = Planner(cfg, 0)
    planner.predict(obs)
    assert planner.slot_assignment().tolist() == [OPTIMAL]


def test_observations_are_read_in_the_goal_frame():
    cfg = task_config("paper")
    obstacles = [(x, -0.8) for x in np.linspace(-0.9, 0.9, 12)]
    goal = (0.7, -0.1)
    obs, pos = constructed_obs(cfg, obstacles, slot_of=[-1, 2, -1, 0], goal=goal)
    f = parse_observations(obs, ObsLayout(5, 12))
    np.testing.assert_allclose(f.pos[0], pos - goal, atol=1e-6)
    np.testing.assert_allclose(f.obstacles[0], np.subtract(obstacles, goal), atol=1e-6)
    np.testing.assert_allclose(f.offsets[0], slot_offsets("plus", 0.05), atol=1e-6)
    assert f.slot_of[0].tolist() == [-1, 2, -1, 0]


def test_docked_aux_send_the_leaders_command_and_the_first_command_heads_home():
    cfg = task_config("open")
    obs, pos = constructed_obs(cfg, slot_of=[0, -1, -1, -1])
    a = Planner(cfg, 0).predict(obs)[0]
    np.testing.assert_array_equal(a[1], a[0])  # docked in slot E
    assert (np.linalg.norm(a, axis=1) <= 1.0 + NORM_TOL).all()
    goal_dir = np.subtract((0.7, -0.1), pos[0])
    assert np.allclose(a[0], 0.0) or a[0] @ goal_dir > 0  # waits to assemble, or goes


# ---------------------------------------------------------------------------------
# determinism and episode bookkeeping
# ---------------------------------------------------------------------------------
def test_same_observations_give_the_same_actions():
    seeds = heldout_seeds("gate", 3)
    runs = [planner_actions(task_config("gate"), "gate", 90, num_envs=3, layout_seeds=seeds) for _ in "ab"]
    np.testing.assert_array_equal(runs[0], runs[1])
    cfg = task_config("gate")
    first = Sim(cfg, task="gate", num_envs=3, layout_seeds=heldout_seeds("gate", 3)).reset()[0]
    np.testing.assert_array_equal(Planner(cfg, 12).predict(first), runs[0][0])


def test_a_new_episode_is_detected_and_replanned():
    cfg = task_config("paper", max_steps=20)
    sim = Sim(cfg, task="paper", num_envs=2, layout_seeds=heldout_seeds("paper", 4))
    planner = Planner(cfg, 12)
    obs, _ = sim.reset()
    for _ in range(20):  # one whole episode, then the sim resets to new layouts
        obs, *_ = sim.step(planner.predict(obs))
    assert planner.plan_counts.tolist() == [1, 1]
    planner.predict(obs)
    assert planner.plan_counts.tolist() == [2, 2]
    planner.predict(obs, episode_start=np.array([False, True]))  # an explicit start
    assert planner.plan_counts.tolist() == [2, 3]
    planner.predict(obs)  # the same observation again continues the episode
    assert planner.plan_counts.tolist() == [2, 3]
    for _ in range(5):
        obs, *_ = sim.step(planner.predict(obs))
    assert planner.plan_counts.tolist() == [2, 3]
    again = Sim(cfg, task="paper", num_envs=2, layout_seeds=heldout_seeds("paper", 4)[2:]).reset()[0]
    planner.predict(again)  # the same layouts, but the modules are back at their starts
    assert planner.plan_counts.tolist() == [3, 4]
    planner.reset()
    planner.predict(obs)
    assert planner.plan_counts.tolist() == [4, 5]


# ---------------------------------------------------------------------------------
# behaviour on held-out layouts
# ---------------------------------------------------------------------------------
def test_gate_success():
    run = cached_rollout("gate", N_GATE)
    assert run.metrics["success"].mean() >= MIN_SUCCESS  # full set: 1.00
    assert run.metrics["assembled_at_goal"].mean() >= MIN_SUCCESS  # full set: 1.00


def test_gate_splits_and_rejoins():
    run = cached_rollout("gate", N_GATE)
    d = run.docked  # (T + 1, E, A)
    split_step = (d[:-1] & ~d[1:]).any(axis=2)  # (T, E): an aux was released
    first = np.where(split_step.any(axis=0), split_step.argmax(axis=0), len(split_step))
    later = np.arange(len(split_step))[:, None] > first[None]
    rejoin = ((~d[:-1] & d[1:]).any(axis=2) & later).any(axis=0)
    whole_again = (d[1:].all(axis=2) & later).any(axis=0)
    ok = (run.metrics["splits"] >= 1) & (run.metrics["merges"] >= 2) & rejoin & whole_again
    assert ok.mean() >= MIN_SPLIT_REJOIN  # full set: 1.00


def test_the_switch_is_minded_on_gate():
    """Aux that stay docked sent exactly the leader's command; aux released sent one
    more than the release threshold away; every command has norm at most 1."""
    run = cached_rollout("gate", N_GATE)
    d, a = run.docked, run.actions
    diff = np.linalg.norm(a[:, :, 1:] - a[:, :, :1], axis=-1)  # (T, E, A)
    assert (diff[d[:-1] & d[1:]] == 0.0).all()
    released = d[:-1] & ~d[1:]
    assert released.any() and (diff[released] > run.cfg.release_distance).all()
    assert (np.linalg.norm(a, axis=-1) <= 1.0 + NORM_TOL).all()


def test_paper_success():
    run = cached_rollout("paper", N_PAPER)
    assert run.metrics["success"].mean() >= MIN_SUCCESS  # full set: 1.00
    assert (run.metrics["obstacle_collisions"] == 0).mean() >= MIN_SUCCESS  # full set: 1.00


def test_open_reaches_and_stays_assembled():
    m = cached_rollout("open", N_OPEN).metrics
    assert (m["success"] == 1).all() and (m["assembled_at_goal"] == 1).all()  # full set: 1.00
    assert (m["formation_ratio_tail"] == 1).all()  # assembled over the last 50 steps
    assert (m["splits"] == 0).all()  # never falls apart


@pytest.mark.parametrize(("task", "leader_switch"), [("forest", True), ("lab", True), ("gate", False)])
def test_other_tasks_and_the_vanilla_model(task, leader_switch):
    m = cached_rollout(task, N_OTHER, leader_switch).metrics
    assert m["success"].mean() >= MIN_SUCCESS_OTHER  # full sets: 1.00
    if task == "gate":  # vanilla: one aux escorts, the others split off and rejoin
        assert (m["splits"] >= 1).mean() >= MIN_SUCCESS_OTHER
