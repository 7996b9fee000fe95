"""`rruav-bench`: the command line.

Subcommands: ``list`` (tasks, methods, profiles), ``train`` (one run: train,
evaluate, write its folder), ``eval`` (a trained run on held-out layouts),
``reproduce`` (the whole suite of a profile, then summary and figures),
``figs`` (summary and figures from ``results/`` only), ``export`` (the results
in marl-eval's JSON format), ``replay`` (one
recorded episode as a GIF), ``rollout`` (a hand policy's metrics) and
``render`` (a layout or short rollout to PNG). Bad input prints one line
naming the problem and exits with status 2.
"""

from __future__ import annotations

import argparse
import importlib
import os
import re
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from rruav_bench.suite.results import RunKey
    from rruav_bench.suite.runconfig import Overrides, RunConfig
    from rruav_bench.suite.runner import SuiteProfile

POLICIES = ("homing", "random", "still")
SEED_MAX = 2**31 - 1


def _check_int(option: str, value: int | None, lo: int, hi: int | None = None) -> None:
    """A one-line error naming ``option`` when ``value`` (if given) is outside ``[lo, hi]``."""
    if value is not None and (value < lo or (hi is not None and value > hi)):
        allowed = f"in [{lo}, {hi}]" if hi is not None else f">= {lo}"
        raise ValueError(f"{option}: expected an integer {allowed}, got {value}")


def _check_results(path: Path) -> None:
    """``--results`` must be a folder or not exist yet."""
    if path.exists() and not path.is_dir():
        raise ValueError(f"--results {path}: not a folder")


#: a number in exponent form without a dot (``3e-4``): YAML 1.1, PyYAML's, reads it as a string
_EXPONENT = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+$")


def parse_overrides(items: Sequence[str], option: str = "--set") -> dict[str, Any]:
    """``KEY=VALUE`` items as a mapping, each value a YAML scalar (or flow list):
    ``3e-4`` a number as YAML 1.2 reads it, ``true``, ``null``, ``[64, 64]``."""
    import yaml

    out: dict[str, Any] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not key:
            raise ValueError(f"{option}: expected KEY=VALUE, got {item!r}")
        if key.strip() in out:
            raise ValueError(f"{option} {key.strip()}: given twice")
        try:
            value = yaml.safe_load(raw)
        except yaml.YAMLError:
            raise ValueError(f"{option} {key}: cannot parse value {raw!r}") from None
        if isinstance(value, str) and _EXPONENT.match(raw.strip()):
            value = float(raw)
        out[key.strip()] = value
    return out


def _model_changes(args: argparse.Namespace) -> dict[str, Any]:
    """The ``SimConfig`` changes of ``eval``, ``rollout`` and ``render``: ``--sim``,
    and ``--set``, its older name there (those commands have no learner to set)."""
    sim, old = parse_overrides(args.sim, "--sim"), parse_overrides(args.set, "--set")
    both = sorted(set(sim) & set(old))
    if both:
        raise ValueError(f"--sim {both[0]} and --set {both[0]}: given twice "
                         "(--set is --sim's older name here)")
    return {**old, **sim}


def _run_overrides(args: argparse.Namespace) -> Overrides:
    """``--set`` (learner fields, ``n_timesteps``) and ``--sim`` (model fields) of the
    commands that train."""
    from rruav_bench.suite.runconfig import Overrides

    return Overrides(parse_overrides(args.set, "--set"), parse_overrides(args.sim, "--sim"))


def _config(args: argparse.Namespace):
    from rruav_bench.sim import SimConfig, task_config

    base = SimConfig.paper_literal() if args.literal else None
    return task_config(args.task, base=base, **_model_changes(args))


def _policy(name: str, cfg, n_obstacles: int, seed: int):
    from rruav_bench.sim.heuristic import HomingPolicy

    if name == "homing":
        return HomingPolicy(cfg, n_obstacles).act
    rng = np.random.default_rng(seed)
    if name == "random":
        return lambda obs: rng.uniform(-1, 1, (obs[0].shape[0], cfg.n_modules, 2))
    return lambda obs: np.zeros((obs[0].shape[0], cfg.n_modules, 2))


