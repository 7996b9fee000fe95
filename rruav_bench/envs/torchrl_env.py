"""A batched TorchRL environment over :class:`~rruav_bench.sim.Sim`.

:class:`RruavTorchEnv` is a TorchRL ``EnvBase`` of ``batch_size=[num_envs]``
that steps all environments in one call of the simulator, as VMAS's TorchRL
env does, with the agents in the two groups BenchMARL expects of a
heterogeneous team: ``leader`` (one agent) and ``aux`` (N-1 agents, the same
observation layout). Per group: ``observation``, ``action`` in ``[-1, 1]^2``
(the simulator clips each command's norm to 1), ``reward`` and per-agent
``done`` / ``terminated`` / ``truncated`` (the episode's flags: the team ends
together); the root has the episode's ``done`` / ``terminated`` /
``truncated`` too.

Resets are TorchRL's: a step that ends an episode returns its last observation
under ``"next"``, and the next ``reset`` with a ``"_reset"`` mask (as
``rollout`` and collectors issue it) starts the masked envs' next episode. The
simulator has already drawn it (it resets finished envs at once, from its
seeded layout stream), so the envs see exactly the episodes a
:class:`~rruav_bench.sim.Sim` of the same seed plays for the same actions; a
masked env in the middle of an episode starts a new one
(:meth:`~rruav_bench.sim.Sim.reset_envs`), and a reset without a mask, or after
``set_seed``, restarts every env.
The episode metrics (:mod:`~rruav_bench.sim.metrics`: success, reached,
obstacle and module contacts, formation ratio, splits, ...) are each group's
``info``, one float64 entry per column of
:func:`~rruav_bench.sim.metrics.metric_names` (``(E, n_agents)``, every agent of
both groups the team's value), as VMAS hands its scenarios' info to BenchMARL.
They are episode-end values, not per-step ones: on the step that ends an env's
episode, ``("next", group, "info", key)`` holds that episode's metric exactly as
the simulator reports it (``time_to_goal`` NaN if the goal was never reached);
on every other step (and after a reset) it is 0. The mask is the same
``("next", group, "done")`` beside it, so ``info[key][done]`` are the finished
episodes' values and their mean is the mean over finished episodes; a plain
mean over all steps would be that times the fraction of steps that end an
episode (why :meth:`~rruav_bench.envs.benchmarl_task.RruavClass.log_info`
replaces BenchMARL's). 0, not NaN, elsewhere keeps any sum or mean over steps
finite. The same metrics are also appended, one dict per finished episode, to
:attr:`episode_metrics` (as ``rruav_nav_v1.parallel_env().episode_metrics``), which keeps
the last ``keep_episodes`` of them (about 2 KB each), so that a long BenchMARL run does not
grow without bound.

Needs the ``torchrl`` extra (``pip install -e ".[torchrl]"``). Tensors live on
``device`` (``"cpu"`` or ``"cuda"``); the simulator runs on the CPU in numpy.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from rruav_bench.sim import Sim, SimConfig
from rruav_bench.sim.layouts import TASKS
from rruav_bench.sim.metrics import metric_names

__all__ = ["GROUPS", "KEEP_EPISODES", "RruavTorchEnv"]

GROUPS = ("leader", "aux")
"""The agent groups, in the simulator's order (leader first)."""

KEEP_EPISODES = 10_000
"""How many finished episodes' metrics :attr:`RruavTorchEnv.episode_metrics` keeps by
default: about 20 MB, more than a BenchMARL evaluation or a test looks back on."""


