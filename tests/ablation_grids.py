"""Small hand-built ablation grids: a ``cells.json`` that names each cell's run folders, and
its runs (3 seeds × a few layouts), for the ablation statistics and figure tests."""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path

import pandas as pd

from rruav_bench.suite.results import RunKey
from tests.run_folders import episodes_frame, write_run

PROFILE = "ablate-learned-quick"
SEEDS = (0, 1, 2)
LAYOUTS = (11, 12, 13, 14)
#: a seed's eval.csv: ``(task, cell, seed) -> frame``
Episodes = Callable[[str, str, int], pd.DataFrame]


def cell(name: str, group: str, tasks: Sequence[str],
         runs: dict[str, str] | None = None) -> dict[str, object]:
    """One cell of cells.json; its runs under the grid's folder unless ``runs`` says otherwise."""
    runs = {t: f"{PROFILE}/{t}/{name}" for t in tasks} | (runs or {})
    return {"name": name, "group": group, "base": "corrected", "sim": {}, "method": {}, "grid": {},
            "alias_of": None, "tasks": list(tasks), "runs": runs}


def flat(task: str, name: str, seed: int, layouts: Sequence[int] = LAYOUTS, **values: float) -> pd.DataFrame:
    """An eval.csv with the same value on every layout for each column of ``values``."""
    return episodes_frame(layouts, **{k: [v] * len(layouts) for k, v in values.items()})


def write_grid(root: Path, cells: Sequence[dict[str, object]], episodes: Episodes,
               seeds: Sequence[int] = SEEDS, default: str = "default",
               targets: dict[str, dict[str, float]] | None = None) -> Path:
    """``root/<PROFILE>/cells.json`` and a finished run per cell, task and seed (an alias's
    folder, already written, is not written again); ``targets``: the default's learning targets."""
    doc = {"file": "dmaddpg_learned.yaml", "method": "dmaddpg", "profile": "quick", "default": default,
           "seeds": list(seeds), "n_timesteps": {"gate": 2080000, "paper": 2600000},
           "targets": targets or {}, "cells": list(cells)}
    (root / PROFILE).mkdir(parents=True, exist_ok=True)
    (root / PROFILE / "cells.json").write_text(json.dumps(doc))
    for c in cells:
        for task in c["tasks"]:
            profile, run_task, method = str(c["runs"][task]).split("/")
            for seed in seeds:
                key = RunKey(profile, run_task, method, seed)
                if not key.path(root).exists():
                    write_run(root, key, episodes(task, str(c["name"]), seed))
    return root / PROFILE
