"""The batched TorchRL env over Sim (rruav_bench.envs.torchrl_env): TorchRL's own
spec check on two tasks, transitions equal to the simulator's for the same seed and
actions across episode ends, partial resets, seeding and the device."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("torchrl")

from tensordict import TensorDict  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402

from rruav_bench.envs.torchrl_env import GROUPS, RruavTorchEnv  # noqa: E402
from rruav_bench.sim import Sim, task_config  # noqa: E402
from rruav_bench.sim.metrics import metric_names  # noqa: E402

E = 3
MAX_STEPS = 40  # short episodes: a rollout of 100 steps crosses two episode ends


def small(task: str):
    return task_config(task).replace(max_steps=MAX_STEPS)


def actions(steps: int, n: int, seed: int = 1) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1.0, 1.0, (steps, E, n, 2)).astype(np.float32)


def with_actions(td, a: np.ndarray):
    td.set(("leader", "action"), torch.tensor(a[:, :1]))
    td.set(("aux", "action"), torch.tensor(a[:, 1:]))
    return td


def same(a, b) -> bool:
    """Every entry of the tensordicts equal, NaN to NaN (``time_to_goal`` of an episode not reached)."""
    return set(a.keys(True, True)) == set(b.keys(True, True)) and all(
        torch.equal(x, b[k]) or (x.is_floating_point() and torch.equal(x.isnan(), b[k].isnan())
                                 and torch.equal(x.nan_to_num(), b[k].nan_to_num()))
        for k, x in a.items(True, True))


@pytest.mark.parametrize("task", ["open", "gate"])
def test_check_env_specs(task):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # TorchRL's own deprecation notes
        check_env_specs(RruavTorchEnv(task, num_envs=E, cfg=small(task), seed=0))


def test_transitions_equal_the_simulators_across_episode_ends():
    cfg, steps = small("gate"), 100
    env = RruavTorchEnv("gate", num_envs=E, cfg=cfg, seed=5)
    sim = Sim(cfg, task="gate", num_envs=E, seed=5)
    acts = actions(steps, cfg.n_modules)
    obs, _ = sim.reset(seed=5)
    td = env.reset()
    ends = 0
    for t in range(steps):
        np.testing.assert_array_equal(td["leader", "observation"].numpy()[:, 0], obs[0])
        np.testing.assert_array_equal(td["aux", "observation"].numpy(), obs[1])
        stepped, td = env.step_and_maybe_reset(with_actions(td, acts[t]))
        obs, rew, term, trunc, info = sim.step(acts[t].astype(np.float64))
        nxt = stepped["next"]
        np.testing.assert_array_equal(nxt["leader", "reward"].numpy()[:, :, 0], rew[:, :1])
        np.testing.assert_array_equal(nxt["aux", "reward"].numpy()[:, :, 0], rew[:, 1:])
        np.testing.assert_array_equal(nxt["terminated"].numpy()[:, 0], term)
        np.testing.assert_array_equal(nxt["done"].numpy()[:, 0], term | trunc)
        for g in GROUPS:  # the team's flags on every agent
            assert (nxt[g, "done"].numpy()[..., 0] == (term | trunc)[:, None]).all()
        done = info["done_envs"]
        if len(done):  # "next" holds the last observation, the root the next episode's first
            ends += len(done)
            np.testing.assert_array_equal(nxt["leader", "observation"].numpy()[done, 0], info["final_obs"][0])
            np.testing.assert_array_equal(nxt["aux", "observation"].numpy()[done], info["final_obs"][1])
    assert ends == 2 * E  # two episode ends in every env (40 steps each: truncated)
    assert len(env.episode_metrics) == 2 * E


def test_info_holds_the_simulators_episode_metrics_at_the_episode_end_and_zero_elsewhere():
    cfg = task_config("gate").replace(max_steps=30)
    env = RruavTorchEnv("gate", num_envs=E, cfg=cfg, seed=2)
    sim = Sim(cfg, task="gate", num_envs=E, seed=2)
    keys = metric_names(cfg.n_modules)
    for g in GROUPS:  # one float64 entry per column of the simulator's metrics, in order
        assert list(env.observation_spec[g, "info"].keys()) == keys
    acts = actions(cfg.max_steps, cfg.n_modules, seed=3)
    sim.reset(seed=2)
    td = env.reset()
    assert all((td[g, "info", k] == 0).all() for g in GROUPS for k in keys)
    ends = 0
    for t in range(cfg.max_steps):
        stepped, td = env.step_and_maybe_reset(with_actions(td, acts[t]))
        *_, info = sim.step(acts[t].astype(np.float64))
        done = info["done_envs"]
        ongoing = np.setdiff1d(np.arange(E), done)
        for g in GROUPS:
            got = stepped["next", g, "info"]
            assert got.batch_size == (E, env.n_agents[g])
            for k in keys:
                v = got[k].numpy()
                assert v.dtype == np.float64
                assert (v[ongoing] == 0).all()  # no episode ended there: 0
                for agent in range(env.n_agents[g]):  # every agent the team's value, exactly (NaN as NaN)
                    np.testing.assert_array_equal(v[done, agent], info["metrics"][k] if len(done) else [])
        ends += len(done)
    assert ends == E and len(done) == E  # every env's episode ended (truncated) at the last step
    assert np.isnan(info["metrics"]["time_to_goal"]).any()  # a NaN among them (random commands: not reached)
    assert [list(m) for m in env.episode_metrics] == [keys] * E  # the list holds the same values
    last = np.stack([stepped["next", "aux", "info", k][:, 0].numpy() for k in keys], axis=1)
    np.testing.assert_array_equal([[m[k] for k in keys] for m in env.episode_metrics], last)


def test_episode_metrics_keeps_the_latest_keep_episodes():
    cfg = small("gate")
    acts = actions(2 * MAX_STEPS, cfg.n_modules)
    envs = {keep: RruavTorchEnv("gate", num_envs=E, cfg=cfg, seed=4, keep_episodes=keep)
            for keep in (None, E + 1)}
    for env in envs.values():
        td = env.reset()
        for a in acts:  # two episode ends in every env: 2 E episodes
            _, td = env.step_and_maybe_reset(with_actions(td, a))
    everything, latest = list(envs[None].episode_metrics), list(envs[E + 1].episode_metrics)
    assert len(everything) == 2 * E and len(latest) == E + 1
    np.testing.assert_equal(latest, everything[-(E + 1):])  # the same dicts, oldest dropped (NaN as NaN)


@pytest.mark.parametrize("keep", [0, -1, 2.5, True])
def test_a_bad_keep_episodes_is_refused_with_its_name(keep):
    with pytest.raises(ValueError, match=r"RruavTorchEnv.keep_episodes: .*allowed: an int >= 1, or None"):
        RruavTorchEnv("gate", num_envs=E, cfg=small("gate"), keep_episodes=keep)


def test_a_reset_mask_restarts_only_those_envs_and_a_seed_repeats_a_rollout():
    cfg = small("gate")
    env = RruavTorchEnv("gate", num_envs=E, cfg=cfg, seed=0)
    first = env.reset()
    stepped, td = env.step_and_maybe_reset(with_actions(first.clone(), actions(1, cfg.n_modules)[0]))
    before = env.sim.layout_seed.copy()
    mask = torch.tensor([[True], [False], [False]])
    out = env.reset(TensorDict({"_reset": mask}, batch_size=[E]))
    after = env.sim.layout_seed
    assert after[0] != before[0] and (after[1:] == before[1:]).all()
    assert env.sim.state.t.tolist() == [0, 1, 1]  # env 0 starts again, the others go on
    assert not np.array_equal(out["aux", "observation"][0].numpy(), td["aux", "observation"][0].numpy())
    acts = actions(60, cfg.n_modules)

    def replay():  # the same commands every time, as a policy
        steps = iter(acts)
        return lambda td: with_actions(td, next(steps))

    env.set_seed(3)
    a = env.rollout(60, policy=replay(), break_when_any_done=False)
    env.set_seed(3)
    b = env.rollout(60, policy=replay(), break_when_any_done=False)
    env.set_seed(4)
    c = env.rollout(60, policy=replay(), break_when_any_done=False)
    assert same(a, b) and not same(a, c)  # the seed decides the layouts


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_tensors_on_cuda():
    env = RruavTorchEnv("gate", num_envs=E, cfg=small("gate"), seed=0, device="cuda")
    td = env.rollout(5)
    assert td["leader", "observation"].device.type == "cuda"
