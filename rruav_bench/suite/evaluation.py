"""Evaluation: run a policy on a fixed list of layouts and collect the
episode metrics of DESIGN §6, one row per layout."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from rruav_bench.algos.base import Policy
from rruav_bench.sim import Sim, SimConfig
from rruav_bench.sim.crossing import STAGES, WALL_TASKS, CrossingTracker
from rruav_bench.sim.metrics import agent_names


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

    The episodes run ``num_envs`` at a time. For a scripted policy a row does not
    depend on ``num_envs`` (each episode sees only its own layout and the
    policy's actions); a network's batched matrix products round differently for
    other batch sizes (1e-7), which the dynamics can amplify, so for a learned
    policy the batch size is part of the evaluation (``config.json``'s
    ``eval.num_envs``). Besides the simulator's metrics each row has
    ``split_rejoin`` (:mod:`rruav_bench.sim.crossing`: 1 / 0 on a task with a
    wall, NaN on the others); with ``stages`` also the event's conditions
    (:data:`~rruav_bench.sim.crossing.STAGES`, the same 1 / 0 / NaN), before it.
    """
    return evaluate_recorded(policy, cfg, task, layout_seeds, (), num_envs, deterministic, stages)[0]


def evaluate_recorded(
    policy: Policy,
    cfg: SimConfig,
    task: str,
    layout_seeds: Sequence[int],
    record: Sequence[int],
    num_envs: int = 25,
    deterministic: bool = True,
    stages: bool = False,
) -> tuple[pd.DataFrame, dict[str, np.ndarray] | None]:
    """:func:`evaluate`, and the episodes on the layouts ``record`` (some of
    ``layout_seeds``) step by step: the arrays of ``trajectories.npz``
    (``docs/results.md``), in the order of ``record``; ``None`` when it is empty.
    They are recorded in the very batch that scores them: each recorded episode
    is its ``eval.csv`` row's, return and metrics alike."""
    seeds = np.asarray(layout_seeds, dtype=np.int64)
    if seeds.ndim != 1 or len(seeds) == 0 or len(np.unique(seeds)) != len(seeds):
        raise ValueError("evaluate: layout_seeds must be a non-empty list of distinct integers")
    record = [int(s) for s in record]
    if len(set(record)) != len(record) or not set(record) <= set(seeds.tolist()):
        raise ValueError(f"evaluate: record {record[:8]}: distinct layouts of layout_seeds")
    num_envs = min(num_envs, len(seeds))
    sim = Sim(cfg, task=task, num_envs=num_envs, layout_seeds=seeds)
    obs, _ = sim.reset()
    if hasattr(policy, "reset"):
        policy.reset()
    recorder = _Recorder(sim, record)
    tracker = CrossingTracker(sim.obs_layout, num_envs) if task in WALL_TASKS else None
    if tracker is not None:
        tracker.observe(*obs)
    rows: dict[int, dict[str, float]] = {}
    while len(rows) < len(seeds):
        playing = sim.layout_seed.copy()  # the layout of each env's episode in progress
        actions = policy.predict(obs, deterministic=deterministic)
        obs, rewards, _, _, info = sim.step(actions)
        recorder.step(playing, actions, rewards, info)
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
    return pd.DataFrame([rows[i] for i in range(len(seeds))]), recorder.arrays()


