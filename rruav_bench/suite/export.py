"""A profile's results in marl-eval's JSON format (InstaDeep's ``id-marl-eval``):
``results/<profile>/marl_eval.json`` (docs/results.md, "marl_eval.json").

``{"rruav": {task: {method: {"seed_<n>": {"step_<k>": {"step_count": t, metric: [...]},
..., "absolute_metrics": {metric: [...]}}}}}}``: every list holds one value per held-out
layout. ``absolute_metrics`` is the run's final evaluation (``eval.csv``); the steps are
its learning curve (``validation.csv``, one evaluation per point of training) where the
run has one, else its final evaluation alone, at its training budget (marl-eval's
pipeline needs a step). ``step_count`` counts joint transitions (``validation.csv``'s
``transitions``; SB3's ``timesteps`` count N per joint transition). Methods that do not
learn (the planner: ``n_timesteps`` 0) and repeated seeds (:func:`stats.repeated_seeds`)
are left out.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from rruav_bench.algos.registry import get_method
from rruav_bench.io import atomic_write_text
from rruav_bench.suite.results import (
    EVAL_FILE,
    MARL_EVAL_JSON,
    VALIDATION_FILE,
    read_config,
    read_eval,
    read_validation,
    require_runs,
)
from rruav_bench.suite.stats import LATER_COLUMNS, all_episodes, repeated_seeds

#: marl-eval's environment name (the BenchMARL task family's too)
ENV_NAME = "rruav"
#: the metrics exported, per episode (``*_rate``: 1 where the episode had any such contact;
#: module contact by depth as in summary.md); none of them is ever NaN, which JSON cannot hold.
#: Runs written before a column of :data:`stats.LATER_COLUMNS` export without it.
EXPORT_METRICS: tuple[str, ...] = (
    "success", "return", "formation_ratio", "obstacle_collision_rate", "module_collision_rate",
    "module_contact_steps", "module_penetration", "path_length", "conflict",
)


def episode_metrics(frame: pd.DataFrame, where: Path) -> dict[str, list[float]]:
    """:data:`EXPORT_METRICS` of an ``eval.csv``-like frame, one list per metric, in row order."""
    derived = ("obstacle_collision_rate", "module_collision_rate")
    needed = ("obstacle_collisions", "module_collisions", *(m for m in EXPORT_METRICS if m not in derived))
    missing = [c for c in needed if c not in frame and c not in LATER_COLUMNS]
    if missing:
        raise ValueError(f"{where}: no column {', '.join(missing)}")
    frame = frame.assign(obstacle_collision_rate=(frame["obstacle_collisions"] > 0).astype(float),
                         module_collision_rate=(frame["module_collisions"] > 0).astype(float))
    out = {}
    for metric in (m for m in EXPORT_METRICS if m in frame):
        values = frame[metric].to_numpy(dtype=float)
        if not np.isfinite(values).all():
            raise ValueError(f"{where}: {metric} has a missing value (marl-eval's JSON holds numbers only)")
        out[metric] = values.tolist()
    return out


def run_entry(run: Path) -> dict[str, Any]:
    """One run's ``{"step_<k>": ..., "absolute_metrics": ...}``."""
    config = read_config(run)
    per_agent = get_method(config["method"]).config.per_agent_timesteps  # for a run without `transitions`
    per_step = int(config["sim_config"]["n_modules"]) if per_agent else 1
    final = episode_metrics(read_eval(run), run / EVAL_FILE)
    if not (run / VALIDATION_FILE).is_file():
        return {"step_0": {"step_count": int(config["n_timesteps"]) // per_step, **final},
                "absolute_metrics": final}
    curve = read_validation(run)
    if "transitions" not in curve:  # only the learner's count
        if "timesteps" not in curve:
            raise ValueError(f"{run / VALIDATION_FILE}: no column transitions or timesteps")
        curve = curve.assign(transitions=curve["timesteps"] // per_step)
    entry: dict[str, Any] = {
        f"step_{k}": {"step_count": int(t), **episode_metrics(g, run / VALIDATION_FILE)}
        for k, (t, g) in enumerate(curve.groupby("transitions", sort=True))}
    return {**entry, "absolute_metrics": final}


def marl_eval_data(root: str | Path, profile: str) -> dict[str, Any]:
    """The ``marl_eval.json`` object of a profile's finished runs."""
    repeated = repeated_seeds(all_episodes(root, profile))
    skip = set(zip(repeated["task"], repeated["method"], repeated["seed"], strict=True))
    tasks: dict[str, Any] = {}
    for key in require_runs(root, profile):
        run = key.path(root)
        if (key.task, key.method, key.seed) in skip or int(read_config(run)["n_timesteps"]) == 0:
            continue
        tasks.setdefault(key.task, {}).setdefault(key.method, {})[f"seed_{key.seed}"] = run_entry(run)
    if not tasks:
        raise ValueError(f"{Path(root) / profile}: no finished run of a learning method to export")
    return {ENV_NAME: tasks}


def marl_eval_problems(data: dict[str, Any]) -> list[str]:
    """What marl-eval's rliable matrices (``create_matrices_for_rliable``) would stop on: in an
    environment every task must have the same algorithms, each the same runs, each the same steps."""
    problems = []
    for env, tasks in data.items():
        tables: dict[str, dict[str, str]] = {"algorithms": {}, "runs": {}, "logged steps": {}}
        for task, algorithms in tasks.items():
            tables["algorithms"][task] = ", ".join(sorted(algorithms))
            for algorithm, runs in algorithms.items():
                tables["runs"][f"{task}/{algorithm}"] = ", ".join(sorted(runs))
                for run, steps in runs.items():
                    tables["logged steps"][f"{task}/{algorithm}/{run}"] = str(len(steps) - 1)
        for what, table in tables.items():
            where: dict[str, list[str]] = {}
            for name, value in table.items():
                where.setdefault(value, []).append(name)
            if len(where) > 1:
                problems.append(f"{env}: not the same {what} everywhere: "
                                + "; ".join(f"[{v}] in {', '.join(names)}" for v, names in where.items()))
    return problems


def write_marl_eval(root: str | Path, profile: str, out: str | Path | None = None) -> tuple[Path, list[str]]:
    """Write ``marl_eval.json`` (default ``root/<profile>/marl_eval.json``) atomically; return its
    path and :func:`marl_eval_problems`."""
    data = marl_eval_data(root, profile)
    path = Path(out) if out is not None else Path(root) / profile / MARL_EVAL_JSON
    atomic_write_text(path, json.dumps(data, allow_nan=False, separators=(",", ":")) + "\n")
    return path, marl_eval_problems(data)


__all__ = ["ENV_NAME", "EXPORT_METRICS", "episode_metrics",
           "marl_eval_data", "marl_eval_problems", "run_entry", "write_marl_eval"]
