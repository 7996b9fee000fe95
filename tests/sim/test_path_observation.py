"""``SimConfig.observe_path``: every agent's observation ends with its module's path
length to the goal and the direction of the path's first leg, against paths
computed by hand; the simulator, the pure functions, the env and the planner agree."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rruav_bench.sim import Sim, SimConfig, observations, step, task_config
from rruav_bench.sim.geodesic import goal_field, grid_cells, path_features
from rruav_bench.sim.observations import ObsLayout
from tests.conftest import make_state, planner_actions

CONTACT, LIM = 0.1, 0.95  # r_o + r_u, 1 - r_u
# cylinders every 0.08 along x = 0 (no module passes between two) but a gap between
# the ones at y = 0.40 and y = 0.64: free centres 0.50 < y < 0.54
WALL = [(0.0, y) for y in np.arange(-0.96, 0.97, 0.08) if abs(y - 0.5) > 0.1]


def features(p, goal, obstacles) -> np.ndarray:
    obstacles = np.asarray(obstacles, dtype=np.float64).reshape(-1, 2)
    field = goal_field(obstacles, np.asarray(goal, float), CONTACT, LIM)
    n, h = grid_cells()
    return path_features(field[None], np.asarray([[p]], float), np.asarray([goal], float), obstacles[None],
                         CONTACT, n, h, np.empty((1, 1, 3)))[0, 0]


def tangent(p, centre, radius, side: int) -> np.ndarray:
    """Unit direction from ``p`` of the tangent to a circle (side +1: counter-clockwise of the centre)."""
    v = np.subtract(centre, p)
    a = math.atan2(v[1], v[0]) + side * math.asin(radius / np.linalg.norm(v))
    return np.array([math.cos(a), math.sin(a)])


def angle(u, v) -> float:
    return math.degrees(math.acos(min(1.0, float(np.dot(u, v)) / np.linalg.norm(u) / np.linalg.norm(v))))


def test_a_clear_line_is_straight_at_the_goal():
    f = features((-0.5, 0.2), (0.4, -0.3), [(0.0, 0.8)])
    assert f == pytest.approx([math.hypot(0.9, 0.5), 0.9 / math.hypot(0.9, 0.5), -0.5 / math.hypot(0.9, 0.5)],
                              abs=1e-12)
    assert features((0.4, -0.3), (0.4, -0.3), []) == pytest.approx([0.0, 0.0, 0.0])  # on the goal


def test_around_one_cylinder_the_first_leg_is_the_shorter_tangent():
    # from just above the axis the path passes above the cylinder: the first leg is
    # the upper tangent, 5.8° above the axis; the 16-connected field resolves it to ~8°
    f = features((-0.5, 0.05), (0.5, 0.0), [(0.0, 0.0)])
    assert angle(f[1:], tangent((-0.5, 0.05), (0.0, 0.0), CONTACT, +1)) < 10.0
    assert f[2] > 0.0  # above, not below
    assert np.linalg.norm(f[1:]) == pytest.approx(1.0)


def test_behind_a_wall_the_first_leg_heads_for_the_gap():
    # the straight line to the goal is blocked: the path runs by the cylinder at
    # (0, 0.40) into the gap above it
    f = features((-0.5, 0.0), (0.5, 0.0), WALL)
    assert angle(f[1:], tangent((-0.5, 0.0), (0.0, 0.40), CONTACT, +1)) < 3.0
    assert f[0] == pytest.approx(2 * math.hypot(0.5, 0.52), rel=0.03)
    # at the gap's far mouth the goal is in sight: straight at it
    inside = features((0.05, 0.52), (0.5, 0.0), WALL)
    length = math.hypot(0.45, 0.52)
    assert inside == pytest.approx([length, 0.45 / length, -0.52 / length])


def test_the_columns_of_every_agent():
    # N = 5 in the "+" around (-0.5, 0), a cylinder far off the paths, goal at (0.5, 0)
    starts = [(-0.5, 0.0), (-0.4, 0.0), (-0.5, 0.1), (-0.6, 0.0), (-0.5, -0.1)]
    st = make_state(starts, obstacles=[(0.0, 0.9)], goal=(0.5, 0.0))
    cfg = SimConfig(observe_path=True)
    lay = ObsLayout.of(cfg, 1)
    assert (lay.leader_dim, lay.aux_dim) == (ObsLayout(5, 1).leader_dim + 3, ObsLayout(5, 1).aux_dim + 3)
    lead, aux = observations(st, cfg)
    plain = observations(st, SimConfig())
    assert lead[:, : lay.leader_dim - 3] == pytest.approx(plain[0])  # the paper's columns unchanged
    assert aux[:, :, : lay.aux_dim - 3] == pytest.approx(plain[1])
    for m, (x, y) in enumerate(starts):
        want = np.array([math.hypot(0.5 - x, y), (0.5 - x), -y]) / [1.0, *[math.hypot(0.5 - x, y)] * 2]
        got = lead[0, lay.path_cols(True)] if m == 0 else aux[0, m - 1, lay.path_cols(False)]
        assert got == pytest.approx(want, abs=1e-6)


def test_the_simulator_writes_what_the_pure_functions_say():
    cfg = task_config("gate", observe_path=True)
    sim = Sim(cfg, task="gate", num_envs=3, seed=2, autoreset=True)
    obs, _ = sim.reset()
    rng = np.random.default_rng(0)
    for t in range(cfg.max_steps + 5):  # through an autoreset
        state = sim.state.copy()
        acts = rng.uniform(-1, 1, (3, 5, 2))
        obs, *_, info = sim.step(acts)
        if len(info["done_envs"]):
            assert t == cfg.max_steps - 1
            final = info["final_obs"]
            want = step(state, acts, cfg)[1].obs
            assert final[0] == pytest.approx(want[0][info["done_envs"]])
        for got, want in zip(obs, observations(sim.state, cfg), strict=True):
            assert got == pytest.approx(want, abs=1e-6)


def test_the_planner_reads_past_the_path_columns():
    # the planner reads its slices: the same layouts give the same commands
    runs = [planner_actions(task_config("gate", observe_path=observe), "gate", 40, num_envs=2, seed=3)
            for observe in (False, True)]
    assert runs[0] == pytest.approx(runs[1])
