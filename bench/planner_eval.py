"""The scripted planner on held-out layouts: the table of docs/performance.md.

For each task, runs :class:`rruav_bench.algos.planner.Planner` on the first
``--episodes`` held-out layouts (``rruav_bench.sim.heldout_seeds(task, n)``, one
env per layout, one 250-step episode each) with the switch on (DMADDPG's model,
the default) and, with ``--vanilla``, off, and prints one markdown row per run:
the means of the simulator's episode metrics (DESIGN §6) and three numbers read
from the observations step by step (what the planner sees):

- ``split→merge``: fraction of episodes with a split and a docking after it;
- ``reassembled``: fraction of episodes fully assembled at some step after their
  first split (among episodes with a split);
- ``s/100 ep``: wall time of the run (planner + simulator), seconds per 100 episodes.

Usage::

    python bench/planner_eval.py [--episodes 100] [--tasks gate paper open forest lab] [--vanilla]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from rruav_bench.algos.planner import Planner, parse_observations
from rruav_bench.sim import Sim, heldout_seeds, task_config

COLUMNS = (
    "success", "reached", "obstacle_collisions", "module_collisions", "splits", "merges",
    "assembled_at_goal", "formation_ratio", "time_to_goal",
)
TASKS = ("gate", "paper", "open", "forest", "lab")
EPISODES_PER_ROW = 100  # the wall-time column is per this many episodes


Arrays = dict[str, np.ndarray]


def rollout(task: str, episodes: int, switch: bool) -> tuple[Arrays, Arrays, float]:
    """One episode on each of the first ``episodes`` held-out layouts.

    Returns:
        ``(metrics, events, seconds)``: the simulator's metrics per episode, the
        split/merge events read from the observations (``split_then_merge``,
        ``reassembled_after_split``, ``split``; bool per episode) and the wall time.
    """
    cfg = task_config(task, leader_switch=switch)
    sim = Sim(cfg, task=task, num_envs=episodes, layout_seeds=heldout_seeds(task, episodes))
    planner = Planner(cfg, sim.spec.n_obstacles)
    obs, _ = sim.reset()
    docked = parse_observations(obs, planner.layout).slot_of >= 0
    split = np.zeros(episodes, dtype=bool)
    merge_after = np.zeros(episodes, dtype=bool)
    whole_after = np.zeros(episodes, dtype=bool)
    start = time.perf_counter()
    for _ in range(cfg.max_steps):
        obs, _, _, _, info = sim.step(planner.predict(obs))
        seen = info["final_obs"] if len(info["done_envs"]) == episodes else obs
        now = parse_observations(seen, planner.layout).slot_of >= 0
        merge_after |= split & (now & ~docked).any(axis=1)
        split |= (docked & ~now).any(axis=1)
        whole_after |= split & now.all(axis=1)
        docked = now
        if len(info["done_envs"]):
            metrics = info["metrics"]
    seconds = time.perf_counter() - start
    events = {"split": split, "split_then_merge": merge_after, "reassembled_after_split": whole_after}
    return metrics, events, seconds


def row(task: str, switch: bool, metrics: Arrays, events: Arrays, seconds: float, episodes: int) -> str:
    """One markdown table row of a run."""
    cells = [task, "on" if switch else "off", str(episodes)]
    cells += [f"{np.nanmean(metrics[c]):.3g}" for c in COLUMNS]
    n_split = int(events["split"].sum())
    cells.append(f"{events['split_then_merge'].mean():.2f}")
    cells.append(f"{events['reassembled_after_split'].sum() / n_split:.2f}" if n_split else "–")
    cells.append(f"{seconds * EPISODES_PER_ROW / episodes:.1f}")
    return "| " + " | ".join(cells) + " |"


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--tasks", nargs="+", default=list(TASKS), choices=TASKS)
    parser.add_argument("--vanilla", action="store_true", help="also run with the switch off")
    args = parser.parse_args()
    header = ["task", "switch", "episodes", *COLUMNS, "split→merge", "reassembled", "s/100 ep"]
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for switch in (True, False) if args.vanilla else (True,):
        for task in args.tasks:
            metrics, events, seconds = rollout(task, args.episodes, switch)
            print(row(task, switch, metrics, events, seconds, args.episodes), flush=True)


if __name__ == "__main__":
    main()
