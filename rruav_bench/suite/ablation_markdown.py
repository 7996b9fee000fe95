"""The ablation grid's ``summary.md``: the default against its learning targets, the success
verdicts per task, the claims, each cell's own scores, every metric's differences, and the runs
left out (:func:`rruav_bench.suite.ablation_stats.write_ablation_summary`).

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


def _score(x: float) -> str:
    return f"{x:.3g}" if np.isfinite(x) else "–"


def targets_markdown(check: pd.DataFrame) -> str:
    """The default against its learning targets (:func:`~rruav_bench.suite.ablation_stats.
    target_check`): per task, a line saying whether every seed meets them, then one row per seed."""
    if check.empty:
        return ""
    out = ["### The default against its learning targets (each seed, on the held-out test layouts)\n"]
    for task, sub in check.groupby("task", sort=True):
        # a seed's verdict over all its targets: not finished, no where one is missed, else yes
        met = {int(s): "not finished" if set(m) == {""} else "no" if "no" in set(m) else "yes"
               for s, m in sub.groupby("seed", sort=False)["met"]}
        missed = [s for s, m in met.items() if m == "no"]
        open_ = [s for s, m in met.items() if m == "not finished"]
        if missed:
            line = (f"`{task}`: **missed** on seed(s) {', '.join(map(str, missed))}: the cells' differences "
                    f"on `{task}` are measured from a default that does not learn at this budget.")
        elif open_:
            line = (f"`{task}`: met on {len(met) - len(open_)} of {len(met)} seeds so far; not finished: "
                    f"seed(s) {', '.join(map(str, open_))}.")
        else:
            line = f"`{task}`: met on each of the {len(met)} seeds."
        table = pd.DataFrame({"seed": list(met)})
        for metric, part in sub.groupby("metric", sort=False):
            target = float(part["target"].iloc[0])
            table[f"{metric} (≥ {target:.3g})"] = [_score(v) for v in part["value"]]
        table["met"] = list(met.values())
        out.append(line + "\n\n" + table.to_markdown(index=False) + "\n")
    return "\n".join(out)


def scores_markdown(scores: pd.DataFrame, metrics: Sequence[str] = ("success", "split_rejoin",
                    "obstacle_collision_rate", "module_contact_steps")) -> str:
    """Per task, one row per cell: its finished seeds and its own score on ``metrics``, the mean
    over the seeds of each seed's mean, success also per seed (``scores.csv``)."""
    if scores.empty:
        return ""
    out = ["### Each cell's own scores (mean over its finished seeds; split_rejoin: of the successes)\n"]
    for task, sub in scores.groupby("task", sort=True):
        rows = []
        for cell, mine in sub.groupby("cell", sort=False):
            row: dict[str, object] = {task: cell, "seeds": len(mine)}
            row.update({m: _score(float(mine[m].mean())) for m in metrics})
            row["success per seed"] = " / ".join(_score(float(v)) for v in mine["success"])
            rows.append(row)
        out.append(pd.DataFrame(rows).to_markdown(index=False) + "\n")
    return "\n".join(out)


def skipped_markdown(skipped: Sequence[tuple[str, str, int]], seeds: Sequence[int] = ()) -> str:
    """The runs left out (missing, or without ``run.json``), by cell: those with none of the
    grid's ``seeds`` finished in one list, then each cell with some finished and the seeds it lacks."""
    if not skipped:
        return "All runs of the grid are finished.\n"
    missing: dict[str, list[int]] = {}
    for task, cell, seed in skipped:
        missing.setdefault(f"{task}/{cell}", []).append(seed)
    every = set(seeds)
    none = [c for c, s in missing.items() if every and set(s) >= every]
    some = [f"`{c}` (seed {', '.join(map(str, sorted(s)))})" for c, s in missing.items() if c not in none]
    parts = [f"Left out, not finished (no run.json) or missing: {len(skipped)} run(s)."]
    if none:
        parts.append(f"No seed finished ({len(none)}): " + ", ".join(f"`{c}`" for c in none) + ".")
    if some:
        parts.append("Some seeds not finished: " + ", ".join(some) + ".")
    return " ".join(parts) + "\n"


def ablation_markdown(doc: dict[str, Any], diffs: pd.DataFrame, claims: pd.DataFrame,
                      skipped: Sequence[tuple[str, str, int]], failed: dict[str, str] | None = None,
                      times: str = "", scores: pd.DataFrame | None = None,
                      targets: pd.DataFrame | None = None) -> str:
    """The whole ``summary.md`` of a grid whose ``cells.json`` is ``doc``: the default against
    its learning ``targets`` (whether the verdicts below it mean anything), the verdicts, the
    claims, each cell's own ``scores``, every metric's differences; ``times``: the wall and CPU
    time of its runs (:func:`~rruav_bench.suite.stats.wall_markdown`); ``failed``: the runs
    whose last attempt failed (``failed.json``), listed last so that no failure hides."""
    head = (f"## Ablation {doc.get('file', '')} ({doc.get('method', '')}, profile "
            f"{doc.get('profile', '')}): each cell against `{doc['default']}`\n")
    none = pd.DataFrame()
    parts = (head, targets_markdown(none if targets is None else targets),
             verdicts_markdown(diffs) or "No cell has a finished run beside the default's.\n",
             claims_markdown(claims), scores_markdown(none if scores is None else scores),
             differences_markdown(diffs), times, skipped_markdown(skipped, doc.get("seeds", ())),
             failures_markdown(failed or {}))
    return "\n".join(part for part in parts if part)


__all__ = ["ablation_markdown", "claims_markdown", "differences_markdown", "scores_markdown",
           "skipped_markdown", "targets_markdown", "verdicts_markdown"]
