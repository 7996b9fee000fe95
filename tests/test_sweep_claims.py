"""One process per run: the claim (rruav_bench.suite.claim), what a sweep does with a
run another process trains, and the sweep's progress line with its ETA."""

from __future__ import annotations

import io
import math
import os
import signal
import subprocess
import sys
import time

import pytest

from rruav_bench.suite.claim import CLAIM_FILE, RunBusy, claim
from rruav_bench.suite.results import RunKey
from rruav_bench.suite.runner import RESUMED, SuiteProfile, run
from rruav_bench.suite.sweep import Progress, sweep

SUITE = SuiteProfile(tasks=("open",), methods=("planner",), seeds=(0,), eval_episodes=2,
                     trajectory_episodes=0, eval_num_envs=2, checkpoint_every=1000)
KEY = RunKey("smoke", "open", "planner", 0)

HOLD = """
import sys, time
from pathlib import Path
from rruav_bench.suite.claim import claim
with claim(Path(sys.argv[1])):
    print("held", flush=True)
    time.sleep(60)
"""


def test_a_second_claim_is_refused_and_names_the_holder(tmp_path):
    with claim(tmp_path):
        assert (tmp_path / CLAIM_FILE).read_text().split()[0] == str(os.getpid())
        with pytest.raises(RunBusy, match=f"pid {os.getpid()} on .* is training this run"):
            with claim(tmp_path):
                pass
    assert not (tmp_path / CLAIM_FILE).exists()  # released and removed
    with claim(tmp_path):  # and free again
        pass


def test_a_claim_dies_with_its_process(tmp_path):
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(tmp_path)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(RunBusy):
            with claim(tmp_path):
                pass
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
    assert (tmp_path / CLAIM_FILE).exists()  # left behind by the kill, but not held
    with claim(tmp_path):
        pass


def test_a_run_another_process_trains_is_left_to_it(tmp_path):
    out = io.StringIO()
    with claim(KEY.path(tmp_path)):
        with pytest.raises(RunBusy):
            run(KEY, tmp_path, SUITE)
        result = sweep([KEY], tmp_path, SUITE, jobs=1, status_every=1e9, out=out)
    assert result.ok and not result.finished and list(result.busy) == [KEY]
    assert f"busy  {KEY}" in out.getvalue()
    assert not (KEY.path(tmp_path) / "done.json").exists()
    assert sweep([KEY], tmp_path, SUITE, jobs=1, status_every=1e9, out=out).finished[KEY]["skipped"] is False


ORPHAN = """
import dataclasses, sys
from rruav_bench.suite.results import RunKey
from rruav_bench.suite.runner import SuiteProfile, resolve_config
from rruav_bench.suite.sweep import sweep_runs
suite = SuiteProfile(tasks=("open",), methods=("dmaddpg",), seeds=(0,), eval_episodes=2,
                     trajectory_episodes=0, eval_num_envs=2, checkpoint_every=10**9)
rc = resolve_config(RunKey("smoke", "open", "dmaddpg", 0), suite)
sweep_runs([dataclasses.replace(rc, n_timesteps=10**9)], sys.argv[1], jobs=1, status_every=1e9)
"""


def _alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie nobody reaps is gone)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rpartition(")")[2].split()[0] != "Z"
    except FileNotFoundError:
        return False


