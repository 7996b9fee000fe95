"""Crash safety (issue 6.1): SIGKILL a training run at random moments — after a
random delay, or inside a checkpoint or result write — resume it, and get the
run that was never interrupted, byte for byte. The harness is
:mod:`rruav_bench.suite.chaos`; ``bench/kill_resume.py`` repeats it many times."""

from __future__ import annotations

import numpy as np
import pytest

from rruav_bench.suite import chaos
from rruav_bench.suite.results import RunKey
from rruav_bench.suite.runner import SuiteProfile, run

SUITE = SuiteProfile(tasks=("open",), methods=("dmaddpg",), seeds=(0,), eval_episodes=2,
                     trajectory_episodes=1, eval_num_envs=2, checkpoint_every=500).to_dict()
KEY = RunKey("smoke", "open", "dmaddpg", 0)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    root = tmp_path_factory.mktemp("reference")
    writes, seconds = chaos.count_writes(KEY, root, SUITE)
    return root, writes, seconds


def test_ten_of_ten_killed_runs_resume_to_the_uninterrupted_result(reference, tmp_path):
    root, writes, seconds = reference
    plans = chaos.plan_kills(np.random.default_rng(2026), trials=10, kills_per_trial=1, writes=writes,
                             seconds=seconds)
    trials = [chaos.trial(KEY, tmp_path / f"trial_{i}", SUITE, root, plan) for i, plan in enumerate(plans)]
    landed = [t.kills for t in trials]
    assert all(len(k) == 1 for k in landed), landed
    assert sum("write event" in k[0] for k in landed) == 5  # five inside a file write
    assert any("checkpoints/" in k[0] for k in landed)  # ... at least one of them a checkpoint's
    assert [t.problems for t in trials] == [[]] * 10
    assert all(t.finished for t in trials) and all(t.files_checked > 0 for t in trials)


def test_a_kill_planned_after_the_run_would_end_lands_before_its_last_write(reference, tmp_path):
    """The race the hold closes: a delay longer than the whole run. The run stops
    before ``run.json``, is killed there, and resumes to the uninterrupted result."""
    root, _, seconds = reference
    t = chaos.trial(KEY, tmp_path, SUITE, root, [("time", 1000.0 * seconds)])
    assert t.kills == [f"time {1000.0 * seconds:.2f} s (held before run.json)"]
    assert (t.held, t.missed, t.resumes) == (1, 0, 1)
    assert t.problems == [] and t.finished


def test_the_integrity_check_finds_a_truncated_file(reference, tmp_path):
    root, _, _ = reference
    run_dir = KEY.path(root)
    assert chaos.check_folder_integrity(run_dir)[0] == []
    copy = tmp_path / "run"
    import shutil

    shutil.copytree(run_dir, copy)
    for name in ("trajectories.npz", "checkpoints/step_3000/training.pt"):
        data = (copy / name).read_bytes()
        (copy / name).write_bytes(data[: len(data) // 2])
    problems, _ = chaos.check_folder_integrity(copy)
    assert any(p.startswith("trajectories.npz: unreadable") for p in problems), problems
    assert any("training.pt: unreadable" in p for p in problems), problems
    assert any("complete but cannot be resumed" in p for p in problems), problems


def test_a_resume_that_is_not_exact_is_caught(reference, tmp_path):
    """compare_runs is what makes the ten trials mean something: a run of another
    seed (different weights, curve and evaluation) is reported as different."""
    root, _, _ = reference
    other = RunKey("smoke", "open", "dmaddpg", 1)
    run(other, tmp_path, SuiteProfile.from_dict(SUITE))
    problems = chaos.compare_runs(other.path(tmp_path), KEY.path(root))
    assert "model/weights.pt differs from the uninterrupted run's" in problems
    assert "progress.csv differs from the uninterrupted run's" in problems
