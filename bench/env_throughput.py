"""Environment throughput: the batched ``Sim`` against VMAS and MPE2.

What it measures, in agent-steps/s and env-steps/s (one env-step = one step of one
environment; agent-steps = env-steps x agents; every environment here has 5 agents):

1. ``rruav_bench.sim.Sim`` (task ``paper``: N=5 modules, K=12 obstacles) at 1, 64,
   1024 and 4096 environments;
2. the PettingZoo env ``rruav_bench.envs.rruav_nav_v0`` (parallel API, 1 environment,
   dict actions) when it is importable;
3. VMAS ``navigation`` (n_agents=5, device ``cpu``, continuous actions) at the same
   environment counts, when ``vmas`` is installed (the ``bench`` extra);
4. PettingZoo MPE2 ``simple_spread_v3`` (N=5, continuous actions, parallel API,
   1 environment), when ``mpe2`` is installed;
5. the ratios named by the project's goals: ``Sim@1024 / VMAS@1024`` (goal >= 10x; >= 20x with
   ``--sim`` levers on) and
   ``rruav_nav_v0 / simple_spread`` in env-steps/s (goal >= 3x), plus Sim/VMAS at every
   environment count.

How: every environment has 250-step episodes (``Sim``'s default ``max_steps``,
``max_steps=250`` for VMAS, ``max_cycles=250`` for MPE2) and the timed loop includes
the resets: ``Sim`` auto-resets finished environments itself (a new seeded layout per
episode); VMAS does not, so the loop calls ``env.reset()`` when every environment is
done and ``env.reset_at(i)`` for each done one otherwise (VMAS's cheapest correct
reset); the PettingZoo environments are reset when their agent list is empty. Random
actions (uniform over each action space, from a seeded ``np.random.default_rng``) are
generated before timing, as a pool of at most :data:`POOL_STEPS` steps that the loop
cycles through.

Each measurement is warmed up (the numba kernels, reset path included, are compiled once
up front), then timed with ``time.perf_counter`` over *windows*. A window starts from a
fresh reset and spans a whole number of episodes, so it holds exactly the share of
resets of steady-state training (one per 250 steps): the first is one episode, the
next ones are sized from the fastest so far to last about ``--seconds / --max-windows``
(more episodes for fast configurations). Windows are
repeated until at least ``--min-steps`` steps were timed (500: two episode ends) and
either the ``--seconds`` time box (3 s) is used up or ``--max-windows`` (5) were timed;
the fastest window is reported, with the slowest/fastest spread, because the machine
may be shared (the load average is printed before and after). ``--quick``: 250 steps,
1 s, 3 windows. A configuration slower than the time box (VMAS at 4096 environments)
runs its minimum steps regardless.

Torch runs with ``torch.set_num_threads(cores)`` unless ``--torch-threads`` says
otherwise; numba uses its default thread count (``NUMBA_NUM_THREADS``).

Usage::

    python bench/env_throughput.py [--quick] [--out FILE.md]
"""

from __future__ import annotations

import argparse
import importlib
import importlib.metadata
import math
import os
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Protocol

import numpy as np
import yaml
from benchlib import Report, Samples, load_average, verdict, versions  # bench/ is on sys.path

EPISODE_STEPS = 250
"""Episode length of every environment measured here."""
N_AGENTS = 5
ENV_COUNTS = (1, 64, 1024, 4096)
POOL_STEPS = 100
"""At most this many steps of random actions are pre-generated, then cycled."""
POOL_BYTES = 64 * 2**20
"""... and at most this much memory for them."""
WARMUP_STEPS = 10
MAX_EPISODES = 40
"""Episodes per window, at most."""
SIM_TASK = "paper"
VMAS_SCENARIO = "navigation"
RATIO_ENVS = 1024
SIM_VMAS_GOAL = 10.0
#: the goal with learning levers on (``--sim``): the issue on the paper's task keeps the
#: Sim at >= 20x VMAS with every new model lever on
SIM_VMAS_LEVERS_GOAL = 20.0
PZ_MPE_GOAL = 3.0

SIM = "Sim (paper)"
PZ = "rruav_nav_v0 (PettingZoo)"
VMAS = "VMAS navigation"
#: the MPE2 modules of simple_spread, newest first (mpe2 1.2 has v4 only, earlier releases v3)
MPE_MODULES = ("mpe2.simple_spread_v4", "mpe2.simple_spread_v3")


