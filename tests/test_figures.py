"""Figures and the GIF replay on a small synthetic results folder written per docs/results.md."""

from __future__ import annotations

import json
import warnings

import matplotlib.image as mpimg
import numpy as np
import pandas as pd
import pytest
from PIL import Image

from rruav_bench.plots.figures import (
    FIG6_EVENTS,
    comparison,
    comparison_panels,
    detect_events,
    fig5_reward_curves,
    fig6_events,
    fig6_trajectories,
    make_figures,
    seed_band,
    smooth,
)
from rruav_bench.plots.replay import frame_steps, replay_gif
from rruav_bench.plots.sample_efficiency import sample_efficiency, seed_matrix, validation_curves
from rruav_bench.sim import metric_names, task_config
from rruav_bench.sim.formation import slot_offsets
from rruav_bench.suite.results import RunKey
from tests.run_folders import episodes_frame
from tests.run_folders import write_run as write_finished

PROFILE, TASK, N, K, T = "smoke", "gate", 5, 12, 60
METHODS, SEEDS, EPISODES = ("dmaddpg", "maddpg", "planner"), (0, 1), 30
DPI = 30
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
# Episode 0: aux i docks at step 4 + 2i (full assembly at 10), aux 2 leaves at 25 and docks
# again at 33; it runs 50 steps. Episode 1: aux 3 never docks; it runs 45 steps.
ASSEMBLED, SPLIT, REASSEMBLED, LENGTH0, LENGTH1 = 10, 25, 33, 50, 45


def hand_slots() -> np.ndarray:
    """``(2, T+1, N-1)`` slot_of of the two hand-made episodes."""
    slots = np.full((2, T + 1, N - 1), -1, dtype=np.int8)
    for i in range(N - 1):
        slots[0, 4 + 2 * i:, i] = i
        if i < N - 2:
            slots[1, 4 + 2 * i:, i] = i
    slots[0, SPLIT:REASSEMBLED, 2] = -1
    slots[0, LENGTH0 + 1:] = slots[0, LENGTH0]
    slots[1, LENGTH1 + 1:] = slots[1, LENGTH1]
    return slots


def trajectories(cfg) -> dict[str, np.ndarray]:
    """Two episodes consistent with :func:`hand_slots` (docked aux sit on their slots)."""
    slots, lengths = hand_slots(), np.array([LENGTH0, LENGTH1])
    t = np.minimum(np.arange(T + 1)[None, :], lengths[:, None]) / T
    pos = np.zeros((2, T + 1, N, 2), dtype=np.float32)
    pos[:, :, 0, 0], pos[:, :, 0, 1] = -0.8 + 1.6 * t, 0.1 * np.sin(6 * t)
    offsets = slot_offsets(cfg.formation, cfg.module_radius)
    for i in range(N - 1):
        start = np.array([-0.9 + 0.1 * i, -0.7 + 0.35 * i])
        free = start + np.stack([0.3 * t, 0.1 * t], axis=-1)
        docked = pos[:, :, 0] + offsets[i]
        pos[:, :, i + 1] = np.where((slots[..., i] >= 0)[..., None], docked, free)
    obstacles = np.stack([np.zeros(K), np.linspace(-0.9, 0.9, K)], axis=-1)
    return {
        "layout_seed": np.array([1000, 1001], dtype=np.int64),
        "length": lengths.astype(np.int64),
        "pos": pos,
        "slot_of": slots,
        "actions": np.zeros((2, T, N, 2), dtype=np.float32),
        "rewards": np.zeros((2, T, N), dtype=np.float32),
        "obstacles": np.broadcast_to(obstacles, (2, K, 2)).astype(np.float32),
        "goal": np.array([[0.8, 0.0], [0.8, 0.1]], dtype=np.float32),
    }


def metrics_frame(rows: int, rng: np.random.Generator) -> pd.DataFrame:
    names = metric_names(N)
    data = pd.DataFrame(rng.random((rows, len(names))), columns=names)
    data["return_leader"] += np.linspace(-5, 0, rows)
    agents = [c for c in names if c.startswith("return_")]
    data["return"] = data[agents].mean(axis=1)
    return data