class RruavTorchEnv(EnvBase):
    """``num_envs`` R-UAV environments of ``task`` as one batched TorchRL env.

    Args:
        task: one of :data:`~rruav_bench.sim.layouts.TASKS`.
        num_envs: E, the batch size.
        cfg: the model (default: the task's, :func:`~rruav_bench.sim.task_config`).
        seed: seeds the simulator's layout stream (``set_seed`` reseeds it).
        layout_seeds: evaluation mode, episodes on these layouts in order (as
            :class:`~rruav_bench.sim.Sim`).
        device: where the tensors live.
        keep_episodes: how many finished episodes :attr:`episode_metrics` keeps, the
            latest (``None``: every one, memory growing with the run).
    """

    def __init__(self, task: str = "gate", num_envs: int = 32, cfg: SimConfig | None = None, seed: int = 0,
                 layout_seeds: Any = None, device: str | torch.device = "cpu",
                 keep_episodes: int | None = KEEP_EPISODES) -> None:
        if task not in TASKS:
            raise ValueError(f"RruavTorchEnv.task: {task!r}; allowed: {', '.join(TASKS)}")
        whole = isinstance(keep_episodes, int) and not isinstance(keep_episodes, bool)
        if keep_episodes is not None and not (whole and keep_episodes >= 1):
            raise ValueError(f"RruavTorchEnv.keep_episodes: {keep_episodes!r}; allowed: an int >= 1, or None")
        super().__init__(batch_size=torch.Size([num_envs]), device=device)
        self.sim = Sim(cfg, task=task, num_envs=num_envs, seed=seed, layout_seeds=layout_seeds)
        self.task, self.num_envs = task, num_envs
        self.n_agents = {"leader": 1, "aux": self.sim.cfg.n_modules - 1}
        self.metric_keys: tuple[str, ...] = tuple(metric_names(self.sim.cfg.n_modules))
        """The keys of each group's ``info``: the simulator's metrics columns, in order."""
        self.episode_metrics: deque[dict[str, float]] = deque(maxlen=keep_episodes)
        """The metrics of the last ``keep_episodes`` finished episodes, in the order they ended."""
        self._obs: tuple[np.ndarray, np.ndarray] | None = None  # what the next step acts on
        self._fresh = np.zeros(num_envs, dtype=bool)  # episode not stepped yet: a reset keeps it
        self._pending_seed: int | None = seed
        self._make_specs()

    # ------------------------------------------------------------------------
    def _make_specs(self) -> None:
        e, lay, dev = self.num_envs, self.sim.obs_layout, self.device
        dims = {"leader": lay.leader_dim, "aux": lay.aux_dim}
        obs, act, rew, done = {}, {}, {}, {}
        for g in GROUPS:
            n = self.n_agents[g]
            metric = Unbounded((e, n), dtype=torch.float64, device=dev)
            info = Composite({k: metric.clone() for k in self.metric_keys}, shape=(e, n))
            obs[g] = Composite(observation=Unbounded((e, n, dims[g]), dtype=torch.float32, device=dev),
                               info=info, shape=(e, n))
            act[g] = Composite(action=Bounded(-1.0, 1.0, (e, n, 2), dtype=torch.float32, device=dev),
                               shape=(e, n))
            rew[g] = Composite(reward=Unbounded((e, n, 1), dtype=torch.float32, device=dev), shape=(e, n))
            done[g] = Composite({k: self._flag_spec((e, n, 1)) for k in ("done", "terminated", "truncated")},
                                shape=(e, n))
        self.observation_spec = Composite(obs, shape=(e,), device=self.device)
        self.action_spec = Composite(act, shape=(e,), device=self.device)
        self.reward_spec = Composite(rew, shape=(e,), device=self.device)
        root = {k: self._flag_spec((e, 1)) for k in ("done", "terminated", "truncated")}
        self.done_spec = Composite(**root, **done, shape=(e,), device=self.device)

    def _flag_spec(self, shape: tuple[int, ...]) -> Categorical:
        return Categorical(2, shape, dtype=torch.bool, device=self.device)

    # ------------------------------------------------------------------------
    def _set_seed(self, seed: int | None) -> None:
        self._pending_seed = seed  # the next full reset reseeds the simulator

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs: Any) -> TensorDictBase:
        mask = None if tensordict is None else tensordict.get("_reset", None)
        if self._obs is None or mask is None or self._pending_seed is not None:
            self._obs, _ = self.sim.reset(seed=self._pending_seed)  # every env
            self._pending_seed = None
            self._fresh[:] = True
        else:  # an env whose episode just ended has its next one drawn already (the simulator's autoreset)
            stale = np.flatnonzero(mask.reshape(self.num_envs).cpu().numpy() & ~self._fresh)
            self.sim.reset_envs(stale, self._obs)
            self._fresh[stale] = True
        false = torch.zeros(self.num_envs, dtype=torch.bool, device=self.device)
        return self._output(self._obs, false, false, rewards=None, metrics=None)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        actions = torch.cat([tensordict.get((g, "action")) for g in GROUPS], dim=1)
        commands = actions.detach().cpu().numpy().astype(np.float64)
        obs, rewards, terminated, truncated, info = self.sim.step(commands)
        done = info["done_envs"]
        shown, metrics = obs, None
        if len(done):  # "next" shows the episode's last observation; its successor waits for reset
            shown = (obs[0].copy(), obs[1].copy())
            shown[0][done], shown[1][done] = info["final_obs"]
            m = info["metrics"]
            self.episode_metrics.extend({k: float(v[j]) for k, v in m.items()} for j in range(len(done)))
            metrics = np.zeros((self.num_envs, len(self.metric_keys)))
            metrics[done] = np.stack([m[k] for k in self.metric_keys], axis=1)
        self._obs = obs
        self._fresh[:] = False
        self._fresh[done] = True
        return self._output(shown, self._tensor(terminated), self._tensor(truncated), rewards, metrics)

    # ------------------------------------------------------------------------
    def _tensor(self, a: np.ndarray) -> torch.Tensor:
        return torch.tensor(a, device=self.device)  # a copy: the simulator reuses its arrays

    def _output(self, obs: tuple[np.ndarray, np.ndarray], terminated: torch.Tensor, truncated: torch.Tensor,
                rewards: np.ndarray | None, metrics: np.ndarray | None) -> TensorDictBase:
        """The envs' tensordict; ``metrics`` ``(E, len(metric_keys))``, the rows of envs whose episode
        just ended (``None``: no episode ended, all 0)."""
        e, n_keys = self.num_envs, len(self.metric_keys)
        values = (torch.zeros((e, n_keys), dtype=torch.float64, device=self.device) if metrics is None
                  else self._tensor(metrics))
        done = terminated | truncated
        out: dict[str, Any] = {"done": done[:, None], "terminated": terminated[:, None],
                               "truncated": truncated[:, None]}
        views = {"leader": (obs[0][:, None], slice(0, 1)), "aux": (obs[1], slice(1, None))}
        for g in GROUPS:
            n = self.n_agents[g]
            group: dict[str, Any] = {
                "observation": self._tensor(views[g][0]),
                **{k: v[:, None, None].expand(e, n, 1).clone() for k, v in
                   (("done", done), ("terminated", terminated), ("truncated", truncated))},
            }
            cols = values[:, None].expand(e, n, n_keys).clone().unbind(-1)  # every agent the team's
            group["info"] = TensorDict(dict(zip(self.metric_keys, cols, strict=True)), batch_size=(e, n),
                                       device=self.device)
            if rewards is not None:
                group["reward"] = self._tensor(rewards[:, views[g][1], None])
            out[g] = TensorDict(group, batch_size=(e, n), device=self.device)
        return TensorDict(out, batch_size=(e,), device=self.device)
