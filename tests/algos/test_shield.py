"""The cylinder shield (``MaddpgConfig.shield_margin``): moves cut by hand, and a
controller that ignores the cylinders no longer touches them."""

from __future__ import annotations

import numpy as np
import pytest

from rruav_bench.algos.shield import FAR, PASSES, cut_moves, shield_actions
from rruav_bench.sim import ObsLayout, Sim, SimConfig, observations, task_config
from rruav_bench.sim.heuristic import HomingPolicy
from tests.conftest import make_state

CFG = SimConfig(n_modules=2, formation="line")
LAY = ObsLayout.of(CFG, 1)


def shielded(pos, cylinder, actions, margin=0.0, slot_of=None):
    st = make_state(pos, obstacles=[cylinder], goal=(0.9, 0.9), slot_of=slot_of)
    return shield_actions(observations(st, CFG), np.asarray([actions], float), CFG, LAY, margin)[0]


def test_a_free_aux_keeps_the_tangential_part_of_a_move_into_a_cylinder():
    # the aux 0.105 from the cylinder's centre (contact at 0.1), commanding straight
    # at it and sideways: the inward part is cut, the sideways part stays
    got = shielded([(-0.5, -0.5), (0.0, 0.0)], (0.105, 0.0), [(0.0, 0.0), (0.8, 0.5)])
    assert got[1] == pytest.approx([0.0, 0.5])
    assert got[0] == pytest.approx([0.0, 0.0])
    start = [(-0.5, -0.5), (0.0, 0.0)]
    # moving away or passing wide: untouched
    assert shielded(start, (0.105, 0.0), [(0, 0), (-1.0, 0.0)])[1] == pytest.approx([-1, 0])
    assert shielded(start, (0.105, 0.5), [(0, 0), (1.0, 0.0)])[1] == pytest.approx([1, 0])
    # a command longer than 1 is clipped as the model clips it
    assert shielded(start, (0.9, 0.9), [(0, 0), (3.0, 4.0)])[1] == pytest.approx([0.6, 0.8])


def test_the_leader_is_shielded_for_its_docked_members():
    # aux docked east of the leader at (0.1, 0), the cylinder 0.105 east of the aux:
    # the leader's eastward command would press the aux into it
    pos = [(0.0, 0.0), (0.1, 0.0)]
    docked = shielded(pos, (0.205, 0.0), [(1.0, 0.0), (1.0, 0.0)], slot_of=[0])
    assert docked[0] == pytest.approx([0.0, 0.0])
    assert docked[1] == pytest.approx([1.0, 0.0])  # a docked aux's own command is left alone
    free = shielded([(0.0, 0.0), (0.1, 0.3)], (0.205, 0.0), [(1.0, 0.0), (0.0, 0.0)])
    assert free[0] == pytest.approx([1.0, 0.0])  # alone, the leader is far from it


@pytest.mark.parametrize("rule", ["distance", "cosine"])
def test_a_docked_aux_the_switch_releases_is_shielded_as_a_free_one(rule):
    # aux docked east of the leader, a cylinder 0.105 north of the aux: the leader
    # flies west, the aux commands north (released under either rule), into it
    cfg = SimConfig(n_modules=2, formation="line", switch_rule=rule)
    st = make_state([(0.0, 0.0), (0.1, 0.0)], obstacles=[(0.1, 0.105)], goal=(0.9, 0.9), slot_of=[0])
    got = shield_actions(observations(st, cfg), np.array([[(-1.0, 0.0), (0.0, 1.0)]]), cfg, LAY, 0.0)[0]
    assert got[1] == pytest.approx([0.0, 0.0])
    # commanding with the leader it stays docked: its own command is left alone
    kept = shield_actions(observations(st, cfg), np.array([[(-1.0, 0.0), (-0.9, 0.4)]]), cfg, LAY, 0.0)[0]
    assert kept[1] == pytest.approx([-0.9, 0.4])


