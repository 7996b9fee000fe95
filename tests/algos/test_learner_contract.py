"""Every learning method of the registry through the one learner contract
(:class:`rruav_bench.algos.base.Learner`): learn a little, act, save and load, keep
a policy, checkpoint and resume exactly, the finished episodes' rows, the one
checkpoint layout and the refusal of an older one."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
import torch

from rruav_bench.algos.base import CHECKPOINT_LAYOUT, CHECKPOINT_META, Learner
from rruav_bench.algos.iddpg import Iddpg
from rruav_bench.algos.registry import METHODS, build, get_method
from rruav_bench.sim import Sim
from rruav_bench.sim.metrics import metric_names

LEARNING = [name for name, spec in METHODS.items() if spec.learns]
#: the smoke profile, smaller still: 2 envs, updates from the 32nd transition on, 10-step episodes
TINY = {"num_envs": 2, "batch_size": 16, "buffer_size": 2000, "learning_starts": 32}
SIM = {"max_steps": 10}
#: joint transitions: the checkpoint, then the end (both past the warm-up, several episodes each)
AT, END = 40, 80


def _build(method: str) -> tuple[Learner, object]:
    model, sim_cfg, _ = build(method, "open", "smoke", seed=0, overrides=TINY, sim_overrides=SIM)
    return model, sim_cfg


def _weights(model: Learner) -> dict[str, torch.Tensor]:
    """Every network's weights (the test's own look inside each learner)."""
    if isinstance(model, Iddpg):
        nets = {"policy": model.model.policy}
    else:
        nets = {name: getattr(model, name) for name in model.network_names()}
    return {f"{n}.{k}": v.detach().clone() for n, net in nets.items() for k, v in net.state_dict().items()}


def test_every_learning_method_is_in_the_test():
    assert set(LEARNING) == {"dmaddpg", "maddpg", "iddpg"}


@pytest.mark.parametrize("method", LEARNING)
def test_a_learner_keeps_the_contract(method, tmp_path):
    spec = get_method(method)
    model, sim_cfg = _build(method)
    assert isinstance(model, Learner)
    per = model.timesteps_per_transition
    assert model.n_agents == sim_cfg.n_modules
    assert per == (model.n_agents if method == "iddpg" else 1)
    assert model.num_timesteps == 0 and model.finished_episodes() == []

    steps = []
    model.learn_until(AT * per, on_step=lambda: steps.append(model.num_timesteps))
    assert model.num_timesteps >= AT * per
    # the hook after every simulator step, in one call (a hook must not stop training)
    assert steps == [per * TINY["num_envs"] * (i + 1) for i in range(len(steps))]
    assert steps[-1] == model.num_timesteps
    first = model.finished_episodes()
    assert first and model.finished_episodes() == []  # each row once
    for row in first:
        assert set(metric_names(sim_cfg.n_modules)) | {"timesteps"} <= set(row)
        assert 0 < row["timesteps"] <= model.num_timesteps

    obs = Sim(sim_cfg, "open", 3).reset(seed=5)[0]
    actions = model.predict(obs, deterministic=True)
    assert actions.shape == (3, model.n_agents, 2) and np.abs(actions).max() <= 1

    # save / load, the kept policy: the same actions
    model.save(tmp_path / "model")
    for loaded in (type(model).load(tmp_path / "model", task="open", sim_cfg=sim_cfg),
                   spec.loader(tmp_path / "model", "open", sim_cfg)):
        np.testing.assert_array_equal(loaded.predict(obs), actions)
    model.save_policy(tmp_path / "policy")
    policy = spec.policy_loader(tmp_path / "policy", "open", sim_cfg)
    np.testing.assert_array_equal(policy.predict(obs), actions)
    assert policy.num_timesteps == model.num_timesteps

    # the one checkpoint layout
    ckpt = tmp_path / "ckpt"
    model.save_checkpoint(ckpt)
    assert {p.name for p in ckpt.iterdir()} == {CHECKPOINT_META, "weights.pt", "training.pt", "env.npz",
                                                 "buffer.npz"}
    meta = json.loads((ckpt / CHECKPOINT_META).read_text())
    assert (meta["format"], meta["method"], meta["num_timesteps"]) == (
        CHECKPOINT_LAYOUT, type(model).kind, model.num_timesteps)
    saved_at = model.num_timesteps

    # uninterrupted, then resumed: the same episodes, weights and actions
    model.learn_until(END * per)
    rows, weights, after = model.finished_episodes(), _weights(model), model.predict(obs)
    resumed = spec.loader(ckpt, "open", sim_cfg, resume=True)
    assert isinstance(resumed, Learner) and resumed.num_timesteps == saved_at
    resumed.learn_until(END * per)
    assert resumed.num_timesteps == model.num_timesteps
    assert rows
    # (MADDPG numbers its own rows from its start: the runner numbers the curve's)
    same = [pd.DataFrame(r).drop(columns="episode", errors="ignore")
            for r in (resumed.finished_episodes(), rows)]
    pd.testing.assert_frame_equal(*same, check_exact=True)
    for name, value in _weights(resumed).items():
        torch.testing.assert_close(value, weights[name], rtol=0, atol=0)
    np.testing.assert_array_equal(resumed.predict(obs), after)

    # without the buffer: still the layout, one file fewer
    model.save_checkpoint(tmp_path / "final", include_buffer=False)
    assert not (tmp_path / "final" / "buffer.npz").exists()
    assert type(model).load_checkpoint(tmp_path / "final").num_timesteps == model.num_timesteps


@pytest.mark.parametrize("method", ["dmaddpg", "iddpg"])
def test_a_checkpoint_of_the_older_layout_is_refused_by_name(method, tmp_path):
    model, sim_cfg = _build(method)
    model.learn_until(8 * model.timesteps_per_transition)
    model.save_checkpoint(tmp_path / "ckpt")
    old = "model.json" if method == "dmaddpg" else "config.json"  # what each wrote before checkpoint.json
    (tmp_path / "ckpt" / CHECKPOINT_META).rename(tmp_path / "ckpt" / old)
    with pytest.raises(ValueError) as err:
        type(model).load_checkpoint(tmp_path / "ckpt", task="open", sim_cfg=sim_cfg)
    assert str(err.value) == (f"{tmp_path / 'ckpt'}: a checkpoint of an older layout (no checkpoint.json): "
                              "retrain the run, or resume it with the version that wrote it")
    (tmp_path / "ckpt" / old).unlink()
    with pytest.raises(ValueError, match=r"not a training checkpoint \(checkpoint.json missing\)"):
        type(model).load_checkpoint(tmp_path / "ckpt")


def test_a_checkpoint_of_the_other_learner_is_refused(tmp_path):
    maddpg, _ = _build("dmaddpg")
    maddpg.learn_until(4)
    maddpg.save_checkpoint(tmp_path / "m")
    iddpg, _ = _build("iddpg")
    with pytest.raises(ValueError, match="a checkpoint of the 'maddpg' learner, not of 'iddpg'"):
        type(iddpg).load_checkpoint(tmp_path / "m")
