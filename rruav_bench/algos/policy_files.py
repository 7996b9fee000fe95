"""A learned run's kept policy: the deterministic actors alone, no pickle.

Every learned run keeps ``policy/`` in its folder (``docs/results.md``): the
weights its evaluation acted with (``actor.pt``, a ``torch.save`` of state
dicts, read back with ``weights_only=True``) and ``policy.json`` (the format,
the task, the sizes and both configurations), without critics, target
networks, optimiser states or a replay buffer. Each learner writes and reads
its own through these two functions (``Maddpg.save_policy`` /
``load_policy``, ``Iddpg.save_policy`` / ``load_policy``).
"""

from __future__ import annotations

import json
import pickle
from pathlib import Path
from typing import Any

import torch

from rruav_bench.io import atomic_write, atomic_write_text, read_format_json

POLICY_WEIGHTS = "actor.pt"
POLICY_META = "policy.json"


def write_policy(path: str | Path, fmt: str, weights: dict[str, Any], meta: dict[str, Any]) -> Path:
    """Write ``path/actor.pt`` (``weights``: name -> state dict, moved to the CPU)
    and ``path/policy.json`` (``meta`` with ``format`` = ``fmt``)."""
    path = Path(path)
    cpu = {name: {k: v.detach().cpu() for k, v in sd.items()} for name, sd in weights.items()}
    atomic_write(path / POLICY_WEIGHTS, lambda f: torch.save(cpu, f), binary=True)
    text = json.dumps({"format": fmt, **meta}, indent=2, allow_nan=False) + "\n"
    atomic_write_text(path / POLICY_META, text)
    return path


def read_policy(path: str | Path, fmt: str, task: str | None = None) -> tuple[dict[str, Any], dict[str, Any]]:
    """``(meta, weights)`` of a folder :func:`write_policy` wrote in format ``fmt``;
    a ``ValueError`` that names the file when it is missing, damaged, of another
    format or (with ``task``) for another task."""
    path = Path(path)
    meta = read_format_json(path / POLICY_META, fmt, f"{path}: no {POLICY_META}; not a kept policy")
    if task is not None and meta.get("task") != task:
        raise ValueError(f"{path}: a policy for task {meta.get('task')!r}, not {task!r}")
    try:
        weights = torch.load(path / POLICY_WEIGHTS, map_location="cpu", weights_only=True)
    except (RuntimeError, EOFError, OSError, pickle.UnpicklingError) as err:
        raise ValueError(f"{path / POLICY_WEIGHTS}: cannot load ({err})") from None
    if not isinstance(weights, dict):
        raise ValueError(f"{path / POLICY_WEIGHTS}: not a mapping of state dicts")
    return meta, weights


__all__ = ["POLICY_META", "POLICY_WEIGHTS", "read_policy", "write_policy"]
