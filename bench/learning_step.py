"""Where a learning step goes: one step of ``Maddpg.learn`` split into its parts.

A learning run's budget is wall clock (docs/learning-log.md, "gate": 60 minutes on the
2-core machine), so what one step of the 32 environments costs decides how many
transitions and updates a run gets. This bench trains DMADDPG with a profile of
``baselines/dmaddpg.yaml`` on a task (default: ``split_dr`` on ``gate``, the
learning work's setting) and times, per simulator step, the parts ``learn`` calls:

- ``update``: :meth:`Maddpg.train_step` (every critic and actor, with the profile's
  extra terms: demonstrations, smoothing, the docked penalty);
- ``shield``: the cylinder shield on the commands (``shield_margin``,
  ``rruav_bench/algos/shield.py``), where the profile has one;
- ``simulator``: :meth:`Sim.step` (resets and the path fields included);
- ``acting``: the actors' forward pass on the observations;
- ``rest``: what ``learn`` does around them (noise, padding, the buffer's ``add``,
  episode bookkeeping).

Each part is timed with ``time.perf_counter`` around the method, over ``--steps``
steps after a warm-up that fills the buffer past ``learning_starts`` and compiles
numba's kernels; the demonstrations are cut to ``--demo-episodes`` (they are
sampled, not collected, during the timed steps). It prints milliseconds per step
and each part's share of the step: shares, not absolute times, are what compare
across machines.

Usage::

    python bench/learning_step.py [--task gate] [--profile split_dr] [--steps 300] [--out FILE.md]
"""

from __future__ import annotations

import argparse
import functools
import sys
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from benchlib import Report, versions

from rruav_bench.algos.maddpg import Maddpg, MaddpgConfig
from rruav_bench.algos.registry import load_profile, profile_sim
from rruav_bench.sim import task_config


def timed(store: dict[str, float], name: str, fn: Callable) -> Callable:
    """``fn`` with its wall time added to ``store[name]`` at every call."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        t = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            store[name] += time.perf_counter() - t

    return wrapper


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", default="gate")
    ap.add_argument("--profile", default="split_dr", help="a profile of baselines/dmaddpg.yaml")
    ap.add_argument("--steps", type=int, default=300, help="timed simulator steps")
    ap.add_argument("--demo-episodes", type=int, default=32,
                    help="the profile's demonstrations cut to this many (where it has any)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, help="also write the report (markdown) here")
    args = ap.parse_args()

    base = load_profile("dmaddpg", args.profile)[0].to_dict()
    if base.get("demo_episodes"):
        base["demo_episodes"] = args.demo_episodes
    cfg = MaddpgConfig.from_dict({**base, "learning_starts": 2_000})
    sim_cfg = task_config(args.task, **profile_sim("dmaddpg", args.profile))
    model = Maddpg(cfg, sim_cfg, args.task, seed=args.seed)
    per_step = cfg.num_envs
    model.learn(cfg.learning_starts + 20 * per_step)  # warm-up: 20 steps of updates; numba compiled

    spent = dict.fromkeys(("update", "shield", "simulator", "acting"), 0.0)
    model.train_step = timed(spent, "update", model.train_step)
    model.shield = timed(spent, "shield", model.shield)
    model.act = timed(spent, "acting", model.act)
    model.sim.step = timed(spent, "simulator", model.sim.step)
    n0, u0, t0 = model.num_timesteps, model.n_updates, time.perf_counter()
    model.learn(n0 + args.steps * per_step)
    total = time.perf_counter() - t0
    steps = (model.num_timesteps - n0) // per_step
    spent["rest"] = total - sum(spent.values())

    report = Report()
    report("# Where a learning step goes")
    report()
    report.header([f"- task `{args.task}`, profile `{args.profile}`, {cfg.num_envs} environments, batch "
                   f"{cfg.batch_size}, hidden {list(cfg.hidden)}, torch threads {cfg.torch_threads}, "
                   f"shield margin {cfg.shield_margin}",
                   f"- {steps} timed steps ({steps * per_step:,d} transitions, "
                   f"{model.n_updates - u0:,d} updates) after a warm-up of {n0:,d} transitions",
                   f"- {versions(('torch', 'numpy', 'numba'))}"])
    report()
    report("| part | ms per step | share of the step |")
    report("|---|---|---|")
    for name, seconds in spent.items():
        report(f"| {name} | {1e3 * seconds / steps:.2f} | {seconds / total:.1%} |")
    report(f"| **step** | **{1e3 * total / steps:.2f}** | 100 % |")
    report()
    rate = per_step * steps / total
    report(f"{rate:,.0f} transitions per second: {rate * 3600 / 1e6:.2f} M in 60 minutes at this rate "
           "(the learning runs' budget)")
    report.write(args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