def write_run(root, key: RunKey, cfg, learned: bool, rng: np.random.Generator) -> None:
    run = key.path(root)
    run.mkdir(parents=True)
    config = {
        "format": "rruav-bench/run/1", "profile": key.profile, "task": key.task,
        "method": key.method, "seed": key.seed, "n_timesteps": 1000 * learned, "method_config": {},
        "sim_config": cfg.to_dict(),
        "eval": {"episodes": 4, "layout_seeds": [1000, 1001, 1002, 1003], "trajectory_episodes": 2,
                 "num_envs": 4},
        "checkpoint_every": 0, "provenance": {"package": "0.1.0"},
    }
    (run / "config.json").write_text(json.dumps(config))
    rows = EPISODES + 3 * key.seed if learned else 0
    prog = metrics_frame(rows, rng)
    prog.insert(0, "timesteps", (np.arange(rows) + 1) * T)
    prog.insert(0, "episode", np.arange(rows))
    prog.to_csv(run / "progress.csv", index=False)
    metrics_frame(4, rng).assign(layout_seed=[1000, 1001, 1002, 1003]).to_csv(run / "eval.csv", index=False)
    if learned:  # the held-out learning curve: 2 validation layouts at 0, 500 and 1000 transitions
        curve = metrics_frame(6, rng).assign(transitions=np.repeat([0, 500, 1000], 2),
                                             layout_seed=np.tile([2**32, 2**32 + 1], 3))
        curve.to_csv(run / "validation.csv", index=False)
    np.savez(run / "trajectories.npz", **trajectories(cfg))
    (run / "run.json").write_text(json.dumps({"wall_time_s": 1.0}))


def write_summary(root, rates: bool = True) -> None:
    metrics = ["success", "obstacle_collisions", "module_collisions", "formation_ratio"]
    metrics += ["obstacle_collision_rate", "module_collision_rate"] if rates else []
    rows = [{"profile": PROFILE, "task": TASK, "method": m, "metric": x, "n_seeds": len(SEEDS),
             "mean": 0.5, "iqm": 0.5, "ci_low": 0.4, "ci_high": 0.7} for m in METHODS for x in metrics]
    pd.DataFrame(rows).to_csv(root / PROFILE / "summary.csv", index=False)


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    root = tmp_path_factory.mktemp("results")
    cfg = task_config(TASK, max_steps=T)
    rng = np.random.default_rng(0)
    for method in METHODS:
        for seed in SEEDS:
            write_run(root, RunKey(PROFILE, TASK, method, seed), cfg, method != "planner", rng)
    write_summary(root)
    return root


def assert_png(path) -> None:
    assert path.is_file() and path.read_bytes()[:8] == PNG_SIGNATURE
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[0] > 10 and img.shape[1] > 10 and img.shape[2] in (3, 4)


def assert_no_temp(folder) -> None:
    assert not [p.name for p in folder.iterdir() if p.name.startswith(".")]


# --- pure parts ------------------------------------------------------------------------------
def test_fig6_events_exact_steps():
    slots = hand_slots()
    assert fig6_events(slots[0], LENGTH0) == {"start": 0, "assembled": ASSEMBLED, "split": SPLIT,
                                              "reassembled": REASSEMBLED}
    assert list(detect_events(slots[0], LENGTH0)) == list(FIG6_EVENTS)


def test_fig6_events_fallback():
    slots = hand_slots()
    assert detect_events(slots[1], LENGTH1) == {"start": 0, "assembled": None, "split": None,
                                                "reassembled": None}
    # the paper's times, clipped to the episode length
    assert fig6_events(slots[1], LENGTH1) == {"start": 0, "assembled": 45, "split": 45, "reassembled": 45}
    long = np.full((201, N - 1), -1, dtype=np.int8)
    assert fig6_events(long, 200) == {"start": 0, "assembled": 50, "split": 90, "reassembled": 140}
    # assembled and never split again: only the missing events fall back
    long[7:] = 0
    assert detect_events(long, 200) == {"start": 0, "assembled": 7, "split": None, "reassembled": None}
    assert fig6_events(long, 200) == {"start": 0, "assembled": 7, "split": 90, "reassembled": 140}
    # the split is cut off by the end of the episode: steps after `length` are not searched
    assert detect_events(slots[0], SPLIT - 1)["split"] is None


