"""`evaluate`: one row per layout, in order, independent of the batch size."""

from __future__ import annotations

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
