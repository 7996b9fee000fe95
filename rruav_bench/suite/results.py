"""The results folder as data: where each run lives and how to read its files.

The layout is DESIGN §7, described field by field in ``docs/results.md``. The
runner writes it; the statistics and the figures read it through this module
only, so that every table and figure is a function of ``results/``.
"""

from __future__ import annotations

import json
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from rruav_bench.io import read_npz

RUN_FORMAT = "rruav-bench/run/1"
CONFIG_FILE = "config.json"
PROGRESS_FILE = "progress.csv"
EVAL_FILE = "eval.csv"
TRAJECTORIES_FILE = "trajectories.npz"
VALIDATION_FILE = "validation.csv"
POLICY_DIR = "policy"
DONE_FILE = "run.json"
CHECKPOINT_DIR = "checkpoint"
SUMMARY_CSV = "summary.csv"
SUMMARY_MD = "summary.md"
DIFFERENCES_CSV = "differences.csv"
CLAIMS_CSV = "claims.csv"
IMPROVEMENT_CSV = "improvement.csv"
MARL_EVAL_JSON = "marl_eval.json"
FAILED_FILE = "failed.json"


@dataclass(frozen=True, order=True)
class RunKey:
    """One run of the suite: ``(profile, task, method, seed)``."""

    profile: str
    task: str
    method: str
    seed: int

    def path(self, root: str | Path) -> Path:
        """``root/<profile>/<task>/<method>/seed_<n>``."""
        return Path(root) / self.profile / self.task / self.method / f"seed_{self.seed}"

    def __str__(self) -> str:
        return f"{self.profile}/{self.task}/{self.method}/seed_{self.seed}"


def find_runs(root: str | Path, profile: str, finished_only: bool = True) -> list[RunKey]:
    """Every run folder under ``root/<profile>`` (finished ones: with ``run.json``), sorted."""
    base = Path(root) / profile
    keys = []
    for cfg in base.glob(f"*/*/seed_*/{CONFIG_FILE}"):
        run = cfg.parent
        if finished_only and not (run / DONE_FILE).is_file():
            continue
        try:
            seed = int(run.name.removeprefix("seed_"))
        except ValueError:
            continue
        keys.append(RunKey(profile, run.parent.parent.name, run.parent.name, seed))
    return sorted(keys)


def require_runs(root: str | Path, profile: str) -> list[RunKey]:
    """:func:`find_runs`, or a clear error saying how to make some."""
    keys = find_runs(root, profile)
    if not keys:
        raise ValueError(f"{Path(root) / profile}: no finished runs; make them with "
                         f"`rruav-bench reproduce --profile {profile}`")
    return keys


def need_file(path: Path) -> Path:
    """``path``, or a ValueError naming it when it is not a file."""
    if not path.is_file():
        raise ValueError(f"{path}: missing (an unfinished or damaged run?)")
    return path


def read_config(run: Path) -> dict[str, Any]:
    """A run's ``config.json``."""
    try:
        data = json.loads(need_file(run / CONFIG_FILE).read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"{run / CONFIG_FILE}: not valid JSON ({err.msg})") from None
    except UnicodeDecodeError:
        raise ValueError(f"{run / CONFIG_FILE}: not a text file") from None
    if not isinstance(data, dict) or data.get("format") != RUN_FORMAT:
        raise ValueError(f"{run / CONFIG_FILE}: not a run configuration (format {RUN_FORMAT!r})")
    return data


def _csv(path: Path) -> pd.DataFrame:
    try:
        return pd.read_csv(need_file(path))
    except (ValueError, UnicodeDecodeError) as err:  # pandas' EmptyDataError and ParserError
        raise ValueError(f"{path}: cannot read ({str(err).strip().splitlines()[0]})") from None


def read_eval(run: Path) -> pd.DataFrame:
    """A run's ``eval.csv``: one row per held-out layout."""
    return _csv(run / EVAL_FILE)


def read_progress(run: Path) -> pd.DataFrame:
    """A run's ``progress.csv``: one row per finished training episode."""
    return _csv(run / PROGRESS_FILE)


def read_validation(run: Path) -> pd.DataFrame:
    """A run's ``validation.csv``: its held-out learning curve, one row per (point, layout)."""
    return _csv(run / VALIDATION_FILE)


def read_trajectories(run: Path) -> dict[str, np.ndarray]:
    """A run's ``trajectories.npz`` as a dict of arrays (no pickles)."""
    path = need_file(run / TRAJECTORIES_FILE)
    try:
        return read_npz(path)
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, zlib.error) as err:
        raise ValueError(f"{path}: cannot read ({err})") from None


def read_done(run: Path) -> dict[str, Any]:
    """A run's ``run.json`` (present once it finished)."""
    path = need_file(run / DONE_FILE)
    try:
        return json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise ValueError(f"{path}: not valid JSON ({err})") from None


def read_failures(root: str | Path, profile: str) -> dict[str, str]:
    """``run -> error`` of ``results/<profile>/failed.json``: the runs whose last
    attempt in a sweep failed (empty when none did)."""
    path = Path(root) / profile / FAILED_FILE
    try:
        data = json.loads(path.read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return {}
    return {str(k): str(v) for k, v in data.items()} if isinstance(data, dict) else {}


__all__ = [
    "CHECKPOINT_DIR",
    "CLAIMS_CSV",
    "CONFIG_FILE",
    "DIFFERENCES_CSV",
    "DONE_FILE",
    "EVAL_FILE",
    "FAILED_FILE",
    "IMPROVEMENT_CSV",
    "MARL_EVAL_JSON",
    "POLICY_DIR",
    "PROGRESS_FILE",
    "RUN_FORMAT",
    "SUMMARY_CSV",
    "SUMMARY_MD",
    "TRAJECTORIES_FILE",
    "VALIDATION_FILE",
    "RunKey",
    "find_runs",
    "need_file",
    "read_config",
    "read_done",
    "read_eval",
    "read_failures",
    "read_progress",
    "read_trajectories",
    "read_validation",
    "require_runs",
]
