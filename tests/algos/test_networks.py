"""Batched networks against a per-agent loop of separate ``nn.Sequential``s."""

from __future__ import annotations

import pytest
import torch

from rruav_bench.algos.networks import BatchedMLP


@pytest.mark.parametrize(("groups", "output"), [([0, 1, 2, 3, 4], "tanh"), ([0, 1, 1, 1, 1], "none")])
def test_batched_equals_loop_outputs_and_gradients(groups, output):
    gen = torch.Generator().manual_seed(0)
    net = BatchedMLP(groups, in_dim=54, hidden=(64, 32), out_dim=2, output=output, generator=gen)
    loop = [net.agent_module(a) for a in range(len(groups))]
    x = torch.randn(len(groups), 17, 54, generator=gen)
    target = torch.randn(len(groups), 17, 2, generator=gen)

    out = net(x)
    ref = torch.stack([loop[a](x[a]) for a in range(len(groups))])
    torch.testing.assert_close(out, ref, atol=1e-5, rtol=1e-5)

    ((out - target) ** 2).sum().backward()
    ((ref - target) ** 2).sum().backward()
    for layer, (w_grad, b_grad) in enumerate(net.layer_grads()):  # (G, in, out), (G, 1, out)
        for g in range(max(groups) + 1):
            members = [a for a, gg in enumerate(groups) if gg == g]
            lin = [loop[a][2 * layer] for a in members]  # Linear layers sit at 0, 2, 4
            torch.testing.assert_close(w_grad[g], sum(m.weight.grad for m in lin).T, atol=1e-5, rtol=1e-5)
            torch.testing.assert_close(b_grad[g, 0], sum(m.bias.grad for m in lin), atol=1e-5, rtol=1e-5)


def test_per_group_gradient_clipping():
    net = BatchedMLP([0, 1], in_dim=3, hidden=(4,), out_dim=1)
    x = torch.ones(2, 5, 3)
    x[1] *= 100.0  # agent 1's gradient is much larger
    net(x).sum().backward()
    norms = net.clip_grad_norm_(1.0)
    after = torch.stack([sum(p.grad[g].pow(2).sum() for p in net.parameters()).sqrt() for g in range(2)])
    assert norms[1] > 1.0
    torch.testing.assert_close(after[1], torch.tensor(1.0), atol=1e-4, rtol=1e-4)
    assert after[0] <= 1.0 + 1e-6


def test_bad_arguments():
    with pytest.raises(ValueError, match="output"):
        BatchedMLP([0], 3, (4,), 1, output="relu")
    with pytest.raises(ValueError, match="groups"):
        BatchedMLP([0, 2], 3, (4,), 1)


def test_replay_buffer_size_formula_matches_its_arrays():
    import numpy as np

    from rruav_bench.algos.buffers import MultiAgentReplayBuffer

    buf = MultiAgentReplayBuffer(1000, 5, 54, np.random.default_rng(0))
    assert MultiAgentReplayBuffer.nbytes_for(1000, 5, 54) == buf.nbytes
    # the paper's 1e6 transitions for N = 5 (README): 2.08 GiB (2.07 of them the transitions,
    # 13 bytes each the episode end, env index and step stamp that n-step returns read)
    assert round(MultiAgentReplayBuffer.nbytes_for(1_000_000, 5, 54) / 2**30, 2) == 2.08


@pytest.mark.parametrize("groups", [[0, 1, 2], [0, 1, 1]])
def test_shared_input_with_a_patch_equals_forward_of_each_agents_input(groups):
    """``forward(x (B, in), (cols, values))``: agent a sees ``x`` with its columns
    ``cols[a]`` replaced by ``values[a]``; the same outputs and gradients (input,
    replacement values, parameters) as the per-agent inputs built explicitly."""
    gen = torch.Generator().manual_seed(3)
    net = BatchedMLP(groups, 11, (16, 8), 1, "none", generator=gen)
    x = torch.randn(5, 11, generator=gen, requires_grad=True)
    cols = torch.tensor([[7, 8], [9, 10], [2, 9]])  # agent 2's columns are not contiguous
    values = torch.randn(3, 5, 2, generator=gen, requires_grad=True)
    full = torch.stack([x.index_put((torch.arange(5)[:, None], cols[a]), values[a]) for a in range(3)])
    ref = net(full)
    out = net(x, (cols, values))
    torch.testing.assert_close(out, ref, rtol=1e-6, atol=1e-6)
    g_ref = torch.autograd.grad(ref.square().sum(), [x, values, *net.parameters()])
    g_out = torch.autograd.grad(out.square().sum(), [x, values, *net.parameters()])
    for a, b in zip(g_out, g_ref, strict=True):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)
    # without a patch, a shared input is every agent's input
    torch.testing.assert_close(net(x), net(x[None].expand(3, -1, -1)), rtol=0, atol=0)
    with pytest.raises(ValueError, match="patch needs one shared input"):
        net(full, (cols, values))


def test_checkpoints_of_the_per_layer_layout_still_load():
    """State dicts written before the flat parameter (``weights.i`` / ``biases.i``)."""
    gen = torch.Generator().manual_seed(5)
    net = BatchedMLP([0, 1, 2], 9, (8, 4), 2, "tanh", generator=gen)
    legacy = {"groups": net.groups.clone()}
    for i, (w, b) in enumerate(zip(net.weights, net.biases, strict=True)):
        legacy[f"weights.{i}"], legacy[f"biases.{i}"] = w.detach().clone(), b.detach().clone()
    other = BatchedMLP([0, 1, 2], 9, (8, 4), 2, "tanh")
    other.load_state_dict(legacy)
    torch.testing.assert_close(other.flat, net.flat, rtol=0, atol=0)
