"""MADDPG with a centralized critic per agent (paper eqs. 2-5): DMADDPG and
vanilla MADDPG are this one learner on the env with the leader switch on or off.

Why a standalone learner and not a subclass of SB3's ``OffPolicyAlgorithm``:
SB3's buffers, rollout collection and ``train`` assume one reward per VecEnv
slot and one policy; MADDPG needs N rewards per transition, N actors and N
critics that see the joint action, and it trains on the batched simulator
directly (E environments per step, no VecEnv copy). Forcing that through
``OffPolicyAlgorithm`` means overriding the rollout, the buffer and the
policy at once. So this file reads top to bottom like CleanRL and reuses
SB3's pieces instead: ``polyak_update``, the ``Logger`` (stdout / CSV /
TensorBoard), ``set_random_seed`` and ``get_device``, and mirrors SB3's
interface: ``learn(total_timesteps, callback=None, progress_bar=False)``,
``predict(obs, deterministic=True)``, ``save(path)`` / ``load(path)``.
(Exploration noise is drawn from the learner's own seeded
``numpy.random.Generator``: SB3's ``NormalActionNoise`` draws from numpy's
global state.)

Design:

- Observations: the leader's is shorter than an aux's; it is zero-padded to
  the aux size inside the algorithm, so all N actors are one
  :class:`BatchedMLP` ``(N, B, d) -> (N, B, 2)``.
- Critics: one per agent, ``Q_i(x, a_1..a_N)`` with ``x`` all padded
  observations, also one :class:`BatchedMLP`. The critics' input is the same
  for all of them, so it is built once and broadcast along the agent axis; in
  the actor loss critic i's own action columns are patched with ``μ_i``
  (``BatchedMLP.forward``), instead of a joint action per critic.
- Each critic learns its own agent's reward; the replay buffer stores the
  actions the actors produced, not what the switch executed (DESIGN §1).
- Truncation at the step limit bootstraps from the real final observation.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import pickle
import sys
import time
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Literal

import numpy as np
import torch
from stable_baselines3.common.logger import HumanOutputFormat, Logger
from stable_baselines3.common.utils import (
    get_device,
    polyak_update,
    set_random_seed,
)

from rruav_bench import __version__
from rruav_bench.algos.base import (
    CHECKPOINT_BUFFER,
    CHECKPOINT_ENV,
    CHECKPOINT_TRAINING,
    CHECKPOINT_WEIGHTS,
    Learner,
    MethodConfig,
    NonFiniteError,
    Obs,
)
from rruav_bench.algos.buffers import MultiAgentReplayBuffer
from rruav_bench.algos.networks import BatchedMLP
from rruav_bench.algos.policy_files import read_policy, write_policy
from rruav_bench.algos.shield import shield_actions
from rruav_bench.io import atomic_write, atomic_write_text, read_npz
from rruav_bench.sim import Sim, SimConfig

POLICY_FORMAT = "rruav-bench/maddpg-policy/1"
"""Version tag of a kept policy's ``policy.json`` (:meth:`Maddpg.save_policy`)."""
MODEL_FORMAT = "rruav-bench/maddpg/1"
"""Version tag of ``model.json`` (:meth:`Maddpg.save`: a run's ``model/``)."""


def _removed_after(commit: str, **off: Any) -> dict[str, tuple[Any, str]]:
    """:attr:`MaddpgConfig.removed` entries: each option's value when off, and
    ``commit``, the last that had them."""
    return {name: (value, commit) for name, value in off.items()}


