"""Small hand-built run folders (docs/results.md) for the summary and export tests."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from rruav_bench.suite.results import RunKey
from rruav_bench.suite.stats import METRICS

#: the eval.csv columns the statistics read (the ``*_rate`` metrics derive from the contact counts)
COLUMNS = [m for m in METRICS if not m.endswith("_rate")] + ["obstacle_collisions", "module_collisions"]


def seeds_of(*values: Sequence[float]) -> list[np.ndarray]:
    """One float array per seed: the per-layout values the statistics take."""
    return [np.asarray(v, dtype=float) for v in values]


def episodes_frame(layouts: Sequence[int], **values: Sequence[float]) -> pd.DataFrame:
    """An eval.csv: ``values`` per column, one per layout; every other column 0."""
    frame = pd.DataFrame({"layout_seed": list(layouts)})
    for column in COLUMNS:
        frame[column] = np.asarray(values.get(column, np.zeros(len(layouts))), dtype=float)
    frame["split_rejoin"] = np.nan
    return frame


def write_run(root: Path, key: RunKey, eval_frame: pd.DataFrame, n_timesteps: int = 1000,
              validation: pd.DataFrame | None = None, n_modules: int = 5) -> Path:
    """A finished run: config.json, eval.csv, a header-only progress.csv, run.json and, where
    given, validation.csv."""
    run = key.path(root)
    run.mkdir(parents=True)
    config = {"format": "rruav-bench/run/1", "profile": key.profile, "task": key.task, "method": key.method,
              "seed": key.seed, "n_timesteps": n_timesteps, "method_config": {},
              "sim_config": {"n_modules": n_modules, "obstacle_radius": 0.1},
              "eval": {"episodes": len(eval_frame), "layout_seeds": eval_frame["layout_seed"].tolist()}}
    (run / "config.json").write_text(json.dumps(config))
    eval_frame.to_csv(run / "eval.csv", index=False)
    (run / "progress.csv").write_text("episode,timesteps\n")
    if validation is not None:
        validation.to_csv(run / "validation.csv", index=False)
    (run / "run.json").write_text(json.dumps({"finished": True, "wall_seconds": 1.0}))
    return run
