"""The PettingZoo env: PettingZoo's API test on every task, a multi-step seed
test, spaces, episode ends and rendering."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from rruav_bench.envs import rruav_nav_v0
from rruav_bench.sim import TASKS

TASK_NAMES = sorted(TASKS)


@pytest.mark.parametrize("task", TASK_NAMES)
def test_parallel_api(task):
    env = rruav_nav_v0.parallel_env(task=task, max_steps=60)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # PettingZoo only warns on many violations
        parallel_api_test(env, num_cycles=200)


def test_parallel_api_with_the_path_observation():
    env = rruav_nav_v0.parallel_env(task="gate", max_steps=60, observe_path=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        parallel_api_test(env, num_cycles=100)
    assert env.observation_space("leader").shape[0] == env.unwrapped.sim.obs_layout.leader_dim
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(1)
    while env.agents:  # the 60 steps of the episode
        for a in env.agents:
            assert env.observation_space(a).contains(obs[a]), a
        obs, *_ = env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})


def rollout(env, seed: int, steps: int, action_seed: int = 7):
    """Positions, observations and rewards of ``steps`` steps under seeded actions."""
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(action_seed)
    out = [np.concatenate([obs[a] for a in env.possible_agents])]
    rewards = []
    for _ in range(steps):
        acts = {a: rng.uniform(-1, 1, 2).astype(np.float32) for a in env.agents}
        obs, rew, term, trunc, _ = env.step(acts)
        out.append(np.concatenate([obs[a] for a in env.possible_agents]))
        rewards.append([rew[a] for a in env.possible_agents])
        if not env.agents:
            break
    return np.array(out), np.array(rewards), env.sim.state.pos.copy()


@pytest.mark.parametrize("task", ["gate", "paper"])
def test_same_seed_same_trajectory_for_250_steps(task):
    a, b = rruav_nav_v0.parallel_env(task=task), rruav_nav_v0.parallel_env(task=task)
    obs_a, rew_a, pos_a = rollout(a, seed=123, steps=250)
    obs_b, rew_b, pos_b = rollout(b, seed=123, steps=250)
    assert obs_a.shape == (251, obs_a.shape[1]) and rew_a.shape == (250, 5)
    np.testing.assert_array_equal(obs_a, obs_b)
    np.testing.assert_array_equal(rew_a, rew_b)
    np.testing.assert_array_equal(pos_a, pos_b)
    obs_c, _, _ = rollout(a, seed=124, steps=5)
    assert not np.array_equal(obs_c, obs_a[:6])


def test_switch_off_disturbance_is_seeded():
    kw = dict(task="open", leader_switch=False)
    a, b = rruav_nav_v0.parallel_env(**kw), rruav_nav_v0.parallel_env(**kw)
    np.testing.assert_array_equal(rollout(a, 5, 250)[0], rollout(b, 5, 250)[0])


def test_spaces_and_observations_agree():
    env = rruav_nav_v0.parallel_env(task="paper")
    obs, infos = env.reset(seed=0)
    assert env.possible_agents == ["leader", "aux_0", "aux_1", "aux_2", "aux_3"]
    assert env.observation_space("leader").shape == (2 + 20 + 24 + 2,)
    assert env.observation_space("aux_0").shape == (2 + 20 + 24 + 8,)
    assert env.action_space("aux_3").shape == (2,)
    assert env.state().shape == env.state_space.shape
    rng = np.random.default_rng(0)
    for _ in range(250):
        for a in env.agents:
            assert env.observation_space(a).contains(obs[a]), a
        obs, *_ = env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
    with pytest.raises(ValueError, match="unknown agent"):
        env.observation_space("aux_9")


def test_truncation_at_the_step_limit_with_episode_metrics():
    env = rruav_nav_v0.parallel_env(task="open", max_steps=30)
    env.reset(seed=1)
    for t in range(30):
        obs, rew, term, trunc, infos = env.step({a: np.zeros(2) for a in env.agents})
        if t < 29:
            assert not any(trunc.values()) and env.agents
    assert all(trunc.values()) and not any(term.values()) and env.agents == []
    ep = infos["leader"]["episode"]
    assert ep["steps"] == 30 and set(infos) == set(env.possible_agents)
    assert ep["return_leader"] == pytest.approx(ep["return_leader"])
    with pytest.raises(RuntimeError, match="reset"):
        env.step({})


def test_terminate_on_collision():
    env = rruav_nav_v0.parallel_env(task="gate", terminate_on_collision=True)
    env.reset(seed=3)
    lead = env.sim.state.pos[0, 0]
    wall = env.sim.state.obstacles[0].mean(axis=0)
    push = np.sign(wall - lead) * np.array([1.0, 0.0])
    for _ in range(250):
        obs, rew, term, trunc, infos = env.step({a: push for a in env.agents})
        if not env.agents:
            break
    assert all(term.values()) and not any(trunc.values())
    assert infos["leader"]["episode"]["obstacle_collisions"] == 1


def test_bad_actions_are_clear_errors():
    env = rruav_nav_v0.parallel_env(task="open")
    env.reset(seed=0)
    good = {a: np.zeros(2) for a in env.agents}
    with pytest.raises(ValueError, match="no action for agent"):
        env.step({"leader": np.zeros(2)})
    with pytest.raises(ValueError, match="shape"):
        env.step({**good, "aux_1": np.zeros(3)})
    with pytest.raises(ValueError, match="NaN"):
        env.step({**good, "aux_2": np.array([np.nan, 0.0])})
    with pytest.raises(ValueError, match="unknown agent"):
        env.step({**good, "aux_7": np.zeros(2)})
    with pytest.raises(ValueError, match="SimConfig: unknown key"):
        rruav_nav_v0.parallel_env(task="open", n_modulez=3)
    with pytest.raises(ValueError, match="render_mode"):
        rruav_nav_v0.parallel_env(render_mode="human")


def test_render_rgb_array():
    env = rruav_nav_v0.parallel_env(task="gate", render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(3):
        env.step({a: np.ones(2) for a in env.agents})
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.shape[0] >= 300 and frame.std() > 10  # something was drawn
    red = (frame[..., 0] > 180) & (frame[..., 1] < 80) & (frame[..., 2] < 80)
    assert red.sum() > 20  # the leader
    env.close()
    assert rruav_nav_v0.parallel_env(task="gate").render() is None
