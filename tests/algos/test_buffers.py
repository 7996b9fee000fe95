"""The multi-agent replay buffer's n-step returns, computed by hand: the same
environment's next steps, cut at an episode end (termination or truncation),
at the newest stored step and at overwritten steps; checkpoints round-trip."""

from __future__ import annotations

import numpy as np
import pytest

from rruav_bench.algos.buffers import MultiAgentReplayBuffer

E, N, D = 2, 2, 1  # environments, agents, observation size


def filled(capacity: int, steps: int, n_step: int = 3, ends: dict[int, int] | None = None):
    """A buffer after ``steps`` adds of E envs. Step t of env e has reward
    ``(10 t + e, -(10 t + e))``, next observation ``10 t + e + 0.5`` and ends
    (terminated if e == 0, truncated if e == 1) where ``ends[t] == e``."""
    buf = MultiAgentReplayBuffer(capacity, N, D, np.random.default_rng(0), n_step=n_step, gamma=0.5)
    ends = ends or {}
    for t in range(steps):
        v = 10.0 * t + np.arange(E)
        ended = np.array([ends.get(t) == e for e in range(E)])
        buf.add(obs=np.repeat(v[:, None, None], N, 1), actions=np.zeros((E, N, 2)),
                rewards=np.stack([v, -v], 1), next_obs=np.repeat(v[:, None, None] + 0.5, N, 1),
                terminated=ended & (np.arange(E) == 0), ended=ended)
    return buf


def n_step(buf, t: int, e: int):
    """(returns of both agents, next_obs value, terminated, discount) of the sample
    at step t, env e (the buffer has not wrapped)."""
    rewards, last, discount = buf.n_step_returns(np.array([t * E + e]))
    return rewards[0].tolist(), float(buf.next_obs[last[0], 0, 0]), float(buf.terminated[last[0]]), \
        float(discount[0])


def test_n_step_returns_by_hand():
    buf = filled(100, 6, ends={2: 0})  # env 0's episode terminates at step 2
    # env 1, step 0: 1 + 0.5*11 + 0.25*21 = 11.75; bootstrap from step 2's next obs, γ³
    assert n_step(buf, 0, 1) == ([11.75, -11.75], 21.5, 0.0, 0.125)
    # env 0, step 1: 10 + 0.5*20, then the episode has ended: two steps, terminated
    assert n_step(buf, 1, 0) == ([20.0, -20.0], 20.5, 1.0, 0.25)
    # env 0, step 3 starts the next episode: 30 + 0.5*40 + 0.25*50
    assert n_step(buf, 3, 0) == ([62.5, -62.5], 50.5, 0.0, 0.125)
    # env 1, step 4: only step 5 is stored after it
    assert n_step(buf, 4, 1) == ([41 + 0.5 * 51, -(41 + 0.5 * 51)], 51.5, 0.0, 0.25)
    # the newest step: one-step
    assert n_step(buf, 5, 0) == ([50.0, -50.0], 50.5, 0.0, 0.5)


def test_a_truncation_cuts_the_return_but_still_bootstraps():
    buf = filled(100, 4, ends={1: 1})  # env 1 is truncated at step 1
    assert n_step(buf, 0, 1) == ([1 + 0.5 * 11, -(1 + 0.5 * 11)], 11.5, 0.0, 0.25)


def test_one_step_is_the_stored_transition():
    buf = filled(100, 4, n_step=1)
    assert n_step(buf, 1, 1) == ([11.0, -11.0], 11.5, 0.0, 0.5)


def test_the_ring_never_joins_overwritten_or_foreign_steps():
    # capacity 5 with 2 envs per step: positions shift by one env at each wrap
    buf = filled(5, 4)  # steps 0, 1 overwritten in part; positions hold (t, e):
    stamps = [(int(t), int(e)) for t, e in zip(buf.step, buf.env, strict=True)]
    assert stamps == [(2, 1), (3, 0), (3, 1), (1, 1), (2, 0)]
    rewards, last, discount = buf.n_step_returns(np.arange(5))
    # (1, 1) at 3 finds (2, 1) at 0 and (3, 1) at 2 across the wrap; (2, 0) at 4 finds (3, 0) at 1;
    # the newest step, (3, *), and (2, 1) before it stop there
    want = [21 + 0.5 * 31, 30, 31, 11 + 0.5 * 21 + 0.25 * 31, 20 + 0.5 * 30]
    np.testing.assert_allclose(rewards[:, 0], want)
    np.testing.assert_allclose(discount, [0.25, 0.5, 0.5, 0.125, 0.25])
    assert last.tolist() == [2, 1, 2, 2, 1]


def test_sample_returns_the_discount_and_round_trips_a_checkpoint():
    import torch

    buf = filled(8, 7, ends={3: 1})
    batch = buf.sample(64, torch.device("cpu"))
    assert [tuple(x.shape) for x in batch] == [(64, N, D), (64, N, 2), (64, N), (64, N, D), (64,), (64,)]
    assert set(batch[5].tolist()) <= {0.5, 0.25, 0.125}
    copy = MultiAgentReplayBuffer(8, N, D, np.random.default_rng(0), n_step=3, gamma=0.5)
    copy.load_state_dict(buf.state_dict())
    idx = np.arange(8)
    for a, b in zip(buf.n_step_returns(idx), copy.n_step_returns(idx), strict=True):
        np.testing.assert_array_equal(a, b)
    # a checkpoint from before the step stamps: every sample is one-step
    legacy = {k: v for k, v in buf.state_dict().items() if k in ("obs", "next_obs", "actions", "rewards",
                                                                 "terminated", "pos")}
    copy.load_state_dict(legacy)
    rewards, last, discount = copy.n_step_returns(idx)
    np.testing.assert_array_equal(rewards, buf.rewards)
    np.testing.assert_array_equal(last, idx)
    assert (discount == 0.5).all()


def test_bad_n_step():
    with pytest.raises(ValueError, match="n_step must be >= 1"):
        MultiAgentReplayBuffer(4, N, D, np.random.default_rng(0), n_step=0)
