"""IDDPG: SuperSuit's three SB3 bugs and their fix, the direct VecEnv against
the SuperSuit route, learning and determinism, checkpoints, configs.

Every SuperSuit test builds the standard chain as a new user would and
asserts the bug on the raw chain and the fix on the wrapped one (SB3 2.9,
SuperSuit 3.11, PettingZoo 1.27).
"""

from __future__ import annotations

import json
import warnings

import numba
import numpy as np
import pytest
import supersuit as ss
import torch
from stable_baselines3 import DDPG
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback

from rruav_bench.algos.iddpg import Iddpg, IddpgConfig
from rruav_bench.algos.sb3_adapters import SimVecEnv, SupersuitFix, supersuit_vec_env
from rruav_bench.envs.rruav_nav_v0 import parallel_env
from rruav_bench.sim import Sim, heldout_seeds, task_config

OPEN2 = {"n_modules": 2, "formation": "line"}


@pytest.fixture(autouse=True, scope="module")
def one_thread():
    """One numba and one torch thread: on a loaded 2-core machine OpenMP's
    spin-waiting makes every parallel region cost ~10 ms (measured), which
    would dominate these small runs. Restored afterwards."""
    nb, th = numba.get_num_threads(), torch.get_num_threads()
    numba.set_num_threads(1)
    torch.set_num_threads(1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # SB3/SuperSuit deprecation chatter
        yield
    numba.set_num_threads(nb)
    torch.set_num_threads(th)


def standard_chain(copies: int, max_steps: int = 5, reset_first: bool = False):
    """The chain of the SuperSuit docs, optionally after ``env.reset(seed=0)`` as
    PettingZoo's SB3 tutorial does before vectorising."""
    env = parallel_env("open", max_steps=max_steps, **OPEN2)
    if reset_first:
        env.reset(seed=0)
    env = ss.agent_indicator_v0(ss.pad_observations_v0(env))
    venv = ss.pettingzoo_env_to_vec_env_v1(env)
    return ss.concat_vec_envs_v1(venv, copies, num_cpus=0, base_class="stable_baselines3")


def run_episode(venv, steps: int):
    """Step with zero actions; the last step's (obs, rewards, dones, infos)."""
    zeros = np.zeros((venv.num_envs, 2), dtype=np.float32)
    for _ in range(steps):
        venv.step_async(zeros)
        out = venv.step_wait()
    return out


# --- SuperSuit bug 1: truncation learned as termination ----------------------------------------
def effective_done_at_time_limit(venv) -> np.ndarray:
    """What SB3's replay buffer learns at the time-limit step: dones * (1 - timeouts)."""
    obs = venv.reset()
    buf = ReplayBuffer(64 * venv.num_envs, venv.observation_space, venv.action_space,
                       device="cpu", n_envs=venv.num_envs)
    zeros = np.zeros((venv.num_envs, 2), dtype=np.float32)
    for _ in range(5):
        venv.step_async(zeros)
        new_obs, rew, dones, infos = venv.step_wait()
        buf.add(obs, new_obs, zeros, rew, dones, infos)
        obs = new_obs
    assert dones.all()  # max_steps = 5: every slot hit the time limit
    return buf.dones[4] * (1 - buf.timeouts[4])


def test_bug1_time_limit_is_learned_as_terminal_without_the_fix():
    raw = standard_chain(2)
    raw.reset()
    infos = run_episode(raw, 5)[3]
    assert all("TimeLimit.truncated" not in info for info in infos)
    np.testing.assert_array_equal(effective_done_at_time_limit(standard_chain(2)), 1.0)  # the bug

    fixed = SupersuitFix(standard_chain(2))
    fixed.reset()
    fixed_infos = run_episode(fixed, 5)[3]
    assert all(info["TimeLimit.truncated"] is True for info in fixed_infos)
    np.testing.assert_array_equal(effective_done_at_time_limit(SupersuitFix(standard_chain(2))), 0.0)


# --- SuperSuit bug 2: DDPG(seed=...) crashes ---------------------------------------------------
def test_bug2_seeding_crashes_without_the_fix():
    with pytest.raises(AttributeError, match="'ConcatVecEnv' object has no attribute 'seed'"):
        DDPG("MlpPolicy", standard_chain(2), seed=0)

    firsts = []
    for seed in (0, 0, 1):
        model = DDPG("MlpPolicy", SupersuitFix(standard_chain(2)), seed=seed, device="cpu")
        firsts.append(model.env.reset())
    np.testing.assert_array_equal(firsts[0], firsts[1])  # the seed reaches the envs
    assert not np.array_equal(firsts[0], firsts[2])


# --- SuperSuit bug 3: cloned generators -------------------------------------------------------
def copies_identical(venv, copies: int) -> bool:
    """Do all copies show the same observations at reset and after one episode?"""
    def same(obs):
        rows = obs.reshape(copies, -1)
        return all(np.array_equal(rows[0], r) for r in rows[1:])

    first = venv.reset()
    return same(first) and same(run_episode(venv, 5)[0])


def test_bug3_copies_replay_one_episode_without_the_fix():
    assert copies_identical(standard_chain(3, reset_first=True), 3)  # the bug
    # a never-reset env draws an OS-entropy seed at its first reset, so copies differ
    assert not copies_identical(standard_chain(3), 3)
    assert not copies_identical(SupersuitFix(standard_chain(3, reset_first=True)), 3)
    seeded = SupersuitFix(standard_chain(3, reset_first=True))
    seeded.seed(5)
    assert not copies_identical(seeded, 3)


def test_env_episode_info_breaks_sb3_logging_without_the_fix():
    """Found on the way: the env's ``infos["episode"]`` (its metrics) is read
    by SB3's logger as Monitor data, ``KeyError: 'r'`` after 4 episodes."""
    with pytest.raises(KeyError, match="'r'"):
        DDPG("MlpPolicy", standard_chain(1), learning_starts=100, device="cpu").learn(40)
    model = DDPG("MlpPolicy", SupersuitFix(standard_chain(1)), learning_starts=100, device="cpu")
    model.learn(40)
    assert len(model.ep_info_buffer) == 8 and "metrics" not in model.ep_info_buffer[0]


# --- direct VecEnv == SuperSuit route -----------------------------------------------------------
def step_record(venv, actions: np.ndarray) -> dict[str, object]:
    """Everything SB3 reads from one step."""
    venv.step_async(actions)
    obs, rew, dones, infos = venv.step_wait()
    return {
        "obs": obs, "rew": rew, "dones": dones,
        "truncated": [info.get("TimeLimit.truncated") for info in infos],
        "terminal": [info.get("terminal_observation") for info in infos],
        "length": [info.get("episode", {}).get("l") for info in infos],
        "ret": [info.get("episode", {}).get("r") for info in infos],
    }


@pytest.mark.parametrize(
    ("task", "overrides", "seed"),
    [("paper", {"terminate_on_collision": True}, 4), ("open", OPEN2, 3)],
)
def test_direct_and_supersuit_routes_give_identical_transitions(task, overrides, seed):
    """Same seed, same actions, one env, several episode ends: bit-identical.
    On ``paper`` seed 4 the first episode ends by collision (terminated),
    the others at the time limit; the leader's observation is padded."""
    cfg = task_config(task, max_steps=20, **overrides)
    direct, chain = SimVecEnv(cfg, task, 1), supersuit_vec_env(cfg, task, 1)
    direct.seed(seed)
    chain.seed(seed)
    first = direct.reset()
    np.testing.assert_array_equal(first, chain.reset())
    assert first.dtype == np.float32
    assert first.shape == (cfg.n_modules, direct.observation_space.shape[0])
    assert direct.observation_space == chain.observation_space
    rng = np.random.default_rng(seed)
    ends = {"terminated": 0, "truncated": 0}
    for _ in range(70):
        act = rng.uniform(-1, 1, (direct.num_envs, 2)).astype(np.float32)
        a, b = step_record(direct, act), step_record(chain, act)
        for key in ("obs", "rew", "dones"):
            np.testing.assert_array_equal(a[key], b[key])
            assert a[key].dtype == b[key].dtype
        assert a["truncated"] == b["truncated"] and a["length"] == b["length"] and a["ret"] == b["ret"]
        for ta, tb in zip(a["terminal"], b["terminal"], strict=True):
            assert (ta is None) == (tb is None)
            if ta is not None:
                np.testing.assert_array_equal(ta, tb)
        if a["dones"][0]:
            ends["truncated" if a["truncated"][0] else "terminated"] += 1
    assert ends["truncated"] >= 2
    assert ends["terminated"] == (1 if task == "paper" else 0)


def test_direct_slots_are_env_major_padded_and_indicated():
    """Slot ``e * N + m`` holds agent m of env e (SuperSuit's order)."""
    cfg = task_config("paper", max_steps=20)
    venv = SimVecEnv(cfg, "paper", 3)
    venv.seed(0)
    rows = venv.reset().reshape(3, 5, -1)
    lead, aux = Sim(cfg, "paper", 3, seed=0).reset(seed=0)[0]
    d_l, d_a = lead.shape[1], aux.shape[2]
    assert d_l < d_a and rows.shape[2] == d_a + 5
    np.testing.assert_array_equal(rows[:, 0, :d_l], lead)
    np.testing.assert_array_equal(rows[:, 0, d_l:d_a], 0.0)
    np.testing.assert_array_equal(rows[:, 1:, :d_a], aux)
    ids = rows[:, :, d_a:]
    np.testing.assert_array_equal(ids, venv.slots.indicator * np.eye(5)[None].repeat(3, axis=0))


# --- learning and determinism --------------------------------------------------------------
LEARN_STEPS = 40
LEARN_CFG = {
    "net_arch": [64, 64], "num_envs": 8, "learning_starts": 500, "batch_size": 128,
    "buffer_size": 100_000, "gamma": 0.8, "noise_sigma": 0.3, "gradient_steps": 2,
    "device": "cpu", "seed": 0,
}


def evaluate(policy, cfg, n: int = 32) -> np.ndarray:
    """Mean return over agents of each of ``n`` held-out ``open`` layouts."""
    sim = Sim(cfg, "open", num_envs=n, layout_seeds=heldout_seeds("open", n))
    obs, _ = sim.reset(seed=0)
    for _ in range(cfg.max_steps):
        obs, _, _, _, info = sim.step(policy(obs))
    assert len(info["done_envs"]) == n
    return info["metrics"]["return"]


def test_learns_on_open_above_random_and_deterministically():
    cfg = task_config("open", max_steps=LEARN_STEPS, **OPEN2)
    rng = np.random.default_rng(0)
    random_ret = evaluate(lambda obs: rng.uniform(-1, 1, (obs[0].shape[0], 2, 2)), cfg).mean()
    runs = []
    for _ in range(2):
        model = Iddpg(IddpgConfig.from_dict(LEARN_CFG), cfg, "open").learn(16_000)
        runs.append(evaluate(model.predict, cfg))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert runs[0].mean() > random_ret + 0.4, (runs[0].mean(), random_ret)


# --- the learner: routes, callbacks, checkpoints -------------------------------------------
class CountSteps(BaseCallback):
    def _on_step(self) -> bool:
        self.calls = getattr(self, "calls", 0) + 1
        return True


TINY = {"net_arch": [16], "num_envs": 2, "learning_starts": 20, "batch_size": 8, "buffer_size": 500,
        "device": "cpu"}


@pytest.mark.parametrize("route", ["direct", "supersuit"])
def test_learn_with_sb3_callback_on_both_routes(route):
    cfg = task_config("open", max_steps=10, **OPEN2)
    model = Iddpg(IddpgConfig.from_dict({**TINY, "route": route}), cfg, "open")
    callback = CountSteps()
    model.learn(200, callback=callback)
    assert callback.calls == 50  # 200 timesteps / (2 envs * 2 agents)
    assert model.model.num_timesteps == 200 and len(model.model.ep_info_buffer) == 20
    actions = model.predict(Sim(cfg, "open", 3).reset(seed=0)[0])
    assert actions.shape == (3, 2, 2) and np.abs(actions).max() <= 1


def test_save_load_predict_identical_and_foreign_checkpoints_refused(tmp_path):
    cfg = task_config("paper", max_steps=10)
    model = Iddpg(IddpgConfig.from_dict(TINY), cfg, "paper").learn(300)
    model.save(tmp_path / "ckpt")
    meta = json.loads((tmp_path / "ckpt" / "config.json").read_text())
    assert meta["task"] == "paper" and meta["n_agents"] == 5 and meta["iddpg"]["net_arch"] == [16]
    torch.load(tmp_path / "ckpt" / "weights.pt", weights_only=True)  # no pickle needed

    loaded = Iddpg.load(tmp_path / "ckpt", task="paper")
    obs = Sim(cfg, "paper", 4).reset(seed=9)[0]
    np.testing.assert_array_equal(loaded.predict(obs), model.predict(obs))
    assert loaded.sim_cfg == cfg and loaded.cfg == model.cfg

    with pytest.raises(ValueError, match="task 'paper', not 'open'"):
        Iddpg.load(tmp_path / "ckpt", task="open")
    with pytest.raises(ValueError, match="5 agents"):
        Iddpg.load(tmp_path / "ckpt", sim_cfg=task_config("paper", n_modules=4, formation="square"))
    with pytest.raises(ValueError, match="not an IDDPG checkpoint"):
        Iddpg.load(tmp_path / "missing")


# --- configs ---------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("data", "field"),
    [
        ({"net_arh": [64]}, "net_arh"),
        ({"batch_size": "256"}, "batch_size"),
        ({"learning_rate": True}, "learning_rate"),
        ({"net_arch": [64, 0]}, "net_arch"),
        ({"gamma": 1.5}, "gamma"),
        ({"tau": 0.0}, "tau"),
        ({"batch_size": 10, "buffer_size": 5}, "batch_size"),
        ({"gradient_steps": 0}, "gradient_steps"),
        ({"noise_sigma": -0.1}, "noise_sigma"),
        ({"num_envs": 0}, "num_envs"),
        ({"route": "pettingzoo"}, "route"),
        ({"device": "tpu"}, "device"),
        ({"seed": -1}, "seed"),
    ],
)
def test_bad_config_names_the_field(data, field):
    with pytest.raises(ValueError, match=field):
        IddpgConfig.from_dict(data)


