"""`evaluate`: one row per layout, in order, independent of the batch size."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from rruav_bench.sim import heldout_seeds, task_config
from rruav_bench.sim.heuristic import HomingPolicy
from rruav_bench.suite.evaluation import evaluate


class Homing:
    def __init__(self, cfg):
        self.policy = HomingPolicy(cfg, 0)

    def predict(self, obs, deterministic=True):
        return self.policy.act(obs)


def test_rows_follow_the_seeds_and_do_not_depend_on_num_envs():
    cfg = task_config("open", max_steps=40)
    seeds = heldout_seeds("open", 7)
    a = evaluate(Homing(cfg), cfg, "open", seeds, num_envs=7)
    b = evaluate(Homing(cfg), cfg, "open", seeds, num_envs=3)
    assert list(a["layout_seed"]) == list(seeds)
    pd.testing.assert_frame_equal(a, b)


@pytest.mark.parametrize("seeds", [[], [1, 1], [[1, 2]]])
def test_bad_seed_lists(seeds):
    cfg = task_config("open")
    with pytest.raises(ValueError, match="distinct integers"):
        evaluate(Homing(cfg), cfg, "open", seeds)


def test_switch_off_the_disturbance_is_the_layouts_own():
    # without the leader switch a combination's move carries a random disturbance
    # (DESIGN §1); in evaluation each layout draws it from a stream of its own, so a
    # layout's episode does not depend on the batch size or the env it lands in, and
    # record_episodes replays the very episode evaluate scored
    from rruav_bench.suite.evaluation import record_episodes

    cfg = task_config("open", max_steps=120, leader_switch=False)
    seeds = heldout_seeds("open", 5)
    a = evaluate(Homing(cfg), cfg, "open", seeds, num_envs=5)
    b = evaluate(Homing(cfg), cfg, "open", seeds, num_envs=2)
    assert (a["conflict"] > 0).any()  # the disturbance acted
    pd.testing.assert_frame_equal(a, b)
    one = record_episodes(Homing(cfg), cfg, "open", seeds[3:4])
    returns = one["rewards"][0].astype(np.float64).sum(axis=0)  # per agent (float32 steps)
    assert one["length"][0] == a["steps"][3]
    assert returns[0] == pytest.approx(a["return_leader"][3], rel=1e-5)
    assert returns[1:] == pytest.approx(a[[f"return_aux_{i}" for i in range(4)]].iloc[3].to_numpy(), rel=1e-5)


@pytest.mark.parametrize("method", ["dmaddpg", "maddpg", "iddpg", "planner"])
def test_the_recorded_episodes_are_the_scored_ones(method):
    # trajectories.npz is recorded in the batch that writes eval.csv: for a network,
    # whose batched products round differently at another batch size, an episode
    # played alone can differ from the scored one (results/archive/quick-3seeds: 15 of 24 did)
    from rruav_bench.algos.registry import build
    from rruav_bench.suite.evaluation import RECORDED_METRICS, evaluate_recorded, recorded_metrics
    from rruav_bench.suite.runner import learn_until

    task = "gate"
    model, cfg, _ = build(method, task, "smoke", seed=3, sim_overrides={"max_steps": 60})
    if method != "planner":
        learn_until(model, 600 * model.timesteps_per_transition)  # learned a little
    seeds = heldout_seeds(task, 7)
    ev, traj = evaluate_recorded(model, cfg, task, seeds, record=seeds[:4], num_envs=5)
    assert list(traj["layout_seed"]) == list(seeds[:4])
    again = recorded_metrics(traj, cfg)
    for col in RECORDED_METRICS:
        exact = col not in ("return", "module_penetration")
        np.testing.assert_allclose(again[col], ev[col][:4], rtol=0 if exact else 1e-5, atol=0, err_msg=col)
    agents = [c for c in ev.columns if c.startswith("return_")]
    np.testing.assert_allclose(again[agents], ev[agents][:4], rtol=1e-5)
    assert (traj["pos"][np.arange(4), traj["length"]] == traj["pos"][:, -1]).all()  # held after the end


class BatchDependent(Homing):
    """Homing with a bias that depends on the batch size, as a network's rounding
    does (here large enough to change the episode)."""

    def predict(self, obs, deterministic=True):
        act = super().predict(obs, deterministic)
        return act + np.array([0.0, 0.3 / obs[0].shape[0]])


def test_a_batch_dependent_policy_is_recorded_as_it_was_scored():
    from rruav_bench.suite.evaluation import evaluate_recorded, record_episodes, recorded_metrics

    cfg = task_config("gate", max_steps=80)
    seeds = heldout_seeds("gate", 6)
    ev, traj = evaluate_recorded(BatchDependent(cfg), cfg, "gate", seeds, record=seeds[:3], num_envs=3)
    np.testing.assert_allclose(recorded_metrics(traj, cfg)["return"], ev["return"][:3], rtol=1e-6)
    alone = recorded_metrics(record_episodes(BatchDependent(cfg), cfg, "gate", seeds[:3]), cfg)
    assert not np.allclose(alone["return"], ev["return"][:3], rtol=1e-3)  # played alone: other episodes