def _children(pid: int) -> list[int]:
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as f:
                    if int(f.read().rpartition(")")[2].split()[1]) == pid:
                        out.append(int(entry))
            except (FileNotFoundError, ProcessLookupError):
                pass
    return out


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="reads /proc (Linux)")
def test_a_killed_sweep_takes_its_workers_with_it(tmp_path):
    # the sweep process alone gets SIGKILL (not its process group): its pool worker,
    # which trains the run and holds its claim, and the progress queue's server go too
    sweep_proc = subprocess.Popen([sys.executable, "-c", ORPHAN, str(tmp_path)],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    claim_file = RunKey("smoke", "open", "dmaddpg", 0).path(tmp_path) / CLAIM_FILE
    try:
        deadline = time.monotonic() + 120
        while not (claim_file.exists() and claim_file.read_text().strip()):
            assert time.monotonic() < deadline and sweep_proc.poll() is None, "the run never started"
            time.sleep(0.2)
        worker = int(claim_file.read_text().split()[0])
        started = _children(sweep_proc.pid)
        assert worker in started and len(started) >= 2  # the pool worker and the manager
    finally:
        sweep_proc.send_signal(signal.SIGKILL)
        sweep_proc.wait()
    deadline = time.monotonic() + 15
    while any(_alive(pid) for pid in started) and time.monotonic() < deadline:
        time.sleep(0.2)
    orphans = [pid for pid in started if _alive(pid)]
    for pid in orphans:  # not left training beside the rest of the suite
        os.kill(pid, signal.SIGKILL)
    assert not orphans
    with claim(claim_file.parent):  # free for the next sweep
        pass


class Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


KEYS = [RunKey("quick", "open", "dmaddpg", s) for s in range(3)]


def test_the_eta_before_any_step_comes_from_the_priors():
    clock = Clock()
    p = Progress(KEYS, jobs=2, priors={k: 30.0 for k in KEYS}, clock=clock)
    p.report(KEYS[0], 0.0, "started")
    assert p.eta_seconds(0.0) == pytest.approx(45.0)  # 3 runs x 30 s on 2 slots
    assert "ETA 0.8 min" in p.line()


def test_a_first_tiny_step_does_not_replace_the_prior():
    # a run that reports 0 during its demonstrations, then 1e-5 after 60 s, would be
    # extrapolated to 6e6 s (the 100 000-minute ETA a quick sweep printed)
    clock = Clock()
    p = Progress(KEYS[:1], jobs=1, priors={KEYS[0]: 1800.0}, clock=clock)
    p.report(KEYS[0], 0.0, "demonstrations: 400 planner episodes")
    clock.now = 60.0
    p.report(KEYS[0], 1e-5, "training: 26/2,600,000 steps")
    assert p.expected_total(KEYS[0], 60.0) is None
    assert p.eta_seconds(60.0) == pytest.approx(1740.0)  # the prior, less the 60 s gone
    clock.now = 120.0
    p.report(KEYS[0], 0.04, "training: 104,000/2,600,000 steps")  # past 1 % in training: its own rate
    # the rest at the training rate alone (0.04 - 1e-5 in 60 s), not at 0.04 in 120 s:
    # the demonstrations' minute is not training
    assert p.eta_seconds(120.0) == pytest.approx(0.96 * 60.0 / (0.04 - 1e-5))


def test_the_eta_without_priors_starts_once_a_training_rate_is_timed():
    clock = Clock()
    p = Progress(KEYS, jobs=2, priors={}, clock=clock)
    p.report(KEYS[0], 0.0, "training: 0/1,000 steps")
    p.report(KEYS[1], 0.0, "started")
    assert math.isnan(p.eta_seconds(0.0)) and "ETA once a run's training rate is timed" in p.line()
    clock.now = 10.0
    # 20 s a run: 10 s left of it, 10 of the second (20 - 10), 20 of the third
    p.report(KEYS[0], 0.5, "training: 500/1,000 steps")
    assert p.eta_seconds(10.0) == pytest.approx((10.0 + 10.0 + 20.0) / 2)
    clock.now = 20.0
    p.finished(KEYS[0], trained=True)
    p.finished(KEYS[1], trained=False)  # failed: its time is no evidence
    assert p.durations == [20.0]
    assert p.eta_seconds(20.0) == pytest.approx(20.0)  # the third, on one slot
    assert p.line().startswith("[2/3 runs,  67%")


def test_only_the_time_in_training_times_the_rate():
    clock = Clock()
    p = Progress(KEYS[:1], jobs=1, priors={}, clock=clock)
    for now, fraction, message in [(0.0, 0.0, "started"), (2.0, 0.0, "validation: 50 layouts, point 1/21"),
                                   (12.0, 0.0, "demonstrations: 400 planner episodes"),
                                   (100.0, 0.0, "pretraining: 2,000 updates"),
                                   (200.0, 0.0, "warm-up: random actions until 20,000 steps"),
                                   (205.0, 0.01, "warm-up: 20,000/2,000,000 steps"),  # fast: no update yet
                                   (206.0, 0.01, "training: 20,032/2,000,000 steps"),
                                   (216.0, 0.1, "validation: 50 layouts, point 2/21"),  # 0.09 in 10 s
                                   (276.0, 0.1, "checkpoint: step_200000")]:
        clock.now = now
        p.report(KEYS[0], fraction, message)
    assert "open/dmaddpg/0  10% checkpoint" in p.line()
    # 0.09 of the budget in 10 s of training: the rest, 0.9, at 0.009 per second (the
    # 276 s since the start would make it 2484 s)
    assert p.eta_seconds(276.0) == pytest.approx(0.9 / 0.009)
    clock.now = 300.0  # the checkpoint took 24 s: not training either
    p.report(KEYS[0], 0.1, "training: 200,000/2,000,000 steps")
    clock.now = 310.0
    p.report(KEYS[0], 0.19, "training: 380,000/2,000,000 steps")
    assert p.eta_seconds(310.0) == pytest.approx(0.81 / (0.18 / 20.0))
    assert "open/dmaddpg/0  19%" in p.line() and "training" not in p.line()


def test_thirty_seconds_of_training_time_the_rate_too():
    clock = Clock()
    p = Progress(KEYS[:1], jobs=1, priors={}, clock=clock)
    p.report(KEYS[0], 0.0, "training: 0/10,000,000 steps")
    clock.now = 29.0
    p.report(KEYS[0], 0.002, "training: 20,000/10,000,000 steps")
    assert math.isnan(p.eta_seconds(29.0))  # under 1 % and under 30 s
    clock.now = 30.0
    p.report(KEYS[0], 0.002, "training: 20,000/10,000,000 steps")
    assert p.eta_seconds(30.0) == pytest.approx(0.998 * 30.0 / 0.002)


def test_a_resumed_run_is_timed_from_where_it_resumed():
    clock = Clock()
    p = Progress(KEYS[:1], jobs=1, priors={}, clock=clock)
    p.report(KEYS[0], 0.0, "started")  # every worker's first report, before it finds a checkpoint
    clock.now = 3.0  # loading the checkpoint
    p.report(KEYS[0], 0.5, f"{RESUMED} 500")
    clock.now = 4.0
    p.report(KEYS[0], 0.5, "training: 500/1,000 steps")
    clock.now = 14.0
    p.report(KEYS[0], 0.75, "training: 750/1,000 steps")
    # the half restored from the checkpoint is not counted as done in 3 s (the ETA a
    # resumed quick run printed: 2.8 min where 25 were left)
    assert p.expected_total(KEYS[0], 14.0) == pytest.approx(11.0 + 10.0)  # 11 s here, 10 s of training left
    assert p.eta_seconds(14.0) == pytest.approx(10.0)


def test_a_late_report_of_a_finished_run_is_dropped():
    p = Progress(KEYS[:1], jobs=1, priors={}, clock=time.perf_counter)
    p.finished(KEYS[0], trained=False)
    p.report(KEYS[0], 0.9, "late")
    assert not p.running and p.share() == 1.0
