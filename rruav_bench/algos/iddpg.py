"""IDDPG: Stable-Baselines3 DDPG with one policy shared by every agent (DESIGN §5).

Each (env, agent) pair is one slot of an SB3 VecEnv (see
:mod:`rruav_bench.algos.sb3_adapters`): observations are zero-padded to the
longest (aux) size and end with an agent indicator, and each slot gets its
own agent's reward, so every agent learns its own (collaborative) reward with
a decentralised critic (own observation and action). Training runs on the
direct VecEnv over the batched Sim by default; ``route="supersuit"`` uses the
standard PettingZoo → SuperSuit chain with :class:`~rruav_bench.algos.
sb3_adapters.SupersuitFix`. Both give the same transitions.

SB3's actor always ends in tanh (the ``paper`` profile's "no output
activation" cannot be reproduced here); hidden layers use ReLU.

Saved models and checkpoints hold no pickle: ``weights.pt`` is
``policy.state_dict()`` (``torch.save``, read back with ``weights_only=True``);
a model's ``config.json`` (a checkpoint's ``checkpoint.json``, the layout of
:class:`~rruav_bench.algos.base.Learner`) holds both configs, the task and the
dimensions.
"""

from __future__ import annotations

import dataclasses
import json
import pickle
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, ClassVar, Literal

import numpy as np
import torch
from stable_baselines3 import DDPG
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.vec_env import VecEnv

from rruav_bench.io import atomic_write, atomic_write_text, read_format_json, read_npz
from rruav_bench.sim import TASKS, ObsLayout, SimConfig
from rruav_bench.sim.layouts import task_spec
from rruav_bench.sim.metrics import agent_names

from .base import (
    CHECKPOINT_BUFFER,
    CHECKPOINT_ENV,
    CHECKPOINT_TRAINING,
    CHECKPOINT_WEIGHTS,
    Learner,
    MethodConfig,
    NonFiniteError,
    Obs,
)
from .maddpg import LOGGED_EPISODE_METRICS
from .policy_files import read_policy, write_policy
from .sb3_adapters import SimVecEnv, agent_slots, supersuit_vec_env
from .shield import shield_actions

__all__ = ["CHECKPOINT_FORMAT", "POLICY_FORMAT", "Iddpg", "IddpgConfig"]

CHECKPOINT_FORMAT = "rruav_bench.iddpg/1"
"""Version tag of a saved model's ``config.json`` (:meth:`Iddpg.save`: a run's ``model/``)."""
POLICY_FORMAT = "rruav-bench/iddpg-policy/1"
"""Version tag of a kept policy's ``policy.json`` (:meth:`Iddpg.save_policy`)."""
CONFIG_FILE = "config.json"
TRAINING_FILE = CHECKPOINT_TRAINING
WEIGHTS_FILE = CHECKPOINT_WEIGHTS
ENV_FILE = CHECKPOINT_ENV
BUFFER_FILE = CHECKPOINT_BUFFER


