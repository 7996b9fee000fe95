"""bench/gate_release.py: where a recorded `gate` episode releases the combination,
on hand-built trajectories (one that releases before the front arm crosses the wall
line, one that releases after it has)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from rruav_bench.sim import slot_offsets

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
from gate_release import release_table, summary

# a wall of two cylinders on x = 0, centres 0.25 apart: a surface gap of 0.15
WALL = np.array([[0.0, -0.125], [0.0, 0.125]])
OFFSETS = slot_offsets("plus", 0.05)  # E (0.1, 0) first: the front arm


def episode(release_at: int, steps: int = 16) -> dict[str, np.ndarray]:
    """The leader at x = -0.5 + 0.05 t with the "+" whole until ``release_at``, then
    the aux apart 0.3 above it."""
    pos, slots = [], []
    for t in range(steps + 1):
        lead = np.array([-0.5 + 0.05 * t, 0.0])
        whole = t < release_at
        aux = lead + (OFFSETS if whole else np.array([[0.0, 0.3 + 0.12 * i] for i in range(4)]))
        pos.append(np.vstack([lead, aux]))
        slots.append([0, 1, 2, 3] if whole else [-1, -1, -1, -1])
    return {"pos": np.array(pos), "slot_of": np.array(slots)}


def recorded(*episodes: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {"pos": np.stack([e["pos"] for e in episodes]),
            "slot_of": np.stack([e["slot_of"] for e in episodes]),
            "obstacles": np.stack([WALL] * len(episodes)), "layout_seed": np.arange(len(episodes)),
            "length": np.full(len(episodes), len(episodes[0]["pos"]) - 1)}


def test_the_release_before_and_after_the_front_arm_crosses():
    # released at t = 8: the leader 0.10 from the line, the front arm at x = -0.05 the step
    # before; released at t = 10: the leader at the line, the front arm at +0.05 before
    df = release_table(recorded(episode(8), episode(10)), r_o=0.05)
    early, late = df.iloc[0], df.iloc[1]
    assert (early["t_release"], late["t_release"]) == (8, 10)
    assert early["t_cross"] == late["t_cross"] == 11  # the leader's first step past x = 0
    assert early["leader_wall_at_release"] == pytest.approx(0.1)
    assert late["leader_wall_at_release"] == pytest.approx(0.0, abs=1e-12)
    assert not early["module_across_before_release"] and late["module_across_before_release"]
    assert early["released_at_wall"] and not late["released_at_wall"]
    assert early["assembled_before_wall"] and late["assembled_before_wall"]
    assert df["gap"].to_numpy() == pytest.approx([0.15, 0.15])
    text = summary(df)
    assert "2 whole before the wall, 1 of them not released at it" in text
    assert "a module across the line at the step before the release: 1" in text
