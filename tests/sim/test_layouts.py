"""Seeded layouts (DESIGN §4): determinism, invariants, gate geometry, feasibility, seeds."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rruav_bench.sim import layouts as L
from rruav_bench.sim.config import SimConfig
from rruav_bench.sim.formation import slot_offsets

N_SEEDS = 50
N_GATE_SEEDS = 30
R = 0.05  # default r_u = r_o


def _layouts(task: str, n: int = N_SEEDS) -> list[L.Layout]:
    return [L.make_layout(task, seed) for seed in range(n)]


def _wall(gap: float, narrow: float = 0.06, x: float = 0.0) -> np.ndarray:
    """A vertical wall at ``x``: one gap of ``gap`` centred at y = 0, the rest ``narrow``,
    plus a cylinder touching each arena edge (every edge gap < narrow)."""
    half = gap / 2 + R
    ys = []
    y = half
    while y <= 1 - R:
        ys += [y, -y]
        y += 2 * R + narrow
    ys += [1 - R, -(1 - R)]
    return np.array([[x, v] for v in sorted(ys)])


# --- determinism -------------------------------------------------------------------
@pytest.mark.parametrize("task", list(L.TASKS))
def test_same_seed_same_layout_and_seeds_differ(task):
    a, b = L.make_layout(task, 7), L.make_layout(task, 7)
    for f in ("obstacles", "goal", "starts"):
        assert np.array_equal(getattr(a, f), getattr(b, f))
    assert a == b
    c = L.make_layout(task, 8)
    assert not np.array_equal(a.starts, c.starts)
    assert not np.array_equal(a.goal, c.goal)
    if L.TASKS[task].n_obstacles:
        assert not np.array_equal(a.obstacles, c.obstacles)
    assert a != c


@pytest.mark.parametrize("task", list(L.TASKS))
def test_only_geometry_fields_matter(task):
    cfg = L.task_config(task, lambda1=0.3, max_steps=17, leader_switch=False)
    assert L.make_layout(task, 3, cfg) == L.make_layout(task, 3)


def test_tasks_use_different_streams():
    assert not np.array_equal(L.make_layout("paper", 5).goal, L.make_layout("forest", 5).goal)


def test_layout_arrays_read_only():
    lay = L.make_layout("paper", 0)
    with pytest.raises(ValueError):
        lay.starts[0, 0] = 0.0


# --- invariants --------------------------------------------------------------------
@pytest.mark.parametrize("task", list(L.TASKS))
def test_layout_invariants(task):
    spec = L.task_spec(task)
    cfg = L.task_config(task)
    r_u, r_o, sigma = cfg.module_radius, cfg.obstacle_radius, cfg.sigma
    slots = slot_offsets(cfg.formation, r_u)
    lim = 1 - r_u
    for lay in _layouts(task):
        obs, goal, starts = lay.obstacles, lay.goal, lay.starts
        assert obs.shape == (spec.n_obstacles, 2) and obs.dtype == np.float64
        assert goal.shape == (2,) and goal.dtype == np.float64
        assert starts.shape == (spec.n_modules, 2) and starts.dtype == np.float64
        assert np.all(np.abs(obs) <= 1.0)
        assert np.all(np.abs(starts) <= lim) and np.all(np.abs(goal) <= lim)
        gap = np.linalg.norm(starts[:, None] - starts[None], axis=-1)
        assert gap[np.triu_indices(spec.n_modules, 1)].min() >= 2 * r_u + sigma
        if spec.n_obstacles:
            clear = np.linalg.norm(np.vstack((starts, goal))[:, None] - obs[None], axis=-1)
            assert clear.min() >= r_o + r_u + sigma
        to_slot = np.linalg.norm(starts[1:, None] - (starts[0] + slots)[None], axis=-1)
        assert to_slot.min() > cfg.dock_tolerance
        assert np.linalg.norm(goal - starts[0]) > cfg.goal_tolerance
        # the assembled vehicle fits at the goal: inside the arena, clear of obstacles
        at_goal = goal + slots
        assert np.all(np.abs(at_goal) <= lim)
        if spec.n_obstacles:
            assert np.linalg.norm(at_goal[:, None] - obs[None], axis=-1).min() >= r_o + r_u + sigma
        assert L.is_feasible(obs, starts[0], goal, cfg, "module")
        for aux in starts[1:]:
            assert L.is_feasible(obs, starts[0], aux, cfg, "module")


@pytest.mark.parametrize("task", ["paper", "forest", "open"])
def test_random_field_choices(task):
    for lay in _layouts(task):
        assert np.linalg.norm(lay.goal - lay.starts[0]) >= L.GOAL_MIN_DISTANCE
        assert np.linalg.norm(lay.starts[1:] - lay.starts[0], axis=1).max() <= L.AUX_START_RADIUS
        if len(lay.obstacles):
            assert np.all(np.abs(lay.obstacles) <= 1 - R)
            d = np.linalg.norm(lay.obstacles[:, None] - lay.obstacles[None], axis=-1)
            assert d[np.triu_indices(len(d), 1)].min() >= 2 * R


def test_lab_band_and_sides():
    for lay in _layouts("lab"):
        assert np.all(np.abs(lay.obstacles[:, 0]) <= L.LAB_BAND_HALF_WIDTH)
        side = np.sign(lay.starts[0, 0])
        assert side * lay.starts[0, 0] >= L.LAB_START_MIN_X
        assert np.all(side * lay.starts[1:, 0] >= L.LAB_AUX_MIN_X)
        assert -side * lay.goal[0] >= L.LAB_START_MIN_X


# --- gate ----------------------------------------------------------------------------
def _gate_gaps(obstacles: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Inner gaps (surface to surface, bottom to top), bottom and top edge gaps."""
    c = obstacles[np.argsort(obstacles[:, 1])]
    inner = np.linalg.norm(np.diff(c, axis=0), axis=1) - 2 * R
    return inner, (c[0, 1] - R) + 1.0, 1.0 - (c[-1, 1] + R)


