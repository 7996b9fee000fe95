"""Multi-agent replay buffer: preallocated float32 arrays, per-agent rewards.

One transition is the joint experience ``(x, x', a_1..a_N, r_1..r_N)`` of the
paper's eq. (2): every agent's (padded) observation and next observation,
every agent's action as its actor produced it (not as the switch executed
it), every agent's reward, and whether the episode terminated (a truncation
at the step limit is not a terminal state: ``next_obs`` is then the real
final observation and the target bootstraps).

With ``n_step`` > 1 a sample is an n-step transition, computed when it is
drawn (the storage stays one-step, so ``n_step`` can change between runs):
``R_i = Σ_k γ^k r_i(t+k)`` over the same environment's next ``n_step`` steps,
stopping at the first episode end (termination or truncation) and at the
newest stored step; the bootstrap uses that last step's ``next_obs``, its
``terminated`` and the discount ``γ^m`` of the ``m`` steps taken — as
Stable-Baselines3's ``NStepReplayBuffer`` does for one reward per env. Each
stored step carries its environment index and simulator step, so a sample
never joins two environments or an overwritten step.
"""

from __future__ import annotations

import numpy as np
import torch


class MultiAgentReplayBuffer:
    """A ring buffer of ``capacity`` joint transitions of ``n_agents`` agents.

    Args:
        capacity: transitions kept (the oldest are overwritten).
        n_agents: N.
        obs_dim: the padded observation size (the same for every agent).
        rng: seeded generator of the sample indices.
        n_step: steps summed in a sampled return (1: the one-step transition).
        gamma: discount of the n-step return and of its bootstrap.
    """

    #: the per-transition arrays (what a checkpoint holds and ``nbytes`` counts)
    _STORED = ("obs", "next_obs", "actions", "rewards", "terminated", "ended", "env", "step")

    def __init__(self, capacity: int, n_agents: int, obs_dim: int, rng: np.random.Generator,
                 n_step: int = 1, gamma: float = 1.0) -> None:
        if capacity < 1:
            raise ValueError(f"buffer capacity must be >= 1, got {capacity}")
        if n_step < 1:
            raise ValueError(f"n_step must be >= 1, got {n_step}")
        self.n_step, self.gamma = int(n_step), float(gamma)
        self.capacity = int(capacity)
        self.obs = np.zeros((capacity, n_agents, obs_dim), dtype=np.float32)
        self.next_obs = np.zeros((capacity, n_agents, obs_dim), dtype=np.float32)
        self.actions = np.zeros((capacity, n_agents, 2), dtype=np.float32)
        self.rewards = np.zeros((capacity, n_agents), dtype=np.float32)
        self.terminated = np.zeros(capacity, dtype=np.float32)
        self.ended = np.zeros(capacity, dtype=bool)  # terminated or truncated
        self.env = np.zeros(capacity, dtype=np.int32)  # which environment
        self.step = np.full(capacity, -1, dtype=np.int64)  # which add() call (-1: never written)
        self.rng = rng
        self.pos = 0
        self.size = 0
        self.n_adds = 0
        self.width = 1  # environments per add()

    @staticmethod
    def nbytes_for(capacity: int, n_agents: int, obs_dim: int) -> int:
        """Memory of a buffer of these sizes, in bytes."""
        per = 4 * (2 * n_agents * obs_dim + 2 * n_agents + n_agents + 1) + 1 + 4 + 8
        return capacity * per

    @property
    def nbytes(self) -> int:
        return sum(getattr(self, key).nbytes for key in self._STORED)

    def add(
        self,
        obs: np.ndarray,
        actions: np.ndarray,
        rewards: np.ndarray,
        next_obs: np.ndarray,
        terminated: np.ndarray,
        ended: np.ndarray | None = None,
    ) -> None:
        """Add one simulator step of E environments: ``obs (E, N, d)``, ``actions
        (E, N, 2)``, ``rewards (E, N)``, ``next_obs (E, N, d)``, ``terminated (E,)``
        and ``ended (E,)``, the episodes that end here (terminated or truncated;
        default: the terminated ones)."""
        e = len(obs)
        idx = (self.pos + np.arange(e)) % self.capacity
        self.obs[idx] = obs
        self.actions[idx] = actions
        self.rewards[idx] = rewards
        self.next_obs[idx] = next_obs
        self.terminated[idx] = terminated
        self.ended[idx] = terminated if ended is None else ended
        self.env[idx] = np.arange(e)
        self.step[idx] = self.n_adds
        self.n_adds += 1
        self.width = e
        self.pos = int((self.pos + e) % self.capacity)
        self.size = min(self.size + e, self.capacity)

    def sample(self, batch_size: int, device: torch.device) -> tuple[torch.Tensor, ...]:
        """``(obs, actions, rewards, next_obs, terminated, discount)`` of a uniform
        batch: ``rewards (B, N)`` the n-step returns, ``next_obs`` and
        ``terminated`` those of each sample's last step, ``discount (B,)`` the
        bootstrap's ``γ^m``."""
        idx = self.rng.integers(0, self.size, batch_size)
        if self.n_step == 1:  # the stored transitions as they are
            rewards, last = self.rewards[idx], idx
            discount = np.full(batch_size, self.gamma, dtype=np.float32)
        else:
            rewards, last, discount = self.n_step_returns(idx)
        arrays = (self.obs[idx], self.actions[idx], rewards, self.next_obs[last], self.terminated[last],
                  discount)
        return tuple(torch.from_numpy(a).to(device) for a in arrays)

    def n_step_returns(self, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The n-step returns ``(B, N)``, the index of each sample's last step and
        its bootstrap discount ``γ^m`` (float32)."""
        rewards = self.rewards[idx].copy()
        last = idx.copy()
        m = np.ones(len(idx), dtype=np.int64)
        alive = np.ones(len(idx), dtype=bool)
        env, step = self.env[idx], self.step[idx]
        for k in range(1, self.n_step):
            j = (idx + k * self.width) % self.capacity  # the same env k steps later, if stored
            alive &= ~self.ended[last] & (self.step[j] == step + k) & (self.env[j] == env)
            if not alive.any():
                break
            rewards[alive] += (self.gamma ** k) * self.rewards[j[alive]]
            last[alive] = j[alive]
            m[alive] += 1
        return rewards, last, (self.gamma ** m).astype(np.float32)

    def state_dict(self) -> dict[str, np.ndarray | int]:
        """Contents for a checkpoint (the filled part only)."""
        n = self.size
        return {**{key: getattr(self, key)[:n] for key in self._STORED}, "pos": self.pos,
                "n_adds": self.n_adds, "width": self.width}

    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict`. A checkpoint written before the buffer kept
        episode ends and step stamps loads with its steps unlinked (each of its
        samples is a one-step transition)."""
        n = len(state["obs"])
        for key in self._STORED[:5]:
            getattr(self, key)[:n] = state[key]
        legacy = "step" not in state
        self.ended[:n] = self.terminated[:n] > 0 if legacy else state["ended"]
        self.env[:n] = -1 if legacy else state["env"]
        self.step[:n] = -1 if legacy else state["step"]
        self.size, self.pos = n, int(state["pos"])
        self.n_adds, self.width = int(state.get("n_adds", 0)), int(state.get("width", 1))