@dataclasses.dataclass(frozen=True)
class IddpgConfig(MethodConfig):
    """Hyper-parameters of :class:`Iddpg` (SB3 ``DDPG`` arguments unless stated).

    Counts in timesteps are SB3's: one VecEnv step of E envs with N agents is
    ``E * N`` timesteps.
    """

    per_agent_timesteps: ClassVar[bool] = True

    # --- network and optimiser ---------------------------------------------------------------
    net_arch: tuple[int, ...] = (256, 512, 256, 64)
    """Hidden layer sizes of the actor and of the critic (ReLU; paper: 256-512-256-64)."""
    learning_rate: float = 1e-3
    """Adam learning rate of actor and critic (paper: 0.01)."""
    gamma: float = 0.97
    """Discount factor (paper: 0.97)."""
    tau: float = 0.005
    """Polyak coefficient of the target networks (ours)."""
    # --- replay and updates ------------------------------------------------------------------
    buffer_size: int = 1_000_000
    """Replay capacity in transitions, shared by all slots (paper: 1e6)."""
    batch_size: int = 256
    """Minibatch size of one gradient step (paper: 1256)."""
    learning_starts: int = 1000
    """Timesteps of uniform random actions before the first update."""
    train_freq: int = 1
    """VecEnv steps between two rounds of updates."""
    gradient_steps: int = 1
    """Gradient steps per round; -1: one per timestep collected (E * N * train_freq)."""
    noise_sigma: float = 0.1
    """Std of the Gaussian exploration noise added to each action component (0: none)."""
    demo_episodes: int = 0
    """Episodes of the scripted planner (DESIGN §5, on the same model) collected on
    training layouts of their own stream into SB3's replay buffer before the first
    step: the demonstrations ``MaddpgConfig.demo_episodes`` gives DMADDPG (the
    same episodes for the same seed), every (env, agent) pair a slot as in
    training. SB3's DDPG loss is unchanged (no behaviour-cloning term), and its
    ring buffer overwrites them after ``buffer_size`` timesteps. 0: off."""
    shield_margin: float | None = None
    """The cylinder shield ``MaddpgConfig.shield_margin`` gives DMADDPG
    (:mod:`~rruav_bench.algos.shield`), between the actions and the env in training
    (the ``direct`` route) and in ``predict``; the buffer keeps the actors' own
    actions. ``None``: off."""
    # --- environment and run -----------------------------------------------------------------
    num_envs: int = 16
    """E, environments stepped together; the VecEnv has E * N slots."""
    route: Literal["direct", "supersuit"] = "direct"
    """``direct``: VecEnv over the batched Sim; ``supersuit``: PettingZoo → SuperSuit chain."""
    device: Literal["cpu", "cuda", "auto"] = "auto"
    """Torch device of the networks (``auto``: cuda when available)."""
    seed: int = 0
    """Seeds torch, numpy, the action space and the env's layout stream."""

    def _check_ranges(self) -> None:
        req = self.require
        req("net_arch", len(self.net_arch) > 0 and all(h >= 1 for h in self.net_arch),
            "a non-empty list of integers >= 1")
        req("learning_rate", self.learning_rate > 0, "> 0")
        req("gamma", 0 < self.gamma <= 1, "0 < gamma <= 1")
        req("tau", 0 < self.tau <= 1, "0 < tau <= 1")
        req("buffer_size", self.buffer_size >= 1, ">= 1")
        req("batch_size", 1 <= self.batch_size <= self.buffer_size, "1 <= batch_size <= buffer_size")
        req("learning_starts", self.learning_starts >= 0, ">= 0")
        req("train_freq", self.train_freq >= 1, ">= 1")
        req("gradient_steps", self.gradient_steps >= 1 or self.gradient_steps == -1, ">= 1 or -1")
        req("noise_sigma", self.noise_sigma >= 0, ">= 0")
        req("num_envs", self.num_envs >= 1, ">= 1")
        req("demo_episodes", self.demo_episodes >= 0, ">= 0")
        req("seed", self.seed >= 0, ">= 0")
        req("shield_margin", self.shield_margin is None or self.shield_margin >= 0, "None or >= 0")
        req("route", self.shield_margin is None or self.route == "direct",
            "'direct' with shield_margin (the SuperSuit chain has no shield)")