def test_config_checked_when_built_directly():
    with pytest.raises(ValueError, match=r"IddpgConfig\.gamma"):
        IddpgConfig(gamma=0.0)
    assert IddpgConfig(net_arch=[8, 8]).net_arch == (8, 8)
    assert IddpgConfig.from_dict(IddpgConfig().to_dict()) == IddpgConfig()
    with pytest.raises(ValueError, match=r"Iddpg\.task: unknown task"):
        Iddpg(IddpgConfig(), task_config("open"), "maze")


def test_demonstrations_go_into_sb3s_replay_buffer():
    from rruav_bench.algos.planner import Planner

    cfg = task_config("open", max_steps=10)
    model = Iddpg(IddpgConfig.from_dict({**TINY, "demo_episodes": 2}), cfg, "open")
    assert model.add_demonstrations() == 10 * 2 * 5  # 10 steps of 2 envs x 5 agents
    buf = model.model.replay_buffer
    # the layouts and the planner's first commands of Maddpg's demonstrations for seed 0
    sim = Sim(cfg, "open", 2, seed=int(np.random.default_rng([0, 4]).integers(0, 2**31)))
    raw = sim.reset()[0]
    first = np.clip(Planner(cfg, 0).predict(raw), -1, 1).reshape(10, 2)
    np.testing.assert_allclose(buf.actions[0], first.astype(np.float32))
    np.testing.assert_array_equal(buf.observations[0], model.slots.rows(raw))
    assert buf.dones[9].all() and not buf.dones[:9].any()  # the episode ends at step 10
    assert buf.timeouts[9].all()  # a truncation, bootstrapped
    fresh = Iddpg(IddpgConfig.from_dict({**TINY, "demo_episodes": 2}), cfg, "open").learn(40)
    assert fresh.model.replay_buffer.pos == 10 + 40 // 10  # demonstrations, then its own 4 steps
