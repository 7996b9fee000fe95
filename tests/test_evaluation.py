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