def test_switch_off_the_combinations_mean_command_is_shielded():
    # vanilla model: the combination moves with the mean of its members' commands.
    # Aux docked east at (0.1, 0), the cylinder 0.105 east of it; the leader commands
    # north, the aux east: the mean (0.5, 0.5) would press the aux into it and is cut
    # to (0, 0.5). Each command is the cut mean plus its deviation (-0.5, 0.5) and
    # (0.5, -0.5) times lam, the largest factor keeping the leader's norm within 1:
    # |(0, 0.5) + lam (-0.5, 0.5)| = 1, lam = (sqrt 7 - 1) / 2
    cfg = SimConfig(n_modules=2, formation="line", leader_switch=False)
    st = make_state([(0.0, 0.0), (0.1, 0.0)], obstacles=[(0.205, 0.0)], goal=(0.9, 0.9), slot_of=[0])
    got = shield_actions(observations(st, cfg), np.array([[(0.0, 1.0), (1.0, 0.0)]]), cfg, LAY, 0.0)[0]
    lam = (np.sqrt(7.0) - 1.0) / 2.0
    assert got[0] == pytest.approx([-lam / 2, 0.5 + lam / 2])
    assert got[1] == pytest.approx([lam / 2, 0.5 - lam / 2])
    assert got.mean(0) == pytest.approx([0.0, 0.5])
    assert np.linalg.norm(got[0]) == pytest.approx(1.0)
    # a mean that leaves the cylinder is left alone
    away = np.array([[(0.0, 1.0), (-1.0, 0.0)]])
    assert shield_actions(observations(st, cfg), away, cfg, LAY, 0.0)[0] == pytest.approx(away[0])


def test_switch_off_an_aux_that_breaks_away_is_shielded_as_a_free_one():
    # magnet_hold 0.5: the aux commanding north is 0.71 from the mean (-0.5, 0.5) and
    # breaks away (docs/model.md 8), into the cylinder 0.105 north of it: cut to nothing;
    # the leader flies on alone, far from it
    cfg = SimConfig(n_modules=2, formation="line", leader_switch=False, magnet_hold=0.5)
    st = make_state([(0.0, 0.0), (0.1, 0.0)], obstacles=[(0.1, 0.105)], goal=(0.9, 0.9), slot_of=[0])
    got = shield_actions(observations(st, cfg), np.array([[(-1.0, 0.0), (0.0, 1.0)]]), cfg, LAY, 0.0)[0]
    assert got == pytest.approx(np.array([[-1.0, 0.0], [0.0, 0.0]]))


@pytest.mark.parametrize("task", ["gate", "paper"])
def test_switch_off_without_the_disturbance_a_blind_controller_stops_touching(task):
    # the shield cuts the combination's mean command; the model's disturbance (a random
    # draw that grows with the members' disagreement) is what it cannot cut: without it
    # (conflict_gain 0), noisy homing commands touch no cylinder
    cfg = task_config(task, leader_switch=False, conflict_gain=0.0)
    lay = ObsLayout.of(cfg, Sim(cfg, task=task).spec.n_obstacles)
    counts = []
    for margin in (None, 0.005):
        sim = Sim(cfg, task=task, num_envs=16, seed=3)
        policy = HomingPolicy(cfg, lay.n_obstacles)
        rng = np.random.default_rng(0)
        obs, _ = sim.reset()
        touched = 0
        for _ in range(150):
            act = policy.act(obs) + rng.normal(0.0, 0.3, (16, cfg.n_modules, 2))
            if margin is not None:
                act = shield_actions(obs, act, cfg, lay, margin)
            obs, *_, info = sim.step(act)
            touched += info["obstacle_contact"].sum()
        counts.append(touched)
    assert counts[0] > 100
    assert counts[1] == 0


def test_a_margin_keeps_the_modules_off_the_cylinders():
    # within the margin of contact already, a move along the contact circle's tangent
    # that dips inward is cut to keep the distance
    got = shielded([(-0.5, -0.5), (0.0, 0.0)], (0.11, 0.0), [(0, 0), (0.3, 0.9)], margin=0.02)
    assert got[1] == pytest.approx([0.0, 0.9])


def _cut_over_the_batch(move, rel, reach):
    """The cut as numpy over the batch, one cylinder at a time (what the numba kernel
    replaced): the reference the kernel must equal to the last bit."""
    move = move.copy()
    for _ in range(PASSES):
        for m in range(rel.shape[1]):
            for k in range(rel.shape[2]):
                r = rel[:, m, k]
                n = r / np.maximum(np.linalg.norm(r, axis=-1), 1e-12)[:, None]
                inward = (move * n).sum(-1)
                hit = (np.linalg.norm(r + move, axis=-1) < reach) & (inward < 0.0)
                move[hit] -= inward[hit, None] * n[hit]
    after = np.linalg.norm(rel + move[:, None, None], axis=-1)
    inward = (move[:, None, None] * rel).sum(-1)
    move[((after < reach) & (inward < -1e-12)).any(axis=(1, 2))] = 0.0
    return move