def test_gate_geometry():
    cfg = L.task_config("gate")
    for seed in range(N_GATE_SEEDS):
        lay = L.make_layout("gate", seed)
        obs = lay.obstacles
        assert obs.shape == (12, 2)
        c = obs[np.argsort(obs[:, 1])]
        direction = c[-1] - c[0]
        tilt = math.degrees(math.atan2(abs(direction[0]), direction[1]))
        assert tilt <= L.GATE_MAX_TILT_DEG + 1e-9
        u = direction / np.linalg.norm(direction)
        off_line = (c - c[0]) @ np.array([u[1], -u[0]])
        assert np.abs(off_line).max() < 1e-9  # collinear
        x_at_0 = c[0, 0] - c[0, 1] * u[0] / u[1]
        assert abs(x_at_0) <= L.GATE_X_JITTER + 1e-9
        inner, bottom, top = _gate_gaps(obs)
        wide = (inner >= 0.12) & (inner <= 0.28)
        assert 2 <= wide.sum() <= 3
        assert np.all(inner[~wide] < 0.09)
        assert 0 <= bottom < 0.09 and 0 <= top < 0.09
        assert L.crossing_blocked(obs, cfg, "formation")
        assert not L.crossing_blocked(obs, cfg, "module")
        start, goal = lay.starts[0], lay.goal
        assert not L.is_feasible(obs, start, goal, cfg, "formation", resolution=0.01)
        assert L.is_feasible(obs, start, goal, cfg, "module", resolution=L.GATE_RESOLUTION)
        # leader and aux on one side, goal on the other
        normal = np.array([u[1], -u[0]])
        dist_start, dist_goal = (start - c[0]) @ normal, (goal - c[0]) @ normal
        dist_aux = (lay.starts[1:] - c[0]) @ normal
        side = np.sign(dist_start)
        assert side * dist_start >= L.GATE_LEADER_MIN_DISTANCE - 1e-9
        assert np.all(side * dist_aux >= L.GATE_AUX_MIN_DISTANCE - 1e-9)
        assert -side * dist_goal >= L.GATE_LEADER_MIN_DISTANCE - 1e-9