@dataclass(frozen=True)
class MaddpgConfig(MethodConfig):
    """Hyper-parameters of MADDPG (the paper's Table I values are the ``paper`` profile)."""

    centralized_critic: ClassVar[bool] = True
    removed: ClassVar[dict[str, tuple[Any, str]]] = {  # measured no gain on `open` (docs/learning-log.md,
    # "Options removed from the learner")
        **_removed_after("5fcfe2e", lr_final_fraction=1.0, noise_per_env="same", action_l2=0.0,
                         action_l2_aux=0.0, action_l2_leader=0.0, docked_target="zero", obs_zoom=0.0),
        **_removed_after("5118067", critic_input="observations", share_aux_params=False, obs_flags=False),
        **_removed_after("8c90cef", noise_sigma_final=None, centralized=True)}

    hidden: tuple[int, ...] = (128, 128)
    """Hidden layer sizes of actors and critics (paper: 256, 512, 256, 64)."""
    actor_output: Literal["tanh", "none"] = "tanh"
    """Actor output activation: ``tanh`` (ours) or ``none`` (the paper; the env clips)."""
    lr_actor: float = 1e-3
    """Adam learning rate of the actors (paper: 0.01)."""
    lr_critic: float = 1e-3
    """Adam learning rate of the critics (paper: 0.01)."""
    gamma: float = 0.97
    """Discount factor (paper: 0.97)."""
    n_step: int = 1
    """Steps of reward summed before the critic target bootstraps (the return
    ``Σ_{k<n} γ^k r_i(t+k) + γ^n Q'_i`` of the same environment's next n steps,
    cut at an episode end; 1: the paper's one-step target, eq. 3). Longer
    returns carry a docking's value back to the approach faster; uncorrected
    for the off-policy actions, as in D4PG and Rainbow."""
    tau: float = 0.01
    """Polyak coefficient of the target networks (paper eq. 5; value ours)."""
    actor_average_tau: float = 0.0
    """Polyak coefficient of an average of the actors, updated after every gradient
    update, that ``predict`` acts with (an exponential moving average of the
    weights, as in Polyak-Ruppert averaging and the EMA of supervised training;
    the noisy exploration during training still acts with the online actors). The
    deterministic policy at the deadline is one sample of a noisy process that
    leaves a module resting beside its slot in some runs and not in others;
    averaging over about ``1 / actor_average_tau`` updates smooths that sample
    (attempts 43-50 in docs/learning-log.md, "open"; docs/learning.md, "Discount and
    averaged actors"; 0: off, ``predict`` uses the last actors, the paper)."""
    buffer_size: int = 1_000_000
    """Replay capacity in joint transitions (paper: 1e6)."""
    batch_size: int = 512
    """Minibatch size (paper: 1256)."""
    num_envs: int = 32
    """Environments stepped together by the simulator."""
    learning_starts: int = 10_000
    """Transitions of uniform random actions before learning starts."""
    train_freq: int = 1
    """Simulator steps (of all envs) between two rounds of updates."""
    gradient_steps: int = 1
    """Gradient updates per round."""
    noise_sigma: float = 0.1
    """Std of the Gaussian exploration noise added to the actors' actions."""
    release_explore: float = 0.0
    """Probability per training step that a docked aux with a cylinder within
    ``release_explore_radius`` sends a uniformly random unit command instead of its
    actor's (the buffer stores that command). A docked aux stays docked while its
    command is within the release threshold (1.3) of the leader's, so Gaussian
    noise of σ 0.1 never splits the vehicle and no transition shows what a split
    at the wall is worth; a random direction is more than 1.3 from a full-speed
    leader command 55 % of the time (ε-greedy exploration of the release;
    docs/learning.md, "Sorted cylinders and release exploration"; 0: off, the paper)."""
    release_explore_radius: float = 0.3
    """Centre distance to the nearest cylinder within which ``release_explore``
    acts (arena units; the wall, not open flight, is where a split pays)."""
    shield_margin: float | None = None
    """Filter the actors' commands through the cylinder shield
    (:mod:`~rruav_bench.algos.shield`) with this margin beyond contact, in training
    and in ``predict``: the part of a move toward a cylinder it would come within
    ``r_o + r_u + margin`` of is cut (shielded RL, Alshiekh et al. 2018; the safety
    layer of Dalal et al. 2018). The buffer keeps what the actors produced; to the
    learner the shield is part of the environment. A different method from the
    paper's, named as such where reported (``None``: off, the paper)."""
    max_grad_norm: float = 10.0
    """Per-agent gradient-norm clip of actors and critics."""
    actor_smoothing: float = 0.0
    """Std of a Gaussian perturbation of the actors' actions in the actor loss: each
    actor ascends ``Q_i(x, .., μ_i(o_i) + ε, ..)``, the critic's slope averaged over
    a neighbourhood of its action instead of at one point. Docking is a jump in
    value just beyond the capture radius that a point gradient does not see: a
    deterministic aux can rest just outside a slot (docs/learning.md, "Actor-loss terms
    and returns"; 0: off, the paper's DDPG gradient)."""
    action_l2_docked: float = 0.0
    """Weight of a mean squared-command penalty in the actor loss on docked aux only
    (an aux whose observation puts it exactly on a slot). A docked, obeying aux
    executes the leader's command whatever it commands itself, so its critic is flat
    in its own action until the command strays past the release threshold; the
    penalty keeps it near zero there, which obeys any leader command of norm up to
    that threshold, without slowing the undocked ones down (0: off, the paper)."""
    action_smoothness: float = 0.0
    """Weight of a temporal-smoothness penalty in the actor loss, the mean
    ``|μ_i(o_i) − μ_i(o_i')|²`` between a transition's two observations (CAPS,
    Mysore et al. 2021). A deterministic actor near an optimum its critic cannot
    resolve flips between two full-speed commands every step (the leader at the
    goal, and an aux answering its last command in anti-phase, so it never obeys
    and never docks; docs/learning.md, "Actor-loss terms and returns"); the penalty
    makes the flip cost what it is, a command that changes by its whole range (0: off,
    the paper)."""
    demo_episodes: int = 0
    """Episodes of the scripted planner (DESIGN §5, on the same model) collected on
    training layouts of their own stream when learning starts, into a replay
    buffer of demonstrations kept for the whole run: DDPG from demonstrations
    (Večerík et al. 2017; Nair et al. 2018), a different method from the paper's,
    named as such where reported. Their collection counts against the training
    budget. 0: off, the paper."""
    demo_fraction: float = 0.25
    """Share of every minibatch drawn from the demonstrations (with ``demo_episodes``)."""
    demo_bc: float = 0.0
    """Weight of a behaviour-cloning term ``|μ_i(o_i) − a_i|²`` on the demonstration
    samples of each minibatch in the actor loss (0: the demonstrations only feed
    the critics)."""
    demo_q_filter: bool = True
    """Clone a demonstrated action only where the agent's critic rates it above its
    actor's (the Q-filter of Nair et al. 2018), so the learner may outgrow the
    demonstrator."""
    demo_pretrain_updates: int = 0
    """Updates on demonstrations alone (every sample a demonstration) before the
    first environment step, once per run."""
    obs_sort_obstacles: bool = False
    """Reorder, inside the learner, each agent's cylinder vectors ``A_self − B_k`` by
    distance, nearest first. No new information (the paper's observation lists
    them in the layout's order), but the cylinder an agent is about to touch is
    then always in the same input columns, where a fixed order puts it anywhere
    among K (False: the paper's order)."""
    device: Literal["cpu", "cuda", "auto"] = "cpu"
    """Torch device."""
    torch_threads: int = 1
    """Threads of torch's CPU kernels (0: torch's default). One by default: on two
    cores the simulator and the learner share the CPU, and below paper sizes a
    second thread costs more in contention than it gains."""

    def _check_ranges(self) -> None:
        self.require("hidden", len(self.hidden) >= 1 and all(h >= 1 for h in self.hidden),
                      "one or more positive sizes")
        for name in ("lr_actor", "lr_critic"):
            self.require(name, 0 < getattr(self, name) <= 1, "(0, 1]")
        self.require("gamma", 0 <= self.gamma <= 1, "[0, 1]")
        self.require("n_step", self.n_step >= 1, "[1, inf)")
        self.require("tau", 0 < self.tau <= 1, "(0, 1]")
        self.require("actor_average_tau", 0 <= self.actor_average_tau <= 1, "[0, 1]")
        for name in ("buffer_size", "batch_size", "num_envs", "train_freq", "gradient_steps"):
            self.require(name, getattr(self, name) >= 1, "[1, inf)")
        self.require("learning_starts", self.learning_starts >= 0, "[0, inf)")
        self.require("noise_sigma", self.noise_sigma >= 0, "[0, inf)")
        self.require("max_grad_norm", self.max_grad_norm > 0, "(0, inf)")
        self.require("actor_smoothing", self.actor_smoothing >= 0, "[0, inf)")
        self.require("action_l2_docked", self.action_l2_docked >= 0, "[0, inf)")
        self.require("action_smoothness", self.action_smoothness >= 0, "[0, inf)")
        self.require("demo_episodes", self.demo_episodes >= 0, "[0, inf)")
        self.require("demo_fraction", 0 < self.demo_fraction < 1, "(0, 1)")
        self.require("demo_bc", self.demo_bc >= 0, "[0, inf)")
        self.require("demo_pretrain_updates", self.demo_pretrain_updates >= 0, "[0, inf)")
        self.require("demo_pretrain_updates", not self.demo_pretrain_updates or self.demo_episodes > 0,
                      "0 without demo_episodes")
        self.require("release_explore", 0 <= self.release_explore <= 1, "[0, 1]")
        self.require("shield_margin", self.shield_margin is None or self.shield_margin >= 0,
                      "None or [0, inf)")
        self.require("release_explore_radius", self.release_explore_radius > 0, "(0, inf)")
        self.require("torch_threads", self.torch_threads >= 0, "[0, inf)")


