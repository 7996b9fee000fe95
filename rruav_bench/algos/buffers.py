"""Multi-agent replay buffer: preallocated float32 arrays, per-agent rewards.

One transition is the joint experience ``(x, x', a_1..a_N, r_1..r_N)`` of the
paper's eq. (2): every agent's (padded) observation and next observation,
every agent's action as its actor produced it (not as the switch executed
it), every agent's reward, and whether the episode terminated (a truncation
at the step limit is not a terminal state: ``next_obs`` is then the real
final observation and the target bootstraps).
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
    """

    def __init__(self, capacity: int, n_agents: int, obs_dim: int, rng: np.random.Generator) -> None:
        if capacity < 1:
            raise ValueError(f"buffer capacity must be >= 1, got {capacity}")
        self.capacity = int(capacity)
        self.obs = np.zeros((capacity, n_agents, obs_dim), dtype=np.float32)
        self.next_obs = np.zeros((capacity, n_agents, obs_dim), dtype=np.float32)
        self.actions = np.zeros((capacity, n_agents, 2), dtype=np.float32)
        self.rewards = np.zeros((capacity, n_agents), dtype=np.float32)
        self.terminated = np.zeros(capacity, dtype=np.float32)
        self.rng = rng
        self.pos = 0
        self.size = 0

    @staticmethod
    def nbytes_for(capacity: int, n_agents: int, obs_dim: int) -> int:
        """Memory of a buffer of these sizes, in bytes."""
        per = 4 * (2 * n_agents * obs_dim + 2 * n_agents + n_agents + 1)
        return capacity * per

    @property
    def nbytes(self) -> int:
        return sum(a.nbytes for a in (self.obs, self.next_obs, self.actions, self.rewards,
                                      self.terminated))

    def add(
        self,
        obs: np.ndarray,
        actions: np.ndarray,
        rewards: np.ndarray,
        next_obs: np.ndarray,
        terminated: np.ndarray,
    ) -> None:
        """Add E transitions: ``obs (E, N, d)``, ``actions (E, N, 2)``,
        ``rewards (E, N)``, ``next_obs (E, N, d)``, ``terminated (E,)``."""
        e = len(obs)
        idx = (self.pos + np.arange(e)) % self.capacity
        self.obs[idx] = obs
        self.actions[idx] = actions
        self.rewards[idx] = rewards
        self.next_obs[idx] = next_obs
        self.terminated[idx] = terminated
        self.pos = int((self.pos + e) % self.capacity)
        self.size = min(self.size + e, self.capacity)

    def sample(self, batch_size: int, device: torch.device) -> tuple[torch.Tensor, ...]:
        """``(obs, actions, rewards, next_obs, terminated)`` of a uniform batch."""
        idx = self.rng.integers(0, self.size, batch_size)
        return tuple(
            torch.from_numpy(a[idx]).to(device)
            for a in (self.obs, self.actions, self.rewards, self.next_obs, self.terminated)
        )

    def state_dict(self) -> dict[str, np.ndarray | int]:
        """Contents for a checkpoint (the filled part only)."""
        n = self.size
        return {"obs": self.obs[:n], "next_obs": self.next_obs[:n], "actions": self.actions[:n],
                "rewards": self.rewards[:n], "terminated": self.terminated[:n], "pos": self.pos}

    def load_state_dict(self, state: dict) -> None:
        n = len(state["obs"])
        for key in ("obs", "next_obs", "actions", "rewards", "terminated"):
            getattr(self, key)[:n] = state[key]
        self.size, self.pos = n, int(state["pos"])