def test_gate_start_sides_vary():
    sides = {np.sign(L.make_layout("gate", s).starts[0, 0]) for s in range(20)}
    assert sides == {-1.0, 1.0}


@pytest.mark.parametrize(("gap", "plus_passes"), [(0.20, False), (0.32, True)])
def test_hand_built_wall(gap, plus_passes):
    cfg = L.task_config("gate")
    wall = _wall(gap)
    inner, bottom, top = _gate_gaps(wall)
    assert np.isclose(inner.max(), gap) and np.sort(inner)[-2] < 0.09
    assert bottom < 0.09 and top < 0.09
    start, goal = np.array([-0.6, 0.0]), np.array([0.6, 0.0])
    assert L.crossing_blocked(wall, cfg, "formation") is (not plus_passes)
    assert L.is_feasible(wall, start, goal, cfg, "formation", resolution=0.005) is plus_passes
    assert L.crossing_blocked(wall, cfg, "module") is False
    assert L.is_feasible(wall, start, goal, cfg, "module", resolution=0.005) is True


def test_wall_of_narrow_gaps_blocks_a_module():
    cfg = L.task_config("gate")
    wall = _wall(0.08)
    assert L.crossing_blocked(wall, cfg, "module")
    assert not L.is_feasible(wall, np.array([-0.6, 0.0]), np.array([0.6, 0.0]), cfg)


# --- is_feasible soundness -------------------------------------------------------------
def test_is_feasible_resolves_a_narrow_gap():
    cfg = L.task_config("paper")
    start, goal = np.array([-0.5, 0.0]), np.array([0.5, 0.0])
    assert L.is_feasible(_wall(0.11), start, goal, cfg, "module", resolution=0.0025)
    assert not L.crossing_blocked(_wall(0.11), cfg, "module")


@pytest.mark.parametrize("resolution", [None, 0.02, 0.005, 0.0025, 0.001])
def test_is_feasible_never_passes_a_closed_gap(resolution):
    cfg = L.task_config("paper")
    start, goal = np.array([-0.5, 0.0]), np.array([0.5, 0.0])
    assert not L.is_feasible(_wall(0.09), start, goal, cfg, "module", resolution=resolution)
    assert L.crossing_blocked(_wall(0.09), cfg, "module")


def test_is_feasible_endpoints():
    cfg = L.task_config("paper")
    obs = np.array([[0.0, 0.0]])
    far = np.array([0.6, 0.6])
    assert not L.is_feasible(obs, np.array([0.09, 0.0]), far, cfg)  # start in contact
    assert not L.is_feasible(obs, far, np.array([0.0, 0.05]), cfg)  # goal in contact
    assert not L.is_feasible(obs, np.array([0.97, 0.0]), far, cfg)  # start outside
    assert L.is_feasible(obs, np.array([0.2, 0.0]), np.array([-0.2, 0.0]), cfg)
    assert L.is_feasible(np.zeros((0, 2)), np.array([-0.95, -0.95]), np.array([0.95, 0.95]), cfg)
    # the "+" does not fit with its leader 0.1 from the arena edge
    assert not L.is_feasible(np.zeros((0, 2)), np.array([0.9, 0.0]), far, cfg, "formation")


@settings(max_examples=40, deadline=None)
@given(
    gap=st.floats(0.05, 0.40),
    tilt=st.floats(-10.0, 10.0),
    footprint=st.sampled_from(L.FOOTPRINTS),
)
def test_feasible_implies_not_blocked(gap, tilt, footprint):
    """Soundness against the exact test: a path found on the grid crosses the wall."""
    cfg = L.task_config("gate")
    t = math.radians(tilt)
    wall = _wall(gap) @ np.array([[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]])
    wall = wall[np.abs(wall[:, 1]) <= 1 - R]
    start, goal = np.array([-0.6, 0.0]), np.array([0.6, 0.0])
    if L.is_feasible(wall, start, goal, cfg, footprint, resolution=0.005):
        assert not L.crossing_blocked(wall, cfg, footprint)


