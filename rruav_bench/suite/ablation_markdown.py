"""The ablation grid's ``summary.md``: the success verdicts per task, the claims, every metric's
differences, and the runs left out (:func:`rruav_bench.suite.ablation_stats.write_ablation_summary`).

Numbers as the comparison's ``summary.md`` has them (:mod:`rruav_bench.suite.stats`):
three significant digits, a difference signed, ``diff [ci_low, ci_high]``, **bold** where
the interval excludes zero, ``–`` where there is nothing to show.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from rruav_bench.suite.stats import failures_markdown


def _difference_cell(diff: float, low: float, high: float, bold: bool = True) -> str:
    if not np.isfinite(diff):
        return "–"
    text = f"{diff:+.3g} [{low:.3g}, {high:.3g}]"
    return f"**{text}**" if bold and (low > 0 or high < 0) else text


def _seeds_cell(per_seed: object) -> str:
    if not isinstance(per_seed, str) or not per_seed:
        return "–"
    return " / ".join(f"{float(x):+.3g}" for x in per_seed.split(";"))


def verdicts_markdown(diffs: pd.DataFrame) -> str:
    """Per task, one row per cell: its success difference from the default and the verdict."""
    part = diffs[diffs["metric"] == "success"]
    if part.empty:
        return ""
    out = []
    for task, sub in part.groupby("task", sort=True):
        against = sub["against"].iloc[0]
        frame = pd.DataFrame({
            "cell": sub["cell"], "group": sub["group"],
            f"success − {against} [95 % interval]": [
                _difference_cell(*v) for v in sub[["diff", "ci_low", "ci_high"]].to_numpy(float)],
            "verdict": sub["verdict"].map(lambda v: f"**{v}**"), "seeds": sub["n_seeds"],
            "per seed": sub["per_seed"].map(_seeds_cell)})
        out.append(f"### {task}: each cell against `{against}` on success (paired by seed and layout, "
                   "95 % two-level bootstrap interval)\n\n" + frame.to_markdown(index=False) + "\n")
    return "\n".join(out)


def claims_markdown(claims: pd.DataFrame) -> str:
    """The claims table: one row per statement with its verdict."""
    if claims.empty:
        return ""
    value = [_difference_cell(*v, bold=False) for v in claims[["value", "ci_low", "ci_high"]].to_numpy(float)]
    frame = pd.DataFrame({"claim": claims["claim"], "task": claims["task"],
                          "statement": claims["statement"], "seeds": claims["n"],
                          "value [95 % interval]": value,
                          "verdict": claims["verdict"].map(lambda v: f"**{v}**")})
    return ("### The paper's claims on λ1 and λ3 (§III.B.2; claims.csv, rules in "
            "rruav_bench/suite/ablation_stats.py)\n\n" + frame.to_markdown(index=False) + "\n")


def differences_markdown(diffs: pd.DataFrame) -> str:
    """Per task, one row per cell, ``diff [ci_low, ci_high]`` per metric (bold: excludes 0)."""
    if diffs.empty:
        return ""
    out = ["### Every metric: cell − default (paired two-level bootstrap, 95 %; **bold**: the "
           "interval excludes 0)\n"]
    metrics = list(pd.unique(diffs["metric"]))
    for task, sub in diffs.groupby("task", sort=True):
        table: dict[str, dict[str, str]] = {}
        for r in sub.to_dict("records"):
            cell = _difference_cell(r["diff"], r["ci_low"], r["ci_high"])
            table.setdefault(r["cell"], {})[r["metric"]] = cell
        frame = pd.DataFrame(table).T.reindex(columns=metrics)
        frame.index.name = task
        out.append(frame.to_markdown() + "\n")
    return "\n".join(out)


def skipped_markdown(skipped: Sequence[tuple[str, str, int]]) -> str:
    """The line naming the runs left out (missing, or without ``run.json``)."""
    if not skipped:
        return "All runs of the grid are finished.\n"
    items = [f"{task}/{cell}/seed_{seed}" for task, cell, seed in skipped]
    return (f"Left out, not finished (no run.json) or missing ({len(items)}): "
            + ", ".join(f"`{i}`" for i in items) + ".\n")


def ablation_markdown(doc: dict[str, Any], diffs: pd.DataFrame, claims: pd.DataFrame,
                      skipped: Sequence[tuple[str, str, int]], failed: dict[str, str] | None = None,
                      times: str = "") -> str:
    """The whole ``summary.md`` of a grid whose ``cells.json`` is ``doc``; ``times``: the wall
    and CPU time of its runs (:func:`~rruav_bench.suite.stats.wall_markdown`); ``failed``: the
    runs whose last attempt failed (``failed.json``), listed last so that no failure hides."""
    head = (f"## Ablation {doc.get('file', '')} ({doc.get('method', '')}, profile "
            f"{doc.get('profile', '')}): each cell against `{doc['default']}`\n")
    parts = (head, verdicts_markdown(diffs) or "No cell has a finished run beside the default's.\n",
             claims_markdown(claims), differences_markdown(diffs), times, skipped_markdown(skipped),
             failures_markdown(failed or {}))
    return "\n".join(part for part in parts if part)


__all__ = ["ablation_markdown", "claims_markdown", "differences_markdown", "skipped_markdown",
           "verdicts_markdown"]
