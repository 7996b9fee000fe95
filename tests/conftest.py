"""Shared helpers: constructed states for exact, hand-computed tests."""

from __future__ import annotations

import numpy as np
import pytest

from rruav_bench.sim import SimConfig, State


def make_state(pos, obstacles=(), goal=(0.9, 0.0), slot_of=None, vel=None) -> State:
    """A one-env State from plain lists (leader first)."""
    pos = np.asarray(pos, dtype=np.float64)[None]
    n = pos.shape[1]
    obstacles = np.asarray(obstacles, dtype=np.float64).reshape(1, -1, 2)
    slots = None if slot_of is None else np.asarray(slot_of, dtype=np.int64)[None]
    v = None if vel is None else np.asarray(vel, dtype=np.float64)[None]
    assert slots is None or slots.shape == (1, n - 1)
    return State(pos=pos, obstacles=obstacles, goal=np.asarray(goal, float)[None], slot_of=slots, vel=v)


def actions(*cmds) -> np.ndarray:
    """A one-env action array ``(1, N, 2)`` from one command per module."""
    return np.asarray(cmds, dtype=np.float64)[None]


@pytest.fixture
def cfg() -> SimConfig:
    return SimConfig()


@pytest.fixture
def literal() -> SimConfig:
    return SimConfig.paper_literal()


def planner_actions(cfg: SimConfig, task: str, steps: int, **sim_kwargs) -> np.ndarray:
    """``(steps, E, N, 2)``: the scripted planner's commands on a fresh :class:`Sim`."""
    from rruav_bench.algos.planner import Planner
    from rruav_bench.sim import Sim

    sim = Sim(cfg, task=task, **sim_kwargs)
    planner = Planner(cfg, sim.spec.n_obstacles)
    obs, _ = sim.reset()
    acts = []
    for _ in range(steps):
        acts.append(planner.predict(obs))
        obs, *_ = sim.step(acts[-1])
    return np.stack(acts)
