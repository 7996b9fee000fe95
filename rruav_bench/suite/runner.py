"""One run of the comparison suite: train (with checkpoints), evaluate, write.

A run is a :class:`~rruav_bench.suite.results.RunKey` ``(profile, task, method,
seed)``. :func:`run` resolves its full configuration (the suite profile of
``baselines/suite.yaml``, the method's profile of ``baselines/<method>.yaml``,
the task's ``SimConfig``), then writes the run folder of ``docs/results.md``:

1. ``config.json`` first. A folder that already holds a different
   configuration is refused; one with ``run.json`` is finished and skipped.
2. Training in chunks of ``checkpoint_every`` (the method's own timestep unit),
   a checkpoint after each under ``checkpoints/step_<n>/`` (a folder is only
   used once its ``complete`` marker exists; older ones are then removed), with
   the training curve so far beside it; the last one (without the replay buffer)
   stays with the finished run. An interrupted run resumes from the
   last complete checkpoint (see ``Maddpg.save_checkpoint`` for what a resume
   does and does not restore).
3. Evaluation of the deterministic policy on the task's held-out layouts
   (``eval.csv``), a recording of the first few (``trajectories.npz``), the
   final model (``model/``), and ``run.json`` last.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import json
import os
import platform
import shutil
import subprocess
import time
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from rruav_bench import __version__
from rruav_bench.algos.base import LEARNER_PHASES, Learner
from rruav_bench.algos.profiles import check_block_names
from rruav_bench.algos.registry import (
    BASELINES_DIR,
    PROFILE_ALIASES,
    PROFILES,
    canonical_profile,
    get_method,
    load_profile,
    profile_sim,
    read_yaml,
)
from rruav_bench.io import atomic_write, atomic_write_csv, atomic_write_text
from rruav_bench.sim import TASKS, SimConfig
from rruav_bench.sim.metrics import metric_names
from rruav_bench.suite.claim import claim
from rruav_bench.suite.evaluation import evaluate, evaluate_recorded
from rruav_bench.suite.results import (
    CONFIG_FILE,
    DONE_FILE,
    EVAL_FILE,
    POLICY_DIR,
    PROGRESS_FILE,
    TRAJECTORIES_FILE,
    VALIDATION_FILE,
    RunKey,
)
from rruav_bench.suite.runconfig import RunConfig, RunSettings, read_run_config, without_execution

#: ``report(fraction_done, message)``: progress of one run, for the sweep's display
Report = Callable[[float, str], None]
#: how the message of a resumed run's first report begins: its fraction is where it
#: resumed, the point from which the sweep times it (:class:`~rruav_bench.suite.sweep.Progress`)
RESUMED = "resumed at"
#: the phases of a run, each reported as it begins with a message ``"<phase>: <detail>"``:
#: the learner's (:data:`~rruav_bench.algos.base.LEARNER_PHASES`: demonstrations,
#: pretraining, warm-up, training), then the runner's own: each held-out validation
#: point, each checkpoint and the final evaluation. While the learner steps, a report
#: every few seconds says ``"<warm-up|training>: <done>/<budget> steps, ..."``.
PHASES = (*LEARNER_PHASES, "validation", "checkpoint", "evaluation")
#: the training rate gives an ETA once it is timed over this share of the budget ...
ETA_MIN_FRACTION = 0.01
#: ... or over this many seconds of training, whichever comes first
ETA_MIN_SECONDS = 30.0


def phase_of(message: str) -> str | None:
    """The phase of :data:`PHASES` a report's message is in (None: another message,
    e.g. ``started`` or :data:`RESUMED`)."""
    head = message.partition(":")[0]
    return head if head in PHASES else None


def rate_measured(fraction: float, seconds: float) -> bool:
    """Whether a training rate timed over ``fraction`` of the budget in ``seconds``
    of training is measured enough for an ETA (:data:`ETA_MIN_FRACTION`,
    :data:`ETA_MIN_SECONDS`)."""
    return seconds > 0 and fraction > 0 and (fraction >= ETA_MIN_FRACTION or seconds >= ETA_MIN_SECONDS)


CHECKPOINTS = "checkpoints"
MODEL_DIR = "model"
#: in each checkpoint: the seconds the run has spent up to it, over all its processes
TIMING_FILE = "timing.json"
HEADLINE = ("success", "reached", "formation_ratio", "obstacle_collisions", "splits", "return")


@dataclasses.dataclass(frozen=True)
class SuiteProfile(RunSettings):
    """What a profile of the suite runs (``baselines/suite.yaml``): its tasks and
    methods, and the seeds, evaluation and checkpoints of :class:`RunSettings`."""

    tasks: tuple[str, ...] = ("gate",)
    """Tasks of :data:`rruav_bench.sim.TASKS`."""
    methods: tuple[str, ...] = ("dmaddpg", "maddpg", "iddpg", "planner")
    """Methods of the registry."""
    method_profiles: tuple[str, ...] = ()
    """The block of ``baselines/<method>.yaml`` each task's runs train with, one per
    task in the order of ``tasks`` (``quick``: ``assembled_release`` on ``gate``,
    ``assembled`` on ``paper``, the learning work's settings; an alias reads as its
    profile); empty: the block of the suite profile's own name. The results folder
    is the suite profile's either way."""

    def _check_ranges(self) -> None:
        self.require("tasks", len(self.tasks) > 0 and all(t in TASKS for t in self.tasks),
                      f"a non-empty list of {', '.join(TASKS)}")
        from rruav_bench.algos.registry import METHODS

        self.require("methods", len(self.methods) > 0 and all(m in METHODS for m in self.methods),
                      f"a non-empty list of {', '.join(METHODS)}")
        self.require("method_profiles", not self.method_profiles
                      or (len(self.method_profiles) == len(self.tasks)
                          and all(p in PROFILES or p in PROFILE_ALIASES for p in self.method_profiles)),
                      f"empty, or one of {', '.join(PROFILES)} per task ({len(self.tasks)})")
        super()._check_ranges()

    def method_profile(self, key: RunKey) -> str:
        """The block of ``baselines/<method>.yaml`` the run ``key`` trains with."""
        if not self.method_profiles:
            return canonical_profile(key.profile)
        if key.task not in self.tasks:
            raise ValueError(f"task {key.task!r} is not in the suite profile {key.profile!r}; "
                             f"allowed: {', '.join(self.tasks)}")
        return canonical_profile(self.method_profiles[self.tasks.index(key.task)])

    def keys(self, profile: str) -> list[RunKey]:
        """Every run of the profile, tasks x methods x seeds, in that order."""
        return [RunKey(profile, t, m, s) for t in self.tasks for m in self.methods for s in self.seeds]