# --- subcommands -----------------------------------------------------------------
def cmd_list(args: argparse.Namespace) -> int:
    from rruav_bench.sim import TASKS

    print(f"{'task':8s} {'N':>2s} {'K':>3s}  formation  description")
    for name, spec in TASKS.items():
        print(f"{name:8s} {spec.n_modules:2d} {spec.n_obstacles:3d}  {spec.formation:9s}  "
              f"{spec.description}")
    from rruav_bench.algos.registry import METHODS, PROFILE_ALIASES, PROFILES

    print(f"\n{'method':8s} learns  description")
    for name, spec in METHODS.items():
        print(f"{name:8s} {'yes' if spec.learns else 'no ':6s}  {spec.description}")
    print(f"\nprofiles: {', '.join(PROFILES)} (baselines/<method>.yaml)")
    print(f"profile aliases: {', '.join(f'{a} = {p}' for a, p in PROFILE_ALIASES.items())}")
    print(f"policies (rollout): {', '.join(POLICIES)}")
    return 0


def cmd_rollout(args: argparse.Namespace) -> int:
    import pandas as pd

    from rruav_bench.io import atomic_write_csv
    from rruav_bench.sim import Sim, heldout_seeds

    if args.episodes < 1 or args.num_envs < 1:
        raise ValueError("--episodes and --num-envs must be >= 1")
    _check_int("--seed", args.seed, 0, SEED_MAX)
    cfg = _config(args)
    seeds = heldout_seeds(args.task, args.episodes) if args.heldout else None
    num_envs = min(args.num_envs, args.episodes)
    sim = Sim(cfg, task=args.task, num_envs=num_envs, seed=args.seed, layout_seeds=seeds)
    act = _policy(args.policy, cfg, sim.spec.n_obstacles, args.seed)
    obs, _ = sim.reset()
    rows: list[dict[str, float]] = []
    start = time.perf_counter()
    while len(rows) < args.episodes:
        obs, _, _, _, info = sim.step(act(obs))
        if len(info["done_envs"]):
            m = info["metrics"]
            for j in range(len(info["done_envs"])):
                if len(rows) < args.episodes:
                    rows.append({"layout_seed": int(info["layout_seed"][j]),
                                 **{k: float(v[j]) for k, v in m.items()}})
            print(f"\r{len(rows)}/{args.episodes} episodes  {time.perf_counter() - start:6.1f} s",
                  end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    frame = pd.DataFrame(rows)
    summary = frame.drop(columns=["layout_seed"]).agg(["mean", "std"]).T
    print(f"{args.task}: {args.policy} policy, {len(rows)} episodes "
          f"({'held-out' if args.heldout else 'training'} layouts), "
          f"{'literal' if args.literal else 'corrected'} model")
    print(summary.to_string(float_format=lambda x: f"{x:9.3f}"))
    if args.out:
        atomic_write_csv(args.out, frame)
        print(f"wrote {args.out}")
    return 0


def cmd_render(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rruav_bench.envs.render import draw_scene
    from rruav_bench.io import atomic_write
    from rruav_bench.sim import Sim

    cfg = _config(args)
    if args.steps < 0 or args.steps > cfg.max_steps:
        raise ValueError(f"--steps must be in [0, {cfg.max_steps}] (max_steps), got {args.steps}")
    sim = Sim(cfg, task=args.task, num_envs=1, layout_seeds=[args.layout_seed], autoreset=False)
    act = _policy(args.policy, cfg, sim.spec.n_obstacles, 0)
    obs, _ = sim.reset()
    trail = [sim.state.pos[0].copy()]
    for _ in range(args.steps):
        obs, *_ = sim.step(act(obs))
        trail.append(sim.state.pos[0].copy())
    fig, ax = plt.subplots(figsize=(5, 5), dpi=120)
    st = sim.state
    draw_scene(ax, st.pos[0], st.slot_of[0], st.obstacles[0], st.goal[0], cfg,
               trails=np.asarray(trail),
               title=f"{args.task} layout {args.layout_seed}, t={args.steps} ({args.policy})")
    atomic_write(args.out, lambda f: fig.savefig(f, format="png"), binary=True)
    plt.close(fig)
    print(f"wrote {args.out}")
    return 0


# --- the suite ---------------------------------------------------------------------
def _key(args: argparse.Namespace):
    from rruav_bench.suite.results import RunKey

    _check_int("--seed", args.seed, 0, SEED_MAX)
    return RunKey(args.profile, args.task, args.method, args.seed)


def default_figs_dir(profile: str, folder: str | None = None) -> Path:
    """``paper_figs/`` for the committed ``quick`` figures, ``paper_figs/<folder>/`` otherwise
    (``folder``: the results folder of the profile, default its name)."""
    return Path("paper_figs") if profile == "quick" else Path("paper_figs") / (folder or profile)


def cmd_train(args: argparse.Namespace) -> int:
    from rruav_bench.suite.runconfig import read_run_config
    from rruav_bench.suite.runner import load_suite, provenance, resolve_config, run_config
    from rruav_bench.suite.sweep import headline

    _check_results(args.results)
    overrides = _run_overrides(args)
    if args.from_config is not None:
        given = [f"--{k}" for k in ("method", "task", "seed", "profile") if getattr(args, k) is not None]
        given += [option for option in ("--set", "--sim") if getattr(args, option[2:])]
        if given:
            raise ValueError(f"--from-config takes the run from the file; drop {', '.join(given)}")
        rc, prov = read_run_config(args.from_config)
        now = provenance()
        for field in ("rruav_bench", "git_commit", "torch"):
            if prov.get(field) not in (None, now[field]):
                print(f"note: {args.from_config} was written by {field} {prov[field]}, this is {now[field]}",
                      file=sys.stderr)
    else:
        missing = [f"--{k}" for k in ("method", "task") if getattr(args, k) is None]
        if missing:
            raise ValueError(f"{' and '.join(missing)} required (or --from-config FILE)")
        args.seed = 0 if args.seed is None else args.seed
        args.profile = args.profile or "smoke"
        key = _key(args)
        rc = overrides.apply(resolve_config(key, load_suite(args.profile)))
    key = rc.key
    started = time.perf_counter()

    def report(fraction: float, message: str) -> None:
        print(f"{key}  {fraction:4.0%}  {message}", file=sys.stderr, flush=True)

    done = run_config(rc, args.results, report=report, tensorboard=args.tensorboard)
    what = "already finished" if done["skipped"] else f"{(time.perf_counter() - started) / 60:.1f} min"
    print(f"{key}: {what}  {headline(done)}")
    print(f"results in {key.path(args.results)}")
    return 0


def cmd_eval(args: argparse.Namespace) -> int:
    from rruav_bench.io import atomic_write_csv
    from rruav_bench.sim import heldout_seeds
    from rruav_bench.suite.evaluation import evaluate
    from rruav_bench.suite.results import CONFIG_FILE, need_file
    from rruav_bench.suite.runconfig import read_run_config
    from rruav_bench.suite.runner import one_torch_thread, run_model

    key = _key(args)
    _check_int("--episodes", args.episodes, 1)
    run_dir = key.path(args.results)
    changes = _model_changes(args)
    if args.rewrite:
        if args.episodes or args.out or args.set or args.sim:
            raise ValueError("eval --rewrite: scores the run's own held-out layouts into its folder; "
                             "it takes neither --episodes, --out nor --sim")
        from rruav_bench.suite.runner import reevaluate

        done = reevaluate(run_dir)
        print(f"{key}: eval.csv, trajectories.npz and run.json rewritten in "
              f"{done['evaluated_again']['seconds']:.0f} s; "
              + "  ".join(f"{k} {v:.3f}" for k, v in done["headline"].items()))
        print(f"then: rruav-bench figs --profile {key.profile} --results {args.results} "
              "(the summary and the figures)")
        return 0
    rc = read_run_config(need_file(run_dir / CONFIG_FILE))[0]
    sim_cfg = rc.sim_config.replace(**changes) if changes else rc.sim_config
    model = run_model(run_dir, rc, sim_cfg)
    n = args.episodes or rc.eval.episodes
    with one_torch_thread():  # as the run's own evaluation: its batch size, one thread
        frame = evaluate(model, sim_cfg, key.task, heldout_seeds(key.task, n), num_envs=rc.eval.num_envs)
    changed = ", ".join(f"{k}={v!r}" for k, v in changes.items())
    print(f"{key}: {n} held-out layouts, deterministic policy"
          + (f", the model changed: {changed}" if changed else ""))
    print(frame.drop(columns=["layout_seed"]).mean().to_string(float_format=lambda x: f"{x:9.3f}"))
    if args.out:
        atomic_write_csv(args.out, frame)
        print(f"wrote {args.out}")
    return 0


def _write_summary(results: Path, profile: str) -> None:
    from rruav_bench.suite.summary import write_summary

    csv, md = write_summary(results, profile)
    print(f"wrote {csv} and {md}")


def _write_figs(results: Path, profile: str, figs: Path | None) -> None:
    from rruav_bench.plots.figures import make_figures

    _write_summary(results, profile)
    for path in make_figures(results, profile, figs or default_figs_dir(profile)):
        print(f"wrote {path}")
    try:
        _write_export(results, profile)
    except ValueError as err:  # a profile without a learned run: its figures stand without it
        print(f"note: no marl-eval export: {err}", file=sys.stderr)


def _write_export(results: Path, profile: str, out: Path | None = None) -> None:
    from rruav_bench.suite.export import write_marl_eval

    path, problems = write_marl_eval(results, profile, out)
    print(f"wrote {path}")
    for problem in problems:
        print(f"note: {path.name}: {problem} (marl-eval's rliable matrices need them equal)", file=sys.stderr)


def _load_writers(*modules: str) -> None:
    """Import now the modules that write a sweep's tables and figures at its end: a sweep
    of hours would otherwise import them from the checkout as it is then, edited or
    half-updated, and lose its last step to an ImportError."""
    for name in ("rruav_bench.suite.summary", "rruav_bench.suite.export", *modules):
        importlib.import_module(name)


def cmd_reproduce(args: argparse.Namespace) -> int:
    from rruav_bench.suite.runner import load_suite, resolve_config
    from rruav_bench.suite.sweep import sweep_runs

    _load_writers("rruav_bench.plots.figures")
    _check_int("--jobs", args.jobs, 1)
    _check_results(args.results)
    overrides = _run_overrides(args)
    suite = load_suite(args.profile)
    keys = [k for k in suite.keys(args.profile)
            if (not args.methods or k.method in args.methods) and (not args.tasks or k.task in args.tasks)
            and (not args.seeds or k.seed in args.seeds)]
    if not keys:
        raise ValueError(f"--tasks/--methods/--seeds: no run of profile {args.profile!r} (tasks: "
                         f"{', '.join(suite.tasks)}; methods: {', '.join(suite.methods)}; seeds: "
                         f"{', '.join(map(str, suite.seeds))})")
    runs = [overrides.apply(resolve_config(k, suite)) for k in keys]  # every run checked before any trains
    name = overrides.folder(args.profile)
    if overrides:
        print(f"{args.profile} with {_overrides_text(overrides)}: its runs go to {args.results / name}",
              file=sys.stderr)
    priors = None
    if args.estimate or args.profile not in QUICK_PROFILES:  # a long sweep: its ETA from the start
        priors = _estimate(runs, suite)
        print(_estimate_line(name, priors, args.jobs, _finished_seconds(runs, args.results)),
              file=sys.stderr)
        if args.estimate:
            return 0
    started = time.perf_counter()
    result = sweep_runs(runs, args.results, jobs=args.jobs, backend=args.backend,
                        ray_address=args.ray_address, priors=priors, tensorboard=args.tensorboard)
    return _sweep_outcome(result, name, started, lambda: _write_figs(args.results, name, args.figs))


def _overrides_text(overrides: Overrides) -> str:
    return " ".join([*(f"--set {k}={v!r}" for k, v in sorted(overrides.learner.items())),
                     *(f"--sim {k}={v!r}" for k, v in sorted(overrides.sim.items()))])


def _sweep_outcome(result: Any, name: str, started: float, write: Any) -> int:
    """Report a sweep, write its summary and figures, list its failures; the exit status."""
    print(f"{name}: {len(result.finished)} run(s) finished, {len(result.failed)} failed, "
          f"{(time.perf_counter() - started) / 60:.1f} min", file=sys.stderr)
    if result.finished:
        write()
    for key, err in result.failed.items():
        print(f"failed: {key}: {err}", file=sys.stderr)
    for key, why in result.busy.items():
        print(f"left to the process training it: {key}: {why}", file=sys.stderr)
    return 0 if result.ok else 1


def cmd_sweep(args: argparse.Namespace) -> int:
    from rruav_bench.suite.ablation import expand, load_sweep, write_cells
    from rruav_bench.suite.sweep import sweep_runs

    _load_writers("rruav_bench.plots.ablation")
    _check_int("--jobs", args.jobs, 1)
    _check_results(args.results)
    overrides = _run_overrides(args)
    grid = load_sweep(args.file)  # every cell checked before anything runs
    for cell in grid.cells:  # an override of what a cell sets would make the cells alike
        for option, given, own in (("--set", overrides.learner, cell.method),
                                   ("--sim", overrides.sim, cell.sim)):
            both = sorted(set(given) & set(own))
            if both:
                raise ValueError(f"{option} {both[0]}: cell {cell.name!r} of {args.file} sets it; an "
                                 "override of every cell would undo it (edit a copy of the file instead)")
    expansion = expand(grid, args.profile, tuple(args.tasks) if args.tasks else None, overrides)
    runs = expansion.runs
    name = overrides.folder(grid.results_profile(args.profile))
    print(f"{args.file}: {len(grid.cells)} cell(s), {len(expansion.aliases)} sharing another's "
          "configuration, "
          f"{len(runs)} run(s) in {args.results / name}"
          + (f" ({_overrides_text(overrides)})" if overrides else ""), file=sys.stderr)
    _print_reused(expansion, grid.profile(args.profile).seeds, args.results)
    if args.estimate:
        priors = _estimate(runs, None)
        print(_estimate_line(name, priors, args.jobs, _finished_seconds(runs, args.results)), file=sys.stderr)
        return 0

    def write() -> None:
        from rruav_bench.plots.ablation import make_ablation_figures
        from rruav_bench.suite.ablation_stats import write_ablation_summary

        print(f"wrote {write_cells(grid, args.profile, args.results, expansion, overrides)}")
        for path in write_ablation_summary(args.results, name):
            print(f"wrote {path}")
        figs = args.figs or default_figs_dir(name if overrides else args.profile, name)
        task = args.tasks[0] if args.tasks else None
        try:
            paths = make_ablation_figures(args.results, name, figs, task=task)
        except ValueError as err:  # nothing to draw yet (only the default finished): the tables stand
            print(f"note: no ablation figures yet: {err}", file=sys.stderr)
            paths = []
        for path in paths:
            print(f"wrote {path}")

    if args.report:  # a grid run in parts: where it stands, from the runs finished so far
        write()
        return 0
    started = time.perf_counter()
    result = sweep_runs(runs, args.results, jobs=args.jobs, backend=args.backend,
                        ray_address=args.ray_address, tensorboard=args.tensorboard)
    return _sweep_outcome(result, name, started, write)


def _print_reused(expansion: Any, seeds: tuple[int, ...], results: Path) -> None:
    """One line per cell and task whose runs are a suite profile's, with how many have finished."""
    from rruav_bench.suite.results import DONE_FILE

    for cell, task in sorted(expansion.reused):
        folder = expansion.folders[cell, task]
        done = sum((results / folder / f"seed_{s}" / DONE_FILE).is_file() for s in seeds)
        rest = "" if done == len(seeds) else (f"; `rruav-bench reproduce --profile {folder.split('/')[0]}` "
                                               "trains the rest")
        print(f"  {task}/{cell}: the runs of {folder} (same configuration and budget), {done} of "
              f"{len(seeds)} seeds finished{rest}", file=sys.stderr)


def cmd_ablate(args: argparse.Namespace) -> int:
    from rruav_bench.suite.ablation import DEFAULT_ABLATION

    args.file = DEFAULT_ABLATION
    args.tasks = [args.task] if args.task else None
    return cmd_sweep(args)


QUICK_PROFILES = ("smoke",)
"""Profiles ``reproduce`` runs without probing each method's speed first (seconds
per run: the probe would cost more than it saves)."""


BUSY_LOAD = 1.0
"""A one-minute load average from which ``--estimate`` warns that its probe shares
the CPU (measured: a leftover training process beside the probe made one run's
estimate 6.1 h against 0.83 h alone)."""


def _estimate(runs: list[RunConfig], suite: SuiteProfile | None) -> dict[RunKey, float]:
    """Each run's estimated training seconds on this machine (one short probe per
    (task, learner), printed), for the sweep's ETA and ``--estimate``. The cells of a
    sweep file share their learner's probe: a cell changes the model or the reward,
    and the update is most of a learning step (docs/performance.md, "A learning step")."""
    from rruav_bench.suite.runner import estimate_seconds

    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else 0.0
    if load >= BUSY_LOAD:
        print(f"estimate: load average {load:.1f} on {os.cpu_count()} cores before the probe: other "
              "processes share the CPU, so the times below are longer than this machine alone gives",
              file=sys.stderr)
    per: dict[tuple[str, str], float] = {}
    for rc in runs:
        key = rc.key
        if (key.task, rc.learner) not in per:
            per[key.task, rc.learner] = estimate_seconds(key, suite=suite, rc=rc)
            print(f"estimate: {key.task}/{rc.learner}: {per[key.task, rc.learner] / 3600:.2f} h per run "
                  "(training, from a short probe on this machine)", file=sys.stderr)
    return {rc.key: per[rc.key.task, rc.learner] for rc in runs}


def _finished_seconds(runs: list[RunConfig], root: str) -> dict[RunKey, float]:
    """The runs of ``runs`` finished under ``root`` with this version's configuration
    (those the sweep skips), with the wall seconds their ``run.json`` records."""
    from rruav_bench.suite.results import read_done
    from rruav_bench.suite.runner import check_folder

    done = {}
    for rc in runs:
        run_dir = rc.key.path(root)
        if check_folder(run_dir, rc.to_dict()):
            done[rc.key] = float(read_done(run_dir).get("wall_seconds", 0.0))
    return done


def _estimate_line(profile: str, priors: dict[RunKey, float], jobs: int,
                   finished: dict[RunKey, float]) -> str:
    """The estimate of the whole sweep, and of what is left of it where some of its
    runs are finished already."""
    def hours(keys: Any) -> float:
        return sum(priors[k] for k in keys) / jobs / 3600

    line = (f"{profile}: about {hours(priors):.1f} h of training at --jobs {jobs} for its {len(priors)} "
            "run(s) (the probe times training steps: the demonstrations, checkpoints and evaluation add "
            "to it)")
    if finished:
        left = [k for k in priors if k not in finished]
        line += (f"; {len(finished)} finished already ({sum(finished.values()) / 3600:.2f} h in their "
                 "run.json, on the machines that ran them), "
                 + (f"{len(left)} left: about {hours(left):.1f} h" if left else "none left to train"))
    return line + "; interrupt it at any time, rerunning resumes"


def cmd_figs(args: argparse.Namespace) -> int:
    _write_figs(args.results, args.profile, args.figs)
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    _write_export(args.results, args.profile, args.out)
    return 0


def cmd_replay(args: argparse.Namespace) -> int:
    from rruav_bench.plots.replay import replay_gif

    key = _key(args)
    out = args.out or Path(f"replay_{key.task}_{key.method}_seed{key.seed}_ep{args.episode}.gif")
    print(f"wrote {replay_gif(key.path(args.results), out, episode=args.episode)}")
    return 0


def _profile_name(value: str) -> str:
    """A ``--profile`` value: an alias reads as its profile (argparse then checks the choices)."""
    from rruav_bench.algos.registry import PROFILE_ALIASES

    return PROFILE_ALIASES.get(value, value)


def _add_profile_arg(p: argparse.ArgumentParser, default: str | None) -> None:
    from rruav_bench.algos.registry import PROFILE_ALIASES, PROFILES

    aliases = ", ".join(f"{a} = {b}" for a, b in PROFILE_ALIASES.items())
    p.add_argument("--profile", type=_profile_name, choices=PROFILES, default=default,
                   help=f"profile (default smoke; old names: {aliases})")


def _results_profile(value: str) -> str:
    """``--profile`` of the commands that read ``results/``: a profile (or an old name of
    one), or the folder of a profile's runs with overrides (``quick+lr_actor=0.0003``,
    ``quick~3f2a1c9b0d``)."""
    from rruav_bench.algos.registry import PROFILES
    from rruav_bench.suite.runconfig import split_overridden

    value = _profile_name(value)
    parts = split_overridden(value)
    if value in PROFILES or (parts is not None and parts[0] in PROFILES):
        return value
    raise argparse.ArgumentTypeError(
        f"invalid choice: {value!r} (choose from {', '.join(PROFILES)}, or the folder of a profile's runs "
        "with overrides: <profile>+KEY=VALUE... or <profile>~HASH)")


def _add_suite_args(p: argparse.ArgumentParser, overridden: bool = False) -> None:
    """``--profile`` and ``--results``; ``overridden``: ``--profile`` may name the folder
    of a profile's runs with overrides (the commands that read ``results/``)."""
    from rruav_bench.algos.registry import PROFILES

    if overridden:
        p.add_argument("--profile", type=_results_profile, default="smoke", metavar="PROFILE",
                       help=f"profile ({', '.join(PROFILES)}; default smoke), or the folder of its runs with "
                       "overrides, e.g. quick+lr_actor=0.0003 (README: Command line)")
    else:
        _add_profile_arg(p, "smoke")
    p.add_argument("--results", type=Path, default=Path("results"), help="results folder (default results/)")


def _add_run_args(p: argparse.ArgumentParser) -> None:
    from rruav_bench.algos.registry import METHODS
    from rruav_bench.sim import TASKS

    p.add_argument("--method", choices=list(METHODS), required=True, help="method of the registry")
    p.add_argument("--task", choices=list(TASKS), required=True, help="task")
    p.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    _add_suite_args(p, overridden=True)


def _add_override_args(p: argparse.ArgumentParser) -> None:
    """``--set`` and ``--sim`` of the commands that train."""
    p.add_argument("--set", action="extend", nargs="+", default=[], metavar="KEY=VALUE",
                   help="learner fields over the profile's (its config dataclass; n_timesteps: the budget), "
                   "e.g. --set lr_actor=3e-4 batch_size=256; values are YAML scalars. Runs with overrides go "
                   "to a profile folder of their own, <profile>+KEY=VALUE... (README: Command line)")
    p.add_argument("--sim", action="extend", nargs="+", default=[], metavar="KEY=VALUE",
                   help="SimConfig fields over the run's model, e.g. --sim gap_penalty=0.2 "
                   "(not n_modules, formation: the task's; nor leader_switch: the method's)")


def _add_sim_args(p: argparse.ArgumentParser, what: str) -> None:
    """``--sim`` of the commands that play a model, and ``--set``, its older name there."""
    p.add_argument("--sim", action="extend", nargs="+", default=[], metavar="KEY=VALUE",
                   help=f"SimConfig overrides {what}")
    p.add_argument("--set", action="extend", nargs="+", default=[], metavar="KEY=VALUE",
                   help="the same as --sim (its older name, kept here: this command has no learner fields; "
                   "in train, reproduce, ablate and sweep --set sets the learner's)")


def _add_backend_args(p: argparse.ArgumentParser) -> None:
    from rruav_bench.suite.sweep import BACKENDS

    p.add_argument("--backend", choices=BACKENDS, default="local",
                   help="local process pool (default) or Ray tasks (docs/scale-out.md)")
    p.add_argument("--ray-address", default=None, metavar="ADDR",
                   help="join this Ray cluster (default: start a local instance of --jobs CPUs)")


def _add_report_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--report", action="store_true",
                   help="train nothing: write cells.json, the tables (summary.md, differences.csv, "
                   "claims.csv, scores.csv) and the figures from the runs finished so far (a grid in parts)")


def _add_sweep_args(p: argparse.ArgumentParser, figs_folder: str = "<name>-<profile>") -> None:
    """``--jobs``, ``--figs`` and the backend options of every command that runs a sweep."""
    p.add_argument("--tensorboard", type=Path, default=None, metavar="DIR",
                   help="also write the learners' training scalars as TensorBoard events under "
                   "DIR/<profile>/<task>/<method>/seed_<n> (SB3's logger; pip install -e '.[tensorboard]')")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                   help="runs at once on this machine (default: one per core)")
    p.add_argument("--figs", type=Path, default=None,
                   help=f"figures folder (default paper_figs/ for quick, paper_figs/{figs_folder}/ "
                   "otherwise)")
    _add_backend_args(p)


