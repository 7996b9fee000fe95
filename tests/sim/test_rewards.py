"""Reward terms of DESIGN §2 against values computed by hand on constructed
states, for the corrected default and for the paper's literal model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rruav_bench.sim import SimConfig, reward_terms, rewards
from tests.conftest import make_state

FAR = [(0.6, 0.0), (0.0, 0.6), (-0.6, 0.0)]  # three aux far from the leader at (0, 0)


def approx(x):
    return pytest.approx(x, rel=1e-6, abs=1e-7)


# --- dr: assignment against the literal min ------------------------------------------
def test_dr_one_aux_by_the_leader_literal_small_assignment_large(cfg, literal):
    # aux_0 sits on the leader: 0.1 from every slot. The literal Σ_slots min_aux
    # is satisfied by it alone; the assignment gives it one slot (S) and sends
    # aux_1..3 (0.5 from E, N, W respectively) to the others.
    st = make_state([(0, 0), (0, 0), *FAR])
    assert reward_terms(st, literal).dr[0] == approx(0.4)
    assert reward_terms(st, cfg).dr[0] == approx(0.1 + 3 * 0.5)
    # any other assignment is longer: aux_0 to E forces aux_1 onto N or S (√0.37)
    assert 0.1 + math.sqrt(0.37) + 0.5 + 0.5 > 1.6


def test_dr_assignment_equals_brute_force_over_permutations(cfg):
    rng = np.random.default_rng(3)
    pos = rng.uniform(-0.9, 0.9, (5, 2))
    st = make_state(pos)
    slots = pos[0] + np.array([(0.1, 0), (0, 0.1), (-0.1, 0), (0, -0.1)])
    d = np.linalg.norm(pos[1:, None] - slots[None], axis=-1)
    from scipy.optimize import linear_sum_assignment

    r, c = linear_sum_assignment(d)
    assert reward_terms(st, cfg).dr[0] == approx(d[r, c].sum())
    assert reward_terms(st, SimConfig(dr_mode="min")).dr[0] == approx(d.min(axis=0).sum())


def test_aux_reward_is_weighted_sum(cfg, literal):
    st = make_state([(0, 0), (0, 0), *FAR])
    r = rewards(st, cfg)[0]
    # default: aux_0 is undocked and overlaps the leader fully: pr = 2 r_u - 0 = 0.1
    assert r[1] == approx(-(0.1 * 1.6 + 0.4 * 0.1))
    assert r[2] == approx(-(0.1 * 1.6))
    # literal: pr cancelled near the leader, no leader-overlap term
    rl = rewards(st, literal)[0]
    assert rl[1:] == approx(np.full(4, -0.1 * 0.4))
    assert r.dtype == np.float32


# --- pr -------------------------------------------------------------------------------
def test_pr_cancelled_between_docked_aux_but_not_undocked(cfg, literal):
    # E and N slots are √2·0.1 = 0.1414 apart, inside 2 r_u + σ = 0.15
    pos = [(0, 0), (0.1, 0), (0, 0.1), (-0.6, 0.5), (0.6, -0.5)]
    pc = 0.15 - math.sqrt(0.02)
    docked = make_state(pos, slot_of=[0, 1, -1, -1])
    assert reward_terms(docked, cfg).pr[0] == approx([0, 0, 0, 0])
    undocked = make_state(pos)
    assert reward_terms(undocked, cfg).pr[0] == approx([pc, pc, 0, 0])
    # one docked, one not: they are not docked together
    mixed = make_state(pos, slot_of=[0, -1, -1, -1])
    assert reward_terms(mixed, cfg).pr[0] == approx([pc, pc, 0, 0])
    # literal: both within 4 r_u + σ = 0.25 of the leader: cancelled
    assert reward_terms(undocked, literal).pr[0] == approx([0, 0, 0, 0])


def test_pr_undocked_aux_pays_for_overlapping_the_leader(cfg, literal):
    st = make_state([(0, 0), (0.06, 0), *FAR])
    assert reward_terms(st, cfg).pr[0, 0] == approx(0.1 - 0.06)
    assert reward_terms(st, literal).pr[0, 0] == approx(0.0)
    docked = make_state([(0, 0), (0.1, 0), *FAR], slot_of=[0, -1, -1, -1])
    assert reward_terms(docked, cfg).pr[0, 0] == approx(0.0)


def test_pr_literal_cancellation_depends_on_the_aux_own_distance(cfg, literal):
    # aux_0 and aux_1 0.1 apart (pc 0.05 each); leader 0.2 from aux_0 (within
    # 0.25: cancelled) and 0.3 from aux_1 (not cancelled)
    pos = [(0.3, 0), (0.5, 0), (0.6, 0), (-0.6, 0.5), (-0.6, -0.5)]
    st = make_state(pos)
    assert reward_terms(st, literal).pr[0] == approx([0.0, 0.05, 0, 0])
    assert reward_terms(st, cfg).pr[0] == approx([0.05, 0.05, 0, 0])


# --- or -------------------------------------------------------------------------------
def test_or_sums_over_obstacles_within_the_warning_margin(cfg):
    # aux_0 0.12 from one cylinder, 0.14 from another, 0.3 from a third
    pos = [(0, 0.5), (0, 0), *FAR]
    obstacles = [(0.12, 0), (0, -0.14), (-0.3, 0)]
    st = make_state(pos, obstacles=obstacles)
    t = reward_terms(st, cfg)
    assert t.or_[0, 1] == approx(0.03 + 0.01)
    r = rewards(st, cfg)[0, 1]
    assert r == approx(-(0.1 * t.dr[0] + 0.4 * t.pr[0, 0] + 0.7 * 0.04))


# --- leader ---------------------------------------------------------------------------
def test_leader_pays_for_its_docked_aux(cfg, literal):
    # leader at the origin, goal 0.5 away; E aux 0.12 from a cylinder
    pos = [(0, 0), (0.1, 0), (0, 0.6), (-0.6, 0), (0, -0.6)]
    obstacles = [(0.22, 0)]
    docked = make_state(pos, obstacles=obstacles, goal=(-0.5, 0), slot_of=[0, -1, -1, -1])
    undocked = make_state(pos, obstacles=obstacles, goal=(-0.5, 0))
    assert rewards(docked, cfg)[0, 0] == approx(-(0.1 * 0.5 + 0.7 * 0.03))
    assert rewards(undocked, cfg)[0, 0] == approx(-(0.1 * 0.5))
    assert rewards(docked, literal)[0, 0] == approx(-(0.1 * 0.5))
    # the leader's own obstacle term counts in both models
    near = make_state(pos, obstacles=[(-0.13, 0)], goal=(-0.5, 0))
    assert rewards(near, literal)[0, 0] == approx(-(0.1 * 0.5 + 0.7 * 0.02))


def test_weights_switch_terms_off(cfg):
    pos = [(0, 0), (0.06, 0), (0.12, 0.2), *FAR[:2]]
    st = make_state(pos, obstacles=[(0.2, 0.3), (-0.13, 0)], goal=(0.5, 0.5))
    t = reward_terms(st, cfg)
    for field, expect in [
        ("w_dr", lambda r: r[1] == approx(-(0.4 * t.pr[0, 0] + 0.7 * t.or_[0, 1]))),
        ("w_pr", lambda r: r[1] == approx(-(0.1 * t.dr[0] + 0.7 * t.or_[0, 1]))),
        ("w_or_aux", lambda r: r[2] == approx(-(0.1 * t.dr[0] + 0.4 * t.pr[0, 1]))),
        ("w_goal", lambda r: r[0] == approx(-0.7 * t.or_[0, 0])),
        ("w_or_leader", lambda r: r[0] == approx(-0.1 * t.goal_dist[0])),
    ]:
        assert expect(rewards(st, cfg.replace(**{field: 0.0}))[0]), field
    assert t.or_[0, 2] > 0 and t.pr[0, 0] > 0 and t.or_[0, 0] > 0


def test_rewards_are_never_positive_and_batched(cfg):
    rng = np.random.default_rng(0)
    from rruav_bench.sim import State

    pos = rng.uniform(-0.95, 0.95, (64, 5, 2))
    st = State(pos=pos, obstacles=rng.uniform(-1, 1, (64, 12, 2)), goal=rng.uniform(-1, 1, (64, 2)))
    r = rewards(st, cfg)
    assert r.shape == (64, 5) and (r <= 0).all()
    one = rewards(State(pos=pos[7:8], obstacles=st.obstacles[7:8], goal=st.goal[7:8]), cfg)
    np.testing.assert_array_equal(one[0], r[7])