def load_suite(profile: str, baselines: Path = BASELINES_DIR) -> SuiteProfile:
    """The suite profile ``profile`` (or its alias) of ``baselines/suite.yaml``."""
    profile = canonical_profile(profile)
    path = baselines / "suite.yaml"
    data = read_yaml(path)
    if not isinstance(data, dict) or profile not in check_block_names(path, data):
        raise ValueError(f"{path}: no profile {profile!r}")
    return SuiteProfile.from_dict(data[profile] or {}, where=f"{path.name}[{profile}]")


# --- configuration --------------------------------------------------------------------------
def resolve(key: RunKey, suite: SuiteProfile) -> dict[str, Any]:
    """The full configuration of a run: what ``config.json`` holds."""
    return {**resolve_config(key, suite).to_dict(), "provenance": provenance()}


def resolve_config(key: RunKey, suite: SuiteProfile) -> RunConfig:
    """A run of the suite as a :class:`RunConfig`: the method's profile of
    ``baselines/<method>.yaml``, the task's ``SimConfig`` with the profile's ``sim``
    block, the suite's evaluation."""
    spec = get_method(key.method)
    if key.task not in TASKS:
        raise ValueError(f"unknown task {key.task!r}; allowed: {', '.join(TASKS)}")
    block = suite.method_profile(key)
    cfg, budget = load_profile(key.method, block, overrides=suite.threads_override(spec.config))
    return RunConfig(key, budget, cfg, spec.sim_config(key.task, **profile_sim(key.method, block)),
                     suite.eval_spec(key.task),
                     suite.checkpoint_every)


def provenance() -> dict[str, Any]:
    """Versions and the git commit (when the package is a git checkout)."""
    return dict(_provenance())


@functools.cache
def _provenance() -> dict[str, Any]:  # read once per process: one `git rev-parse`, not one per run
    import torch

    commit = None
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5,
                             cwd=Path(__file__).resolve().parent)
        commit = out.stdout.strip() or None if out.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        pass
    return {"rruav_bench": __version__, "git_commit": commit, "python": platform.python_version(),
            "numpy": np.__version__, "torch": torch.__version__}


def _comparable(cfg: dict[str, Any]) -> dict[str, Any]:
    """What must be equal for a folder to hold this run: all but the provenance and
    the thread count (:data:`~rruav_bench.suite.runconfig.EXECUTION_FIELD`)."""
    return without_execution({k: v for k, v in cfg.items() if k != "provenance"})


