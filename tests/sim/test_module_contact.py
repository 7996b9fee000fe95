"""Module contact by depth: only overlaps deeper than MODULE_CONTACT_DEPTH r_u count
as contact (``module_contact_steps``); ``module_penetration`` sums the depths."""

from __future__ import annotations

import numpy as np
import pytest

from rruav_bench.sim import SimConfig, kernels, step
from rruav_bench.suite.evaluation import recorded_metrics
from tests.conftest import actions, make_state

FAR = [(-0.6, 0.6), (-0.6, -0.6)]
STILL = (0.0, 0.0)
E = 0


@pytest.fixture
def cfg() -> SimConfig:
    return SimConfig(dock_tolerance=0.001)  # a tiny capture radius keeps close aux free


def test_the_tolerance_is_a_fifth_of_a_radius(cfg):
    assert kernels.kernel_params(cfg).contact_depth == pytest.approx(0.2 * 0.05)


def test_a_graze_overlaps_but_is_no_contact(cfg):
    # two free aux 0.095 apart: they overlap by 2 r_u - 0.095 = 0.005, half the tolerance
    st = make_state([(0, 0), (0.5, 0.5), (0.595, 0.5), *FAR])
    ev = step(st, actions(*[STILL] * 5), cfg)[1]
    assert ev.module_contact[0] and not ev.module_contact_deep[0]
    assert ev.module_penetration[0] == pytest.approx(0.005, abs=1e-12)


def test_a_pass_through_is_a_contact(cfg):
    # a free aux 0.04 from another's centre: 0.06 deep, six times the tolerance
    st = make_state([(0, 0), (0.5, 0.5), (0.54, 0.5), *FAR])
    ev = step(st, actions(*[STILL] * 5), cfg)[1]
    assert ev.module_contact[0] and ev.module_contact_deep[0]
    assert ev.module_penetration[0] == pytest.approx(0.06, abs=1e-12)


def test_depths_add_up_over_pairs(cfg):
    # aux 1 overlaps aux 0 by 0.03 and aux 2 by 0.02
    st = make_state([(0, 0), (0.5, 0.5), (0.57, 0.5), (0.65, 0.5), FAR[1]])
    ev = step(st, actions(*[STILL] * 5), cfg)[1]
    assert ev.module_penetration[0] == pytest.approx(0.03 + 0.02, abs=1e-12)
    assert ev.module_contact_deep[0]


def test_the_step_of_a_release_is_no_contact():
    # the east aux, docked, turns away from the leader: released, it leaves its
    # slot, which touches the leader (centres exactly 2 r_u apart: no overlap)
    cfg = SimConfig()
    st = make_state([(0, 0), (0.1, 0), *FAR, (0.5, -0.5)], slot_of=[E, -1, -1, -1])
    new, ev = step(st, actions((0, 1), (1, 0), STILL, STILL, STILL), cfg)
    assert ev.released[0] and new.slot_of[0, 0] == -1
    assert not ev.module_contact[0] and not ev.module_contact_deep[0]
    assert ev.module_penetration[0] == 0.0
    # docked modules touch their neighbours in the "+" without any contact
    st = make_state([(0, 0), (0.1, 0), (0, 0.1), (-0.1, 0), (0, -0.1)], slot_of=[0, 1, 2, 3])
    ev = step(st, actions(*[STILL] * 5), cfg)[1]
    assert not ev.module_contact[0] and ev.module_penetration[0] == 0.0


def test_a_hand_built_episode_counts_the_deep_steps_only(cfg):
    # 4 steps: apart, a graze (0.005), a pass-through (0.06), apart again
    t = 4
    pos = np.zeros((1, t + 1, 5, 2), dtype=np.float64)
    pos[0, :, 0] = (0.0, 0.0)
    pos[0, :, 3:] = FAR
    aux1 = [(0.5, 0.3), (0.5, 0.405), (0.5, 0.46), (0.5, 0.3), (0.5, 0.3)]
    pos[0, :, 1] = (0.5, 0.5)
    pos[0, :, 2] = aux1
    traj = {
        "layout_seed": np.array([7]), "length": np.array([t]), "pos": pos.astype(np.float32),
        "slot_of": np.full((1, t + 1, 4), -1, dtype=np.int8), "rewards": np.zeros((1, t, 5), np.float32),
        "obstacles": np.zeros((1, 0, 2), np.float32),
    }
    row = recorded_metrics(traj, cfg).iloc[0]
    assert row["module_collisions"] == 2
    assert row["module_contact_steps"] == 1
    assert row["module_penetration"] == pytest.approx(0.005 + 0.06, abs=1e-6)  # float32 positions


def test_the_episode_metrics_sum_the_steps():
    # the Sim's accumulators agree with step-by-step contacts on a planner episode
    from rruav_bench.algos.planner import Planner
    from rruav_bench.sim import Sim, heldout_seeds, task_config

    cfg = task_config("gate", max_steps=120)
    sim = Sim(cfg, task="gate", num_envs=1, layout_seeds=heldout_seeds("gate", 1), autoreset=False)
    obs, _ = sim.reset()
    planner = Planner(cfg, sim.spec.n_obstacles)
    deep, depth, p = 0, 0.0, kernels.kernel_params(cfg)
    while True:
        obs, _, term, trunc, info = sim.step(planner.predict(obs))
        st = sim.state
        _, _, d, x = kernels.contacts_env(st.pos[0], st.slot_of[0], st.obstacles[0], p)
        deep, depth = deep + d, depth + x
        if term[0] or trunc[0]:
            break
    m = info["metrics"]
    assert m["module_contact_steps"][0] == deep > 0
    assert m["module_penetration"][0] == pytest.approx(depth, rel=1e-12)
    assert m["module_contact_steps"][0] < m["module_collisions"][0]  # the planner's grazes
