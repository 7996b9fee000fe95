"""Batched MLPs: the networks of A agents, weights stacked along an agent axis.

Each layer of every agent is one ``torch.baddbmm``: input ``(A, B, in)`` →
output ``(A, B, out)``, instead of a Python loop over A separate networks.
Agents may share parameters through ``groups``: agent ``a`` uses parameter
group ``groups[a]`` (e.g. leader → 0, every aux → 1 with ``share_aux_params``).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import torch
from torch import nn

OUTPUT_ACTIVATIONS = ("tanh", "none")


class BatchedMLP(nn.Module):
    """``len(hidden)`` ReLU layers and a linear output, for every agent at once.

    Args:
        groups: ``(A,)`` parameter group of each agent (``list(range(A))``: no sharing).
        in_dim: input size (the same for every agent; pad shorter inputs).
        hidden: hidden layer sizes.
        out_dim: output size.
        output: ``"tanh"`` (bounded) or ``"none"`` (linear, the paper's choice).
        generator: seeded generator of the initial weights (PyTorch's ``nn.Linear``
            initialisation: uniform in ±1/√in for weights and biases).
    """

    def __init__(
        self,
        groups: Sequence[int],
        in_dim: int,
        hidden: Sequence[int],
        out_dim: int,
        output: str = "none",
        generator: torch.Generator | None = None,
    ) -> None:
        super().__init__()
        if output not in OUTPUT_ACTIVATIONS:
            raise ValueError(f"output: {output!r} is not allowed; allowed: {', '.join(OUTPUT_ACTIVATIONS)}")
        groups_t = torch.as_tensor(list(groups), dtype=torch.long)
        n_groups = int(groups_t.max()) + 1
        if sorted(set(groups_t.tolist())) != list(range(n_groups)):
            raise ValueError(f"groups must use every index 0..{n_groups - 1}, got {list(groups)}")
        self.register_buffer("groups", groups_t)
        self.shared = n_groups < len(groups_t)
        self.output = output
        sizes = [in_dim, *hidden, out_dim]
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for fan_in, fan_out in itertools.pairwise(sizes):
            bound = 1.0 / math.sqrt(fan_in)
            w = torch.empty(n_groups, fan_in, fan_out).uniform_(-bound, bound, generator=generator)
            b = torch.empty(n_groups, 1, fan_out).uniform_(-bound, bound, generator=generator)
            self.weights.append(nn.Parameter(w))
            self.biases.append(nn.Parameter(b))

    @property
    def n_agents(self) -> int:
        return len(self.groups)

    def _layer(self, i: int) -> tuple[torch.Tensor, torch.Tensor]:
        w, b = self.weights[i], self.biases[i]
        if self.shared:
            return w[self.groups], b[self.groups]
        return w, b

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``(A, B, in)`` → ``(A, B, out)``."""
        w, b = self._layer(0)
        return self._from_first(torch.baddbmm(b, x, w))

    def forward_split(self, shared: torch.Tensor, own: torch.Tensor) -> torch.Tensor:
        """The same as ``forward(cat([shared expanded to every agent, own], -1))``
        without building that input: ``shared (B, S)`` (e.g. every observation, the
        same for all agents' critics) goes through the first layer in one wide
        GEMM ``(B, S) @ (S, A·h)``, ``own (A, B, in − S)`` (e.g. the joint action
        each critic evaluates) in a batched one. No ``expand`` + ``cat`` copy, and
        when only ``own`` needs a gradient autograd skips the S input columns."""
        w, b = self._layer(0)
        s = shared.shape[-1]
        a, _, h = w.shape
        wide = w[:, :s].transpose(0, 1).reshape(s, a * h)
        first = (shared @ wide).view(-1, a, h).transpose(0, 1)
        return self._from_first(torch.baddbmm(b, own, w[:, s:]) + first)

    def _from_first(self, x: torch.Tensor) -> torch.Tensor:
        """The rest of the network after the first layer's affine map."""
        for i in range(1, len(self.weights)):
            x = torch.relu(x)
            w, b = self._layer(i)
            x = torch.baddbmm(b, x, w)
        return torch.tanh(x) if self.output == "tanh" else x

    def clip_grad_norm_(self, max_norm: float) -> torch.Tensor:
        """Clip the gradient of each parameter group to ``max_norm`` separately
        (what a per-agent ``clip_grad_norm_`` does); returns the norms ``(G,)``."""
        params = [p for p in self.parameters() if p.grad is not None]
        if not params:
            return torch.zeros(0)
        sq = sum(p.grad.detach().pow(2).flatten(1).sum(1) for p in params)
        norms = sq.sqrt()
        scale = (max_norm / (norms + 1e-6)).clamp(max=1.0)
        for p in params:
            p.grad.mul_(scale.view(-1, *([1] * (p.grad.dim() - 1))))
        return norms

    def agent_module(self, agent: int) -> nn.Sequential:
        """A plain ``nn.Sequential`` copy of one agent's network (for export and tests)."""
        layers: list[nn.Module] = []
        g = int(self.groups[agent])
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            lin = nn.Linear(w.shape[1], w.shape[2])
            with torch.no_grad():
                lin.weight.copy_(w[g].T)
                lin.bias.copy_(b[g, 0])
            layers.append(lin)
            if i < last:
                layers.append(nn.ReLU())
        if self.output == "tanh":
            layers.append(nn.Tanh())
        return nn.Sequential(*layers)
