"""Evaluation: run a policy on a fixed list of layouts and collect the
episode metrics of DESIGN §6, one row per layout."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from rruav_bench.algos.base import Policy
from rruav_bench.sim import Sim, SimConfig


def evaluate(
    policy: Policy,
    cfg: SimConfig,
    task: str,
    layout_seeds: Sequence[int],
    num_envs: int = 25,
    deterministic: bool = True,
) -> pd.DataFrame:
    """One episode per layout seed; rows in the order of ``layout_seeds``.

    The result does not depend on ``num_envs`` (each episode sees only its own
    layout and the policy's actions).
    """
    seeds = np.asarray(layout_seeds, dtype=np.int64)
    if seeds.ndim != 1 or len(seeds) == 0 or len(np.unique(seeds)) != len(seeds):
        raise ValueError("evaluate: layout_seeds must be a non-empty list of distinct integers")
    num_envs = min(num_envs, len(seeds))
    sim = Sim(cfg, task=task, num_envs=num_envs, layout_seeds=seeds)
    obs, _ = sim.reset()
    if hasattr(policy, "reset"):
        policy.reset()
    rows: dict[int, dict[str, float]] = {}
    while len(rows) < len(seeds):
        obs, _, _, _, info = sim.step(policy.predict(obs, deterministic=deterministic))
        done = info["done_envs"]
        if len(done):
            m = info["metrics"]
            for j, seed in enumerate(info["layout_seed"]):
                order = int(np.flatnonzero(seeds == seed)[0])
                if order not in rows:
                    rows[order] = {"layout_seed": int(seed), **{k: float(v[j]) for k, v in m.items()}}
    return pd.DataFrame([rows[i] for i in range(len(seeds))])