def check_folder(run_dir: Path, cfg: dict[str, Any]) -> bool:
    """``True`` when ``run_dir`` is finished with this configuration; ``False``
    when it is new or unfinished with it; a ``ValueError`` when it holds another."""
    path = run_dir / CONFIG_FILE
    if not path.exists():
        return False
    try:
        old = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise ValueError(f"{path}: not valid JSON; move the folder away to rerun") from None
    new = json.loads(json.dumps(_comparable(cfg)))
    old = _comparable(_without_removed(old)) if isinstance(old, dict) else {}
    if old != new:
        diff = _first_difference(old, new)
        raise ValueError(f"{run_dir}: holds a run with a different configuration ({diff}); "
                         "use another --results folder or remove it")
    return (run_dir / DONE_FILE).is_file()


def _without_removed(old: dict[str, Any]) -> dict[str, Any]:
    """A configuration written while a method option now removed still existed, with
    that option dropped (:meth:`MethodConfig.drop_removed`), so it compares equal to
    the same run described by this version."""
    from rruav_bench.algos.registry import METHODS

    spec = METHODS.get(old.get("method")) if isinstance(old.get("method"), str) else None
    if spec is None or not isinstance(old.get("method_config"), dict):
        return old
    return {**old, "method_config": spec.config.drop_removed(old["method_config"])}


def _first_difference(old: Any, new: Any, where: str = "") -> str:
    if isinstance(old, dict) and isinstance(new, dict):
        for k in sorted(set(old) | set(new), key=str):
            if old.get(k, "<missing>") != new.get(k, "<missing>"):
                return _first_difference(old.get(k, "<missing>"), new.get(k, "<missing>"), f"{where}.{k}")
    return f"{where.lstrip('.')}: {old!r} there, {new!r} now"


# --- one run --------------------------------------------------------------------------------
def run(key: RunKey, root: str | Path, suite: SuiteProfile | None = None,
        report: Report | None = None) -> dict[str, Any]:
    """Train (or resume) and evaluate one run of the suite; returns its ``run.json``
    content (with ``"skipped": True`` when it was already finished)."""
    return run_config(resolve_config(key, suite or load_suite(key.profile)), root, report)


def run_config(rc: RunConfig, root: str | Path, report: Report | None = None,
               tensorboard: str | Path | None = None) -> dict[str, Any]:
    """Train (or resume) and evaluate the run ``rc`` describes, under
    ``root/<profile>/<task>/<method>/seed_<n>``; nothing but ``rc`` decides it
    (``rruav-bench train --from-config`` reruns a ``config.json`` this way).
    ``tensorboard``: also write a learner's training scalars (SB3's logger) as
    TensorBoard events under ``tensorboard/<profile>/<task>/<method>/seed_<n>``;
    it changes nothing else (not part of the configuration)."""
    run_dir = rc.key.path(root)
    cfg = {**rc.to_dict(), "provenance": provenance()}
    if check_folder(run_dir, cfg):
        return {**json.loads((run_dir / DONE_FILE).read_text()), "skipped": True}
    with claim(run_dir):  # RunBusy while another live process trains it
        if check_folder(run_dir, cfg):  # it finished between the check and the claim
            return {**json.loads((run_dir / DONE_FILE).read_text()), "skipped": True}
        return _train_and_evaluate(rc, run_dir, cfg, report, tensorboard)


def _train_and_evaluate(rc: RunConfig, run_dir: Path, cfg: dict[str, Any], report: Report | None,
                        tensorboard: str | Path | None) -> dict[str, Any]:
    key = rc.key
    _remove_temporaries(run_dir)
    atomic_write_text(run_dir / CONFIG_FILE, json.dumps(cfg, indent=2, allow_nan=False) + "\n")
    report = report or (lambda fraction, message: None)
    clock = _RunClock()
    spec = get_method(rc.learner)
    sim_cfg, budget = rc.sim_config, rc.n_timesteps
    model = spec.factory(rc.method_config, sim_cfg, key.task, key.seed)
    resumed_at, validator = None, None
    if spec.learns:
        logger = None if tensorboard is None else tensorboard_logger(Path(tensorboard), key)
        validator = _Validator(rc, model.timesteps_per_transition)
        model, resumed_at = _train(model, key, run_dir, sim_cfg, budget, rc.checkpoint_every, report,
                                   clock, logger, validator)
        model.save(run_dir / MODEL_DIR)
        model.save_policy(run_dir / POLICY_DIR)
        model = spec.policy_loader(run_dir / POLICY_DIR, key.task, sim_cfg)  # scored as it is kept
    else:
        atomic_write_csv(run_dir / PROGRESS_FILE, pd.DataFrame(columns=_progress_columns(sim_cfg)))
    train_s = clock.seconds()
    threads = _threads()  # as this process trained (a learner sets torch's count when it is built)
    report(1.0, f"evaluation: {rc.eval.episodes} held-out layouts")
    headline = _evaluate_into(model, rc, run_dir)
    timing = clock.timing()
    done = {
        "run": str(key), "finished": True, "train_seconds": round(train_s, 3),
        "wall_seconds": timing["seconds"], "cpu_seconds": timing["cpu_seconds"], "n_timesteps": budget,
        "resumed_at": resumed_at, "headline": headline, "threads": threads,
    }
    if validator is not None and validator.points:
        done["validation_seconds"] = round(validator.seconds, 3)  # inside train_seconds
    atomic_write_text(run_dir / DONE_FILE, json.dumps(done, indent=2, allow_nan=False) + "\n")
    return {**done, "skipped": False}


