"""Evaluation: run a policy on a fixed list of layouts and collect the
episode metrics of DESIGN §6, one row per layout."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from rruav_bench.algos.base import Policy
from rruav_bench.sim import Sim, SimConfig
from rruav_bench.sim.crossing import STAGES, WALL_TASKS, CrossingTracker


def evaluate(
    policy: Policy,
    cfg: SimConfig,
    task: str,
    layout_seeds: Sequence[int],
    num_envs: int = 25,
    deterministic: bool = True,
    stages: bool = False,
) -> pd.DataFrame:
    """One episode per layout seed; rows in the order of ``layout_seeds``.

    The result does not depend on ``num_envs`` (each episode sees only its own
    layout and the policy's actions). Besides the simulator's metrics each row
    has ``split_rejoin`` (:mod:`rruav_bench.sim.crossing`: 1 / 0 on a task with a
    wall, NaN on the others); with ``stages`` also the event's conditions
    (:data:`~rruav_bench.sim.crossing.STAGES`, the same 1 / 0 / NaN), before it.
    """
    seeds = np.asarray(layout_seeds, dtype=np.int64)
    if seeds.ndim != 1 or len(seeds) == 0 or len(np.unique(seeds)) != len(seeds):
        raise ValueError("evaluate: layout_seeds must be a non-empty list of distinct integers")
    num_envs = min(num_envs, len(seeds))
    sim = Sim(cfg, task=task, num_envs=num_envs, layout_seeds=seeds)
    obs, _ = sim.reset()
    if hasattr(policy, "reset"):
        policy.reset()
    tracker = CrossingTracker(sim.obs_layout, num_envs) if task in WALL_TASKS else None
    if tracker is not None:
        tracker.observe(*obs)
    rows: dict[int, dict[str, float]] = {}
    while len(rows) < len(seeds):
        obs, _, _, _, info = sim.step(policy.predict(obs, deterministic=deterministic))
        done = info["done_envs"]
        crossed = np.full((len(done), len(STAGES) + 1), np.nan)
        if tracker is not None:
            going = np.setdiff1d(np.arange(num_envs), done)
            tracker.observe(obs[0][going], obs[1][going], going)
            if len(done):
                tracker.observe(*info["final_obs"], done)
                crossed = tracker.finish_stages(done)
                tracker.observe(obs[0][done], obs[1][done], done)
        if len(done):
            m = info["metrics"]
            for j, seed in enumerate(info["layout_seed"]):
                order = int(np.flatnonzero(seeds == seed)[0])
                if order not in rows:
                    rows[order] = {"layout_seed": int(seed), **{k: float(v[j]) for k, v in m.items()}}
                    if stages:
                        rows[order].update(zip(STAGES, crossed[j, :-1].tolist(), strict=True))
                    rows[order]["split_rejoin"] = float(crossed[j, -1])
    return pd.DataFrame([rows[i] for i in range(len(seeds))])


def record_episodes(
    policy: Policy,
    cfg: SimConfig,
    task: str,
    layout_seeds: Sequence[int],
    deterministic: bool = True,
) -> dict[str, np.ndarray]:
    """Episodes step by step, one per layout seed: the arrays of
    ``trajectories.npz`` (``docs/results.md``). Each episode runs alone, so it
    is the same episode :func:`evaluate` scores for that seed."""
    seeds = [int(s) for s in layout_seeds]
    t_max, n = cfg.max_steps, cfg.n_modules
    out: dict[str, list[np.ndarray]] = {key: [] for key in
                                        ("pos", "slot_of", "actions", "rewards", "obstacles", "goal")}
    lengths = []
    for seed in seeds:
        sim = Sim(cfg, task=task, num_envs=1, layout_seeds=[seed], autoreset=False)
        obs, _ = sim.reset()
        if hasattr(policy, "reset"):
            policy.reset()
        st = sim.state
        pos = np.zeros((t_max + 1, n, 2), dtype=np.float32)
        slot = np.full((t_max + 1, n - 1), -1, dtype=np.int8)
        act = np.zeros((t_max, n, 2), dtype=np.float32)
        rew = np.zeros((t_max, n), dtype=np.float32)
        pos[0], slot[0] = st.pos[0], st.slot_of[0]
        out["obstacles"].append(st.obstacles[0].astype(np.float32))
        out["goal"].append(st.goal[0].astype(np.float32))
        t = 0
        while t < t_max:
            a = np.asarray(policy.predict(obs, deterministic=deterministic), dtype=np.float64)
            obs, r, term, trunc, _ = sim.step(a)
            act[t], rew[t] = a[0], r[0]
            t += 1
            pos[t], slot[t] = st.pos[0], st.slot_of[0]
            if term[0] or trunc[0]:
                break
        pos[t + 1:], slot[t + 1:] = pos[t], slot[t]
        lengths.append(t)
        for key, arr in (("pos", pos), ("slot_of", slot), ("actions", act), ("rewards", rew)):
            out[key].append(arr)
    result = {key: np.stack(v) for key, v in out.items()}  # obstacles (M, 0, 2) on `open`
    result["layout_seed"] = np.asarray(seeds, dtype=np.int64)
    result["length"] = np.asarray(lengths, dtype=np.int64)
    return result
