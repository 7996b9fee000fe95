"""Batched MLPs: the networks of A agents, weights stacked along an agent axis.

Each layer of every agent is one ``torch.baddbmm``: input ``(A, B, in)`` →
output ``(A, B, out)``, instead of a Python loop over A separate networks.
Agents may share parameters through ``groups``: agent ``a`` uses parameter
group ``groups[a]`` (e.g. leader → 0, every aux → 1; MADDPG gives each agent its own).

All weights and biases of a network live in one parameter ``flat`` of shape
``(G, P)``, a row per group; the layers are views of it. So Adam, the
per-group gradient clipping and the Polyak update each touch one tensor per
network instead of two per layer: at small sizes the update is short enough
for that per-tensor overhead to count (docs/performance.md).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import Any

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
        # per layer: weight (in, out) then bias (1, out), each flattened into the row
        self._shapes = [shape for fan_in, fan_out in itertools.pairwise(sizes)
                        for shape in ((fan_in, fan_out), (1, fan_out))]
        chunks = []
        for fan_in, fan_out in itertools.pairwise(sizes):
            bound = 1.0 / math.sqrt(fan_in)
            for numel in (fan_in * fan_out, fan_out):
                chunks.append(torch.empty(n_groups, numel).uniform_(-bound, bound, generator=generator))
        self.flat = nn.Parameter(torch.cat(chunks, dim=1))

    @property
    def n_agents(self) -> int:
        return len(self.groups)

    @property
    def n_layers(self) -> int:
        return len(self._shapes) // 2

    def _views(self, t: torch.Tensor) -> list[torch.Tensor]:
        """``t (G, P)`` (the parameters or their gradient) as per-layer ``(G, in, out)``
        weights and ``(G, 1, out)`` biases, alternating."""
        parts = t.split([a * b for a, b in self._shapes], dim=1)
        return [p.view(p.shape[0], *shape) for p, shape in zip(parts, self._shapes, strict=True)]

    @property
    def weights(self) -> list[torch.Tensor]:
        """Per layer, the ``(G, in, out)`` weights (views of ``flat``)."""
        return self._views(self.flat)[0::2]

    @property
    def biases(self) -> list[torch.Tensor]:
        """Per layer, the ``(G, 1, out)`` biases (views of ``flat``)."""
        return self._views(self.flat)[1::2]

    def layer_grads(self) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """Per layer, the gradients of its weights and biases (views of ``flat.grad``)."""
        if self.flat.grad is None:
            raise RuntimeError("BatchedMLP.layer_grads: no gradient yet")
        v = self._views(self.flat.grad)
        return list(zip(v[0::2], v[1::2], strict=True))

    def _layers(self) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """Per layer, ``(weight, bias)`` for each agent (groups expanded)."""
        v = self._views(self.flat)
        if self.shared:
            v = [p[self.groups] for p in v]
        return list(zip(v[0::2], v[1::2], strict=True))

    def forward(self, x: torch.Tensor,
                patch: tuple[torch.Tensor, torch.Tensor] | None = None) -> torch.Tensor:
        """``(A, B, in)`` → ``(A, B, out)``; or ``x (B, in)``, one input every agent
        sees (e.g. all observations and actions, for centralized critics), which is
        broadcast along the agent axis without a copy.

        ``patch = (cols, values)``, with ``x (B, in)`` only: agent ``a`` sees
        ``values[a] (B, k)`` in its input columns ``cols[a] (k,)`` instead of
        ``x[:, cols[a]]`` (e.g. critic i evaluates its own actor's action in place
        of the replayed one). The first layer then computes
        ``x W_a + (values_a − x[:, cols_a]) W_a[cols_a]``: the shared product plus a
        rank-k correction, and the gradient reaches ``values`` through the
        correction alone (no copy of the input per agent)."""
        layers = self._layers()
        w, b = layers[0]
        if x.dim() == 3:
            if patch is not None:
                raise ValueError("BatchedMLP.forward: a patch needs one shared input (B, in)")
            return self._from_first(torch.baddbmm(b, x, w), layers)
        first = torch.baddbmm(b, x.expand(self.n_agents, -1, -1), w)
        if patch is not None:
            cols, values = patch
            replaced = x[:, cols].transpose(0, 1)  # (B, A, k) → (A, B, k)
            agents = torch.arange(self.n_agents, device=cols.device)[:, None]
            first = torch.baddbmm(first, values - replaced, w[agents, cols])
        return self._from_first(first, layers)

    def _from_first(self, x: torch.Tensor, layers: list[tuple[torch.Tensor, torch.Tensor]]) -> torch.Tensor:
        """The rest of the network after the first layer's affine map."""
        for w, b in layers[1:]:
            x = torch.baddbmm(b, torch.relu(x), w)
        return torch.tanh(x) if self.output == "tanh" else x

    def clip_grad_norm_(self, max_norm: float) -> torch.Tensor:
        """Clip the gradient of each parameter group to ``max_norm`` separately
        (what a per-agent ``clip_grad_norm_`` does); returns the norms ``(G,)``."""
        grad = self.flat.grad
        if grad is None:
            return torch.zeros(0)
        norms = torch.linalg.vector_norm(grad, dim=1)
        grad.mul_((max_norm / (norms + 1e-6)).clamp(max=1.0)[:, None])
        return norms

    def _load_from_state_dict(self, state_dict: dict[str, Any], prefix: str, *args: Any) -> None:
        """Also read checkpoints of rruav-bench before the flat layout
        (``weights.i`` / ``biases.i`` per layer)."""
        legacy = [f"{prefix}weights.{i}" for i in range(self.n_layers)]
        if f"{prefix}flat" not in state_dict and all(k in state_dict for k in legacy):
            chunks = []
            for i in range(self.n_layers):
                chunks += [state_dict.pop(f"{prefix}weights.{i}"), state_dict.pop(f"{prefix}biases.{i}")]
            state_dict[f"{prefix}flat"] = torch.cat([c.flatten(1) for c in chunks], dim=1)
        super()._load_from_state_dict(state_dict, prefix, *args)

    def agent_module(self, agent: int) -> nn.Sequential:
        """A plain ``nn.Sequential`` copy of one agent's network (for export and tests)."""
        layers: list[nn.Module] = []
        g = int(self.groups[agent])
        last = self.n_layers - 1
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