def _threads() -> dict[str, int]:
    """The threads this process computes with: torch's CPU kernels and the simulator's
    numba kernels. ``run.json`` records them beside the times they explain (the
    numbers do not depend on them)."""
    import numba
    import torch

    return {"torch": torch.get_num_threads(), "numba": numba.get_num_threads()}


def _evaluate_into(model: Any, rc: RunConfig, run_dir: Path) -> dict[str, float]:
    """Score ``model`` on the run's held-out layouts: write ``eval.csv`` and
    ``trajectories.npz`` (its first episodes, recorded in the batch that scores
    them); return the headline means."""
    seeds = list(rc.eval.layout_seeds)
    with one_torch_thread():
        ev, traj = evaluate_recorded(model, rc.sim_config, rc.key.task, seeds,
                                     seeds[: rc.eval.trajectory_episodes], num_envs=rc.eval.num_envs)
    atomic_write_csv(run_dir / EVAL_FILE, ev)
    if traj is not None:
        atomic_write(run_dir / TRAJECTORIES_FILE, lambda f: np.savez_compressed(f, **traj), binary=True)
    means = ev.drop(columns=["layout_seed"]).mean()
    return {k: float(means[k]) for k in HEADLINE}


@contextlib.contextmanager
def one_torch_thread() -> Iterator[None]:
    """Torch on one thread inside, the caller's count after: every evaluation runs
    so, in a sweep's worker, in ``train`` and in ``eval --rewrite`` alike, since a
    matrix product split over other threads may round otherwise."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(threads)


def reevaluate(run_dir: Path) -> dict[str, Any]:
    """Score a finished run again with this version's evaluation, in place: its
    ``eval.csv``, ``trajectories.npz`` and ``run.json``'s headline are rewritten
    from its kept policy (``policy/``; a run trained before policies were kept: its
    ``model/``; scripted methods: rebuilt from its configuration); the
    training and its times stay; ``run.json`` gains ``evaluated_again`` (this
    version's commit, the seconds it took). For a fix to the evaluation that
    leaves training alone (``rruav-bench eval --rewrite``)."""
    run_dir = Path(run_dir)
    if not (run_dir / DONE_FILE).is_file():
        raise ValueError(f"{run_dir}: not a finished run (no {DONE_FILE}); train it first")
    rc = read_run_config(run_dir / CONFIG_FILE)[0]
    with claim(run_dir):  # not under a sweep that is training or skipping it
        t0 = time.perf_counter()
        model = run_model(run_dir, rc, rc.sim_config)
        done = json.loads((run_dir / DONE_FILE).read_text())
        done["headline"] = _evaluate_into(model, rc, run_dir)
        done["evaluated_again"] = {"git_commit": provenance()["git_commit"],
                                   "seconds": round(time.perf_counter() - t0, 3)}
        atomic_write_text(run_dir / DONE_FILE, json.dumps(done, indent=2, allow_nan=False) + "\n")
    return done


def _remove_temporaries(run_dir: Path) -> None:
    """Temporary files of writes a kill interrupted (``io.atomic_path`` names them
    ``.<name>.<random>.tmp``); the files they were for are intact or absent."""
    for tmp in run_dir.rglob(".*.tmp") if run_dir.is_dir() else ():
        tmp.unlink(missing_ok=True)


def _progress_columns(sim_cfg: SimConfig) -> list[str]:
    return ["episode", "timesteps", *metric_names(sim_cfg.n_modules)]


# --- how long a profile takes ------------------------------------------------------------------
def estimate_seconds(key: RunKey, probe_seconds: float = 5.0, suite: SuiteProfile | None = None,
                     rc: RunConfig | None = None) -> float:
    """The training time of a run on this machine, from a short probe: the
    method built with its profile's sizes (networks, batch, envs) and model,
    learning from the first batch on, trained until ``probe_seconds`` have passed
    (at least a few updates), and the measured timesteps per second scaled to the
    budget, with torch on one thread as a sweep's worker runs it (an SB3 probe on
    torch's default two threads here was 1.2x faster than its runs). Evaluation,
    checkpoints and a warm start (collecting the demonstrations, pre-training on
    them: a minute or two) are not counted. 0 for the planner.
    ``suite``: the suite profile that names the method's block (default
    ``key.profile``'s); ``rc``: the run itself, resolved already (with its
    command-line overrides)."""
    spec = get_method(rc.learner if rc is not None else key.method)
    if not spec.learns:
        return 0.0
    rc = rc or resolve_config(key, suite or load_suite(key.profile))
    fields = rc.method_config.to_dict()
    batch = fields["batch_size"]
    probe_cfg = {"learning_starts": batch, "buffer_size": max(10 * batch, 10_000)}
    if fields.get("demo_episodes"):  # a few demonstrations keep their share of each update's cost
        probe_cfg["demo_episodes"] = min(fields["demo_episodes"], fields["num_envs"])
    if fields.get("demo_pretrain_updates"):
        probe_cfg["demo_pretrain_updates"] = 0
    probe = dataclasses.replace(rc.method_config, **probe_cfg)
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # as a sweep's worker trains (suite.sweep.run_worker; MADDPG sets its own)
    try:
        model = spec.factory(probe, rc.sim_config, key.task, key.seed)
        per_step = fields["num_envs"] * model.timesteps_per_transition  # timesteps per sim step
        learn_until(model, per_step * (batch // fields["num_envs"] + 2))  # warm-up: first batch, compiling
        t0, start = time.perf_counter(), model.num_timesteps
        while time.perf_counter() - t0 < probe_seconds or model.num_timesteps - start < 3 * per_step:
            learn_until(model, model.num_timesteps + per_step)
        rate = (model.num_timesteps - start) / (time.perf_counter() - t0)
    finally:
        torch.set_num_threads(threads)
    return rc.n_timesteps / rate


# --- training with checkpoints ----------------------------------------------------------------
def tensorboard_logger(folder: Path, key: RunKey) -> Any:
    """An SB3 logger writing TensorBoard events for the run ``key`` under ``folder``."""
    from stable_baselines3.common.logger import configure

    try:
        import tensorboard  # noqa: F401  (SB3's TensorBoard output needs it)
    except ImportError:
        raise ValueError("--tensorboard needs TensorBoard: pip install -e '.[tensorboard]'") from None
    return configure(str(folder / key.profile / key.task / key.method / f"seed_{key.seed}"), ["tensorboard"])


def run_model(run_dir: Path, rc: RunConfig, sim_cfg: SimConfig) -> Any:
    """The policy of the run ``rc`` in ``run_dir``: its kept policy (``policy/``,
    committed with the run), else its saved model (``model/``, a run trained before
    policies were kept), or for a scripted method the method built from the run's
    own configuration."""
    spec = get_method(rc.learner)
    if not spec.learns:
        return spec.factory(rc.method_config, sim_cfg, rc.key.task, rc.key.seed)
    if (run_dir / POLICY_DIR).is_dir():
        return spec.policy_loader(run_dir / POLICY_DIR, rc.key.task, sim_cfg)
    if not (run_dir / MODEL_DIR).is_dir():
        raise ValueError(f"{run_dir}: no kept policy and no trained model (train it first: "
                         "`rruav-bench train ...`)")
    return spec.loader(run_dir / MODEL_DIR, rc.key.task, sim_cfg)


class _RunClock:
    """A run's seconds over all the processes that worked on it: this one's, plus
    those a resumed checkpoint had spent (its :data:`TIMING_FILE`). Wall seconds, and
    CPU seconds (:func:`time.process_time`: every thread of the process, torch's and
    numba's, user and system), so that a sweep states the CPU hours it took however
    many runs shared the cores."""

    def __init__(self) -> None:
        self.t0, self.before = time.perf_counter(), 0.0
        self.cpu_t0, self.cpu_before = time.process_time(), 0.0

    def seconds(self) -> float:
        return self.before + time.perf_counter() - self.t0

    def cpu_seconds(self) -> float | None:
        """None when a resumed checkpoint did not record its CPU time (written before
        ``cpu_seconds`` was): the run's total is then unknown, not the part seen here."""
        if self.cpu_before is None:
            return None
        return self.cpu_before + time.process_time() - self.cpu_t0

    def timing(self) -> dict[str, float | None]:
        """What a checkpoint's :data:`TIMING_FILE` holds."""
        cpu = self.cpu_seconds()
        return {"seconds": round(self.seconds(), 3), "cpu_seconds": None if cpu is None else round(cpu, 3)}

    def resume(self, ckpt: Path) -> None:
        """Add what ``ckpt`` had spent (nothing for a checkpoint written before
        :data:`TIMING_FILE` existed)."""
        path = ckpt / TIMING_FILE
        if not path.is_file():
            return
        try:
            timing = json.loads(path.read_text())
            seconds, cpu = _a_time("seconds", timing["seconds"]), timing.get("cpu_seconds")
            cpu = None if cpu is None else _a_time("cpu_seconds", cpu)
        except (OSError, ValueError, KeyError, TypeError, AttributeError, UnicodeDecodeError) as err:
            raise ValueError(f"{path}: cannot resume from this checkpoint ({err})") from None
        self.before, self.cpu_before = seconds, cpu


def _a_time(name: str, value: Any) -> float:
    """``value`` as seconds, or a ValueError naming ``name``."""
    if not isinstance(value, (int, float)) or not 0 <= value < float("inf"):
        raise ValueError(f"{name} {value!r} is not a time")
    return float(value)


def _train(model: Learner, key: RunKey, run_dir: Path, sim_cfg: SimConfig, budget: int, every: int,
           report: Report, clock: _RunClock, logger: Any = None,
           validator: _Validator | None = None) -> tuple[Any, int | None]:
    """The trained model, and the timestep it resumed at (None: trained from 0).
    Training stops at every checkpoint and every validation point (``validator``)."""
    ckpt_root = run_dir / CHECKPOINTS
    rows: list[dict[str, float]] = []
    validator = validator or _Validator(None, 1)
    _sweep_discarded(ckpt_root)  # a kill midway through a discard, even after the last checkpoint
    latest = _latest_checkpoint(ckpt_root)
    resumed_at = None
    if latest is not None:
        model = type(model).load_checkpoint(latest, task=key.task, sim_cfg=sim_cfg)
        rows = _read_checkpoint_progress(latest, sim_cfg)
        validator.resume(latest, model.num_timesteps)
        clock.resume(latest)
        resumed_at = int(model.num_timesteps)
        report(model.num_timesteps / budget, f"{RESUMED} {model.num_timesteps:,d}")
    if logger is not None:
        model.set_logger(logger)
    ticker = Ticker(model, budget, report)
    model.on_phase = ticker.enter  # the learner's phases: demonstrations, pretraining, warm-up, training
    collector = _EpisodeCollector(model, rows, ticker)
    validator.validate(model, ticker)  # the point at 0 (or one a resume left unscored)
    while model.num_timesteps < budget:
        checkpoint = min(budget, (model.num_timesteps // every + 1) * every)
        collector.learn(min(checkpoint, validator.next_point(model.num_timesteps)))
        validator.validate(model, ticker)
        if model.num_timesteps >= checkpoint:
            # the last one guards the evaluation; it needs no replay buffer
            ticker.enter("checkpoint", f"step_{model.num_timesteps}")
            _write_checkpoint(model, ckpt_root, collector.rows, sim_cfg, final=model.num_timesteps >= budget,
                              timing=clock.timing(), validation=validator.frame())
    model.on_phase = None
    atomic_write_csv(run_dir / PROGRESS_FILE, collector.frame(sim_cfg))
    if validator.points:
        atomic_write_csv(run_dir / VALIDATION_FILE, validator.frame())
    return model, resumed_at


class _Validator:
    """The held-out learning curve (``validation.csv``): the deterministic policy
    scored on the run's validation layouts at its validation points (joint
    transitions, :meth:`EvalSpec.validation_points`), one row per point and layout:
    ``transitions``, ``timesteps`` (the learner's unit, as ``progress.csv``), then
    ``eval.csv``'s columns. The rows so far go into every checkpoint."""

    def __init__(self, rc: RunConfig | None, per_transition: int) -> None:
        self.rc, self.per = rc, per_transition
        budget = 0 if rc is None else rc.n_timesteps // per_transition
        self.points = [] if rc is None else rc.eval.validation_points(budget)
        self.rows: list[pd.DataFrame] = []
        self.done: set[int] = set()  # the points scored
        self.seconds = 0.0

    def next_point(self, timesteps: int) -> int:
        """The first validation point past ``timesteps``, in the learner's unit (a
        large number past the last)."""
        ahead = [p * self.per for p in self.points if p * self.per > timesteps]
        return ahead[0] if ahead else 2**62

    def validate(self, model: Any, ticker: Ticker | None = None) -> None:
        """Score ``model`` where it has reached or passed a point not yet scored (at
        most one row block per call: the points lie a chunk of training apart);
        ``ticker``: where to report the validation phase."""
        due = [p for p in self.points if p not in self.done and p * self.per <= model.num_timesteps]
        if not due:
            return
        if ticker is not None:
            ticker.enter("validation", f"{len(self.rc.eval.validation_seeds)} held-out validation layouts, "
                         f"point {len(self.done) + 1}/{len(self.points)}")
        t0, rc = time.perf_counter(), self.rc
        with one_torch_thread():
            frame = evaluate(model, rc.sim_config, rc.key.task, list(rc.eval.validation_seeds),
                             num_envs=rc.eval.num_envs)
        frame.insert(0, "timesteps", int(model.num_timesteps))
        frame.insert(0, "transitions", int(model.num_timesteps) // self.per)
        self.rows.append(frame)
        self.done.update(due)
        self.seconds += time.perf_counter() - t0

    def frame(self) -> pd.DataFrame | None:
        return pd.concat(self.rows, ignore_index=True) if self.rows else None

    def resume(self, ckpt: Path, timesteps: int) -> None:
        """The rows a checkpoint saved (its :data:`VALIDATION_FILE`), checked to cover
        exactly the points up to ``timesteps``."""
        if not self.points:
            return
        path = ckpt / VALIDATION_FILE
        try:
            frame = pd.read_csv(path)
        except (OSError, ValueError, UnicodeDecodeError) as err:
            raise ValueError(f"{path}: cannot resume from this checkpoint ({err})") from None
        scored = sorted(set(frame["transitions"])) if "transitions" in frame else None
        expected = [p for p in self.points if p * self.per <= timesteps]
        if scored is None or len(scored) != len(expected):
            raise ValueError(f"{path}: cannot resume from this checkpoint (its validation points are "
                             f"{scored}, the run's up to {timesteps:,d} are {expected})")
        self.rows, self.done = [frame], set(expected)


class Ticker:
    """A run's progress reports: each phase of :data:`PHASES` as it begins
    (:meth:`enter`: the learner's ``on_phase`` hook and the runner call it), and while
    the learner steps (:meth:`tick`) a line at most every ``every`` seconds with the
    steps done and, once the training rate is measured (:func:`rate_measured`), that
    rate and the minutes of training left at it.

    The rate is timesteps per second of the ``training`` phase alone: timed from the
    phase's start to the next phase or the end of the learner's ``learn`` call
    (:meth:`pause`), so the demonstrations, the pretraining, the warm-up (random
    actions, no updates: much faster steps), the validation points and the
    checkpoints count in neither its steps nor its seconds. ``clock``: the seconds
    (``time.perf_counter``; a fake one in the tests)."""

    def __init__(self, model: Any, budget: int, report: Report, every: float = 5.0,
                 clock: Callable[[], float] | None = None) -> None:
        self.model, self.budget, self.report, self.every = model, budget, report, every
        self.clock = clock or time.perf_counter
        self.last = -float("inf")
        self.phase: str | None = None
        self.span: tuple[float, int] | None = None  # the open training span: where it began (clock, steps)
        self.seconds, self.steps = 0.0, 0  # the closed training spans

    def enter(self, phase: str, detail: str = "") -> None:
        """``phase`` begins: reported at once (training: with the steps done)."""
        self.pause()
        self.phase = phase
        if phase == "training":
            self.span = (self.clock(), self.model.num_timesteps)
            self.tick(force=True)
            return
        self.report(self.fraction(), f"{phase}: {detail}" if detail else phase)
        if phase == "warm-up":
            self.last = self.clock()

    def pause(self) -> None:
        """The training span in progress (if any) ends: the learner's call returned."""
        if self.span is not None:
            began, steps = self.span
            self.seconds += self.clock() - began
            self.steps += self.model.num_timesteps - steps
            self.span = None

    def fraction(self) -> float:
        return min(self.model.num_timesteps / self.budget, 1.0)

    def rate(self) -> float | None:
        """Timesteps per second of training so far; None until :func:`rate_measured`."""
        seconds, steps = self.seconds, self.steps
        if self.span is not None:
            seconds += self.clock() - self.span[0]
            steps += self.model.num_timesteps - self.span[1]
        return steps / seconds if rate_measured(steps / self.budget, seconds) else None

    def tick(self, force: bool = False) -> None:
        """After a learner's step: the progress line, at most every ``every`` seconds."""
        now = self.clock()
        if not force and now - self.last < self.every:
            return
        self.last = now
        done = self.model.num_timesteps
        line = f"{done:,d}/{self.budget:,d} steps"
        if self.phase == "warm-up":
            self.report(self.fraction(), f"warm-up: {line} (untimed: the ETA comes with training)")
            return
        rate = self.rate()
        if rate is None:
            line += (f", timing the training rate (an ETA after {ETA_MIN_SECONDS:.0f} s of it or "
                     f"{ETA_MIN_FRACTION:.0%} of the budget)")
        else:
            left = max(self.budget - done, 0) / rate
            line += f", {rate:,.0f} steps/s, ETA {left / 60:.1f} min of training"
        self.report(self.fraction(), f"training: {line}")


class _EpisodeCollector:
    """The training curve of a learner (its :meth:`Learner.finished_episodes`), and
    the progress ticks during training."""

    def __init__(self, model: Learner, rows: list[dict[str, float]], ticker: Ticker) -> None:
        self.model, self.rows, self.ticker = model, list(rows), ticker

    def learn(self, target: int) -> None:
        try:
            for r in learn_until(self.model, target, self.ticker.tick):
                self.rows.append({**r, "episode": len(self.rows)})
        finally:
            self.ticker.pause()

    def frame(self, sim_cfg: SimConfig) -> pd.DataFrame:
        return pd.DataFrame(self.rows, columns=_progress_columns(sim_cfg))


def learn_until(model: Learner, target: int,
                on_step: Callable[[], None] | None = None) -> list[dict[str, float]]:
    """Train a learner until ``model.num_timesteps >= target`` (:meth:`Learner.learn_until`),
    ``on_step()`` after every simulator step. Returns the metrics rows of the training
    episodes that finished since the learner's last rows were read (:meth:`Learner.finished_episodes`)."""
    model.learn_until(target, on_step)
    return model.finished_episodes()


def _read_checkpoint_progress(ckpt: Path, sim_cfg: SimConfig) -> list[dict[str, float]]:
    """The training curve saved with a checkpoint, checked against its ``complete``
    marker (row count, columns, no hole) so that a damaged one is never resumed from."""
    path = ckpt / PROGRESS_FILE
    try:
        frame = pd.read_csv(path)
        marker = (ckpt / "complete").read_text().split()
    except (OSError, ValueError, UnicodeDecodeError) as err:
        raise ValueError(f"{path}: cannot resume from this checkpoint ({err})") from None
    columns = _progress_columns(sim_cfg)
    problem = None
    if list(frame.columns) != columns:
        problem = "its columns are not the training curve's"
    elif len(marker) > 1 and len(frame) != int(marker[1]):
        problem = f"{len(frame)} rows, the checkpoint saved {marker[1]}"
    elif frame.drop(columns=["time_to_goal"]).isna().to_numpy().any():
        problem = "it has empty cells"
    if problem:
        raise ValueError(f"{path}: cannot resume from this checkpoint ({problem})")
    return frame.to_dict("records")


def _latest_checkpoint(root: Path) -> Path | None:
    done = [p for p in root.glob("step_*") if (p / "complete").is_file()]
    return max(done, key=lambda p: int(p.name.removeprefix("step_"))) if done else None


def _write_checkpoint(model: Learner, root: Path, rows: list[dict[str, float]], sim_cfg: SimConfig,
                      final: bool, timing: Mapping[str, float | None],
                      validation: pd.DataFrame | None = None) -> None:
    path = root / f"step_{model.num_timesteps}"
    _discard(path)  # an incomplete one a kill left behind
    model.save_checkpoint(path, include_buffer=not final)
    atomic_write_csv(path / PROGRESS_FILE, pd.DataFrame(rows, columns=_progress_columns(sim_cfg)))
    if validation is not None:
        atomic_write_csv(path / VALIDATION_FILE, validation)
    atomic_write_text(path / TIMING_FILE, json.dumps(dict(timing)) + "\n")
    atomic_write_text(path / "complete", f"{model.num_timesteps}\n{len(rows)}\n")  # step, curve rows
    for old in root.glob("step_*"):
        if old != path:
            _discard(old)


DISCARDED = ".discard-"


def _discard(path: Path) -> None:
    """Remove a checkpoint folder so that a kill midway never leaves a folder that
    looks complete but is not: it is first renamed (atomically) out of the
    ``step_*`` namespace, then deleted; leftovers are deleted on the next call."""
    if path.exists():
        trash = path.with_name(f"{DISCARDED}{path.name}")
        shutil.rmtree(trash, ignore_errors=True)
        os.replace(path, trash)
    _sweep_discarded(path.parent)


def _sweep_discarded(root: Path) -> None:
    """Delete the discarded checkpoint folders under ``root`` (a kill can interrupt a delete)."""
    for trash in root.glob(f"{DISCARDED}*"):
        shutil.rmtree(trash, ignore_errors=True)


__all__ = ["ETA_MIN_FRACTION", "ETA_MIN_SECONDS", "PHASES", "SuiteProfile", "Ticker", "check_folder",
           "estimate_seconds", "load_suite", "phase_of", "provenance", "rate_measured", "reevaluate",
           "resolve", "resolve_config", "run", "run_config", "run_model"]
