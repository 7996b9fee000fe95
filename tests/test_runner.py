"""The runner: one run's folder, skipping, refusing, resuming; the sweep; the statistics."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from types import SimpleNamespace

import numba
import numpy as np
import pandas as pd
import pytest

from rruav_bench.sim import heldout_seeds
from rruav_bench.sim.metrics import metric_names
from rruav_bench.suite.results import RunKey, find_runs, read_config, read_progress, read_trajectories
from rruav_bench.suite.runner import CHECKPOINTS, TIMING_FILE, SuiteProfile, load_suite, reevaluate, run
from rruav_bench.suite.stats import summarize
from rruav_bench.suite.sweep import sweep

SUITE = SuiteProfile(tasks=("open",), methods=("dmaddpg", "planner"), seeds=(0,), eval_episodes=3,
                     trajectory_episodes=1, eval_num_envs=2, checkpoint_every=1000)


class Interrupt(Exception):
    pass


def test_a_run_writes_its_folder(tmp_path):
    key = RunKey("smoke", "open", "dmaddpg", 0)
    done = run(key, tmp_path, SUITE)
    folder = key.path(tmp_path)
    assert done["skipped"] is False and done["finished"] is True
    cfg = read_config(folder)
    # the threads it computed with: the learner's torch_threads, the simulator's numba count
    threads = {"torch": cfg["method_config"]["torch_threads"], "numba": numba.get_num_threads()}
    assert done["threads"] == threads
    assert (cfg["task"], cfg["method"], cfg["seed"], cfg["n_timesteps"]) == ("open", "dmaddpg", 0, 3000)
    assert cfg["sim_config"]["leader_switch"] is True and cfg["method_config"]["hidden"] == [32, 32]
    assert cfg["eval"]["layout_seeds"] == heldout_seeds("open", 3).tolist()
    assert set(cfg["provenance"]) >= {"rruav_bench", "git_commit", "torch"}
    ev = pd.read_csv(folder / "eval.csv")
    assert ev["layout_seed"].tolist() == cfg["eval"]["layout_seeds"]
    assert list(ev.columns) == ["layout_seed", *metric_names(5), "split_rejoin"]
    progress = read_progress(folder)
    assert list(progress.columns) == ["episode", "timesteps", *metric_names(5)]
    # 3000 transitions of 8 envs x 250 steps: 8 episodes finished
    assert progress["episode"].tolist() == list(range(8))
    traj = read_trajectories(folder)
    assert traj["pos"].shape == (1, 251, 5, 2) and traj["slot_of"].shape == (1, 251, 4)
    assert traj["actions"].shape == (1, 250, 5, 2) and traj["obstacles"].shape == (1, 0, 2)
    assert traj["layout_seed"].tolist() == cfg["eval"]["layout_seeds"][:1]
    # the recorded episode is the one eval.csv scored: the same undiscounted returns
    np.testing.assert_allclose(traj["rewards"][0].sum(0)[0], ev.loc[0, "return_leader"], rtol=1e-5)
    assert (folder / "model" / "weights.pt").is_file()
    final = folder / CHECKPOINTS / "step_3000"  # the last checkpoint stays, without the buffer
    assert [p.name for p in (folder / CHECKPOINTS).iterdir()] == ["step_3000"]
    assert (final / "complete").is_file() and not (final / "buffer.npz").exists()
    assert find_runs(tmp_path, "smoke") == [key]
    # scored again from its saved model: the same files, the training record kept
    scored = (folder / "eval.csv").read_bytes()
    (folder / "eval.csv").write_text("layout_seed\n")
    again = reevaluate(folder)
    assert (folder / "eval.csv").read_bytes() == scored
    assert again["train_seconds"] == done["train_seconds"] and again["headline"] == done["headline"]
    assert json.loads((folder / "run.json").read_text())["evaluated_again"]["seconds"] > 0


def test_only_a_finished_run_is_scored_again(tmp_path):
    with pytest.raises(ValueError, match="not a finished run"):
        reevaluate(tmp_path)


def test_finished_run_is_skipped_and_another_configuration_refused(tmp_path):
    key = RunKey("smoke", "open", "planner", 0)
    run(key, tmp_path, SUITE)
    before = {p.name: p.read_bytes() for p in key.path(tmp_path).iterdir()}
    assert run(key, tmp_path, SUITE)["skipped"] is True
    other = SuiteProfile(**{**SUITE.to_dict(), "eval_episodes": 4})
    with pytest.raises(ValueError, match=r"different configuration \(eval.episodes: 3 there, 4 now\)"):
        run(key, tmp_path, other)
    assert {p.name: p.read_bytes() for p in key.path(tmp_path).iterdir()} == before


def cut_after_first_checkpoint(key: RunKey, root: Path) -> None:
    """Run ``key`` and interrupt it as soon as its first checkpoint is complete."""

    def stop_after_first_checkpoint(fraction, message):
        if list((key.path(root) / CHECKPOINTS).glob("step_*/complete")):
            raise Interrupt

    with pytest.raises(Interrupt):
        run(key, root, SUITE, report=stop_after_first_checkpoint)


def test_interrupted_run_resumes_from_its_last_checkpoint(tmp_path):
    key = RunKey("smoke", "open", "dmaddpg", 0)
    cut_after_first_checkpoint(key, tmp_path)
    folder = key.path(tmp_path)
    ckpts = list((folder / CHECKPOINTS).glob("step_*"))
    assert [p.name for p in ckpts] == ["step_1000"] and not (folder / "run.json").exists()
    timing = ckpts[0] / TIMING_FILE
    spent = json.loads(timing.read_text())
    assert spent["seconds"] > 0 and spent["cpu_seconds"] > 0
    # as if the first process had run for long, on more than one core
    timing.write_text(json.dumps({"seconds": 5000.0, "cpu_seconds": 9000.0}))
    messages: list[str] = []
    done = run(key, tmp_path, SUITE, report=lambda f, m: messages.append(m))
    assert messages[0] == "resumed at 1,000" and done["finished"]
    # the run's seconds count both processes: 5000 s before the resume, a few after
    assert done["resumed_at"] == 1000 and 5000.0 < done["train_seconds"] <= done["wall_seconds"] < 5600.0
    assert 9000.0 < done["cpu_seconds"] < 9600.0  # its CPU seconds too
    # exactly the run that was never interrupted: same curve, same weights, same evaluation
    whole = key.path(tmp_path / "whole")
    assert run(key, tmp_path / "whole", SUITE)["resumed_at"] is None
    for name in ("progress.csv", "eval.csv", "trajectories.npz"):
        assert (folder / name).read_bytes() == (whole / name).read_bytes(), name
    assert_same_weights(folder / "model", whole / "model")


def test_a_checkpoint_without_cpu_seconds_leaves_the_runs_cpu_time_unknown(tmp_path):
    # a checkpoint written before timing.json held cpu_seconds: the wall seconds still add up,
    # the CPU seconds of the process before the resume are unknown, so the run's are too
    key = RunKey("smoke", "open", "dmaddpg", 0)
    cut_after_first_checkpoint(key, tmp_path)
    (timing,) = (key.path(tmp_path) / CHECKPOINTS).glob(f"step_*/{TIMING_FILE}")
    timing.write_text(json.dumps({"seconds": 100.0}))
    done = run(key, tmp_path, SUITE)
    assert done["cpu_seconds"] is None and 100.0 < done["wall_seconds"]
    assert json.loads((key.path(tmp_path) / "run.json").read_text())["cpu_seconds"] is None
    fresh = run(key, tmp_path / "fresh", SUITE)  # a run from zero knows its CPU time
    assert 0.0 < fresh["cpu_seconds"]


def test_a_kill_inside_the_last_discard_leaves_nothing_behind(tmp_path):
    # killed after the last checkpoint was complete, while the one before it was being deleted:
    # the resume has no checkpoint left to write, and still deletes the half-deleted folder
    key = RunKey("smoke", "open", "dmaddpg", 0)
    last = key.path(tmp_path) / CHECKPOINTS / "step_3000"

    def stop_after_last_checkpoint(fraction, message):
        if (last / "complete").is_file():
            raise Interrupt

    with pytest.raises(Interrupt):
        run(key, tmp_path, SUITE, report=stop_after_last_checkpoint)
    half_deleted = last.with_name(".discard-step_2000")
    half_deleted.mkdir()
    (half_deleted / "actor_0.pt").write_bytes(b"part")
    messages: list[str] = []
    assert run(key, tmp_path, SUITE, report=lambda f, m: messages.append(m))["finished"]
    assert messages[0] == "resumed at 3,000"
    assert [p.name for p in last.parent.iterdir()] == ["step_3000"]


class FakeClock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def test_the_eta_comes_from_the_training_rate_alone():
    """The issue's run: nothing while the demonstrations were collected and the actors
    pretrained, then "ETA 176196.0 min" from its first report. Here each phase is named
    as it begins, and the ETA is the budget left at the rate of the training phase alone,
    printed once that rate is timed over 1 % of the budget or 30 s."""
    from rruav_bench.suite.runner import ETA_MIN_SECONDS, Ticker, phase_of

    clock, model, seen = FakeClock(), SimpleNamespace(num_timesteps=0), []
    ticker = Ticker(model, 2_600_000, lambda f, m: seen.append((clock.now, f, m)), every=5.0, clock=clock)

    def steps(n: int, per_second: float, every: float = 1.0) -> None:  # the learner's steps
        for _ in range(int(n / (per_second * every))):
            clock.now += every
            model.num_timesteps += int(per_second * every)
            ticker.tick()

    ticker.enter("validation", "50 held-out validation layouts, point 1/21")
    clock.now += 20.0
    ticker.enter("demonstrations", "400 planner episodes")
    clock.now += 600.0
    ticker.enter("pretraining", "2,000 updates on the demonstrations alone")
    clock.now += 300.0
    ticker.enter("warm-up", "random actions until 20,000 steps, no updates before")
    steps(20_000, per_second=4000.0)  # no update: fast steps, 5 s
    ticker.enter("training")
    steps(20_000, per_second=2000.0)  # 10 s of training: not yet 1 % of the budget (26,000) nor 30 s
    ticker.pause()
    ticker.enter("validation", "50 held-out validation layouts, point 2/21")
    clock.now += 90.0
    ticker.enter("checkpoint", "step_30000")
    clock.now += 40.0
    ticker.enter("training")
    steps(20_000, per_second=2000.0)
    messages = [m for _, _, m in seen]
    assert [phase_of(m) for m in messages[:5]] == ["validation", "demonstrations", "pretraining", "warm-up",
                                                   "warm-up"]
    assert messages[0] == "validation: 50 held-out validation layouts, point 1/21"
    assert messages[1] == "demonstrations: 400 planner episodes"
    assert all(phase_of(m) is not None for m in messages)
    training = [(t, m) for t, _, m in seen if m.startswith("training:")]
    timed = [(t, m) for t, m in training if "ETA" in m and "after" not in m]
    assert timed, messages
    first_at, first = timed[0]
    # the first ETA: 30,000 training steps (past 1 %) timed over their 15 s, 5 s into the second
    # span; never from the 1,000 s of validation, demonstrations, pretraining, warm-up and
    # checkpoint before it, nor from the 20,000 fast steps of the warm-up
    assert first_at == pytest.approx(20 + 600 + 300 + 5 + 10 + 90 + 40 + 5)
    assert "50,000/2,600,000 steps" in first and "2,000 steps/s" in first
    assert f"ETA {(2_600_000 - 50_000) / 2000 / 60:.1f} min of training" in first
    before = [m for t, m in training if t < first_at]
    assert before and all("timing the training rate" in m for m in before)
    assert not any("min of training" in m for m in messages if m.startswith("warm-up"))
    last = training[-1][1]
    assert "60,000/2,600,000 steps" in last and f"{(2_600_000 - 60_000) / 2000 / 60:.1f} min" in last
    assert ETA_MIN_SECONDS == 30.0


def test_thirty_seconds_of_training_are_enough_for_an_eta():
    from rruav_bench.suite.runner import Ticker

    clock, model, seen = FakeClock(), SimpleNamespace(num_timesteps=0), []
    ticker = Ticker(model, 10_000_000, lambda f, m: seen.append(m), every=5.0, clock=clock)
    ticker.enter("training")
    for _ in range(6):  # 100 steps/s: 3,000 steps in 30 s, far from 1 % (100,000)
        clock.now += 5.0
        model.num_timesteps += 500
        ticker.tick()
    assert "timing the training rate" in seen[-2] and "100 steps/s" in seen[-1]


@pytest.mark.parametrize("method", ["dmaddpg", "iddpg"])
def test_each_phase_is_reported_as_it_begins(tmp_path, method):
    from rruav_bench.suite.runconfig import Overrides
    from rruav_bench.suite.runner import phase_of, resolve_config, run_config

    suite = SuiteProfile(tasks=("open",), methods=(method,), eval_episodes=2, trajectory_episodes=0,
                         eval_num_envs=2, validation_episodes=1, validation_every=1000, checkpoint_every=1000)
    demos = {"demo_episodes": 4, **({"demo_pretrain_updates": 3} if method == "dmaddpg" else {})}
    rc = Overrides(demos).apply(resolve_config(RunKey("smoke", "open", method, 0), suite))
    seen: list[tuple[float, str]] = []
    assert run_config(rc, tmp_path, report=lambda f, m: seen.append((f, m)))["finished"]
    phases = [phase_of(m) for _, m in seen]
    assert None not in phases, seen
    order = [p for i, p in enumerate(phases) if i == 0 or p != phases[i - 1]]
    learner = ["demonstrations", "pretraining"] if method == "dmaddpg" else ["demonstrations"]
    assert order[: len(learner) + 3] == ["validation", *learner, "warm-up", "training"]
    assert order[-3:] == ["validation", "checkpoint", "evaluation"]
    assert {"validation", "checkpoint"} <= set(order[len(learner) + 3:])
    assert seen[-1] == (1.0, "evaluation: 2 held-out layouts")
    fractions = [f for f, _ in seen]
    assert fractions == sorted(fractions)


def test_the_sweeps_workers_report_the_phases_too():
    import queue
    import tempfile

    import torch

    from rruav_bench.suite.runconfig import Overrides
    from rruav_bench.suite.runner import phase_of, resolve_config
    from rruav_bench.suite.sweep import run_worker

    rc = Overrides({"demo_episodes": 2}).apply(resolve_config(RunKey("smoke", "open", "dmaddpg", 0), SUITE))
    updates: queue.Queue = queue.Queue()
    threads = torch.get_num_threads()
    try:
        with tempfile.TemporaryDirectory() as root:
            assert run_worker(rc, root, updates)["finished"]
    finally:
        torch.set_num_threads(threads)
    items = [updates.get_nowait() for _ in range(updates.qsize())]
    assert {key for key, _, _ in items} == {rc.key}
    assert items[0][2] == "started"
    phases = {phase_of(m) for _, _, m in items[1:]}
    assert phases >= {"demonstrations", "warm-up", "training", "checkpoint", "evaluation"}


def assert_same_weights(a, b):
    import torch

    wa, wb = (torch.load(p / "weights.pt", weights_only=True) for p in (a, b))
    flat = [(k, n) for k in wa for n in (wa[k] if isinstance(wa[k], dict) else {k: wa[k]})]
    for k, n in flat:
        x = wa[k][n] if isinstance(wa[k], dict) else wa[k]
        y = wb[k][n] if isinstance(wb[k], dict) else wb[k]
        assert torch.equal(x, y), (k, n)


def test_same_run_twice_and_across_jobs_gives_identical_eval(tmp_path):
    keys = SUITE.keys("smoke")
    a = sweep(keys, tmp_path / "a", SUITE, jobs=1, status_every=1e9)
    b = sweep(keys, tmp_path / "b", SUITE, jobs=2, status_every=1e9)
    assert a.ok and b.ok and set(a.finished) == set(keys)
    for key in keys:
        assert (key.path(tmp_path / "a") / "eval.csv").read_bytes() == \
            (key.path(tmp_path / "b") / "eval.csv").read_bytes()
    summary = summarize(tmp_path / "a", "smoke")
    assert set(summary["method"]) == {"dmaddpg", "planner"}
    row = summary.query("method == 'planner' and metric == 'success'").iloc[0]
    ev = pd.read_csv(RunKey("smoke", "open", "planner", 0).path(tmp_path / "a") / "eval.csv")
    assert row["mean"] == ev["success"].mean() and row["n_seeds"] == 1


def test_workers_share_the_cores_out_for_the_simulator(monkeypatch):
    from rruav_bench.suite import sweep as sweep_mod

    cap = numba.config.NUMBA_NUM_THREADS
    assert sweep_mod.worker_threads(1, cores=2) == min(cap, 2)
    assert sweep_mod.worker_threads(2, cores=2) == 1
    assert sweep_mod.worker_threads(4, cores=2) == 1  # never 0
    assert sweep_mod.worker_threads(2, cores=1024) == cap  # never above numba's own cap
    # the worker sets it before its run starts
    monkeypatch.setattr(sweep_mod, "run_config", lambda *a, **k: {"threads": numba.get_num_threads()})
    before = numba.get_num_threads()
    try:
        rc = SimpleNamespace(key="quick/gate/dmaddpg/seed_0")
        assert sweep_mod.run_worker(rc, "", _NoQueue(), None, numba_threads=1) == {"threads": 1}
    finally:
        numba.set_num_threads(before)


class _NoQueue:
    def put(self, item: object) -> None:
        pass


def test_a_failing_run_is_reported_and_the_others_finish(tmp_path):
    keys = SUITE.keys("smoke")
    bad = keys[0].path(tmp_path)
    bad.mkdir(parents=True)
    (bad / "config.json").write_text("{not json")
    result = sweep(keys[1:], tmp_path, SUITE, jobs=1, status_every=1e9)
    assert result.ok
    with pytest.raises(ValueError, match="not valid JSON"):
        sweep(keys, tmp_path, SUITE, jobs=1, status_every=1e9)


def test_suite_profiles_load_and_bad_ones_are_refused(tmp_path):
    for name in ("smoke", "quick", "paper"):
        suite = load_suite(name)
        assert len(suite.keys(name)) == len(suite.tasks) * len(suite.methods) * len(suite.seeds)
    assert load_suite("quick").eval_episodes >= 100 and len(load_suite("quick").seeds) >= 3
    with pytest.raises(ValueError, match="unknown profile 'fast'"):
        load_suite("fast")
    with pytest.raises(ValueError, match=r"SuiteProfile\.tasks"):
        SuiteProfile(tasks=("moon",))
    with pytest.raises(ValueError, match="unknown key"):
        SuiteProfile.from_dict({"task": ["gate"]})
    (tmp_path / "suite.yaml").write_text("smoke:\n  seeds: [0, 0]\n")
    with pytest.raises(ValueError, match=r"SuiteProfile\.seeds"):
        load_suite("smoke", baselines=tmp_path)
    assert json.loads(json.dumps(SUITE.to_dict()))["tasks"] == ["open"]


def test_convergence_episode_by_hand():
    from rruav_bench.suite.stats import convergence_episode

    assert convergence_episode(np.array([0.0, 0, 0, 10, 10]), window=1) == 3
    assert convergence_episode(np.array([-10.0, -6, -2, -1, -1]), share=0.5, window=1) == 2  # -5.5
    assert np.isnan(convergence_episode(np.array([5.0, 4, 3])))  # never improves
    assert convergence_episode(np.array([0.0, 10, 0, 10]), window=2) == 1  # smoothed 0, 5, 5, 5


def test_estimate_is_a_positive_training_time():
    from rruav_bench.suite.runner import estimate_seconds

    assert estimate_seconds(RunKey("smoke", "open", "planner", 0)) == 0.0
    seconds = estimate_seconds(RunKey("smoke", "open", "dmaddpg", 0), probe_seconds=0.2)
    assert 0 < seconds < 600 and np.isfinite(seconds)


def test_the_estimate_probes_on_the_workers_torch_threads(monkeypatch):
    import torch

    from rruav_bench.suite import runner

    seen, learn = [], runner.learn_until

    def spy(model, target, *args):
        seen.append(torch.get_num_threads())
        return learn(model, target, *args)

    monkeypatch.setattr(runner, "learn_until", spy)
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        runner.estimate_seconds(RunKey("smoke", "open", "iddpg", 0), probe_seconds=0.1)
        assert seen and set(seen) == {1}  # as suite.sweep.run_worker trains
        assert torch.get_num_threads() == 2  # and this process's count is given back
    finally:
        torch.set_num_threads(before)


def test_the_planner_splits_at_the_wall_and_reassembles(tmp_path):
    from rruav_bench.suite.stats import split_sites

    suite = SuiteProfile(tasks=("gate",), methods=("planner",), eval_episodes=2, trajectory_episodes=2)
    run(RunKey("smoke", "gate", "planner", 0), tmp_path, suite)
    sites = split_sites(tmp_path, "smoke").iloc[0]
    assert sites["episodes"] == 2 and sites["releases"] >= 2 and sites["episodes_with_split"] == 2
    assert sites["near_obstacles"] == 1.0 and sites["reassembled"] == 1.0


def test_an_sb3_run_resumes_too(tmp_path):
    key = RunKey("smoke", "open", "iddpg", 0)
    suite = SuiteProfile(tasks=("open",), methods=("iddpg",), eval_episodes=2, trajectory_episodes=0,
                         checkpoint_every=6000)

    def stop(fraction, message):
        if list((key.path(tmp_path) / CHECKPOINTS).glob("step_*/complete")):
            raise Interrupt

    with pytest.raises(Interrupt):
        run(key, tmp_path, suite, report=stop)
    messages: list[str] = []
    assert run(key, tmp_path, suite, report=lambda f, m: messages.append(m))["finished"]
    assert messages[0] == "resumed at 6,000"
    # 4 envs x 5 agents: the four episodes that ended at step 250 were kept across the resume
    progress = read_progress(key.path(tmp_path))
    assert progress["episode"].tolist() == [0, 1, 2, 3] and set(progress["timesteps"]) == {5000}
    # and the resumed run is exactly the one that was never interrupted
    run(key, tmp_path / "whole", suite)
    for name in ("progress.csv", "eval.csv"):
        assert (key.path(tmp_path) / name).read_bytes() == (key.path(tmp_path / "whole") / name).read_bytes()
    assert_same_weights(key.path(tmp_path) / "model", key.path(tmp_path / "whole") / "model")


@pytest.mark.parametrize("method", ["dmaddpg", "iddpg"])
def test_a_kept_policy_scores_the_run_again_without_its_model(tmp_path, method, capsys):
    """``policy/`` (the actors alone) is what a clone has: ``eval --rewrite`` from it writes
    the committed eval.csv byte for byte, and the held-out learning curve is in the folder."""
    from rruav_bench.cli import main

    key = RunKey("smoke", "open", method, 0)
    suite = SuiteProfile(tasks=("open",), methods=(method,), eval_episodes=3, trajectory_episodes=1,
                         eval_num_envs=2, validation_episodes=2, validation_every=1000,
                         checkpoint_every=6000)
    done = run(key, tmp_path, suite)
    folder = key.path(tmp_path)
    assert sorted(p.name for p in (folder / "policy").iterdir()) == ["actor.pt", "policy.json"]
    meta = json.loads((folder / "policy" / "policy.json").read_text())
    assert meta["format"] == f"rruav-bench/{'maddpg' if method == 'dmaddpg' else 'iddpg'}-policy/1"
    per = 5 if method == "iddpg" else 1  # SB3 counts every agent's step
    budget = read_config(folder)["n_timesteps"] // per
    curve = pd.read_csv(folder / "validation.csv")
    points = sorted({*range(0, budget, 1000), budget})
    assert sorted(set(curve["transitions"])) == points and len(curve) == 2 * len(points)
    assert (curve["timesteps"] == curve["transitions"] * per).all()
    assert set(curve["layout_seed"]) == {2**32, 2**32 + 1}  # validation layouts, no test layout
    assert done["validation_seconds"] > 0
    committed = {name: (folder / name).read_bytes() for name in ("eval.csv", "trajectories.npz")}
    for local in ("model", CHECKPOINTS):  # not committed: a clone has neither
        shutil.rmtree(folder / local)
    args = ["--profile", "smoke", "--task", "open", "--method", method, "--seed", "0",
            "--results", str(tmp_path)]
    assert main(["eval", *args, "--rewrite"]) == 0
    assert {name: (folder / name).read_bytes() for name in committed} == committed
    assert main(["replay", *args, "--out", str(tmp_path / "r.gif")]) == 0
    assert (tmp_path / "r.gif").stat().st_size > 0
