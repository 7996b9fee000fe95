"""`Sim`: episode metrics on a scripted episode, autoreset, evaluation seeds,
batching and determinism, and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rruav_bench.sim import NonFiniteActions, Sim, layouts, metric_names, slot_offsets, task_config

MOVE = (1.0, 0.0)


def scripted_sim(**overrides) -> Sim:
    """Two modules on `open`, leader at the origin, aux 0.13 east of it."""
    cfg = task_config("open", n_modules=2, formation="line", max_steps=10, **overrides)
    sim = Sim(cfg, task="open", num_envs=1, seed=0)
    sim.reset()
    sim.state.pos[0] = [(0.0, 0.0), (0.13, 0.0)]
    sim.state.goal[0] = (0.5, 0.0)
    return sim


SCRIPT = (
    [(MOVE, (0.8, 0.0))]  # 1: aux reaches slot E and docks
    + [(MOVE, MOVE), (MOVE, (0.8, 0.6)), (MOVE, MOVE)]  # 2-4: docked (3: obeys within 1.3)
    + [(MOVE, (-1.0, 0.0))]  # 5: turns back: |Δ| = 2 > 1.3, released
    + [(MOVE, (-1.0, 0.0))] * 5  # 6-10: flies apart
)


def test_metrics_of_a_scripted_episode():
    sim = scripted_sim()
    rewards = []
    for t, (lead, aux) in enumerate(SCRIPT, start=1):
        _, rew, term, trunc, info = sim.step(np.array([[lead, aux]]))
        rewards.append(rew[0].astype(np.float64))
        assert bool(trunc[0]) is (t == 10) and not term[0]
        if t == 1:
            assert sim.state.slot_of[0, 0] == 0
    m = {k: v[0] for k, v in info["metrics"].items()}
    assert set(m) == set(metric_names(2))
    assert m["merges"] == 1 and m["splits"] == 1
    assert m["formation_ratio"] == pytest.approx(0.4)  # docked after steps 1-4
    assert m["formation_ratio_tail"] == pytest.approx(0.4)  # 10 steps < tail window
    assert m["docked_fraction"] == pytest.approx(0.4)
    # members at steps 2-4; spread 0 except step 3: (1,0),(0.8,0.6) are √0.1 from their mean
    assert m["conflict"] == pytest.approx(math.sqrt(0.1) / 3)
    # leader 10 × 0.014; aux 0.016 (snap) + 3 × 0.014 + 0.02 + 5 × 0.02
    assert m["path_length"] == pytest.approx(0.14 + 0.016 + 0.042 + 0.02 + 0.1)
    assert m["reached"] == 0 and m["success"] == 0 and math.isnan(m["time_to_goal"])
    # released at x = 0.136 with the leader at 0.07, the aux flies back through it:
    # centre distances 0.066, 0.032, 0.002, 0.036, 0.07 (< 0.1) at steps 5-9, 0.104 at 10
    assert m["obstacle_collisions"] == 0 and m["module_collisions"] == 5
    returns = np.sum(rewards, axis=0)
    assert m["return_leader"] == pytest.approx(returns[0])
    assert m["return_aux_0"] == pytest.approx(returns[1])
    assert m["return"] == pytest.approx(returns.mean())
    # leader: −0.1 × distance to the goal after each step
    assert m["return_leader"] == pytest.approx(-0.1 * sum(0.5 - 0.014 * t for t in range(1, 11)), rel=1e-6)
    assert m["steps"] == 10


def test_reaching_the_goal_and_success():
    sim = scripted_sim()
    sim.state.goal[0] = (0.07, 0.0)
    sim.state.pos[0, 1] = (-0.6, 0.6)  # aux parked away
    for t in range(10):
        lead = MOVE if t < 2 else (0.0, 0.0)
        _, _, _, _, info = sim.step(np.array([[lead, (0.0, 0.0)]]))
    m = {k: v[0] for k, v in info["metrics"].items()}
    # 0.07 - 2 × 0.014 = 0.042 <= 0.05 after step 2
    assert m["reached"] == 1 and m["success"] == 1 and m["time_to_goal"] == 2
    assert m["path_length"] == pytest.approx(0.028)
    assert m["assembled_at_goal"] == 0  # the aux never docked
    assert m["return_leader"] == pytest.approx(-0.1 * (0.056 + 9 * 0.042), rel=1e-6)


def test_contact_before_the_goal_is_a_failure():
    cfg = task_config("paper", n_modules=2, formation="line", max_steps=10)
    sim = Sim(cfg, task="paper", num_envs=1, seed=0)
    sim.reset()
    sim.state.pos[0] = [(0.0, 0.0), (-0.6, 0.6)]
    sim.state.goal[0] = (0.07, 0.0)
    sim.state.obstacles[0] = 0.9  # all cylinders in the corner ...
    sim.state.obstacles[0, 0] = (-0.6, 0.71)  # ... but one 0.11 above the aux
    for t in range(10):
        lead = MOVE if t < 2 else (0.0, 0.0)
        _, _, _, _, info = sim.step(np.array([[lead, (0.0, 1.0)]]))  # aux flies into it
    m = {k: v[0] for k, v in info["metrics"].items()}
    assert m["reached"] == 1 and m["success"] == 0
    assert m["obstacle_collisions"] == 10  # touching from step 1 on (it presses on)


def test_autoreset_returns_final_obs_and_new_episode():
    cfg = task_config("paper", max_steps=20)
    sim = Sim(cfg, task="paper", num_envs=3, seed=5)
    obs, info = sim.reset()
    first_seeds = info["layout_seed"]
    rng = np.random.default_rng(0)
    for _ in range(20):
        obs, rew, term, trunc, info = sim.step(rng.uniform(-1, 1, (3, 5, 2)))
    assert trunc.all() and list(info["done_envs"]) == [0, 1, 2]
    np.testing.assert_array_equal(info["layout_seed"], first_seeds)
    assert not np.array_equal(info["final_obs"][0], obs[0])
    assert (sim.state.t == 0).all() and (sim.state.slot_of == -1).all()
    assert not np.array_equal(sim.layout_seed, first_seeds)
    # the new observations are those of the new layouts' start
    for e in range(3):
        lay = layouts.make_layout("paper", int(sim.layout_seed[e]), cfg)
        np.testing.assert_array_equal(sim.state.pos[e], lay.starts)
        np.testing.assert_allclose(obs[0][e, -2:], lay.starts[0] - lay.goal, atol=1e-6)


def test_autoreset_off_requires_reset():
    sim = Sim(task_config("open", max_steps=3), task="open", num_envs=2, autoreset=False)
    sim.reset()
    for _ in range(3):
        sim.step(np.zeros((2, 5, 2)))
    with pytest.raises(RuntimeError, match="reset"):
        sim.step(np.zeros((2, 5, 2)))
    sim.reset()
    sim.step(np.zeros((2, 5, 2)))


def test_evaluation_layout_seeds_in_order():
    seeds = layouts.heldout_seeds("gate", 5)
    sim = Sim(task="gate", num_envs=2, layout_seeds=seeds, seed=0)
    _, info = sim.reset()
    np.testing.assert_array_equal(info["layout_seed"], seeds[:2])
    _, info = sim.reset()
    np.testing.assert_array_equal(info["layout_seed"], seeds[2:4])
    _, info = sim.reset()
    np.testing.assert_array_equal(info["layout_seed"], [seeds[4], seeds[0]])  # cycles


def test_batched_envs_equal_separate_envs():
    seeds = [11, 22, 33]
    rng = np.random.default_rng(1)
    acts = rng.uniform(-1.2, 1.2, (250, 3, 5, 2))
    big = Sim(task="paper", num_envs=3, layout_seeds=seeds)
    big.reset()
    small = [Sim(task="paper", num_envs=1, layout_seeds=[s]) for s in seeds]
    for s in small:
        s.reset()
    for t in range(249):
        ob, rb, *_ = big.step(acts[t])
        for e, s in enumerate(small):
            os_, rs, *_ = s.step(acts[t, e : e + 1])
            np.testing.assert_array_equal(ob[0][e], os_[0][0])
            np.testing.assert_array_equal(ob[1][e], os_[1][0])
            np.testing.assert_array_equal(rb[e], rs[0])


@pytest.mark.parametrize("leader_switch", [True, False])
def test_same_seed_same_run(leader_switch):
    cfg = task_config("forest", leader_switch=leader_switch)
    runs = []
    for _ in range(2):
        sim = Sim(cfg, task="forest", num_envs=4, seed=9)
        sim.reset()
        rng = np.random.default_rng(2)
        trace = []
        for _ in range(300):
            obs, rew, *_ = sim.step(rng.uniform(-1, 1, (4, 5, 2)))
            trace.append(np.concatenate([obs[0].ravel(), rew.ravel()]))
        runs.append(np.array(trace))
    np.testing.assert_array_equal(runs[0], runs[1])


@pytest.mark.parametrize(
    ("bad", "match"),
    [
        (np.zeros((2, 5, 2)), r"shape \(1, 5, 2\)"),
        (np.zeros((1, 4, 2)), "shape"),
        (np.zeros((5, 2)), "shape"),
        (np.full((1, 5, 2), np.nan), "NaN or inf .*env 0, agent 'leader'"),
        (np.array([[[0, 0]] * 4 + [[np.inf, 0]]]), "agent 'aux_3'"),
        ([["a", "b"]], "numeric"),
    ],
)
def test_bad_actions(bad, match):
    sim = Sim(task="open")
    sim.reset()
    with pytest.raises(ValueError, match=match) as err:
        sim.step(bad)
    # a diverged policy's actions have their own class, which a runner can catch and record
    assert isinstance(err.value, NonFiniteActions) is ("NaN" in match or "aux_3" in match)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(num_envs=0), "num_envs"),
        (dict(num_envs=2.5), "num_envs"),
        (dict(seed=-1), "seed"),
        (dict(task="maze"), "task"),
        (dict(layout_seeds=[]), "layout_seeds"),
        (dict(cfg={"n_modules": 5}), "SimConfig"),
    ],
)
def test_bad_sim_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Sim(**kwargs)


def test_start_assembled_docks_the_training_starts_that_fit():
    cfg = task_config("gate", start_assembled=1.0)
    sim = Sim(cfg, task="gate", num_envs=64, seed=3)
    plain = Sim(task_config("gate"), task="gate", num_envs=64, seed=3)
    sim.reset()
    plain.reset()
    st, ps = sim.state, plain.state
    np.testing.assert_array_equal(sim.layout_seed, plain.layout_seed)  # the same layout stream
    np.testing.assert_array_equal(st.pos[:, 0], ps.pos[:, 0])
    offsets = np.array([(0.1, 0.0), (0.0, 0.1), (-0.1, 0.0), (0.0, -0.1)])  # plus, 2 r_u
    whole = (st.slot_of >= 0).all(axis=1)
    plus = ps.pos[:, :1] + offsets
    fits = (np.abs(plus) <= 0.95).all(axis=(1, 2)) & (
        np.linalg.norm(plus[:, :, None] - ps.obstacles[:, None], axis=-1) > 0.1 + 1e-6).all(axis=(1, 2))
    np.testing.assert_array_equal(whole, fits)
    assert 0 < fits.sum() < 64  # some starts by the wall or the edge do not fit
    np.testing.assert_array_equal(st.slot_of[whole], np.tile(np.arange(4), (whole.sum(), 1)))
    np.testing.assert_allclose(st.pos[whole, 1:], plus[whole])
    np.testing.assert_array_equal(st.pos[~whole], ps.pos[~whole])
    assert (st.slot_of[~whole] == -1).all()
    # the docked aux obey a shared command: the "+" moves as one, at the combination speed
    e = int(np.flatnonzero(whole)[0])
    before = st.pos[e].copy()
    sim.step(np.tile([0.0, 1.0], (64, 5, 1)))
    np.testing.assert_allclose(st.pos[e] - before, np.tile([0.0, 0.7 * 0.02], (5, 1)), atol=1e-12)


def test_start_assembled_leaves_the_held_out_layouts_as_drawn():
    seeds = layouts.heldout_seeds("gate", 8)
    a = Sim(task_config("gate", start_assembled=1.0), task="gate", num_envs=8, layout_seeds=seeds)
    b = Sim(task_config("gate"), task="gate", num_envs=8, layout_seeds=seeds)
    a.reset()
    b.reset()
    np.testing.assert_array_equal(a.state.pos, b.state.pos)
    assert (a.state.slot_of == -1).all()


def test_start_assembled_draws_are_seeded_and_partial():
    def starts(seed):
        sim = Sim(task_config("open", start_assembled=0.5), task="open", num_envs=200, seed=seed)
        sim.reset()
        return (sim.state.slot_of >= 0).all(axis=1)

    first = starts(5)
    np.testing.assert_array_equal(first, starts(5))
    assert 0.35 < first.mean() < 0.65
    assert not np.array_equal(first, starts(6))


def test_a_resumed_simulator_draws_the_same_assembled_starts():
    cfg = task_config("open", start_assembled=0.5, max_steps=5)
    a, b = Sim(cfg, task="open", num_envs=16, seed=2), Sim(cfg, task="open", num_envs=16, seed=7)
    a.reset()
    b.reset()
    for _ in range(3):
        a.step(np.zeros((16, 5, 2)))
    b.load_state_dict(a.state_dict())
    for _ in range(4):  # through the episodes' ends: the next starts are drawn
        a.step(np.zeros((16, 5, 2)))
        b.step(np.zeros((16, 5, 2)))
    np.testing.assert_array_equal(a.state.slot_of, b.state.slot_of)
    np.testing.assert_array_equal(a.state.pos, b.state.pos)


def test_reset_envs_restarts_only_those_rows_on_the_streams_next_layout():
    cfg = task_config("gate")
    sim = Sim(cfg, task="gate", num_envs=3, seed=2)
    sim.reset()
    obs, *_ = sim.step(np.zeros((3, cfg.n_modules, 2)))
    kept = (obs[0][1:].copy(), obs[1][1:].copy())
    before = sim.layout_seed.copy()
    sim.reset_envs([0], obs)
    assert sim.state.t.tolist() == [0, 1, 1]
    assert sim.layout_seed[0] != before[0] and (sim.layout_seed[1:] == before[1:]).all()
    np.testing.assert_array_equal(obs[0][1:], kept[0])
    np.testing.assert_array_equal(obs[1][1:], kept[1])
    # env 0's first observation is that layout's, as a fresh Sim on it starts it
    fresh, _ = Sim(cfg, task="gate", num_envs=1, layout_seeds=[int(sim.layout_seed[0])]).reset()
    np.testing.assert_array_equal(obs[0][0], fresh[0][0])
    np.testing.assert_array_equal(obs[1][0], fresh[1][0])
    with pytest.raises(ValueError, match=r"Sim\.reset_envs: rows must be in"):
        sim.reset_envs([3], obs)


def test_a_resumed_evaluation_simulator_draws_the_same_disturbance():
    # switch off, layout seeds given: each env's disturbance has a stream of its own
    cfg = task_config("open", leader_switch=False, max_steps=6)
    seeds = [11, 12, 13]
    a = Sim(cfg, task="open", num_envs=2, layout_seeds=seeds)
    b = Sim(cfg, task="open", num_envs=2, layout_seeds=seeds)
    a.reset()
    b.reset()
    a.state.pos[:, 1:] = a.state.pos[:, :1] + slot_offsets(cfg.formation, cfg.module_radius)
    a.state.slot_of[:] = np.arange(4)  # assembled: disagreeing commands draw the disturbance
    moves = np.random.default_rng(0).uniform(-0.3, 0.3, (12, 2, 5, 2))
    for m in moves[:3]:
        a.step(m)
    b.load_state_dict(a.state_dict())
    for m in moves[3:]:  # through the episodes' ends: the next layouts' streams start
        a.step(m)
        b.step(m)
        np.testing.assert_array_equal(a.state.pos, b.state.pos)
