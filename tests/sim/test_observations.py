"""Observation layout and values of DESIGN §3 on a constructed state."""

from __future__ import annotations

import numpy as np
import pytest

from rruav_bench.sim import ObsLayout, SimConfig, observations
from tests.conftest import make_state

POS = [(0.1, 0.2), (0.3, -0.1), (-0.4, 0.5), (0.6, 0.6), (-0.2, -0.7)]
VEL = [(0.7, 0.0), (1.0, 0.0), (0.0, -1.0), (0.5, 0.5), (-0.3, 0.4)]
OBST = [(0.0, 0.9), (-0.8, -0.8)]
GOAL = (0.8, -0.5)
SLOTS = np.array([(0.1, 0), (0, 0.1), (-0.1, 0), (0, -0.1)])


@pytest.mark.parametrize(("n", "k"), [(5, 12), (4, 7), (2, 0), (5, 24)])
def test_sizes(n, k):
    lay = ObsLayout(n, k)
    assert lay.leader_dim == 2 + 4 * n + 2 * k + 2
    assert lay.aux_dim == 2 + 4 * n + 2 * k + 2 * (n - 1)


def test_leader_observation_values(cfg):
    st = make_state(POS, obstacles=OBST, goal=GOAL, vel=VEL)
    lead, aux = observations(st, cfg)
    assert lead.shape == (1, 2 + 20 + 4 + 2) and aux.shape == (1, 4, 2 + 20 + 4 + 8)
    assert lead.dtype == np.float32 and aux.dtype == np.float32
    p, v = np.array(POS), np.array(VEL)
    expect = [v[0]]
    for j in range(5):
        expect += [p[0] - p[j], v[j]]
    expect += [p[0] - np.array(o) for o in OBST]
    expect += [p[0] - np.array(GOAL)]
    np.testing.assert_allclose(lead[0], np.concatenate(expect), rtol=0, atol=1e-7)


def test_aux_observation_values(cfg):
    st = make_state(POS, obstacles=OBST, goal=GOAL, vel=VEL)
    _, aux = observations(st, cfg)
    p, v = np.array(POS), np.array(VEL)
    for i in range(4):
        me = p[i + 1]
        expect = [v[i + 1]]
        for j in range(5):
            expect += [me - p[j], v[j]]
        expect += [me - np.array(o) for o in OBST]
        expect += [me - (p[0] + s) for s in SLOTS]
        np.testing.assert_allclose(aux[0, i], np.concatenate(expect), rtol=0, atol=1e-7)


def test_layout_slices_address_the_parts(cfg):
    st = make_state(POS, obstacles=OBST, goal=GOAL, vel=VEL)
    lead, aux = observations(st, cfg)
    lay = ObsLayout(5, 2)
    np.testing.assert_allclose(lead[0, lay.goal], np.array(POS[0]) - GOAL, atol=1e-7)
    np.testing.assert_allclose(lead[0, lay.module_vel(3)], VEL[3], atol=1e-7)
    np.testing.assert_allclose(aux[0, 1, lay.module_rel(0)], np.subtract(POS[2], POS[0]), atol=1e-7)
    np.testing.assert_allclose(
        aux[0, 2, lay.slots].reshape(4, 2), np.array(POS[3]) - (np.array(POS[0]) + SLOTS), atol=1e-7
    )
    np.testing.assert_allclose(
        aux[0, 0, lay.obstacles].reshape(2, 2), np.array(POS[1]) - np.array(OBST), atol=1e-7
    )


def test_square_formation_slots():
    cfg = SimConfig(n_modules=4, formation="square")
    pos = [(0.0, 0.0), (0.5, 0.5), (-0.5, 0.5), (0.5, -0.5)]
    _, aux = observations(make_state(pos), cfg)
    lay = ObsLayout(4, 0)
    slots = np.array([(0.1, 0), (0, 0.1), (0.1, 0.1)])
    np.testing.assert_allclose(aux[0, 0, lay.slots].reshape(3, 2), np.array(pos[1]) - slots, atol=1e-7)
