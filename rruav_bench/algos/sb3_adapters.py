"""Stable-Baselines3 vector envs for parameter-shared learners (IDDPG).

Each (env, agent) pair is one VecEnv slot, ``slot = env * N + agent`` (leader
first), and sees its own observation zero-padded to the longest (aux) size
plus an agent indicator, and its own reward. Two routes give the same
transitions:

- :class:`SimVecEnv`, a direct VecEnv over the batched
  :class:`~rruav_bench.sim.Sim` (the default, fast);
- :func:`supersuit_vec_env`, the standard PettingZoo → SuperSuit chain
  (``pad_observations_v0`` → ``agent_indicator_v0`` →
  ``pettingzoo_env_to_vec_env_v1`` → ``concat_vec_envs_v1``) made correct by
  :class:`SupersuitFix`.

The observation space and the indicator value are SuperSuit's own: the
indicator is the largest bound of the padded space when all bounds are
finite (2.1 for the default model, whose relative positions reach ±2.1),
else 1.0; so both routes agree to the bit.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices

from rruav_bench.algos.shield import shield_actions
from rruav_bench.sim import Sim, SimConfig

Obs = tuple[np.ndarray, np.ndarray]

__all__ = ["AgentSlots", "SimVecEnv", "SupersuitFix", "agent_slots", "supersuit_vec_env"]


# --- padding and agent indicator ---------------------------------------------------------
class AgentSlots:
    """Turns batched Sim observations into padded, agent-indicated slot rows.

    Args:
        observation_space: The padded, indicated Box (SuperSuit's).
        obs_dim: Length of a padded observation, without the indicator.
        n_agents: N, the leader and N-1 aux.
        indicator: Value of the indicator's hot entry.
    """

    def __init__(self, observation_space: spaces.Box, obs_dim: int, n_agents: int, indicator: float):
        self.observation_space = observation_space
        self.obs_dim = obs_dim
        self.n_agents = n_agents
        self.indicator = np.float32(indicator)

    def rows(self, obs: Obs) -> np.ndarray:
        """``(lead (E, d_l), aux (E, N-1, d_a))`` → ``(E * N, obs_dim + N)`` float32."""
        lead, aux = obs
        e, n = lead.shape[0], self.n_agents
        out = np.zeros((e, n, self.obs_dim + n), dtype=np.float32)
        out[:, 0, : lead.shape[1]] = lead
        out[:, 1:, : aux.shape[2]] = aux
        out[:, np.arange(n), self.obs_dim + np.arange(n)] = self.indicator
        return out.reshape(e * n, -1)


def agent_slots(sim_cfg: SimConfig, task: str) -> AgentSlots:
    """The :class:`AgentSlots` of a model, built with SuperSuit's own space rules
    from the PettingZoo env's spaces (so both routes share one space)."""
    from supersuit.utils.action_transforms.homogenize_ops import homogenize_spaces
    from supersuit.utils.agent_indicator import change_obs_space

    from rruav_bench.envs.rruav_nav_v0 import parallel_env

    env = parallel_env(task, **sim_cfg.to_dict())
    padded = homogenize_spaces([env.observation_space(a) for a in env.possible_agents])
    n = len(env.possible_agents)
    high = padded.high
    indicator = float(np.max(high)) if np.isfinite(high).all() else 1.0  # SuperSuit's rule
    return AgentSlots(change_obs_space(padded, n), padded.shape[0], n, indicator)


# --- episode statistics in SB3's Monitor format --------------------------------------------
class _EpisodeStats:
    """Per-slot returns and lengths, reported as SB3's ``info["episode"]``
    (``r``, ``l``, ``t``) so SB3's ``rollout/ep_rew_mean`` logging works."""

    def __init__(self, n_slots: int) -> None:
        self.ret = np.zeros(n_slots)
        self.length = np.zeros(n_slots, dtype=np.int64)
        self.start = time.time()

    def update(self, rewards: np.ndarray, dones: np.ndarray) -> list[dict[str, float]]:
        """Add one step; return the finished slots' episode dicts (aligned with
        ``np.flatnonzero(dones)``) and restart them."""
        self.ret += rewards
        self.length += 1
        done = np.flatnonzero(dones)
        t = round(time.time() - self.start, 6)
        out = [{"r": float(self.ret[i]), "l": int(self.length[i]), "t": t} for i in done]
        self.ret[done] = 0.0
        self.length[done] = 0
        return out


# --- the direct route --------------------------------------------------------------------
class SimVecEnv(VecEnv):
    """SB3 VecEnv with one slot per (env, agent) pair of a batched :class:`Sim`.

    Observations are padded and agent-indicated (:class:`AgentSlots`), rewards
    are each agent's own. A slot whose episode ended gets
    ``infos[slot]["terminal_observation"]``, ``"TimeLimit.truncated"`` (true at
    the time limit, false at a termination), ``"episode"`` (SB3 Monitor format)
    and ``"metrics"`` (the env's episode metrics, :mod:`rruav_bench.sim.metrics`).

    Seeding follows SB3: :meth:`seed` takes effect at the next :meth:`reset`;
    the first reset of an unseeded env draws a fresh seed.

    Args:
        sim_cfg: The model.
        task: A task of :data:`rruav_bench.sim.TASKS`.
        num_envs: E; the VecEnv has ``E * N`` slots.
        shield_margin: the cylinder shield (:mod:`~rruav_bench.algos.shield`) between
            the actions and the Sim with this margin; ``None``: none.
    """

    def __init__(self, sim_cfg: SimConfig, task: str, num_envs: int,
                 shield_margin: float | None = None) -> None:
        self.sim = Sim(sim_cfg, task=task, num_envs=num_envs, seed=0, autoreset=True)
        self.shield_margin = shield_margin
        self._raw: tuple[np.ndarray, np.ndarray] | None = None  # the Sim observations the actions answer
        self.slots = agent_slots(sim_cfg, task)
        self.n_agents = self.slots.n_agents
        self.render_mode = None
        self._was_reset = False
        self._actions = np.zeros((num_envs, self.n_agents, 2))
        action_space = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
        super().__init__(num_envs * self.n_agents, self.slots.observation_space, action_space)
        self.episode_stats = _EpisodeStats(self.num_envs)

    def reset(self) -> np.ndarray:
        seed = self._seeds[0]
        if seed is None and not self._was_reset:
            seed = int(np.random.SeedSequence().generate_state(1)[0])
        obs, info = self.sim.reset(seed=seed)
        self._raw = obs
        self._was_reset = True
        self._reset_seeds()
        self.episode_stats = _EpisodeStats(self.num_envs)
        self.reset_infos = [{"layout_seed": int(s)} for s in np.repeat(info["layout_seed"], self.n_agents)]
        return self.slots.rows(obs)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions).reshape(self.sim.num_envs, self.n_agents, 2)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        actions = self._actions
        if self.shield_margin is not None and self._raw is not None:
            sim = self.sim
            actions = shield_actions(self._raw, actions, sim.cfg, sim.obs_layout, self.shield_margin)
        obs, rew, term, trunc, info = self.sim.step(actions)
        self._raw = obs
        rewards = rew.reshape(-1)
        dones = np.repeat(term | trunc, self.n_agents)
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        episodes = self.episode_stats.update(rewards, dones)
        if len(info["done_envs"]):
            self._finish(infos, info, trunc & ~term, episodes)
        return self.slots.rows(obs), rewards, dones, infos

    def _finish(self, infos: list[dict[str, Any]], info: dict[str, Any], time_limit: np.ndarray,
                episodes: list[dict[str, float]]) -> None:
        """Fill the infos of the slots whose episode ended (``episodes`` aligned
        with the done slots, ``time_limit (E,)`` truncated and not terminated)."""
        final = self.slots.rows(info["final_obs"])
        for k, e in enumerate(info["done_envs"]):
            metrics = {key: float(v[k]) for key, v in info["metrics"].items()}
            for m in range(self.n_agents):
                row = k * self.n_agents + m
                infos[e * self.n_agents + m] = {
                    "terminal_observation": final[row],
                    "TimeLimit.truncated": bool(time_limit[e]),
                    "episode": episodes[row],
                    "metrics": dict(metrics),
                }

    # --- the rest of SB3's VecEnv interface ---------------------------------------------
    def close(self) -> None:
        return None

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(self, attr_name)] * len(self._indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None,
                   **method_kwargs: Any) -> list[Any]:
        raise NotImplementedError("SimVecEnv slots share one batched Sim; call methods on .sim")

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False] * len(self._indices(indices))

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None] * self.num_envs

    def _indices(self, indices: VecEnvIndices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [indices] if isinstance(indices, int) else list(indices)


# --- the SuperSuit route -----------------------------------------------------------------
class SupersuitFix(VecEnvWrapper):
    """Makes SuperSuit's SB3 vector env correct for off-policy SB3 learners.

    Wraps the output of ``concat_vec_envs_v1(..., base_class="stable_baselines3")``
    (SuperSuit 3.11, SB3 2.9, PettingZoo 1.27) and fixes:

    1. **Truncation learned as termination.** SuperSuit's ``SB3VecEnvWrapper``
       returns ``done = terminated or truncated`` and never sets
       ``infos[i]["TimeLimit.truncated"]``, so SB3's replay buffer stores every
       time-limit end as a terminal state (no bootstrap). We step the inner
       gymnasium vector env, which still has both flags, and set it.
    2. **``seed`` crashes.** ``DDPG(..., seed=0)`` calls ``env.seed(0)``, which
       SuperSuit forwards to its ``ConcatVecEnv``, a gymnasium ``VectorEnv``
       with no ``seed`` (``AttributeError``); and SuperSuit's ``reset`` never
       receives SB3's seed. We keep the seed and pass it to the next reset,
       where copy ``i`` is reset with ``seed + i`` (ConcatVecEnv's rule).
    3. **Copies replay one episode.** ``concat_vec_envs_v1`` clones the env with
       cloudpickle, random generator included: copies of an env that was reset
       before vectorising (as PettingZoo's SB3 tutorial does) then draw
       identical layouts forever. Our first reset always seeds every copy
       separately, with the given seed or a fresh one.

    It also reports ``info["episode"]`` in SB3's Monitor format (``r``, ``l``,
    ``t``), moving an env's own ``"episode"`` dict to ``"metrics"``: our env's
    ``{"episode": metrics}`` info otherwise makes SB3's logger fail with
    ``KeyError: 'r'`` after a few episodes.

    Args:
        venv: SuperSuit's ``SB3VecEnvWrapper``.
    """

    def __init__(self, venv: VecEnv) -> None:
        inner = getattr(venv, "venv", None)
        if inner is None or not hasattr(inner, "step_wait"):
            raise ValueError(
                "SupersuitFix: expected the output of supersuit.concat_vec_envs_v1(..., "
                f"base_class='stable_baselines3'), got {type(venv).__name__}"
            )
        self.inner = inner
        super().__init__(venv)
        self._seed: int | None = None
        self._was_reset = False
        self.episode_stats = _EpisodeStats(self.num_envs)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        if attr_name == "render_mode":  # SuperSuit's ConcatVecEnv has no get_attr
            return [self.inner.render_mode] * self.num_envs
        return self.venv.get_attr(attr_name, indices)

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seed the next reset (fix 2); copy ``i`` gets ``seed + i``."""
        if seed is None:
            seed = int(np.random.SeedSequence().generate_state(1)[0])
        self._seed = int(seed)
        copies = len(getattr(self.inner, "vec_envs", [None]))
        return [self._seed + i * copies // self.num_envs for i in range(self.num_envs)]

    def reset(self) -> np.ndarray:
        seed = self._seed
        if seed is None and not self._was_reset:  # fix 3: never trust cloned generators
            seed = int(np.random.SeedSequence().generate_state(1)[0])
        obs, infos = self.inner.reset(seed=seed)
        self._seed, self._was_reset = None, True
        self.episode_stats = _EpisodeStats(self.num_envs)
        self.reset_infos = list(infos)
        return obs

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        obs, rewards, term, trunc, infos = self.inner.step_wait()
        term, trunc = np.asarray(term, dtype=bool), np.asarray(trunc, dtype=bool)
        dones = term | trunc
        episodes = self.episode_stats.update(rewards, dones)
        for i, episode in zip(np.flatnonzero(dones), episodes, strict=True):
            info = infos[i] = dict(infos[i])
            info["TimeLimit.truncated"] = bool(trunc[i] and not term[i])  # fix 1
            if "episode" in info:
                info["metrics"] = info.pop("episode")
            info["episode"] = episode
        return obs, rewards, dones, infos


def supersuit_vec_env(sim_cfg: SimConfig, task: str, num_envs: int, fix: bool = True) -> VecEnv:
    """The standard PettingZoo → SuperSuit → SB3 chain over ``rruav_nav_v0``.

    Args:
        sim_cfg: The model.
        task: A task of :data:`rruav_bench.sim.TASKS`.
        num_envs: Copies of the env (``concat_vec_envs_v1``), each with N slots.
        fix: Wrap the result in :class:`SupersuitFix`; ``False`` gives the raw
            chain with its three bugs (for the tests).

    Returns:
        An SB3 VecEnv with ``num_envs * N`` slots.
    """
    import supersuit as ss

    from rruav_bench.envs.rruav_nav_v0 import parallel_env

    env = parallel_env(task, **sim_cfg.to_dict())
    env = ss.agent_indicator_v0(ss.pad_observations_v0(env))
    venv = ss.pettingzoo_env_to_vec_env_v1(env)
    venv = ss.concat_vec_envs_v1(venv, num_envs, num_cpus=0, base_class="stable_baselines3")
    return SupersuitFix(venv) if fix else venv