Callback = Callable[["Maddpg"], bool | None]

#: an aux this close to a slot in its observation is docked there (docking snaps it exactly)
DOCKED_EPS = 1e-6
#: the logger writes its means every this many gradient updates (and at the end of each learn)
LOG_EVERY_UPDATES = 1000
#: per-episode metrics (DESIGN §6) whose means since the last write are logged as rollout/<name>
LOGGED_EPISODE_METRICS = ("return", "return_leader", "reached", "success", "assembled_at_goal",
                          "formation_ratio", "formation_ratio_tail", "obstacle_collisions", "splits")


class Maddpg(Learner):
    """MADDPG on the batched simulator (the :class:`~rruav_bench.algos.base.Learner` contract).

    Args:
        cfg: hyper-parameters.
        sim_cfg: the model (``leader_switch`` on: DMADDPG; off: vanilla MADDPG).
        task: the task trained on.
        seed: seeds the networks, the noise, the buffer sampling and the layouts.
        logger: an SB3 logger (default: none, or stdout with ``verbose``).
        verbose: 1 prints a progress line every few seconds.
    """

    def __init__(
        self,
        cfg: MaddpgConfig,
        sim_cfg: SimConfig,
        task: str,
        seed: int = 0,
        logger: Logger | None = None,
        verbose: int = 0,
    ) -> None:
        self.cfg, self.sim_cfg, self.task, self.seed = cfg, sim_cfg, task, int(seed)
        self.verbose = verbose
        set_random_seed(self.seed)
        if cfg.torch_threads:
            torch.set_num_threads(cfg.torch_threads)
        self.device = get_device(cfg.device)
        self.rng = np.random.default_rng([self.seed, 1])
        gen = torch.Generator().manual_seed(self.seed)

        self.sim = Sim(sim_cfg, task=task, num_envs=cfg.num_envs, seed=self.seed)
        lay = self.sim.obs_layout
        n = self.n_agents = sim_cfg.n_modules
        self._layout = lay
        self.obs_dim = max(lay.leader_dim, lay.aux_dim)  # the env's observation, padded
        groups = list(range(n))  # one actor and one critic per agent
        critic_in = n * (self.obs_dim + 2)  # every observation and action
        mk = dict(generator=gen)
        self.actor = BatchedMLP(groups, self.obs_dim, cfg.hidden, 2, cfg.actor_output, **mk).to(self.device)
        self.critic = BatchedMLP(groups, critic_in, cfg.hidden, 1, "none", **mk).to(self.device)
        self.actor_target = BatchedMLP(groups, self.obs_dim, cfg.hidden, 2, cfg.actor_output,
                                       **mk).to(self.device)
        self.critic_target = BatchedMLP(groups, critic_in, cfg.hidden, 1, "none", **mk).to(self.device)
        self.actor_target.load_state_dict(self.actor.state_dict())
        self.critic_target.load_state_dict(self.critic.state_dict())
        # the actors predict acts with: their Polyak average (actor_average_tau), or themselves
        self.actor_average = copy.deepcopy(self.actor) if cfg.actor_average_tau else None
        fused = self.device.type in ("cpu", "cuda")
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.lr_actor, fused=fused)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=cfg.lr_critic, fused=fused)
        self.buffer = MultiAgentReplayBuffer(cfg.buffer_size, n, self.obs_dim,
                                             np.random.default_rng([self.seed, 2]),
                                             n_step=cfg.n_step, gamma=cfg.gamma)
        # the planner's demonstrations (demo_episodes): collected when learning starts
        self.demo_buffer: MultiAgentReplayBuffer | None = None
        self._demo_rng = np.random.default_rng([self.seed, 5])
        # no folder: SB3's configure(None, ...) would make an empty tempdir/SB3-<time> per model
        self.logger = logger or Logger(None, [HumanOutputFormat(sys.stdout)] if verbose else [])
        # the actor-loss perturbation's own stream (actor_smoothing), in the checkpoint
        self._torch_gen = torch.Generator(device=self.device).manual_seed(self.seed + 3)
        self._slot_cols = lay.slots  # an aux's A_i - R_f columns (the padding leaves them in place)
        # where centralized critic i reads agent i's action
        own_cols = n * self.obs_dim + 2 * torch.arange(n)[:, None] + torch.arange(2)
        self._own_cols = own_cols.to(self.device)
        self.num_timesteps = 0
        self.n_updates = 0
        self._obs: np.ndarray | None = None  # the observations the next step acts on (None: reset first)
        self.episodes: list[dict[str, float]] = []  # one row per finished training episode
        self._episodes_read = 0  # how many of them finished_episodes has given
        self.policy_only = False  # loaded from a kept policy (load_policy): acts, cannot train

    # ------------------------------------------------------------------------------
    # acting
    # ------------------------------------------------------------------------------
    def pad(self, obs: Obs) -> np.ndarray:
        """Batched Sim observations → ``(E, N, d)`` float32, leader zero-padded (the
        cylinders sorted by distance with ``obs_sort_obstacles``)."""
        lead, aux = obs
        out = np.zeros((lead.shape[0], self.n_agents, self.obs_dim), dtype=np.float32)
        out[:, 0, : lead.shape[1]] = lead
        out[:, 1:, : aux.shape[2]] = aux
        k = self._layout.n_obstacles
        if self.cfg.obs_sort_obstacles and k > 1:
            cols = self._layout.obstacles  # the same columns in the leader's and the aux's observation
            vec = out[:, :, cols].reshape(*out.shape[:2], k, 2)
            order = np.argsort((vec * vec).sum(-1), axis=-1, kind="stable")
            out[:, :, cols] = np.take_along_axis(vec, order[..., None], axis=2).reshape(*out.shape[:2], 2 * k)
        return out

    def _self_docked(self, aux: np.ndarray) -> np.ndarray:
        """``(E, N-1)`` bool: each aux docked, read off its observation (exactly on a
        slot: docking snaps it there); :meth:`docked` in torch."""
        to_slot = aux[..., self._slot_cols].reshape(*aux.shape[:2], self.n_agents - 1, 2)
        return np.linalg.norm(to_slot, axis=-1).min(axis=-1) < DOCKED_EPS

    @property
    def acting_actor(self) -> BatchedMLP:
        """The actors ``predict`` acts with: their Polyak average when
        ``actor_average_tau`` is on, else the online actors (training explores
        with the online ones either way)."""
        return self.actor if self.actor_average is None else self.actor_average

    def act(self, obs_padded: np.ndarray, actor: BatchedMLP | None = None) -> np.ndarray:
        """The commands ``(E, N, 2)`` of ``actor`` (default: the online actors) for
        padded observations ``(E, N, d)``: no noise, no shield (:meth:`predict` adds them)."""
        x = torch.from_numpy(obs_padded).to(self.device).transpose(0, 1)  # (N, E, d)
        net = self.actor if actor is None else actor
        with torch.no_grad():
            act = net(x).transpose(0, 1).cpu().numpy().astype(np.float64)
        self._check_finite(act, "actor output", agent_axis=1)
        return act

    def _check_finite(self, values: np.ndarray | torch.Tensor, what: str, agent_axis: int) -> None:
        """Stop training at the first NaN or inf in ``values`` (agent axis ``agent_axis``)."""
        is_tensor = isinstance(values, torch.Tensor)
        finite = torch.isfinite(values).cpu().numpy() if is_tensor else np.isfinite(values)
        if finite.all():
            return
        per_agent = np.moveaxis(finite, agent_axis, 0).reshape(finite.shape[agent_axis], -1).all(-1)
        agent = self.sim.agents[int(np.flatnonzero(~per_agent)[0])]
        raise NonFiniteError(
            f"training stopped: {what} of agent {agent!r} is not finite at timestep "
            f"{self.num_timesteps:,d} (update {self.n_updates:,d}); the last checkpoint is untouched "
            "(try lower learning rates or a smaller max_grad_norm)")

    def predict(self, obs: Obs, deterministic: bool = True) -> np.ndarray:
        """Actions ``(E, N, 2)`` for batched observations (noise unless deterministic),
        from the averaged actors when ``actor_average_tau`` is on."""
        act = self.act(self.pad(obs), self.acting_actor)
        if not deterministic:
            act = act + self.rng.normal(0.0, self.cfg.noise_sigma, act.shape)
        return self.shield(obs, act)

    def _unpad(self, padded: np.ndarray) -> Obs:
        """The Sim observations inside padded ones (the cylinders in the learner's order)."""
        lay = self._layout
        return padded[:, 0, : lay.leader_dim], padded[:, 1:, : lay.aux_dim]

    def shield(self, obs: Obs, actions: np.ndarray) -> np.ndarray:
        """``actions`` through the cylinder shield when ``shield_margin`` is set."""
        if self.cfg.shield_margin is None:
            return actions
        return shield_actions(obs, actions, self.sim_cfg, self._layout, self.cfg.shield_margin)

    # ------------------------------------------------------------------------------
    # learning
    # ------------------------------------------------------------------------------
    kind = "maddpg"

    @property
    def timesteps_per_transition(self) -> int:
        """1: a timestep is one joint transition (one step of one env)."""
        return 1

    def learn_until(self, target: int, on_step: Callable[[], None] | None = None) -> Maddpg:
        """:meth:`learn` until ``target`` timesteps, ``on_step()`` after every simulator step."""
        return self.learn(target, callback=None if on_step is None else lambda _: on_step())

    def finished_episodes(self) -> list[dict[str, float]]:
        """The rows of :attr:`episodes` since the last call."""
        rows, self._episodes_read = self.episodes[self._episodes_read:], len(self.episodes)
        return rows

    def learn(self, total_timesteps: int, callback: Callback | None = None,
              progress_bar: bool = False, max_seconds: float | None = None) -> Maddpg:
        """Train until ``total_timesteps`` transitions (summed over environments)
        have been collected in all, or until ``max_seconds`` of wall-clock time
        have passed. Calling it again with a larger total continues exactly where
        it stopped (the same episodes, noise and updates as one longer call).

        ``callback(self)`` runs after every simulator step; returning ``False``
        stops training. ``progress_bar`` prints a progress line to stderr. Each
        phase (demonstrations, pretraining, warm-up, training) is announced to
        :attr:`on_phase` as it begins (:class:`~rruav_bench.algos.base.PhaseReporting`).
        """
        if self.policy_only:
            raise ValueError("Maddpg.learn: this learner was loaded from a kept policy (load_policy): "
                             "it has the actors only; resume training from a checkpoint instead")
        cfg, sim, n = self.cfg, self.sim, self.n_agents
        if self._obs is None:
            self._obs = self.pad(sim.reset(seed=self.seed)[0])
        obs = self._obs
        warm = min(cfg.learning_starts, self.buffer.capacity)  # updates wait for this many transitions
        start_steps, t0, last_print = self.num_timesteps, time.perf_counter(), 0.0
        if cfg.demo_episodes and self.demo_buffer is None:
            self.announce_phase("demonstrations", f"{cfg.demo_episodes:,d} planner episodes")
            self.collect_demonstrations()
            if self.n_updates == 0 and cfg.demo_pretrain_updates:
                self.announce_phase("pretraining",
                                    f"{cfg.demo_pretrain_updates:,d} updates on the demonstrations alone")
                for _ in range(cfg.demo_pretrain_updates):
                    self.train_step(demo_only=True)
        warming = self.num_timesteps < cfg.learning_starts
        if warming:
            self.announce_phase("warm-up",
                                f"random actions until {cfg.learning_starts:,d} steps, no updates before")
        else:
            self.announce_phase("training")
        while self.num_timesteps < total_timesteps:
            elapsed = time.perf_counter() - t0
            if max_seconds is not None and elapsed >= max_seconds:
                break
            # ALGO LOGIC: uniform actions during warm-up, then the actors plus noise
            if self.num_timesteps < cfg.learning_starts:
                actions = self.rng.uniform(-1.0, 1.0, (sim.num_envs, n, 2))
            else:
                actions = self.act(obs) + self.rng.normal(0.0, 1.0, (sim.num_envs, n, 2)) * cfg.noise_sigma
                if cfg.release_explore:
                    self.explore_release(obs, actions)
            next_raw, rewards, terminated, truncated, info = sim.step(self.shield(self._unpad(obs), actions))
            next_obs = self.pad(next_raw)
            self._check_finite(next_obs, "observation", agent_axis=1)
            self._check_finite(rewards, "reward", agent_axis=1)
            real_next = next_obs.copy()
            done = info["done_envs"]
            if len(done):  # the real last observation of each finished episode
                real_next[done] = self.pad(info["final_obs"])
                self._record_episodes(info)
            self.buffer.add(obs, actions, rewards, real_next, terminated, terminated | truncated)
            obs = self._obs = next_obs
            self.num_timesteps += sim.num_envs
            step = self.num_timesteps // sim.num_envs  # simulator steps since the start, across calls

            if self.buffer.size >= max(warm, 1) and step % cfg.train_freq == 0:
                for _ in range(cfg.gradient_steps):
                    self.train_step()
            if warming and self.num_timesteps >= cfg.learning_starts:
                warming = False
                self.announce_phase("training")
            if callback is not None and callback(self) is False:
                break
            now = time.perf_counter() - t0
            if (progress_bar or self.verbose) and now - last_print >= 5.0:
                last_print = now
                self._print_progress(total_timesteps, start_steps, now, max_seconds)
        self.dump_logs()
        return self

    def explore_release(self, obs: np.ndarray, actions: np.ndarray) -> None:
        """``release_explore``: replace, in place, the commands of docked aux near a
        cylinder by uniformly random unit commands, each with that probability."""
        aux = obs[:, 1:]
        docked = self._self_docked(aux)
        k = self._layout.n_obstacles
        if k:
            cyl = aux[..., self._layout.obstacles].reshape(*aux.shape[:2], k, 2)
            near = np.linalg.norm(cyl, axis=-1).min(axis=-1) < self.cfg.release_explore_radius
        else:
            near = np.zeros_like(docked)
        draw = self.rng.random(docked.shape) < self.cfg.release_explore
        angle = self.rng.uniform(0.0, 2.0 * np.pi, docked.shape)
        pick = docked & near & draw
        actions[:, 1:][pick] = np.stack([np.cos(angle), np.sin(angle)], axis=-1)[pick]

    def collect_demonstrations(self) -> None:
        """Fill :attr:`demo_buffer` with ``demo_episodes`` episodes of the scripted
        planner on training layouts of their own seeded stream (the same episodes
        for the same seed: a resumed run rebuilds them)."""
        from rruav_bench.algos.planner import Planner

        cfg, t0 = self.cfg, time.perf_counter()
        envs = min(cfg.num_envs, cfg.demo_episodes)
        steps = -(-cfg.demo_episodes // envs) * self.sim_cfg.max_steps
        buf = MultiAgentReplayBuffer(envs * steps, self.n_agents, self.obs_dim, self._demo_rng,
                                     n_step=cfg.n_step, gamma=cfg.gamma)
        sim = Sim(self.sim_cfg, task=self.task, num_envs=envs,
                  seed=int(np.random.default_rng([self.seed, 4]).integers(0, 2**31)))
        planner = Planner(self.sim_cfg, sim.spec.n_obstacles)
        raw, _ = sim.reset()
        obs, done_eps, success = self.pad(raw), 0, []
        for _ in range(steps):
            actions = np.clip(planner.predict(raw), -1.0, 1.0)
            raw, rewards, terminated, truncated, info = sim.step(actions)
            next_obs = self.pad(raw)
            real_next = next_obs.copy()
            if len(info["done_envs"]):
                real_next[info["done_envs"]] = self.pad(info["final_obs"])
                done_eps += len(info["done_envs"])
                success.extend(info["metrics"]["success"].tolist())
            buf.add(obs, actions, rewards, real_next, terminated, terminated | truncated)
            obs = next_obs
        self.demo_buffer = buf
        if self.verbose:
            print(f"demonstrations: {done_eps} planner episodes ({buf.size:,d} transitions, success "
                  f"{np.mean(success):.2f}) in {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)

    def _sample(self, demo_only: bool = False) -> tuple[tuple[torch.Tensor, ...], int]:
        """A minibatch and how many of its last rows are demonstrations."""
        cfg = self.cfg
        if self.demo_buffer is None:
            return self.buffer.sample(cfg.batch_size, self.device), 0
        n_demo = cfg.batch_size if demo_only else max(1, round(cfg.demo_fraction * cfg.batch_size))
        demo = self.demo_buffer.sample(n_demo, self.device)
        if n_demo == cfg.batch_size:
            return demo, n_demo
        own = self.buffer.sample(cfg.batch_size - n_demo, self.device)
        return tuple(torch.cat(pair) for pair in zip(own, demo, strict=True)), n_demo

    def train_step(self, demo_only: bool = False) -> dict[str, float]:
        """One gradient update of every critic and actor (eqs. 3-5); ``demo_only``:
        on a minibatch of demonstrations alone."""
        cfg, n = self.cfg, self.n_agents
        (obs, act, rew, next_obs, term, discount), n_demo = self._sample(demo_only)
        obs_a, next_a = obs.transpose(0, 1), next_obs.transpose(0, 1)  # (N, B, d)

        # ALGO LOGIC: critic targets y_i = r_i + γ (1 − done) Q'_i(x', μ'(o')); with
        # n_step, r_i is the n-step return and γ^m the discount of its m steps
        with torch.no_grad():
            next_act = self.actor_target(next_a).transpose(0, 1)  # (B, N, 2)
            q_next = self.q_values(self.critic_target, next_obs, next_act)
            y = rew.T.unsqueeze(-1) + (discount * (1.0 - term))[None, :, None] * q_next  # (N, B, 1)
        q = self.q_values(self.critic, obs, act)
        critic_losses = ((q - y) ** 2).mean(dim=(1, 2))  # (N,)
        self._check_finite(critic_losses.detach(), "critic loss", agent_axis=0)
        critic_loss = critic_losses.sum()
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic.clip_grad_norm_(cfg.max_grad_norm)
        self.critic_opt.step()

        # ALGO LOGIC: actor i ascends Q_i(x, a_1..μ_i(o_i)..a_N); the critics are
        # frozen for this pass (their weight gradients would be thrown away)
        mu = self.actor(obs_a)  # (N, B, 2)
        mu_q = mu
        if cfg.actor_smoothing:
            eps = torch.randn(mu.shape, generator=self._torch_gen, device=self.device)
            mu_q = mu + cfg.actor_smoothing * eps
        self.critic.requires_grad_(False)
        q_mu = self.q_values(self.critic, obs, act, mu_q)  # (N, B, 1)
        actor_q = -q_mu.mean(dim=(1, 2))  # (N,)
        actor_loss = actor_q.sum()
        if cfg.demo_bc and n_demo:  # clone the demonstrated actions (where the critic prefers them)
            actor_loss = actor_loss + cfg.demo_bc * self.demo_clone_loss(
                mu[:, -n_demo:], act[-n_demo:].transpose(0, 1), q.detach()[:, -n_demo:, 0],
                q_mu.detach()[:, -n_demo:, 0])
        if cfg.action_l2_docked:
            actor_loss = actor_loss + cfg.action_l2_docked * self.docked_penalty(mu, obs_a)
        if cfg.action_smoothness:
            flips = (mu - self.actor(next_a)).pow(2).sum(-1).mean(-1).sum()
            actor_loss = actor_loss + cfg.action_smoothness * flips
        if not bool(torch.isfinite(actor_loss)):  # whose: its actor's output, or its Q term
            self.critic.requires_grad_(True)
            self._check_finite(mu.detach(), "actor output", agent_axis=0)
            self._check_finite(actor_q.detach(), "actor loss", agent_axis=0)
            raise NonFiniteError(f"training stopped: the actors' action penalty is not finite at timestep "
                                 f"{self.num_timesteps:,d} (update {self.n_updates:,d})")
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.critic.requires_grad_(True)
        self.actor.clip_grad_norm_(cfg.max_grad_norm)
        self.actor_opt.step()

        # ALGO LOGIC: soft target updates (eq. 5)
        with torch.no_grad():
            polyak_update(self.critic.parameters(), self.critic_target.parameters(), cfg.tau)
            polyak_update(self.actor.parameters(), self.actor_target.parameters(), cfg.tau)
            if self.actor_average is not None:
                polyak_update(self.actor.parameters(), self.actor_average.parameters(), cfg.actor_average_tau)
        self.n_updates += 1
        stats = {"train/critic_loss": critic_loss.item() / n, "train/actor_loss": actor_loss.item() / n}
        for k, v in stats.items():
            self.logger.record_mean(k, v)
        if self.n_updates % LOG_EVERY_UPDATES == 0:
            self.dump_logs()
        return stats

    def set_logger(self, logger: Logger) -> None:
        """Write the training scalars (``train/*`` loss means, ``rollout/*`` episode
        means) through this SB3 logger, as SB3's ``set_logger``: e.g.
        ``configure(folder, ["tensorboard"])``."""
        self.logger = logger

    def dump_logs(self) -> None:
        """Write what the logger holds (every :data:`LOG_EVERY_UPDATES` updates and
        at the end of :meth:`learn`); nothing when it holds nothing."""
        if self.logger.name_to_value:
            self.logger.record("train/n_updates", self.n_updates)
            self.logger.dump(self.num_timesteps)

    def demo_clone_loss(self, mu: torch.Tensor, demo: torch.Tensor, q_demo: torch.Tensor,
                        q_mu: torch.Tensor) -> torch.Tensor:
        """``demo_bc``'s term from the actors' commands ``mu (N, B_d, 2)`` on
        demonstration samples, the demonstrated ones ``demo (N, B_d, 2)`` and each
        critic's value of both, ``q_demo``, ``q_mu (N, B_d)``: per agent the batch
        mean of ``|μ_i − a_i|²``, counted only where ``q_demo > q_mu`` with
        ``demo_q_filter``, summed over the agents."""
        clone = (mu - demo).pow(2).sum(-1)
        if self.cfg.demo_q_filter:
            clone = clone * (q_demo > q_mu)
        return clone.mean(-1).sum()

    def docked_penalty(self, mu: torch.Tensor, obs_a: torch.Tensor) -> torch.Tensor:
        """``action_l2_docked``'s term from the actors' commands ``(N, B, 2)`` and
        observations ``(N, B, d)``: per aux the batch mean of ``|μ_i − target|²``
        over its docked samples (0 elsewhere), summed over the aux."""
        return (mu[1:].pow(2).sum(-1) * self.docked(obs_a[1:])).mean(-1).sum()

    def docked(self, aux_obs: torch.Tensor) -> torch.Tensor:
        """Which aux are docked, from their (padded) observations ``(..., d)``: an
        aux exactly on a slot (docking snaps it there) → bool ``(...)``."""
        slots = aux_obs[..., self._slot_cols].unflatten(-1, (self.n_agents - 1, 2))
        return slots.norm(dim=-1).amin(dim=-1) < DOCKED_EPS

    def q_values(self, critic: BatchedMLP, obs: torch.Tensor, act: torch.Tensor,
           mu: torch.Tensor | None = None) -> torch.Tensor:
        """``Q_i`` of every critic ``(N, B, 1)`` from observations ``(B, N, d)`` and
        the joint action ``(B, N, 2)``; given ``mu (N, B, 2)``, critic i evaluates
        agent i's action ``mu[i]`` in place of ``act[:, i]`` (the actor loss).

        A centralized critic's input ``[all observations, joint action]`` is the
        same for every critic but for agent i's own action, so it is built once and
        each critic's own action columns enter as a patch (:meth:`BatchedMLP.forward`)."""
        b = obs.shape[0]
        x = torch.cat([obs.reshape(b, -1), act.reshape(b, -1)], dim=-1)
        return critic(x) if mu is None else critic(x, (self._own_cols, mu))

    # ------------------------------------------------------------------------------
    # bookkeeping
    # ------------------------------------------------------------------------------
    def _record_episodes(self, info: dict[str, Any]) -> None:
        m = info["metrics"]
        for j in range(len(info["done_envs"])):
            row = {k: float(v[j]) for k, v in m.items()}
            row["episode"] = len(self.episodes)
            row["timesteps"] = self.num_timesteps
            self.episodes.append(row)
            for k in LOGGED_EPISODE_METRICS:
                if k in row:
                    self.logger.record_mean(f"rollout/{k}", row[k])

    def _print_progress(self, total: int, start: int, elapsed: float, max_seconds: float | None) -> None:
        recent = self.episodes[-100:]
        done = self.num_timesteps - start
        fps = done / max(elapsed, 1e-9)
        eta = (total - self.num_timesteps) / max(fps, 1e-9)
        if max_seconds is not None and max_seconds - elapsed < eta:  # the clock ends training first
            msg = (f"{elapsed / 60:6.1f}/{max_seconds / 60:.1f} min  {self.num_timesteps:>10,d} steps  "
                   f"{self.n_updates:>8,d} updates  {fps:6,.0f} steps/s")
        else:
            msg = f"{self.num_timesteps:>10,d}/{total:,d} steps  {fps:8,.0f} steps/s  ETA {eta / 60:5.1f} min"
        if recent:
            ret = np.mean([r["return"] for r in recent])
            reach = np.mean([r["reached"] for r in recent])
            form = np.mean([r["formation_ratio_tail"] for r in recent])
            msg += f"  return {ret:7.2f}  reached {reach:4.2f}  assembled(tail) {form:4.2f}"
            if self.sim.spec.n_obstacles:
                succ = np.mean([r["success"] for r in recent])
                contact = np.mean([r["obstacle_collisions"] > 0 for r in recent])
                msg += f"  success {succ:4.2f}  contact {contact:4.2f}"
        print(msg, file=sys.stderr, flush=True)

    # ------------------------------------------------------------------------------
    # persistence: weights with torch.save, configuration as JSON, never a pickle
    # ------------------------------------------------------------------------------
    def network_names(self) -> tuple[str, ...]:
        """The attributes holding this learner's networks (what ``weights.pt`` holds)."""
        average = ("actor_average",) if self.actor_average is not None else ()
        return ("actor", "critic", "actor_target", "critic_target", *average)

    def _meta(self) -> dict[str, Any]:
        """What rebuilds this learner: ``model.json``, a checkpoint's ``learner``."""
        return {
            "format": MODEL_FORMAT,
            "version": __version__,
            "task": self.task,
            "n_agents": self.n_agents,
            "obs_dim": self.obs_dim,
            "seed": self.seed,
            "num_timesteps": self.num_timesteps,
            "maddpg": self.cfg.to_dict(),
            "sim": self.sim_cfg.to_dict(),
        }

    def _write_weights(self, path: Path) -> None:
        weights = {name: getattr(self, name).state_dict() for name in self.network_names()}
        atomic_write(path / CHECKPOINT_WEIGHTS, lambda f: torch.save(weights, f), binary=True)

    def save(self, path: str | Path) -> Path:
        """Write ``path/weights.pt`` (state dicts) and ``path/model.json``."""
        path = Path(path)
        self._write_weights(path)
        atomic_write_text(path / "model.json", json.dumps(self._meta(), indent=2))
        return path

    @classmethod
    def load(cls, path: str | Path, task: str | None = None, sim_cfg: SimConfig | None = None,
             device: str | None = None) -> Maddpg:
        """Rebuild a saved learner. With ``task`` / ``sim_cfg`` given, a checkpoint
        made for another task or agent count is refused."""
        path = Path(path)
        try:
            meta = json.loads((path / "model.json").read_text())
        except FileNotFoundError:
            raise ValueError(f"{path}: no model.json: not a MADDPG checkpoint") from None
        except json.JSONDecodeError as err:
            raise ValueError(f"{path}/model.json: not valid JSON ({err.msg})") from None
        if meta.get("format") != MODEL_FORMAT:
            raise ValueError(f"{path}: not a MADDPG checkpoint (format {meta.get('format')!r})")
        return cls._from_meta(path, meta, task, sim_cfg, device)

    @classmethod
    def _from_meta(cls, path: Path, meta: dict[str, Any], task: str | None, sim_cfg: SimConfig | None,
                   device: str | None = None) -> Maddpg:
        """The learner ``meta`` (:meth:`_meta`) describes, with the weights of ``path/weights.pt``."""
        if task is not None and task != meta["task"]:
            raise ValueError(f"{path}: checkpoint is for task {meta['task']!r}, not {task!r}")
        saved_sim = SimConfig.from_dict(meta["sim"])
        if sim_cfg is not None and sim_cfg.n_modules != saved_sim.n_modules:
            raise ValueError(f"{path}: checkpoint has {saved_sim.n_modules} agents, the env has "
                             f"{sim_cfg.n_modules}")
        cfg_dict = dict(MaddpgConfig.drop_removed(meta["maddpg"]))  # written before an option went
        if device is not None:
            cfg_dict["device"] = device
        model = cls(MaddpgConfig.from_dict(cfg_dict), sim_cfg or saved_sim, meta["task"], seed=meta["seed"])
        if model.obs_dim != meta["obs_dim"]:
            raise ValueError(f"{path}: observation size {meta['obs_dim']} does not match the env's "
                             f"{model.obs_dim}")
        try:
            weights = torch.load(path / CHECKPOINT_WEIGHTS, map_location=model.device, weights_only=True)
            for name in model.network_names():
                getattr(model, name).load_state_dict(weights[name])
        except (RuntimeError, KeyError, EOFError, OSError, pickle.UnpicklingError) as err:
            raise ValueError(f"{path}/weights.pt: cannot load ({err})") from None
        model.num_timesteps = int(meta["num_timesteps"])
        return model

    def save_policy(self, path: str | Path) -> Path:
        """Write the deterministic policy alone (:mod:`~rruav_bench.algos.policy_files`):
        the actors :meth:`predict` acts with (the averaged ones with
        ``actor_average_tau``), no critic, target, optimiser or buffer."""
        meta = {"task": self.task, "n_agents": self.n_agents, "obs_dim": self.obs_dim, "seed": self.seed,
                "num_timesteps": self.num_timesteps, "maddpg": self.cfg.to_dict(),
                "sim": self.sim_cfg.to_dict()}
        return write_policy(path, POLICY_FORMAT, {"actor": self.acting_actor.state_dict()}, meta)

    @classmethod
    def load_policy(cls, path: str | Path, task: str | None = None,
                    sim_cfg: SimConfig | None = None) -> Maddpg:
        """A learner that acts as the one :meth:`save_policy` saved (``predict`` gives
        the same actions, bit for bit, on the same torch build) and cannot train: its
        critics were not kept. ``task`` / ``sim_cfg``: refuse a policy of another
        task or agent count."""
        meta, weights = read_policy(path, POLICY_FORMAT, task)
        saved_sim = SimConfig.from_dict(meta["sim"])
        if sim_cfg is not None and sim_cfg.n_modules != saved_sim.n_modules:
            raise ValueError(f"{path}: a policy of {saved_sim.n_modules} agents, "
                             f"the env has {sim_cfg.n_modules}")
        cfg = MaddpgConfig.from_dict(meta["maddpg"])
        small = dataclasses.replace(cfg, buffer_size=cfg.batch_size, num_envs=1, demo_episodes=0,
                                    demo_pretrain_updates=0)  # nothing of training is allocated
        model = cls(small, sim_cfg or saved_sim, meta["task"], seed=meta["seed"])
        model.cfg = cfg
        try:
            model.acting_actor.load_state_dict(weights["actor"])
        except (RuntimeError, KeyError) as err:
            raise ValueError(f"{path}: the actors do not fit this configuration ({err})") from None
        model.num_timesteps, model.policy_only = int(meta["num_timesteps"]), True
        return model

    # ------------------------------------------------------------------------------
    # resuming: a checkpoint is the model plus everything training carries along
    # ------------------------------------------------------------------------------
    def save_checkpoint(self, path: str | Path, include_buffer: bool = True) -> Path:
        """The one checkpoint layout (:class:`~rruav_bench.algos.base.Learner`): ``checkpoint.json``
        (the layout, ``method`` ``maddpg``, ``num_timesteps`` and what rebuilds the learner,
        ``model.json``'s content), ``weights.pt`` (the networks), and everything training carries
        along: ``training.pt`` (both optimisers, the update count, the noise, sampling, simulator and
        torch RNG states), ``env.npz`` (the simulator's state: the episodes in
        progress, and the observations the next step acts on) and, by default,
        the filled part of the replay buffer as ``buffer.npz``.

        A learner resumed from a checkpoint with its buffer continues exactly as
        the saved one would have: the same episodes, actions, updates and
        weights, bit for bit (on the same device and torch build; tested).
        Without the buffer it refills ``learning_starts`` transitions before
        updating again (the runner's last checkpoint, which only guards the
        evaluation, omits it).
        """
        path = Path(path)
        learner = {k: v for k, v in self._meta().items() if k not in ("format", "num_timesteps")}
        self._write_weights(path)
        sim_state = self.sim.state_dict()
        state = {
            "actor_opt": self.actor_opt.state_dict(),
            "critic_opt": self.critic_opt.state_dict(),
            "n_updates": self.n_updates,
            "rng": self.rng.bit_generator.state,
            "buffer_rng": self.buffer.rng.bit_generator.state,
            "torch_rng": torch.get_rng_state(),
            "smoothing_rng": self._torch_gen.get_state(),
            "demo_rng": self._demo_rng.bit_generator.state,
            "sim": sim_state["meta"],
        }
        arrays = dict(sim_state["arrays"])
        if self._obs is not None:
            arrays["learner.obs"] = self._obs
        atomic_write(path / CHECKPOINT_ENV, lambda f: np.savez(f, **arrays), binary=True)
        atomic_write(path / CHECKPOINT_TRAINING, lambda f: torch.save(state, f), binary=True)
        if include_buffer:
            atomic_write(path / CHECKPOINT_BUFFER, lambda f: np.savez(f, **self.buffer.state_dict()),
                         binary=True)
        else:
            (path / CHECKPOINT_BUFFER).unlink(missing_ok=True)
        self.write_checkpoint_meta(path, learner)  # last: what it is, once the rest is written
        return path

    @classmethod
    def load_checkpoint(cls, path: str | Path, task: str | None = None,
                        sim_cfg: SimConfig | None = None) -> Maddpg:
        """A learner rebuilt from :meth:`save_checkpoint`, ready to ``learn`` on."""
        path = Path(path)
        meta = cls.read_checkpoint_meta(path)
        try:
            model = cls._from_meta(path, {**meta["learner"], "num_timesteps": meta["num_timesteps"]},
                                   task, sim_cfg)
        except (KeyError, TypeError) as err:
            raise ValueError(f"{path}: cannot resume from this checkpoint "
                             f"(checkpoint.json: {err!r})") from None
        try:
            state = torch.load(path / CHECKPOINT_TRAINING, map_location="cpu", weights_only=True)
            model.actor_opt.load_state_dict(state["actor_opt"])
            model.critic_opt.load_state_dict(state["critic_opt"])
            model.n_updates = int(state["n_updates"])
            model.rng.bit_generator.state = state["rng"]
            model.buffer.rng.bit_generator.state = state["buffer_rng"]
            torch.set_rng_state(state["torch_rng"])
            if "smoothing_rng" in state:  # absent in checkpoints before actor_smoothing
                model._torch_gen.set_state(state["smoothing_rng"])
            if "demo_rng" in state:  # the demonstrations themselves are rebuilt by the next learn()
                model._demo_rng.bit_generator.state = state["demo_rng"]
            arrays = read_npz(path / CHECKPOINT_ENV)
            model._obs = arrays.pop("learner.obs", None)
            model.sim.load_state_dict({"arrays": arrays, "meta": state["sim"]})
            if (path / CHECKPOINT_BUFFER).is_file():
                model.buffer.load_state_dict(read_npz(path / CHECKPOINT_BUFFER))
        except FileNotFoundError as err:
            missing = Path(err.filename).name
            raise ValueError(f"{path}: not a training checkpoint ({missing} missing)") from None
        except (RuntimeError, KeyError, ValueError, EOFError, OSError, pickle.UnpicklingError,
                zipfile.BadZipFile) as err:
            raise ValueError(f"{path}: cannot resume from this checkpoint ({err})") from None
        return model


__all__ = ["MODEL_FORMAT", "POLICY_FORMAT", "Maddpg", "MaddpgConfig"]