def test_the_cut_kernel_equals_the_batch_formulation_bit_for_bit():
    rng = np.random.default_rng(0)
    for _ in range(200):
        b, m, k = rng.integers(1, 40), rng.integers(1, 6), rng.integers(1, 13)
        rel = rng.uniform(-0.3, 0.3, (b, m, k, 2))
        rel[rng.random((b, m, k)) < 0.3] = FAR  # non-members
        move = rng.uniform(-0.05, 0.05, (b, 2))
        reach = float(rng.uniform(0.1, 0.25))
        assert np.array_equal(cut_moves(move, rel, reach), _cut_over_the_batch(move, rel, reach))


def test_a_move_into_two_cylinders_is_cut_to_nothing():
    # cylinders 0.105 east and 0.105 north of a free aux: a north-east move is cut
    # along the first to north, then along the second to nothing; a move south-west
    # is left alone
    rel = -np.array([[[[0.105, 0.0], [0.0, 0.105]]]])
    assert cut_moves(np.array([[0.03, 0.03]]), rel, 0.1).tolist() == [[0.0, 0.0]]
    assert cut_moves(np.array([[-0.03, -0.02]]), rel, 0.1).tolist() == [[-0.03, -0.02]]


@pytest.mark.parametrize("task", ["gate", "paper"])
def test_a_controller_blind_to_cylinders_stops_touching_them(task):
    cfg = task_config(task)
    lay = ObsLayout.of(cfg, Sim(cfg, task=task).spec.n_obstacles)
    counts = []
    for margin in (None, 0.005):
        sim = Sim(cfg, task=task, num_envs=16, seed=3)
        policy = HomingPolicy(cfg, lay.n_obstacles)
        obs, _ = sim.reset()
        touched = 0
        for _ in range(150):
            act = policy.act(obs)
            if margin is not None:
                act = shield_actions(obs, act, cfg, lay, margin)
            obs, *_, info = sim.step(act)
            touched += info["obstacle_contact"].sum()
        counts.append(touched)
    assert counts[0] > 100  # homing flies through the cylinders' places
    assert counts[1] == 0


def test_a_shielded_learner_explores_without_contact_and_keeps_its_own_actions():
    from rruav_bench.algos.maddpg import Maddpg, MaddpgConfig

    cfg = task_config("gate", max_steps=100)
    mcfg = MaddpgConfig(hidden=(8,), num_envs=4, buffer_size=1000, learning_starts=10**6,
                        shield_margin=0.005)
    model = Maddpg(mcfg, cfg, "gate", seed=1)
    model.learn(4 * 200)  # uniform random commands throughout: two episodes per env
    assert len(model.episodes) == 8
    assert all(row["obstacle_collisions"] == 0 for row in model.episodes)
    stored = model.buffer.actions[: model.buffer.size]
    assert (np.linalg.norm(stored, axis=-1) > 1.0).mean() > 0.1  # the uniform draws, not what was flown
    # predict acts through the shield
    obs = model.sim.reset(seed=2)[0]
    raw = model.act(model.pad(obs), model.acting_actor)
    assert model.predict(obs) == pytest.approx(shield_actions(obs, raw, cfg, model.sim.obs_layout, 0.005))


def test_iddpg_gets_the_same_shield():
    from rruav_bench.algos.iddpg import Iddpg, IddpgConfig

    cfg = task_config("gate", max_steps=50)
    model = Iddpg(IddpgConfig(net_arch=(8,), num_envs=2, learning_starts=200, batch_size=32,
                              shield_margin=0.005), cfg, "gate")
    model.learn(2 * 5 * 60)
    obs = model.env.sim.reset(seed=4)[0]
    rows = model.slots.rows(obs)
    raw = model.model.predict(rows, deterministic=True)[0].reshape(2, 5, 2)
    assert model.predict(obs) == pytest.approx(shield_actions(obs, raw, cfg, model.env.sim.obs_layout, 0.005))
    with pytest.raises(ValueError, match="route"):
        IddpgConfig(route="supersuit", shield_margin=0.005)