# --- parser ------------------------------------------------------------------------
def _add_model_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--task", default="gate", help="task (see `rruav-bench list`); default gate")
    p.add_argument("--literal", action="store_true",
                   help="the paper's literal model (SimConfig.paper_literal()) instead of the corrected one")
    _add_sim_args(p, "of the task's model, e.g. --sim leader_switch=false k=0.8")
    p.add_argument("--policy", choices=POLICIES, default="homing",
                   help="hand policy: homing (leader to goal, aux to assigned slots), random, still")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="rruav-bench",
        description="Benchmark of multi-agent RL on reconfigurable UAVs (DMADDPG and baselines).",
    )
    from rruav_bench import __version__

    parser.add_argument("--version", action="version", version=f"rruav-bench {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    from rruav_bench.algos.registry import METHODS
    from rruav_bench.sim import TASKS

    p = sub.add_parser("list", help="list the tasks, methods, profiles and hand policies")
    p.set_defaults(func=cmd_list)

    p = sub.add_parser("train", help="one run: train a method (resuming if interrupted), evaluate, write")
    p.add_argument("--method", choices=list(METHODS), help="method of the registry (required without "
                   "--from-config)")
    p.add_argument("--task", choices=list(TASKS), help="task (required without --from-config)")
    p.add_argument("--seed", type=int, default=None, help="training seed (default 0)")
    _add_profile_arg(p, None)
    p.add_argument("--results", type=Path, default=Path("results"), help="results folder (default results/)")
    p.add_argument("--from-config", type=Path, default=None, metavar="CONFIG_JSON",
                   help="rerun the run a config.json describes (from the file alone, not baselines/); "
                   "it goes to the same place under --results")
    p.add_argument("--tensorboard", type=Path, default=None, metavar="DIR",
                   help="also write the learners' training scalars as TensorBoard events under "
                   "DIR/<profile>/<task>/<method>/seed_<n> (SB3's logger; pip install -e '.[tensorboard]')")
    _add_override_args(p)
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("eval", help="evaluate a trained run on its task's held-out layouts")
    _add_run_args(p)
    p.add_argument("--episodes", type=int, default=None, help="held-out layouts (default: the run's)")
    p.add_argument("--out", type=Path, help="write one CSV row per layout here (results/ is not touched)")
    _add_sim_args(p, "of the run's: score it under a changed model, e.g. --sim conflict_gain=0 "
                  "(results/ is not touched)")
    p.add_argument("--rewrite", action="store_true",
                   help="score the finished run again with this version's evaluation, in its folder "
                        "(eval.csv, trajectories.npz, run.json's headline; training untouched)")
    p.set_defaults(func=cmd_eval)

    p = sub.add_parser("reproduce", help="the whole suite of a profile, then summary and figures")
    _add_suite_args(p)
    p.add_argument("--methods", nargs="*", choices=list(METHODS), help="only these methods")
    p.add_argument("--tasks", nargs="*", choices=list(TASKS), help="only these tasks")
    p.add_argument("--seeds", nargs="*", type=int, help="only these of the profile's seeds (a long sweep "
                   "in parts: docs/results.md)")
    p.add_argument("--estimate", action="store_true",
                   help="only estimate the training time on this machine (always done for paper)")
    _add_override_args(p)
    _add_sweep_args(p, figs_folder="<profile>")
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser("ablate", help="the DMADDPG ablation grid (baselines/ablations/dmaddpg.yaml)")
    _add_suite_args(p)
    p.add_argument("--task", choices=list(TASKS), default=None, help="only this task of the grid")
    p.add_argument("--estimate", action="store_true",
                   help="only estimate the grid's training time on this machine (runs still to train)")
    _add_report_arg(p)
    _add_override_args(p)
    _add_sweep_args(p)
    p.set_defaults(func=cmd_ablate)

    p = sub.add_parser("sweep", help="run any ablation / sweep file (the format: baselines/ablations/)")
    p.add_argument("file", type=Path, help="a sweep file, e.g. baselines/ablations/dmaddpg.yaml")
    _add_suite_args(p)
    p.add_argument("--tasks", nargs="*", choices=list(TASKS), help="only these of the file's tasks")
    p.add_argument("--estimate", action="store_true",
                   help="only estimate the file's training time on this machine (runs still to train)")
    _add_report_arg(p)
    _add_override_args(p)
    _add_sweep_args(p)
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("figs", help="summary and figures of a profile from results/ only")
    _add_suite_args(p, overridden=True)
    p.add_argument("--figs", type=Path, default=None,
                   help="figures folder (default paper_figs/ for quick, paper_figs/<profile>/ otherwise)")
    p.set_defaults(func=cmd_figs)

    p = sub.add_parser("export", help="a profile's results in marl-eval's JSON format (docs/results.md)")
    _add_suite_args(p, overridden=True)
    p.add_argument("--out", type=Path, default=None,
                   help="JSON file to write (default <results>/<profile>/marl_eval.json)")
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("replay", help="one recorded held-out episode of a run as an animated GIF")
    _add_run_args(p)
    p.add_argument("--episode", type=int, default=0, help="index in trajectories.npz (default 0)")
    p.add_argument("--out", type=Path, default=None, help="GIF file (default replay_<task>_<method>_...gif)")
    p.set_defaults(func=cmd_replay)

    p = sub.add_parser("rollout", help="run a hand policy on a task and report episode metrics")
    _add_model_args(p)
    p.add_argument("--episodes", type=int, default=16, help="episodes to run (default 16)")
    p.add_argument("--num-envs", type=int, default=16, help="environments stepped together")
    p.add_argument("--seed", type=int, default=0, help="seed of the layout stream and the policy")
    p.add_argument("--heldout", action="store_true", help="use the task's held-out evaluation layouts")
    p.add_argument("--out", type=Path, help="write one CSV row of metrics per episode here")
    p.set_defaults(func=cmd_rollout)

    p = sub.add_parser("render", help="draw a layout (after --steps of a policy) to PNG")
    _add_model_args(p)
    p.add_argument("--layout-seed", type=int, default=0, help="layout seed (default 0)")
    p.add_argument("--steps", type=int, default=0, help="steps of the policy before drawing")
    p.add_argument("--out", type=Path, required=True, help="PNG file to write")
    p.set_defaults(func=cmd_render)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, RuntimeError, OSError) as err:
        print(f"rruav-bench {args.command}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