class _Recorder:
    """The steps of the episodes on ``seeds``, taken from the evaluation's batch
    as it plays them (an env's first episode on a recorded layout is the one its
    row scores: the evaluation plays each layout once before any again)."""

    def __init__(self, sim: Sim, seeds: Sequence[int]) -> None:
        self.sim, self.seeds = sim, [int(s) for s in seeds]
        t_max, n = sim.cfg.max_steps, sim.cfg.n_modules
        self.pos = np.zeros((len(seeds), t_max + 1, n, 2), dtype=np.float32)
        self.slot = np.full((len(seeds), t_max + 1, n - 1), -1, dtype=np.int8)
        self.act = np.zeros((len(seeds), t_max, n, 2), dtype=np.float32)
        self.rew = np.zeros((len(seeds), t_max, n), dtype=np.float32)
        self.obstacles = np.zeros((len(seeds), sim.state.obstacles.shape[1], 2), dtype=np.float32)
        self.goal = np.zeros((len(seeds), 2), dtype=np.float32)
        self.length = np.zeros(len(seeds), dtype=np.int64)
        self.state = {s: "waiting" for s in self.seeds}  # waiting -> playing -> done
        self._start(np.arange(sim.num_envs))

    def _start(self, envs: np.ndarray) -> None:
        """Note the first state of recorded episodes starting in ``envs``."""
        st = self.sim.state
        for e in envs:
            seed = int(self.sim.layout_seed[e])
            if self.state.get(seed) == "waiting":
                m = self.seeds.index(seed)
                self.state[seed] = "playing"
                self.pos[m, 0], self.slot[m, 0] = st.pos[e], st.slot_of[e]
                self.obstacles[m], self.goal[m] = st.obstacles[e], st.goal[e]

    def step(self, playing: np.ndarray, actions: np.ndarray, rewards: np.ndarray,
             info: dict[str, Any]) -> None:
        """Record one step of the batch: ``playing`` the envs' layouts before it."""
        if not self.seeds:
            return
        st, done = self.sim.state, info["done_envs"]
        last = {int(e): j for j, e in enumerate(done)}
        for e, seed in enumerate(playing.tolist()):
            if self.state.get(seed) != "playing":
                continue
            m = self.seeds.index(seed)
            t = self.length[m]
            self.act[m, t], self.rew[m, t] = actions[e], rewards[e]
            j = last.get(e)
            if j is None:
                self.pos[m, t + 1], self.slot[m, t + 1] = st.pos[e], st.slot_of[e]
            else:
                self.pos[m, t + 1], self.slot[m, t + 1] = info["final_pos"][j], info["final_slot_of"][j]
                self.pos[m, t + 2:], self.slot[m, t + 2:] = self.pos[m, t + 1], self.slot[m, t + 1]
                self.state[seed] = "done"
            self.length[m] = t + 1
        if len(done):
            self._start(done)  # the episodes that began on the envs that finished

    def arrays(self) -> dict[str, np.ndarray] | None:
        if not self.seeds:
            return None
        return {"pos": self.pos, "slot_of": self.slot, "actions": self.act, "rewards": self.rew,
                "obstacles": self.obstacles, "goal": self.goal,
                "layout_seed": np.asarray(self.seeds, dtype=np.int64), "length": self.length}


def record_episodes(
    policy: Policy,
    cfg: SimConfig,
    task: str,
    layout_seeds: Sequence[int],
    deterministic: bool = True,
    num_envs: int = 1,
) -> dict[str, np.ndarray]:
    """Episodes step by step, one per layout seed: the arrays of
    ``trajectories.npz`` (``docs/results.md``), played ``num_envs`` at a time.
    To record the episodes an evaluation scores, use :func:`evaluate_recorded`
    (a learned policy's episode can depend on the batch it is played in)."""
    seeds = [int(s) for s in layout_seeds]
    return evaluate_recorded(policy, cfg, task, seeds, seeds, num_envs, deterministic)[1]


#: the columns :func:`recorded_metrics` recomputes from a recording
RECORDED_METRICS = ("steps", "return", "formation_ratio", "docked_fraction", "splits", "merges",
                    "module_collisions", "module_contact_steps", "module_penetration")


def recorded_metrics(traj: dict[str, np.ndarray], cfg: SimConfig) -> pd.DataFrame:
    """Metrics of the episodes of a recording (``trajectories.npz``), recomputed
    from its steps alone, one row per episode: the episode's length, its return
    (the per-agent sums of the recorded float32 rewards, their mean), the
    formation and docking shares and the splits and merges from ``slot_of``, and
    the module contacts from ``pos`` with the simulator's own contact kernel
    (on the recording's float32 positions, so a depth at the tolerance can round
    the other way). For checking a recording against its ``eval.csv`` rows, and
    a figure's episode against the tables."""
    from rruav_bench.sim import kernels

    p = kernels.kernel_params(cfg)
    rows = []
    for m, seed in enumerate(traj["layout_seed"]):
        t = int(traj["length"][m])
        slot = traj["slot_of"][m, : t + 1]
        docked = slot >= 0
        counts = docked.sum(axis=1)
        ret = traj["rewards"][m, :t].astype(np.float64).sum(axis=0)
        contacts = [kernels.contacts_env(traj["pos"][m, k].astype(np.float64), slot[k],
                                         traj["obstacles"][m].astype(np.float64), p) for k in range(1, t + 1)]
        released = (docked[:-1] & ~docked[1:]).any(axis=1)
        joined = (~docked[:-1] & docked[1:]).any(axis=1)
        rows.append({
            "layout_seed": int(seed), "steps": float(t), "return": float(ret.mean()),
            **{f"return_{name}": float(r) for name, r in zip(agent_names(len(ret)), ret, strict=True)},
            "formation_ratio": float((counts[1:] == cfg.n_aux).mean()),
            "docked_fraction": float((counts[1:] / cfg.n_aux).mean()),
            "splits": float(released.sum()), "merges": float(joined.sum()),
            "module_collisions": float(sum(c[1] for c in contacts)),
            "module_contact_steps": float(sum(c[2] for c in contacts)),
            "module_penetration": float(sum(c[3] for c in contacts)),
        })
    return pd.DataFrame(rows)
