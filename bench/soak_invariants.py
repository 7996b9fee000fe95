"""Invariant soak: many random-action episodes, every step and every episode checked.

What it measures: whether any invariant of DESIGN §1
(:mod:`rruav_bench.sim.invariants`: finite state, observations and rewards;
modules inside the arena and, with hard obstacles, outside every cylinder;
docked slots unique and docked aux exactly at their slots; speeds; rewards
<= 0; episode metrics in range) is ever violated, over ``--episodes``
(10 000) full-length episodes split evenly over every task of
``rruav_bench.sim.TASKS`` x both models (``default`` = ``task_config(task)``,
``literal`` = ``task_config(task, base=SimConfig.paper_literal())``, which keeps
the task's ``n_modules`` and ``formation``) x the leader switch on and off.

How: each group (task, model, switch) runs batched ``Sim``s of at most
``--num-envs`` environments (``autoreset=False``, so the last state of every
episode is checked too, then ``reset()`` for the next round). At every reset
each environment draws a policy for the episode: a third uniform random
actions in ``[-1, 1]^2`` (norms above 1 are clipped by the simulator); the rest
``HomingPolicy`` (the aux fly to their assigned slots and follow the leader:
docking, combined flight) plus Gaussian noise of std 0.05, 0.2 or 0.5, with a
per-step chance of 0, 2 % or 10 % of a uniform random action instead (splits
and re-docking). ``step_violations`` checks the state, observations and
rewards after every step, ``metric_violations`` the metrics of every finished
episode. Everything is seeded by ``--seed`` and the group, not by the order of
the groups: rerunning one group with ``--tasks/--models/--switch`` reproduces it.

Prints one row per group: episodes, env-steps, docking events (steps at which
an aux docked, the ``merges`` metric, summed), splits, the share of episodes
with at least one docking, the mean docked fraction, violations and wall time;
then the first violations with their reproducer (group, seed, round, step).
Exits 1 on any violation.

Usage::

    OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1 python bench/soak_invariants.py \\
        [--episodes 10000] [--seed 0] [--num-envs 256] [--tasks ...] [--models ...] [--switch ...]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass, field

import numba
import numpy as np

from rruav_bench.sim import TASKS, Sim, SimConfig, task_config
from rruav_bench.sim.heuristic import HomingPolicy
from rruav_bench.sim.invariants import metric_violations, nonfinite_violations, step_violations

MODELS = ("default", "literal")
SWITCH = ("on", "off")
NOISE_STD = (0.05, 0.2, 0.5)
RANDOM_STEP_PROB = (0.0, 0.02, 0.1)
UNIFORM_SHARE = 1 / 3
SHOW = 20  # violations printed in full


@dataclass
class Group:
    """Tallies of one (task, model, switch) group."""

    task: str
    model: str
    switch: str
    episodes: int = 0
    env_steps: int = 0
    merges: float = 0.0
    splits: float = 0.0
    docked_episodes: int = 0
    docked_fraction_sum: float = 0.0
    violations: int = 0
    seconds: float = 0.0
    examples: list[str] = field(default_factory=list)


def group_config(task: str, model: str, switch: str) -> SimConfig:
    """The model of a group (the task's default length, 250 steps)."""
    base = SimConfig.paper_literal() if model == "literal" else None
    return task_config(task, base=base, leader_switch=switch == "on")


def group_seeds(seed: int, task: str, model: str, switch: str) -> tuple[int, np.random.Generator]:
    """(Sim seed, action generator) of a group, from ``--seed`` and the group alone."""
    key = [seed, list(TASKS).index(task), MODELS.index(model), SWITCH.index(switch)]
    sim_ss, act_ss = np.random.SeedSequence(key).spawn(2)
    return int(sim_ss.generate_state(1, dtype=np.uint32)[0]), np.random.default_rng(act_ss)


def draw_policies(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per env: (uniform random, noise std, per-step random-action probability)."""
    uniform = rng.random(n) < UNIFORM_SHARE
    return uniform, rng.choice(NOISE_STD, n), rng.choice(RANDOM_STEP_PROB, n)


def run_group(g: Group, episodes: int, max_envs: int, seed: int) -> None:
    """Run ``episodes`` checked episodes of group ``g`` (in rounds of at most ``max_envs``)."""
    cfg = group_config(g.task, g.model, g.switch)
    sim_seed, rng = group_seeds(seed, g.task, g.model, g.switch)
    rounds = math.ceil(episodes / max_envs)
    n_envs = math.ceil(episodes / rounds)
    sim = Sim(cfg, task=g.task, num_envs=n_envs, seed=sim_seed, autoreset=False)
    homing = HomingPolicy(cfg, sim.spec.n_obstacles)
    shape = (n_envs, cfg.n_modules, 2)
    start = time.perf_counter()

    def record(found: list[str], rnd: int, step: int) -> None:
        g.violations += len(found)
        for v in found[: max(0, SHOW - len(g.examples))]:
            g.examples.append(
                f"{g.task}/{g.model}/switch {g.switch} (--seed {seed}: Sim seed {sim_seed}, "
                f"{n_envs} envs) round {rnd} step {step}: {v}"
            )

    for rnd in range(rounds):
        obs, _ = sim.reset()
        record(step_violations(sim.state, cfg, obs), rnd, 0)
        uniform, noise, p_random = draw_policies(rng, n_envs)
        for step in range(1, cfg.max_steps + 1):
            acts = homing.act(obs) + noise[:, None, None] * rng.normal(size=shape)
            rand = uniform[:, None] | (rng.random(shape[:2]) < p_random[:, None])
            acts = np.where(rand[..., None], rng.uniform(-1.0, 1.0, shape), acts)
            obs, rew, _, _, info = sim.step(acts)
            found = step_violations(sim.state, cfg, obs, rew)
            done = info["done_envs"]
            if len(done):
                m = info["metrics"]
                fin = info["final_obs"]
                found += nonfinite_violations({"final_obs[0]": fin[0], "final_obs[1]": fin[1]}, done)
                found += metric_violations(m, cfg, done)
                g.episodes += len(done)
                g.merges += float(np.nansum(m["merges"]))
                g.splits += float(np.nansum(m["splits"]))
                g.docked_episodes += int((m["merges"] > 0).sum())
                g.docked_fraction_sum += float(np.nansum(m["docked_fraction"]))
            g.env_steps += n_envs
            record(found, rnd, step)
            if len(done):
                if len(done) != n_envs:  # fixed-length episodes end together
                    record([f"episode_end: env -: only {len(done)} of {n_envs} envs done"], rnd, step)
                break
    g.seconds = time.perf_counter() - start


def table(groups: list[Group]) -> str:
    """Markdown table of the groups and their total."""
    head = ["task", "model", "switch", "episodes", "env-steps", "dockings", "splits",
            "ep. docked", "docked frac.", "violations", "wall s"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]

    def row(cells: list[str], g: Group) -> str:
        n = max(g.episodes, 1)
        cells += [str(g.episodes), str(g.env_steps), f"{g.merges:.0f}", f"{g.splits:.0f}",
                  f"{g.docked_episodes / n:.3f}", f"{g.docked_fraction_sum / n:.3f}",
                  str(g.violations), f"{g.seconds:.1f}"]
        return "| " + " | ".join(cells) + " |"

    total = Group("all", "", "")
    for g in groups:
        lines.append(row([g.task, g.model, g.switch], g))
        for f in ("episodes", "env_steps", "merges", "splits", "docked_episodes", "docked_fraction_sum",
                  "violations", "seconds"):
            setattr(total, f, getattr(total, f) + getattr(g, f))
    lines.append(row(["**all**", "", ""], total))
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--episodes", type=int, default=10_000, help="in all, split over the groups")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--num-envs", type=int, default=256, help="most environments of one Sim")
    parser.add_argument("--tasks", nargs="+", default=list(TASKS), choices=list(TASKS))
    parser.add_argument("--models", nargs="+", default=list(MODELS), choices=MODELS)
    parser.add_argument("--switch", nargs="+", default=list(SWITCH), choices=SWITCH)
    args = parser.parse_args()
    if args.episodes < 1 or args.num_envs < 1 or args.seed < 0:
        parser.error("--episodes and --num-envs must be >= 1, --seed >= 0")
    groups = [Group(t, m, s) for t in args.tasks for m in args.models for s in args.switch]
    share, extra = divmod(args.episodes, len(groups))
    print(f"# invariant soak: {args.episodes} episodes over {len(groups)} groups, seed {args.seed}, "
          f"at most {args.num_envs} envs per Sim, numba threads {numba.get_num_threads()}", flush=True)
    start = time.perf_counter()
    for i, g in enumerate(groups):
        episodes = share + (i < extra)
        if episodes:
            run_group(g, episodes, args.num_envs, args.seed)
            print(f"  {g.task}/{g.model}/switch {g.switch}: {g.episodes} episodes, "
                  f"{g.violations} violations, {g.seconds:.1f} s", flush=True)
    wall = time.perf_counter() - start
    print()
    print(table(groups))
    print(f"\nwall time {wall:.1f} s (first group includes numba's cache load)")
    examples = [e for g in groups for e in g.examples]
    n_bad = sum(g.violations for g in groups)
    if n_bad:
        print(f"\nFAIL: {n_bad} violation(s); first {min(len(examples), SHOW)}:")
        for e in examples[:SHOW]:
            print("  " + e)
        return 1
    print("\nOK: no invariant violated")
    return 0


if __name__ == "__main__":
    sys.exit(main())
