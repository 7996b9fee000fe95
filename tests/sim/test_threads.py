"""The simulator's parallel kernels give the same numbers at any numba thread count:
each environment is one ``prange`` iteration that writes its own rows, nothing is
reduced across environments. The sweep relies on it when it shares the cores out
among its workers (:func:`rruav_bench.suite.sweep.worker_threads`)."""

from __future__ import annotations

import hashlib

import numba
import numpy as np
import pytest

from rruav_bench.sim import Sim, task_config
from rruav_bench.sim.kernels import PARALLEL_MIN_ENVS

pytestmark = pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 numba threads")


def rollout_digest(threads: int, steps: int = 30) -> str:
    """A hash of every observation, reward and flag of ``steps`` random-action steps of
    a batch big enough for the parallel step kernel, on the learning work's model
    (the geodesic goal field is built by a parallel kernel too), at ``threads``."""
    before = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        cfg = task_config("gate", goal_distance="geodesic", aux_goal_weight=0.5, contact_penalty=0.2,
                          slot_distance="path_bound", leader_dr_weight=0.7, gap_penalty=0.3,
                          apart_penalty=0.05, observe_path=True)
        sim = Sim(cfg, task="gate", num_envs=PARALLEL_MIN_ENVS, seed=3, autoreset=True)
        obs, _ = sim.reset()
        rng = np.random.default_rng(7)
        digest = hashlib.sha256()
        for _ in range(steps):
            out = sim.step(rng.uniform(-1, 1, (PARALLEL_MIN_ENVS, cfg.n_modules, 2)))
            for part in (*out[0], *out[1:4]):
                digest.update(np.ascontiguousarray(part).tobytes())
        return digest.hexdigest()
    finally:
        numba.set_num_threads(before)


def test_one_thread_and_two_give_the_same_steps() -> None:
    assert rollout_digest(1) == rollout_digest(2)