def test_is_feasible_bad_input():
    cfg = L.task_config("paper")
    p = np.zeros(2)
    with pytest.raises(ValueError, match="footprint"):
        L.is_feasible(np.zeros((0, 2)), p, p, cfg, footprint="vehicle")
    with pytest.raises(ValueError, match="resolution"):
        L.is_feasible(np.zeros((0, 2)), p, p, cfg, resolution=0.0)
    with pytest.raises(ValueError, match="footprint"):
        L.crossing_blocked(np.zeros((0, 2)), cfg, footprint="vehicle")


# --- seeds ---------------------------------------------------------------------------------
def test_heldout_seeds():
    held = L.heldout_seeds("paper")
    assert held.shape == (100,) and held.dtype == np.int64
    assert np.array_equal(held, L.heldout_seeds("paper"))
    assert L.heldout_seeds("gate", n=7).shape == (7,)
    assert L.heldout_seeds("lab", n=0).shape == (0,)
    assert held.min() >= L.TRAINING_SEED_END
    assert len(set(held.tolist())) == 100
    train = L.training_seed(np.random.default_rng(0), size=100_000)
    assert train.min() >= 0 and train.max() < L.TRAINING_SEED_END
    assert not set(train.tolist()) & set(held.tolist())
    one = L.training_seed(np.random.default_rng(1))
    assert isinstance(one, int) and 0 <= one < L.TRAINING_SEED_END
    lay = L.make_layout("paper", int(held[0]))
    assert lay.seed == held[0]
    with pytest.raises(ValueError, match="n must be"):
        L.heldout_seeds("paper", n=-1)
    with pytest.raises(ValueError, match="allowed"):
        L.heldout_seeds("nope")


@pytest.mark.parametrize("seed", [-1, 1.5, True, "3", None])
def test_bad_seed(seed):
    with pytest.raises(ValueError, match="seed"):
        L.make_layout("paper", seed)


# --- task_spec / task_config ------------------------------------------------------------
def test_task_spec_and_config():
    assert set(L.TASKS) == {"paper", "gate", "open", "forest", "lab"}
    assert [L.TASKS[t].n_obstacles for t in ("paper", "gate", "open", "forest", "lab")] == [
        12, 12, 0, 24, 7,
    ]
    with pytest.raises(ValueError, match=r"unknown task 'nope'.*paper.*gate.*open.*forest.*lab"):
        L.task_spec("nope")
    with pytest.raises(ValueError, match="allowed"):
        L.make_layout("nope", 0)
    lab = L.task_config("lab")
    assert (lab.n_modules, lab.formation) == (4, "square")
    assert L.task_config("paper").n_modules == 5
    assert L.task_config("lab", base=SimConfig(sigma=0.03)).sigma == 0.03
    assert L.task_config("paper", sigma=0.02).sigma == 0.02
    assert L.task_config("paper", n_modules=2, formation="line").formation == "line"
    with pytest.raises(ValueError, match="unknown key"):
        L.task_config("paper", not_a_field=1)
    with pytest.raises(ValueError, match="sigma"):
        L.task_config("paper", sigma=-1.0)


def test_make_layout_other_geometry():
    cfg = L.task_config("paper", n_modules=2, formation="line", sigma=0.02)
    lay = L.make_layout("paper", 4, cfg)
    assert lay.starts.shape == (2, 2)
    assert lay != L.make_layout("paper", 4)


@pytest.mark.parametrize(("n", "formation"), [(2, "line"), (4, "square")])
def test_gate_refuses_a_formation_it_cannot_block(n, formation):
    cfg = L.task_config("gate", n_modules=n, formation=formation)
    with pytest.raises(ValueError, match="no wall can block it"):
        L.make_layout("gate", 0, cfg)