def test_smooth_and_band():
    y = np.array([[1.0, 3.0, 5.0, 7.0]])
    np.testing.assert_allclose(smooth(y, 2), [[1.0, 2.0, 4.0, 6.0]])
    np.testing.assert_allclose(smooth(y, 1), y)
    two = np.array([[0.0, 2.0], [2.0, 6.0]])
    mean, low, high, label = seed_band(two)
    np.testing.assert_allclose([mean, low, high], [[1, 4], [0, 2], [2, 6]])
    assert "min/max" in label
    three = np.array([[0.0], [1.0], [2.0]])
    mean, low, high, label = seed_band(three)
    np.testing.assert_allclose([low[0], high[0]], [1 - 1.96 / np.sqrt(3), 1 + 1.96 / np.sqrt(3)])
    assert "1.96" in label


def test_comparison_panels_fallback():
    rates = comparison_panels(["success", "obstacle_collision_rate", "module_collision_rate"])
    assert [m for m, _ in rates] == ["success", "obstacle_collision_rate", "module_collision_rate",
                                     "formation_ratio"]
    deep = comparison_panels(["success", "obstacle_collision_rate", "module_collision_rate",
                              "module_contact_steps"])
    assert [m for m, _ in deep][2] == "module_contact_steps"  # depth over the any-overlap rate
    steps = comparison_panels(["success", "obstacle_collisions"])
    assert [m for m, _ in steps][1:3] == ["obstacle_collisions", "module_collisions"]
    assert "steps" in steps[1][1]


def test_frame_steps():
    assert frame_steps(6, 2) == [0, 2, 4, 6]
    assert frame_steps(7, 3) == [0, 3, 6, 7]
    assert frame_steps(0, 2) == [0]


# --- figures ---------------------------------------------------------------------------------
def test_fig5(results, tmp_path):
    paths = fig5_reward_curves(results, PROFILE, tmp_path, dpi=DPI)
    assert [p.name for p in paths] == ["fig5_reward_curves.png", "fig5_reward_curves_methods.png"]
    for p in paths:
        assert_png(p)
    assert_no_temp(tmp_path)


def test_fig6(results, tmp_path):
    paths = fig6_trajectories(results, PROFILE, tmp_path, dpi=DPI)
    assert sorted(p.name for p in paths) == ["fig6_trajectories.png", "fig6_trajectories_maddpg.png",
                                             "fig6_trajectories_planner.png"]
    for p in paths:
        assert_png(p)
    assert_no_temp(tmp_path)


def test_comparison(results, tmp_path):
    assert_png(comparison(results, PROFILE, tmp_path, dpi=DPI))


def test_comparison_step_counts(results, tmp_path):
    root = tmp_path / "res"
    (root / PROFILE).mkdir(parents=True)
    write_summary(root, rates=False)
    assert_png(comparison(root, PROFILE, tmp_path, dpi=DPI))


