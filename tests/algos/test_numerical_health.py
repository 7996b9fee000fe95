"""Numerical health (issue 6.4): a NaN or inf in a loss, a network output, an
observation or a reward stops training with one message naming the agent and
the timestep, and the last good checkpoint stays as it was."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from rruav_bench.algos.base import NonFiniteError
from rruav_bench.algos.maddpg import Maddpg
from rruav_bench.algos.registry import build
from rruav_bench.cli import main
from rruav_bench.suite.results import RunKey
from rruav_bench.suite.runner import CHECKPOINTS, SuiteProfile, run


def maddpg(steps: int = 800) -> Maddpg:
    model = build("dmaddpg", "open", "smoke", seed=0, overrides={"learning_starts": 400})[0]
    return model.learn(steps)  # updating by now


def test_nan_reward_in_the_buffer_stops_at_that_agents_critic_loss():
    model = maddpg()
    model.buffer.rewards[: model.buffer.size, 2] = np.nan  # aux_1's column
    with pytest.raises(NonFiniteError, match=r"critic loss of agent 'aux_1' is not finite at timestep 808 "):
        model.learn(2000)


def test_nan_actor_weights_stop_at_that_agents_output():
    model = maddpg()
    with torch.no_grad():
        next(model.actor.parameters())[3].fill_(np.nan)  # group 3: aux_2's first layer
    with pytest.raises(NonFiniteError, match=r"actor output of agent 'aux_2' is not finite"):
        model.learn(2000)


def test_an_infinite_observation_stops_naming_the_agent(monkeypatch):
    model = maddpg()
    step = model.sim.step

    def bad_step(actions):
        obs, *rest = step(actions)
        obs[1][5, 3, 0] = np.inf  # env 5, aux_3
        return (obs, *rest)

    monkeypatch.setattr(model.sim, "step", bad_step)
    with pytest.raises(NonFiniteError, match=r"observation of agent 'aux_3' is not finite at timestep 800"):
        model.learn(2000)


def test_sb3_learner_stops_at_a_nan_loss_or_weight():
    model = build("iddpg", "open", "smoke", seed=0)[0].learn(1500)
    buf = model.model.replay_buffer
    buf.rewards[: buf.pos] = np.nan
    with pytest.raises(NonFiniteError, match=r"critic loss \(shared by all agents\) is not finite at"):
        model.learn(1000, reset_num_timesteps=False)
    model = build("iddpg", "open", "smoke", seed=0)[0].learn(1500)
    with torch.no_grad():
        for p in model.model.actor.parameters():
            p.fill_(np.nan)
    with pytest.raises(NonFiniteError, match=r"a weight of the actor \(shared by all agents\) is not finite"):
        model.learn(1000, reset_num_timesteps=False)


def test_a_run_that_diverges_fails_cleanly_and_keeps_its_last_checkpoint(tmp_path, monkeypatch, capsys):
    suite = SuiteProfile(tasks=("open",), methods=("dmaddpg",), eval_episodes=2, trajectory_episodes=0,
                         checkpoint_every=1000)
    key = RunKey("smoke", "open", "dmaddpg", 0)
    train_step = Maddpg.train_step

    def diverging(self):
        if self.num_timesteps > 1500:
            self.buffer.rewards[:] = np.inf
        return train_step(self)

    monkeypatch.setattr(Maddpg, "train_step", diverging)
    with pytest.raises(NonFiniteError, match="critic loss of agent 'leader'"):
        run(key, tmp_path, suite)
    folder = key.path(tmp_path)
    ckpts = sorted(p.name for p in (folder / CHECKPOINTS).glob("step_*"))
    assert ckpts == ["step_1000"] and not (folder / "run.json").exists() and not (folder / "model").exists()
    good = Maddpg.load_checkpoint(folder / CHECKPOINTS / "step_1000", task="open")
    assert all(torch.isfinite(p).all() for p in good.actor.parameters())
    assert good.num_timesteps == 1000
    # through the CLI: one line, exit 2, the checkpoint still there
    before = {p: p.read_bytes() for p in (folder / CHECKPOINTS).rglob("*") if p.is_file()}
    assert main(["train", "--from-config", str(folder / "config.json"), "--results", str(tmp_path)]) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if "error" in line]
    assert len(err) == 1 and "not finite" in err[0] and "Traceback" not in err[0]
    assert {p: p.read_bytes() for p in (folder / CHECKPOINTS).rglob("*") if p.is_file()} == before
