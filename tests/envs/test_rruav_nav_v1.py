"""`rruav_nav_v1`: the v0 env with flat, fixed ``infos``; the stock pipelines a user
writes run over it unmodified: SuperSuit → Stable-Baselines3 DDPG ``learn`` across
episode ends, and TorchRL's ``PettingZooWrapper`` (``check_env_specs`` and a rollout
across episode ends) on two tasks."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from rruav_bench.envs import rruav_nav_v0, rruav_nav_v1
from rruav_bench.envs.rruav_nav_v1 import INFO_KEYS


@pytest.mark.parametrize("task", ["open", "gate"])
def test_parallel_api(task):
    env = rruav_nav_v1.parallel_env(task=task, max_steps=60)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        parallel_api_test(env, num_cycles=200)
    assert env.metadata["name"] == "rruav_nav_v1"


def homing(obs, lay):
    """The leader flies straight at the goal (into `gate`'s wall), every aux straight at the
    leader at full speed (too fast to dock: it overlaps it)."""
    def unit(v):
        return -v / max(np.linalg.norm(v), 1e-9)

    acts = {"leader": unit(obs["leader"][lay.goal])}
    acts.update({a: unit(o[lay.module_rel(0)]) for a, o in obs.items() if a != "leader"})
    return acts


def test_every_infos_has_the_same_numeric_keys_and_the_metrics_are_on_the_env():
    v1 = rruav_nav_v1.parallel_env(task="gate", max_steps=80)
    v0 = rruav_nav_v0.parallel_env(task="gate", max_steps=80)
    lay = v1.sim.obs_layout
    for episode in range(2):
        obs, infos = v1.reset(seed=11 + episode)
        _, infos0 = v0.reset(seed=11 + episode)
        assert v1.episode_metrics is None
        assert infos == {a: {"layout_seed": infos0[a]["layout_seed"], "t": 0, "obstacle_contact": 0,
                             "module_contact": 0} for a in v1.possible_agents}
        contacts = np.zeros(2)
        while v1.agents:
            acts = homing(obs, lay)
            obs, rew, _, _, infos = v1.step(acts)
            _, rew0, _, _, infos0 = v0.step(acts)
            assert rew == rew0
            for info in infos.values():
                assert tuple(info) == INFO_KEYS and all(type(v) is int for v in info.values()), info
            first = infos["leader"]
            assert all(info == first for info in infos.values())
            contacts += (first["obstacle_contact"], first["module_contact"])
        assert first["t"] == 80
        np.testing.assert_equal(v1.episode_metrics, infos0["leader"]["episode"])  # v0's end-of-episode infos
        assert tuple(contacts) == (v1.episode_metrics["obstacle_collisions"],
                                   v1.episode_metrics["module_collisions"])
        assert contacts.min() > 0  # the leader pressed on the wall, the aux on the leader


def test_stock_supersuit_to_sb3_ddpg_learns_across_episode_ends():
    import supersuit as ss
    import torch
    from stable_baselines3 import DDPG

    torch.manual_seed(0)
    env = rruav_nav_v1.parallel_env(task="open", max_steps=20)
    env.reset(seed=0)  # seeds the layouts (DDPG(seed=...) is SuperSuit's AttributeError, not ours)
    env = ss.agent_indicator_v0(ss.pad_observations_v0(env))
    vec = ss.concat_vec_envs_v1(ss.pettingzoo_env_to_vec_env_v1(env), 1, num_cpus=0,
                                base_class="stable_baselines3")
    model = DDPG("MlpPolicy", vec, learning_starts=50, policy_kwargs={"net_arch": [16]})
    model.learn(total_timesteps=5 * 20 * 4, log_interval=1)  # 4 episodes of the 5 agents, a dump at each
    assert model.num_timesteps == 400 and model._episode_num == 20


@pytest.mark.parametrize("task", ["open", "gate"])
def test_torchrl_pettingzoo_wrapper_checks_its_specs_and_rolls_across_episode_ends(task):
    pytest.importorskip("torchrl")
    from torchrl.envs import PettingZooWrapper
    from torchrl.envs.utils import check_env_specs

    env = PettingZooWrapper(env=rruav_nav_v1.parallel_env(task=task, max_steps=10), seed=0)
    check_env_specs(env)
    td = env.rollout(35, break_when_any_done=False)  # three episode ends and their resets
    assert td.batch_size == (35,)
    group = next(iter(env.group_map))
    info = td["next", group, "info"]
    assert set(info.keys()) == set(INFO_KEYS)
    assert info["t"][:, 0].tolist() == [1, 2, 3, 4, 5, 6, 7, 8, 9, 10] * 3 + [1, 2, 3, 4, 5]