def mpe_module() -> str | None:
    """The newest simple_spread module the installed mpe2 provides (None: none)."""
    return next((m for m in MPE_MODULES if importable(m)), None)


MPE = "MPE2 simple_spread"


# =====================================================================================
# Runners: one per environment family, stepping a pre-generated action pool
# =====================================================================================
class Runner(Protocol):
    """A ready environment: ``reset`` restarts every episode, ``step(i)`` takes one
    step with the ``i``-th pooled action (resetting finished episodes) and returns how
    many episodes ended in it."""

    def reset(self) -> None: ...

    def step(self, i: int) -> int: ...


def pool_size(steps: int, floats_per_step: int) -> int:
    """Steps of actions to pre-generate: ``steps`` capped by the pool limits."""
    by_bytes = max(1, POOL_BYTES // (8 * floats_per_step))
    return max(1, min(steps, POOL_STEPS, by_bytes))


class SimRunner:
    """``rruav_bench.sim.Sim`` with ``(E, N, 2)`` float64 actions in [-1, 1]."""

    #: ``SimConfig`` overrides of the task's model (``--sim``: the learning levers)
    overrides: ClassVar[dict[str, Any]] = {}

    def __init__(self, num_envs: int, steps: int, seed: int = 0) -> None:
        from rruav_bench.sim import Sim, task_config

        self.sim = Sim(task_config(SIM_TASK, **self.overrides), task=SIM_TASK, num_envs=num_envs, seed=seed)
        n = self.sim.cfg.n_modules
        rng = np.random.default_rng(seed)
        size = pool_size(steps, num_envs * n * 2)
        self.actions = rng.uniform(-1.0, 1.0, (size, num_envs, n, 2))
        self.size = size

    def reset(self) -> None:
        self.sim.reset(seed=0)

    def step(self, i: int) -> int:
        info = self.sim.step(self.actions[i % self.size])[4]
        return len(info["done_envs"])


class VmasRunner:
    """VMAS ``navigation`` with per-agent ``(E, 2)`` float32 tensors in [-1, 1]."""

    def __init__(self, num_envs: int, steps: int, seed: int = 0) -> None:
        import torch
        import vmas

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self.env = vmas.make_env(
                scenario=VMAS_SCENARIO, num_envs=num_envs, device="cpu",
                continuous_actions=True, n_agents=N_AGENTS, seed=seed,
                max_steps=EPISODE_STEPS,
            )
        self.num_envs = num_envs
        rng = np.random.default_rng(seed)
        size = pool_size(steps, num_envs * N_AGENTS * 2)
        spaces = self.env.action_space
        self.actions: list[list[Any]] = []
        for _ in range(size):
            step_actions = []
            for space in spaces:
                low, high = space.low, space.high
                a = rng.uniform(low, high, (num_envs, *space.shape)).astype(np.float32)
                step_actions.append(torch.from_numpy(a))
            self.actions.append(step_actions)
        self.size = size

    def reset(self) -> None:
        self.env.reset()

    def step(self, i: int) -> int:
        dones = self.env.step(self.actions[i % self.size])[2]
        n_done = int(dones.sum())
        if n_done == self.num_envs:
            self.env.reset()
        elif n_done:
            for e in dones.nonzero().flatten().tolist():
                self.env.reset_at(e)
        return n_done


class ParallelRunner:
    """A PettingZoo parallel env, reset when its agent list is empty."""

    def __init__(self, make: Callable[[], Any], steps: int, seed: int = 0) -> None:
        self.env = make()
        self.seed = seed
        self.env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        size = pool_size(steps, 8 * len(self.env.possible_agents))
        self.actions = [
            {a: _sample(self.env.action_space(a), rng) for a in self.env.possible_agents}
            for _ in range(size)
        ]
        self.size = size

    def reset(self) -> None:
        self.env.reset(seed=self.seed)

    def step(self, i: int) -> int:
        env = self.env
        env.step(self.actions[i % self.size])
        if not env.agents:
            env.reset()
            return 1
        return 0


def _sample(space: Any, rng: np.random.Generator) -> np.ndarray:
    """A uniform draw from a bounded gymnasium ``Box``."""
    return rng.uniform(space.low, space.high, space.shape).astype(space.dtype)


def make_pz_env() -> Any:
    from rruav_bench.envs import rruav_nav_v0

    return rruav_nav_v0.parallel_env(task=SIM_TASK, render_mode=None)


def make_mpe_env() -> Any:
    module = mpe_module()
    if module is None:
        raise ImportError(f"none of {', '.join(MPE_MODULES)} is importable (pip install -e .[bench])")
    return importlib.import_module(module).parallel_env(
        N=N_AGENTS, max_cycles=EPISODE_STEPS, continuous_actions=True
    )


# =====================================================================================
# Measuring
# =====================================================================================
@dataclass(frozen=True)
class Window:
    """One timed stretch: ``steps`` steps from a fresh reset."""

    steps: int
    seconds: float
    episodes: int  # ended inside it, summed over the environments

    @property
    def seconds_per_step(self) -> float:
        return self.seconds / self.steps


@dataclass(frozen=True)
class Plan:
    """How long to measure (see the module docstring)."""

    min_steps: int
    seconds: float
    max_windows: int

    def window_steps(self, seconds_per_step: float) -> int:
        """Whole episodes lasting about ``seconds / max_windows``, at least one."""
        target = self.seconds / self.max_windows
        fit = math.floor(target / max(seconds_per_step, 1e-9) / EPISODE_STEPS)
        return EPISODE_STEPS * min(MAX_EPISODES, max(1, fit))

    def more(self, windows: Sequence[Window]) -> bool:
        """Whether to time another window after ``windows``."""
        if sum(w.steps for w in windows) < self.min_steps:
            return True
        return len(windows) < self.max_windows and sum(w.seconds for w in windows) < self.seconds


@dataclass(frozen=True)
class Result:
    name: str
    num_envs: int | None  # None: not measured
    windows: tuple[Window, ...] = ()
    note: str = ""

    @property
    def ok(self) -> bool:
        return bool(self.windows)

    @property
    def best(self) -> Window:
        return min(self.windows, key=lambda w: w.seconds_per_step)

    @property
    def env_steps_per_s(self) -> float:
        """Of the fastest window."""
        return (self.num_envs or 0) / self.best.seconds_per_step if self.ok else math.nan

    @property
    def agent_steps_per_s(self) -> float:
        return N_AGENTS * self.env_steps_per_s

    @property
    def spread(self) -> float:
        """Slowest over fastest window, per step: 1 on a quiet machine."""
        return Samples([w.seconds_per_step for w in self.windows]).slowest_over_fastest

    @property
    def steps(self) -> int:
        return sum(w.steps for w in self.windows)

    @property
    def episodes(self) -> int:
        return sum(w.episodes for w in self.windows)

    @property
    def seconds(self) -> float:
        return sum(w.seconds for w in self.windows)


def time_steps(runner: Runner, steps: int) -> tuple[float, int]:
    """Seconds for ``steps`` steps from a fresh reset, and the episodes that ended."""
    runner.reset()
    ended = 0
    step = runner.step
    t0 = time.perf_counter()
    for i in range(steps):
        ended += step(i)
    return time.perf_counter() - t0, ended


def measure(
    name: str, num_envs: int, factory: Callable[[int], Runner], plan: Plan
) -> Result:
    """Warm up, then time windows: the first is one episode, the others are sized from
    the fastest so far. ``factory(steps)`` builds the runner."""
    runner = factory(POOL_STEPS)
    time_steps(runner, WARMUP_STEPS)
    windows: list[Window] = []
    steps = EPISODE_STEPS
    while plan.more(windows):
        windows.append(Window(steps, *time_steps(runner, steps)))
        steps = plan.window_steps(min(w.seconds_per_step for w in windows))
    return Result(name, num_envs, tuple(windows))


def warm_up_sim() -> None:
    """Compile the numba kernels once (step, observations, reset path)."""
    runner = SimRunner(num_envs=2, steps=1)
    time_steps(runner, EPISODE_STEPS + 1)


def importable(module: str) -> bool:
    try:
        importlib.import_module(module)
    except Exception:  # any failure (missing, half-written) means "not measurable"
        return False
    return True


def run_all(env_counts: Sequence[int], plan: Plan, log: Callable[[str], None]) -> list[Result]:
    results: list[Result] = []

    def record(result: Result) -> None:
        results.append(result)
        if result.ok:
            log(f"  {result.name} @ {result.num_envs}: {result.agent_steps_per_s:,.0f} "
                f"agent-steps/s (fastest of {len(result.windows)} windows, "
                f"{result.steps} steps in {result.seconds:.2f} s, spread {result.spread:.2f}x)")
        else:
            log(f"  {result.name}: {result.note}")

    if importable("rruav_bench.sim"):
        warm_up_sim()
        for e in env_counts:
            record(measure(SIM, e, lambda s, e=e: SimRunner(e, s), plan))
    else:
        record(Result(SIM, None, note="n/a (not importable)"))

    if importable("rruav_bench.envs.rruav_nav_v0"):
        record(measure(PZ, 1, lambda s: ParallelRunner(make_pz_env, s), plan))
    else:
        record(Result(PZ, None, note="n/a (not importable)"))

    if importable("vmas"):
        for e in env_counts:
            record(measure(VMAS, e, lambda s, e=e: VmasRunner(e, s), plan))
    else:
        record(Result(VMAS, None, note="n/a (vmas not installed: pip install -e .[bench])"))

    if mpe_module() is not None:
        record(measure(MPE, 1, lambda s: ParallelRunner(make_mpe_env, s), plan))
    elif importable("mpe2"):
        record(Result(MPE, None, note=f"n/a (mpe2 installed without any of {', '.join(MPE_MODULES)})"))
    else:
        record(Result(MPE, None, note="n/a (mpe2 not installed: pip install -e .[bench])"))
    return results


# =====================================================================================
# Reporting
# =====================================================================================
def find(results: Sequence[Result], name: str, num_envs: int) -> Result | None:
    for r in results:
        if r.name == name and r.num_envs == num_envs and r.ok:
            return r
    return None


@dataclass(frozen=True)
class Ratio:
    label: str
    value: float  # nan: not measurable
    goal: float | None

    @property
    def status(self) -> str:
        return verdict(self.value, self.goal)


def ratios(results: Sequence[Result], env_counts: Sequence[int]) -> list[Ratio]:
    def ratio(a: Result | None, b: Result | None) -> float:
        return a.env_steps_per_s / b.env_steps_per_s if a and b else math.nan

    out = [
        Ratio(
            f"Sim@{RATIO_ENVS} / VMAS@{RATIO_ENVS} (agent-steps/s)",
            ratio(find(results, SIM, RATIO_ENVS), find(results, VMAS, RATIO_ENVS)),
            SIM_VMAS_LEVERS_GOAL if SimRunner.overrides else SIM_VMAS_GOAL,
        ),
        Ratio(
            "rruav_nav_v0 / simple_spread (env-steps/s, 1 env)",
            ratio(find(results, PZ, 1), find(results, MPE, 1)),
            PZ_MPE_GOAL,
        ),
    ]
    out += [
        Ratio(f"Sim@{e} / VMAS@{e}", ratio(find(results, SIM, e), find(results, VMAS, e)), None)
        for e in env_counts
    ]
    return out


def _num(x: float) -> str:
    return "n/a" if math.isnan(x) else f"{x:,.0f}"


def results_table(results: Sequence[Result]) -> list[str]:
    lines = [
        "| Environment | Envs | Agent-steps/s | Env-steps/s | Steps timed "
        "| Episodes ended | Time (s) | Windows (slowest/fastest) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in results:
        if r.ok:
            lines.append(
                f"| {r.name} | {r.num_envs} | {_num(r.agent_steps_per_s)} "
                f"| {_num(r.env_steps_per_s)} | {r.steps} | {r.episodes} | {r.seconds:.2f} "
                f"| {len(r.windows)} ({r.spread:.2f}×) |"
            )
        else:
            lines.append(f"| {r.name} | – | {r.note} | | | | | |")
    return lines


def ratio_table(rows: Sequence[Ratio]) -> list[str]:
    lines = ["| Ratio | Value | Goal | Status |", "|---|---:|---:|---|"]
    for r in rows:
        value = "n/a" if math.isnan(r.value) else f"{r.value:.2f}×"
        goal = f"≥ {r.goal:g}×" if r.goal is not None else ""
        lines.append(f"| {r.label} | {value} | {goal} | {r.status} |")
    return lines


DISTRIBUTIONS = ("rruav-bench", "numpy", "numba", "torch", "pettingzoo", "vmas", "mpe2")


def machine(torch_threads: int | None, requested: bool) -> list[str]:
    import numba

    if torch_threads is None:
        torch_line = "torch not installed"
    else:
        why = "--torch-threads" if requested else "the default: the core count"
        torch_line = f"{torch_threads} (torch.set_num_threads, {why})"
    numba_why = "NUMBA_NUM_THREADS" if "NUMBA_NUM_THREADS" in os.environ else "numba's default"
    return [
        f"- torch threads: {torch_line}; numba threads: {numba.get_num_threads()} "
        f"({numba_why}, threading layer {numba_layer()})",
        f"- versions: {versions(DISTRIBUTIONS)}",
    ]


def numba_layer() -> str:
    """numba's threading layer, known only once a parallel kernel has run."""
    import numba

    try:
        return str(numba.threading_layer())
    except ValueError:
        return "not yet chosen"


def report(results: Sequence[Result], env_counts: Sequence[int]) -> list[str]:
    return [
        "",
        *results_table(results),
        "",
        *ratio_table(ratios(results, env_counts)),
    ]


# =====================================================================================
# Command line
# =====================================================================================
def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="shorter measurements (1 episode)")
    p.add_argument("--out", type=Path, help="also write the report as Markdown to this file")
    p.add_argument("--envs", type=int, nargs="+", default=list(ENV_COUNTS),
                   help=f"environment counts for Sim and VMAS (default {list(ENV_COUNTS)})")
    p.add_argument("--min-steps", type=int, help="steps timed per measurement, at least")
    p.add_argument("--seconds", type=float, help="time box per measurement (s)")
    p.add_argument("--max-windows", type=int, help="timed windows per measurement, at most")
    p.add_argument("--torch-threads", type=int, help="torch.set_num_threads (default: cores)")
    p.add_argument("--check-envs", action="store_true",
                   help="time nothing: build and step every comparison env once, print which module each "
                   "is, and fail if one is missing (CI)")
    p.add_argument("--sim", nargs="*", default=[], metavar="KEY=VALUE",
                   help="SimConfig overrides of the Sim rows (the learning levers: goal_distance=geodesic)")
    args = p.parse_args(argv)
    args.sim = {k: yaml.safe_load(v) for k, _, v in (item.partition("=") for item in args.sim)}
    if args.min_steps is None:
        args.min_steps = EPISODE_STEPS if args.quick else 2 * EPISODE_STEPS
    if args.seconds is None:
        args.seconds = 1.0 if args.quick else 3.0
    if args.max_windows is None:
        args.max_windows = 3 if args.quick else 5
    if min(args.min_steps, args.max_windows, *args.envs) < 1 or args.seconds <= 0:
        p.error("--min-steps, --max-windows, --envs and --seconds must be positive")
    return args


def set_torch_threads(requested: int | None) -> int | None:
    try:
        import torch
    except ImportError:
        return None
    torch.set_num_threads(requested or os.cpu_count() or 1)
    return torch.get_num_threads()


def check_envs() -> int:
    """Build every env the bench compares, step it once and name it; 1 if any is missing."""
    runners = {PZ: lambda: ParallelRunner(make_pz_env, 1), VMAS: lambda: VmasRunner(2, 1),
               MPE: lambda: ParallelRunner(make_mpe_env, 1)}
    failed = 0
    for name, make in runners.items():
        try:
            runner = make()
            runner.reset()
            runner.step(0)
        except Exception as err:  # what a user of the bench would meet
            failed += 1
            print(f"MISSING {name}: {type(err).__name__}: {err}")
            continue
        module = {PZ: "rruav_bench.envs.rruav_nav_v0", VMAS: f"vmas {VMAS_SCENARIO}", MPE: mpe_module()}[name]
        print(f"ok {name}: {module}")
    print(f"- versions: {versions(DISTRIBUTIONS)}")
    return 1 if failed else 0


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    if args.check_envs:
        return check_envs()
    SimRunner.overrides = args.sim
    torch_threads = set_torch_threads(args.torch_threads)
    plan = Plan(args.min_steps, args.seconds, args.max_windows)
    load_at_start = load_average()
    print("measuring ...", flush=True)
    results = run_all(args.envs, plan, lambda s: print(s, flush=True))
    out = Report(echo=lambda line: None)  # printed whole at the end, after the progress lines
    out(f"Environment throughput ({'quick' if args.quick else 'full'} run: windows of whole "
        f"{EPISODE_STEPS}-step episodes, resets included; per measurement >= {plan.min_steps} steps, "
        f"{plan.seconds:g} s time box, fastest of <= {plan.max_windows} windows reported)")
    out()
    out.header([
        *machine(torch_threads, args.torch_threads is not None),
        f"- Sim model: task {SIM_TASK!r} default" + (
            "" if not args.sim else " with " + ", ".join(f"{k}={v}" for k, v in args.sim.items())),
    ], load_at_start=load_at_start)
    out(f"- load average at the end: {load_average()}")
    out.extend(report(results, args.envs))
    print("\n" + "\n".join(out.lines))
    out.write(args.out)
    if args.out is not None:
        print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