class Iddpg(Learner):
    """SB3 DDPG, one policy shared by all agents of a task (the
    :class:`~rruav_bench.algos.base.Learner` contract).

    It *is* SB3 underneath (:attr:`model`): SB3 callbacks, loggers and
    ``model.get_parameters()`` work unchanged.

    Args:
        cfg: The hyper-parameters.
        sim_cfg: The model (the registry's ``iddpg`` runs with the leader switch on, DESIGN §5;
            switch-off runs are an ablation).
        task: A task of :data:`rruav_bench.sim.TASKS`.

    Raises:
        ValueError: bad config, unknown task or switch off.
    """

    def __init__(self, cfg: IddpgConfig, sim_cfg: SimConfig, task: str) -> None:
        _check_inputs(cfg, sim_cfg, task)
        self.cfg, self.sim_cfg, self.task = cfg, sim_cfg, task
        self.slots = agent_slots(sim_cfg, task)
        self._layout = ObsLayout.of(sim_cfg, task_spec(task).n_obstacles)  # what the shield reads
        self.env = _make_env(cfg, sim_cfg, task)
        self.model = DDPG(
            "MlpPolicy", self.env, learning_rate=cfg.learning_rate, buffer_size=cfg.buffer_size,
            learning_starts=cfg.learning_starts, batch_size=cfg.batch_size, tau=cfg.tau,
            gamma=cfg.gamma, train_freq=cfg.train_freq, gradient_steps=cfg.gradient_steps,
            action_noise=_action_noise(cfg.noise_sigma),
            policy_kwargs={"net_arch": list(cfg.net_arch)}, seed=cfg.seed, device=cfg.device,
        )
        # SB3 would configure its own logger at learn(), in an empty tempdir/SB3-<time> per call
        self.model.set_logger(Logger(None, []))
        self.policy_only = False  # loaded from a kept policy (load_policy): acts, cannot train
        self._finished: list[dict[str, float]] = []  # training episodes finished, not yet read

    kind = "iddpg"

    @property
    def n_agents(self) -> int:
        """N, agents per env."""
        return self.slots.n_agents

    @property
    def timesteps_per_transition(self) -> int:
        """N: SB3 counts every agent's step (one VecEnv slot per agent)."""
        return self.n_agents

    def learn_until(self, target: int, on_step: Callable[[], None] | None = None) -> Iddpg:
        """:meth:`learn` of the timesteps up to ``target``, continuing the count,
        ``on_step()`` after every VecEnv step."""
        if self.num_timesteps >= target:
            return self
        return self.learn(target - self.num_timesteps, callback=None if on_step is None else _OnStep(on_step),
                          reset_num_timesteps=False)

    def finished_episodes(self) -> list[dict[str, float]]:
        """The metrics rows of the training episodes finished since the last call (one
        per env, read off the VecEnv's infos, with SB3's ``timesteps`` when it ended)."""
        rows = list(self._finished)
        self._finished.clear()  # the list the callback of a learn call appends to
        return rows

    def learn(
        self, total_timesteps: int, callback: BaseCallback | list | None = None,
        progress_bar: bool = False, reset_num_timesteps: bool = True,
    ) -> Iddpg:
        """Train for ``total_timesteps`` SB3 timesteps (E * N per VecEnv step).

        Args:
            total_timesteps: Timesteps to collect (more, with ``reset_num_timesteps=False``).
            callback: Any SB3 callback (or list of them).
            progress_bar: Show SB3's progress bar (needs ``tqdm`` and ``rich``).
            reset_num_timesteps: SB3's flag: ``False`` continues the count (a resumed run).

        Returns:
            ``self``.
        """
        if self.policy_only:
            raise ValueError("Iddpg.learn: this model was loaded from a kept policy (load_policy): it has "
                             "the actor only; resume training from a checkpoint instead")
        if self.cfg.demo_episodes and self.model.num_timesteps == 0:  # a resumed run has them in its buffer
            self.announce_phase("demonstrations", f"{self.cfg.demo_episodes:,d} planner episodes")
            self.add_demonstrations()
        guard = NonFiniteGuard(self.slots.n_agents, self.sim_cfg.n_modules)
        given = callback if isinstance(callback, list) else [] if callback is None else [callback]
        callbacks = [guard, _EpisodeRows(self._finished, self.n_agents), *given]
        starts = self.model.learning_starts  # SB3's random actions, no update, below it
        if (0 if reset_num_timesteps else self.model.num_timesteps) < starts:
            self.announce_phase("warm-up", f"random actions until {starts:,d} steps, no updates before")
            if self.on_phase is not None:
                callbacks.append(_WarmUpEnd(self))
        else:
            self.announce_phase("training")
        self.model.learn(total_timesteps, callback=callbacks, progress_bar=progress_bar,
                         reset_num_timesteps=reset_num_timesteps)
        return self

    def set_logger(self, logger: Any) -> None:
        """Write SB3's training scalars through this logger (SB3's ``set_logger``),
        e.g. ``configure(folder, ["tensorboard"])``."""
        self.model.set_logger(logger)

    def add_demonstrations(self) -> int:
        """Put ``demo_episodes`` planner episodes into SB3's replay buffer (the
        layouts of :meth:`Maddpg.collect_demonstrations
        <rruav_bench.algos.maddpg.Maddpg.collect_demonstrations>` for the same seed,
        on ``num_envs`` envs); returns the transitions added (slots x steps)."""
        from rruav_bench.algos.planner import Planner
        from rruav_bench.sim import Sim

        e, n = self.cfg.num_envs, self.n_agents
        sim = Sim(self.sim_cfg, task=self.task, num_envs=e,
                  seed=int(np.random.default_rng([self.cfg.seed, 4]).integers(0, 2**31)))
        planner = Planner(self.sim_cfg, sim.spec.n_obstacles)
        raw, _ = sim.reset()
        buf, done_eps, added = self.model.replay_buffer, 0, 0
        while done_eps < self.cfg.demo_episodes:
            actions = np.clip(planner.predict(raw), -1.0, 1.0)
            nxt, rew, term, trunc, info = sim.step(actions)
            rows, next_rows = self.slots.rows(raw), self.slots.rows(nxt)
            infos: list[dict[str, Any]] = [{} for _ in range(e * n)]
            if len(info["done_envs"]):
                final = self.slots.rows(info["final_obs"]).reshape(-1, n, next_rows.shape[1])
                next_rows = next_rows.reshape(e, n, -1)
                next_rows[info["done_envs"]] = final
                next_rows = next_rows.reshape(e * n, -1)
                for env in info["done_envs"]:
                    for m in range(n):
                        infos[env * n + m]["TimeLimit.truncated"] = bool(trunc[env] and not term[env])
                done_eps += len(info["done_envs"])
            buf.add(rows, next_rows, actions.reshape(e * n, 2).astype(np.float32), rew.reshape(-1),
                    np.repeat(term | trunc, n).astype(np.float32), infos)
            raw, added = nxt, added + e * n
        return added

    @property
    def num_timesteps(self) -> int:
        """SB3 timesteps collected so far."""
        return int(self.model.num_timesteps)

    def predict(self, obs: Obs, deterministic: bool = True) -> np.ndarray:
        """Actions of every agent of every env.

        Args:
            obs: The Sim's ``(leader (E, d_l), aux (E, N-1, d_a))``.
            deterministic: Unused: a DDPG policy is deterministic (SB3 adds no
                noise at prediction).

        Returns:
            ``(E, N, 2)`` float32 actions in ``[-1, 1]``, leader first.
        """
        rows = self.slots.rows(obs)
        actions, _ = self.model.predict(rows, deterministic=deterministic)
        actions = actions.reshape(obs[0].shape[0], self.n_agents, 2)
        if self.cfg.shield_margin is None:
            return actions
        shielded = shield_actions(obs, actions, self.sim_cfg, self._layout, self.cfg.shield_margin)
        return shielded.astype(np.float32)

    # --- checkpoints -------------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Write ``path/weights.pt`` (state dict) and ``path/config.json``; no pickle.

        The replay buffer and optimiser states are not saved: a loaded model
        acts like the saved one but does not resume training exactly.

        Returns:
            The checkpoint folder.
        """
        path = Path(path)
        self._write_weights(path)
        atomic_write_text(path / CONFIG_FILE, json.dumps(self._meta(), indent=2, allow_nan=False) + "\n")
        return path

    def _meta(self) -> dict[str, Any]:
        """What rebuilds this model: a saved model's ``config.json``, a checkpoint's ``learner``."""
        return {
            "format": CHECKPOINT_FORMAT,
            "method": "iddpg",
            "task": self.task,
            "n_agents": self.n_agents,
            "obs_dim": int(self.slots.observation_space.shape[0]),
            "action_dim": 2,
            "iddpg": self.cfg.to_dict(),
            "sim": self.sim_cfg.to_dict(),
        }

    def _write_weights(self, path: Path) -> None:
        state = {k: v.detach().cpu() for k, v in self.model.policy.state_dict().items()}
        atomic_write(path / WEIGHTS_FILE, lambda f: torch.save(state, f), binary=True)

    @classmethod
    def load(
        cls, path: str | Path, task: str | None = None, sim_cfg: SimConfig | None = None,
        device: Literal["cpu", "cuda", "auto"] | None = None,
    ) -> Iddpg:
        """Rebuild a saved model.

        Args:
            path: A folder written by :meth:`save`.
            task: If given, the task the caller wants to run it on.
            sim_cfg: If given, the model to run it on (defaults to the saved one).
            device: Override the saved device.

        Returns:
            The model, with the saved weights.

        Raises:
            ValueError: not an IDDPG checkpoint, or saved for another task,
                agent count or observation size.
        """
        return cls._from_meta(Path(path), _read_meta(Path(path)), task, sim_cfg, device)

    @classmethod
    def _from_meta(cls, path: Path, meta: dict[str, Any], task: str | None, sim_cfg: SimConfig | None,
                   device: Literal["cpu", "cuda", "auto"] | None = None) -> Iddpg:
        """The model ``meta`` (:meth:`_meta`) describes, with the weights of ``path/weights.pt``."""
        _check_compatible(meta, task, sim_cfg)
        cfg = IddpgConfig.from_dict(meta["iddpg"], where=f"{path}: iddpg")
        if device is not None:
            cfg = dataclasses.replace(cfg, device=device)
        sim = sim_cfg or SimConfig.from_dict(meta["sim"])
        model = cls(cfg, sim, meta["task"])
        obs_dim = int(model.slots.observation_space.shape[0])
        if obs_dim != meta["obs_dim"]:
            raise ValueError(
                f"Iddpg.load: {path} expects observations of size {meta['obs_dim']}, "
                f"this model has {obs_dim}"
            )
        try:
            weights = torch.load(Path(path) / WEIGHTS_FILE, map_location=model.model.device,
                                 weights_only=True)
            model.model.policy.load_state_dict(weights)
        except (RuntimeError, KeyError, EOFError, OSError, pickle.UnpicklingError) as err:
            raise ValueError(f"{Path(path) / WEIGHTS_FILE}: cannot load ({err})") from None
        return model

    def save_policy(self, path: str | Path) -> Path:
        """Write the deterministic policy alone (:mod:`~rruav_bench.algos.policy_files`):
        SB3's actor (the network ``predict`` acts with), no critic, target,
        optimiser or buffer."""
        meta = {"method": "iddpg", "task": self.task, "n_agents": self.n_agents,
                "obs_dim": int(self.slots.observation_space.shape[0]), "num_timesteps": self.num_timesteps,
                "iddpg": self.cfg.to_dict(), "sim": self.sim_cfg.to_dict()}
        return write_policy(path, POLICY_FORMAT, {"actor": self.model.policy.actor.state_dict()}, meta)

    @classmethod
    def load_policy(cls, path: str | Path, task: str | None = None,
                    sim_cfg: SimConfig | None = None) -> Iddpg:
        """A model that acts as the one :meth:`save_policy` saved (``predict`` gives
        the same actions, bit for bit, on the same torch build); it cannot train
        (its critic was not kept). ``task`` / ``sim_cfg``: refuse a policy of
        another task or agent count."""
        meta, weights = read_policy(path, POLICY_FORMAT, task)
        _check_compatible(meta, task, sim_cfg)
        cfg = IddpgConfig.from_dict(meta["iddpg"], where=f"{path}: iddpg")
        small = dataclasses.replace(cfg, buffer_size=cfg.batch_size, num_envs=1, demo_episodes=0)
        model = cls(small, sim_cfg or SimConfig.from_dict(meta["sim"]), meta["task"])
        model.cfg = cfg
        try:
            model.model.policy.actor.load_state_dict(weights["actor"])
        except (RuntimeError, KeyError) as err:
            raise ValueError(f"{path}: the actor does not fit this configuration ({err})") from None
        model.model.num_timesteps, model.policy_only = int(meta["num_timesteps"]), True
        return model

    # --- resuming ----------------------------------------------------------------------------
    def save_checkpoint(self, path: str | Path, include_buffer: bool = True) -> Path:
        """The one checkpoint layout (:class:`~rruav_bench.algos.base.Learner`):
        ``checkpoint.json`` (the layout, ``method`` ``iddpg``, ``num_timesteps`` and what
        rebuilds the model, a saved model's ``config.json`` content), ``weights.pt`` (SB3's
        policy) and everything SB3 carries from one ``learn`` call to the
        next, so that a resumed model continues exactly as the saved one would:

        - ``training.pt``: both optimisers, SB3's counters, and the random states
          SB3 draws from — numpy's global generator (replay sampling, action
          noise), torch's (TD3's target-noise draw) and the action space's
          (warm-up actions);
        - ``env.npz`` (direct route): the simulator's state, SB3's last
          observations and episode starts, the per-slot episode returns;
        - ``buffer.npz`` (``include_buffer``): the filled part of SB3's replay
          buffer as plain arrays (SB3's own ``save_replay_buffer`` is a pickle).

        On the SuperSuit route the env's state is not saved: a resumed model
        starts new episodes there.
        """
        path = Path(path)
        learner = {k: v for k, v in self._meta().items() if k not in ("format", "method")}
        self._write_weights(path)
        m = self.model
        state = {"actor_opt": m.actor.optimizer.state_dict(), "critic_opt": m.critic.optimizer.state_dict(),
                 "num_timesteps": int(m.num_timesteps), "n_updates": int(m._n_updates),
                 "episode_num": int(m._episode_num), "torch_rng": torch.get_rng_state(),
                 "numpy_rng": _numpy_global_state(),
                 "action_space_rng": m.action_space.np_random.bit_generator.state}
        if isinstance(self.env, SimVecEnv) and m._last_obs is not None:
            sim_state = self.env.sim.state_dict()
            state["sim"] = sim_state["meta"]
            arrays = {**sim_state["arrays"], "sb3.last_obs": m._last_obs,
                      "sb3.last_episode_starts": m._last_episode_starts,
                      "env.ret": self.env.episode_stats.ret, "env.length": self.env.episode_stats.length}
            atomic_write(path / ENV_FILE, lambda f: np.savez(f, **arrays), binary=True)
        else:
            (path / ENV_FILE).unlink(missing_ok=True)
        if include_buffer:
            buf = m.replay_buffer
            upto = buf.buffer_size if buf.full else buf.pos
            arrays = {name: getattr(buf, name)[:upto] for name in _BUFFER_ARRAYS}
            arrays.update(pos=np.int64(buf.pos), full=np.bool_(buf.full))
            atomic_write(path / BUFFER_FILE, lambda f: np.savez(f, **arrays), binary=True)
        else:
            (path / BUFFER_FILE).unlink(missing_ok=True)
        atomic_write(path / TRAINING_FILE, lambda f: torch.save(state, f), binary=True)
        self.write_checkpoint_meta(path, learner)  # last: what it is, once the rest is written
        return path

    @classmethod
    def load_checkpoint(cls, path: str | Path, task: str | None = None,
                        sim_cfg: SimConfig | None = None) -> Iddpg:
        """A model rebuilt from :meth:`save_checkpoint`; continue it with
        ``learn(total - num_timesteps, reset_num_timesteps=False)``. Without a
        buffer in the checkpoint it collects ``learning_starts`` fresh transitions
        before it updates again."""
        path = Path(path)
        meta = cls.read_checkpoint_meta(path)
        try:
            model = cls._from_meta(path, meta["learner"], task, sim_cfg)
        except (KeyError, TypeError) as err:
            raise ValueError(f"{path}: cannot resume from this checkpoint "
                             f"(checkpoint.json: {err!r})") from None
        m = model.model
        try:
            state = torch.load(path / TRAINING_FILE, map_location="cpu", weights_only=True)
            m.actor.optimizer.load_state_dict(state["actor_opt"])
            m.critic.optimizer.load_state_dict(state["critic_opt"])
            m.num_timesteps = int(state["num_timesteps"])
            m._n_updates = int(state["n_updates"])
            m._episode_num = int(state["episode_num"])
            torch.set_rng_state(state["torch_rng"])
            _set_numpy_global_state(state["numpy_rng"])
            m.action_space.np_random.bit_generator.state = state["action_space_rng"]
            if (path / ENV_FILE).is_file() and isinstance(model.env, SimVecEnv):
                arrays = read_npz(path / ENV_FILE)
                m._last_obs = arrays.pop("sb3.last_obs")
                m._last_episode_starts = arrays.pop("sb3.last_episode_starts")
                model.env.episode_stats.ret[:] = arrays.pop("env.ret")
                model.env.episode_stats.length[:] = arrays.pop("env.length")
                model.env.sim.load_state_dict({"arrays": arrays, "meta": state["sim"]})
                model.env._was_reset = True
            if (path / BUFFER_FILE).is_file():
                arrays = read_npz(path / BUFFER_FILE)
                buf = m.replay_buffer
                for name in _BUFFER_ARRAYS:
                    getattr(buf, name)[: len(arrays[name])] = arrays[name]
                buf.pos, buf.full = int(arrays["pos"]), bool(arrays["full"])
            else:
                m.learning_starts = m.num_timesteps + model.cfg.learning_starts  # the buffer starts empty
        except FileNotFoundError as err:
            missing = Path(err.filename).name if err.filename else TRAINING_FILE
            raise ValueError(f"{path}: not a training checkpoint ({missing} missing)") from None
        except (RuntimeError, KeyError, ValueError, TypeError, EOFError, OSError, zipfile.BadZipFile,
                pickle.UnpicklingError) as err:
            raise ValueError(f"{path}: cannot resume from this checkpoint ({err})") from None
        return model


_BUFFER_ARRAYS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")


def _numpy_global_state() -> dict[str, Any]:
    """numpy's global generator state (SB3 samples from it) as plain Python values."""
    st = np.random.get_state(legacy=False)  # noqa: NPY002 (SB3's generator, not ours)
    return {**st, "state": {"key": st["state"]["key"].tolist(), "pos": int(st["state"]["pos"])}}


def _set_numpy_global_state(st: dict[str, Any]) -> None:
    key = np.asarray(st["state"]["key"], dtype=np.uint32)
    np.random.set_state({**st, "state": {"key": key, "pos": st["state"]["pos"]}})  # noqa: NPY002


class _EpisodeRows(BaseCallback):
    """Appends to ``rows`` the metrics row of every training episode that ends (one per
    env: its leader's slot), with the timesteps then, and logs the ``rollout/`` means
    MADDPG logs."""

    def __init__(self, rows: list[dict[str, float]], n_agents: int) -> None:
        super().__init__()
        self.rows, self.n_agents = rows, n_agents

    def _on_step(self) -> bool:
        for slot, info in enumerate(self.locals["infos"]):
            if slot % self.n_agents == 0 and "metrics" in info:  # one row per env, not per agent
                self.rows.append({**info["metrics"], "timesteps": self.num_timesteps})
                for k in LOGGED_EPISODE_METRICS:
                    if k in info["metrics"]:
                        self.logger.record_mean(f"rollout/{k}", info["metrics"][k])
        return True


class _OnStep(BaseCallback):
    """``on_step()`` after every VecEnv step (:meth:`Iddpg.learn_until`)."""

    def __init__(self, hook: Callable[[], None]) -> None:
        super().__init__()
        self.hook = hook  # not `on_step`: BaseCallback's own method of that name calls _on_step

    def _on_step(self) -> bool:
        self.hook()
        return True


class _WarmUpEnd(BaseCallback):
    """Announces ``training`` (:class:`~rruav_bench.algos.base.PhaseReporting`) at the
    step that ends SB3's warm-up (``learning_starts``)."""

    def __init__(self, owner: Iddpg) -> None:
        super().__init__()
        self.owner, self.warming = owner, True

    def _on_step(self) -> bool:
        if self.warming and self.model.num_timesteps >= self.model.learning_starts:
            self.warming = False
            self.owner.announce_phase("training")
        return True


class NonFiniteGuard(BaseCallback):
    """Stops SB3 training at the first NaN or inf: in the last losses or the
    weights (checked after each round of updates, before the next actions; one
    policy for all agents, so these name no agent), or in an observation,
    reward or action (VecEnv slot ``e * N + i`` is agent ``i`` of env ``e``).
    Weights it stops on never reach a checkpoint."""

    def __init__(self, n_agents: int, n_modules: int) -> None:
        super().__init__()
        self.n_agents = n_agents
        self.agents = agent_names(n_modules)

    def _on_rollout_start(self) -> None:
        """After the last updates, before the next actions: the losses and the weights."""
        for name in ("train/critic_loss", "train/actor_loss"):
            value = self.model.logger.name_to_value.get(name)
            if value is not None and not np.isfinite(value):
                self._stop(f"{name.removeprefix('train/').replace('_', ' ')} (shared by all agents)")
        for net in ("actor", "critic"):
            if not all(bool(torch.isfinite(p).all()) for p in getattr(self.model, net).parameters()):
                self._stop(f"a weight of the {net} (shared by all agents)")

    def _on_step(self) -> bool:
        for what in ("new_obs", "rewards", "actions"):
            values = np.asarray(self.locals.get(what, 0.0), dtype=np.float64)
            finite = np.isfinite(values).reshape(values.shape[0], -1).all(-1) if values.ndim else [True]
            if not np.all(finite):
                slot = int(np.flatnonzero(~np.asarray(finite))[0])
                self._stop(f"{what.removeprefix('new_').rstrip('s')} of agent "
                           f"{self.agents[slot % self.n_agents]!r} (VecEnv slot {slot})")
        return True

    def _stop(self, what: str) -> None:
        raise NonFiniteError(
            f"training stopped: {what} is not finite at timestep {self.num_timesteps:,d} "
            f"(update {self.model._n_updates:,d}); the last checkpoint is untouched "
            "(try a lower learning_rate)")


# --- helpers -------------------------------------------------------------------------------
def _check_inputs(cfg: IddpgConfig, sim_cfg: SimConfig, task: str) -> None:
    if not isinstance(cfg, IddpgConfig):
        raise ValueError(f"Iddpg.cfg: expected an IddpgConfig, got {type(cfg).__name__}")
    if not isinstance(sim_cfg, SimConfig):
        raise ValueError(f"Iddpg.sim_cfg: expected a SimConfig, got {type(sim_cfg).__name__}")
    if not isinstance(task, str) or task not in TASKS:
        raise ValueError(f"Iddpg.task: unknown task {task!r}; allowed: {', '.join(TASKS)}")


def _make_env(cfg: IddpgConfig, sim_cfg: SimConfig, task: str) -> VecEnv:
    if cfg.route == "direct":
        return SimVecEnv(sim_cfg, task, cfg.num_envs, cfg.shield_margin)
    return supersuit_vec_env(sim_cfg, task, cfg.num_envs)


def _action_noise(sigma: float) -> NormalActionNoise | None:
    if sigma == 0:
        return None
    return NormalActionNoise(mean=np.zeros(2), sigma=np.full(2, sigma))


def _read_meta(path: Path) -> dict[str, Any]:
    return read_format_json(path / CONFIG_FILE, CHECKPOINT_FORMAT,
                            f"Iddpg.load: {path} has no {CONFIG_FILE}; not an IDDPG checkpoint")


def _check_compatible(meta: dict[str, Any], task: str | None, sim_cfg: SimConfig | None) -> None:
    if task is not None and task != meta["task"]:
        raise ValueError(
            f"Iddpg.load: the checkpoint was trained on task {meta['task']!r}, not {task!r}"
        )
    if sim_cfg is not None and sim_cfg.n_modules != meta["n_agents"]:
        raise ValueError(
            f"Iddpg.load: the checkpoint was trained with {meta['n_agents']} agents, "
            f"sim_cfg.n_modules is {sim_cfg.n_modules}"
        )