def test_make_figures(results, tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a full folder: nothing skipped
        paths = make_figures(results, PROFILE, tmp_path / "figs", dpi=DPI)
    assert sorted(p.name for p in paths) == sorted(
        ["fig5_reward_curves.png", "fig5_reward_curves_methods.png", "fig6_trajectories.png",
         "fig6_trajectories_maddpg.png", "fig6_trajectories_planner.png", "comparison.png",
         "sample_efficiency.png"])
    assert_no_temp(tmp_path / "figs")


def test_make_figures_draws_what_it_can(tmp_path):
    """Only planner runs and no summary.csv: fig6 alone, the rest skipped with warnings."""
    root, cfg = tmp_path / "res", task_config(TASK, max_steps=T)
    write_run(root, RunKey(PROFILE, TASK, "planner", 0), cfg, False, np.random.default_rng(1))
    with pytest.raises(ValueError, match="no finished dmaddpg runs"):
        fig5_reward_curves(root, PROFILE, tmp_path / "figs", dpi=DPI)
    with pytest.warns(UserWarning) as caught:
        paths = make_figures(root, PROFILE, tmp_path / "figs", dpi=DPI)
    assert [p.name for p in paths] == ["fig6_trajectories_planner.png"]
    text = " ".join(str(w.message) for w in caught)
    assert "dmaddpg" in text and "summary.csv" in text and "validation.csv" in text


# --- errors ----------------------------------------------------------------------------------
def test_missing_folder_errors(tmp_path):
    for draw in (fig5_reward_curves, fig6_trajectories, make_figures):
        with pytest.raises(ValueError, match=r"nowhere.*no finished runs.*rruav-bench reproduce"):
            draw(tmp_path / "nowhere", PROFILE, tmp_path, dpi=DPI)
    with pytest.raises(ValueError, match=r"summary\.csv: missing"):
        comparison(tmp_path / "nowhere", PROFILE, tmp_path, dpi=DPI)
    with pytest.raises(ValueError, match="no such run folder"):
        replay_gif(tmp_path / "nowhere", tmp_path / "x.gif")
    assert not list(tmp_path.glob("*.png"))


def test_one_line_error(tmp_path):
    with pytest.raises(ValueError) as err:
        make_figures(tmp_path / "nowhere", PROFILE, tmp_path)
    assert "\n" not in str(err.value)


# --- replay ----------------------------------------------------------------------------------
def test_replay_gif(results, tmp_path):
    run = RunKey(PROFILE, TASK, "dmaddpg", 0).path(results)
    out = replay_gif(run, tmp_path / "replay.gif", episode=0, fps=10, stride=8, dpi=DPI)
    assert out.read_bytes()[:6] in (b"GIF87a", b"GIF89a")
    with Image.open(out) as img:
        assert img.format == "GIF" and img.n_frames == len(frame_steps(LENGTH0, 8)) == 8
    assert_no_temp(tmp_path)


def test_replay_gif_episode_out_of_range(results, tmp_path):
    run = RunKey(PROFILE, TASK, "dmaddpg", 0).path(results)
    with pytest.raises(ValueError, match=r"trajectories\.npz: episode 2 out of range.*2 episode"):
        replay_gif(run, tmp_path / "replay.gif", episode=2)
    with pytest.raises(ValueError, match="out of range"):
        replay_gif(run, tmp_path / "replay.gif", episode=-1)
    assert not list(tmp_path.iterdir())



def test_sample_efficiency_curves_are_the_validation_means(tmp_path):
    def curve(successes: dict[int, list[int]]) -> pd.DataFrame:
        return pd.concat([episodes_frame([2**32, 2**32 + 1], success=s).assign(transitions=t)
                          for t, s in successes.items()], ignore_index=True)

    final = episodes_frame([7], success=[1])
    planner = RunKey("p", "gate", "planner", 0)
    write_finished(tmp_path / "none", planner, final, n_timesteps=0)  # no run with a curve
    with pytest.raises(ValueError, match=r"no run has a validation\.csv"):
        validation_curves(tmp_path / "none", "p")
    write_finished(tmp_path, RunKey("p", "gate", "dmaddpg", 0), final,
                   validation=curve({0: [0, 0], 100: [1, 0], 200: [1, 1]}))
    write_finished(tmp_path, RunKey("p", "gate", "dmaddpg", 1), final,
                   validation=curve({0: [0, 0], 100: [0, 0]}))  # still training: two points so far
    write_finished(tmp_path, planner, final, n_timesteps=0)
    curves = validation_curves(tmp_path, "p")
    assert curves[["seed", "transitions", "success", "layouts"]].values.tolist() == [
        [0, 0, 0.0, 2], [0, 100, 0.5, 2], [0, 200, 1.0, 2], [1, 0, 0.0, 2], [1, 100, 0.0, 2]]
    x, values = seed_matrix(curves)
    assert x.tolist() == [0, 100] and values.tolist() == [[0.0, 0.5], [0.0, 0.0]]
    path = sample_efficiency(tmp_path, "p", tmp_path / "figs", dpi=40)
    assert path.name == "sample_efficiency.png" and path.read_bytes()[:4] == b"\x89PNG"
