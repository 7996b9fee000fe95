"""The paper's claims as data: ``claims.csv`` and the claims section of ``summary.md``.

Each claim is one or more rows, each a statement tested on the held-out episodes of
a profile with the statistics of :mod:`rruav_bench.suite.stats` (the two-level
bootstrap over seeds, then layouts), and given a verdict:

- **shown**: the interval lies wholly on the claimed side (of the threshold, or of
  zero for a difference); for (c), every seed is on the claimed side;
- **refuted**: it lies wholly on the other side;
- **not shown**: anything else, including too little data (no seed, no success).

The four claims (README, docs/results.md):

(a) ``split_rejoin``: on ``gate``, the combination splits at the wall and reassembles
    behind it: per method, the share of its *successful* episodes that score
    ``split_rejoin`` (docs/results.md) is at least :data:`SPLIT_REJOIN_SHARE`.
(b) ``switch``: DMADDPG beats vanilla MADDPG: a higher formation ratio and a lower
    control conflict (``dmaddpg − maddpg`` above, resp. below, zero), per task.
(c) ``leader_first``: Fig. 5's shape: the leader's return converges first (90 % of
    its improvement, :func:`~rruav_bench.suite.stats.convergence_episode`) before
    every aux's; per seed, the earliest aux's episode minus the leader's is at least the
    curves' smoothing window (a shorter gap is a tie). One convergence episode per
    curve gives no interval: the rule is every seed.
(d) ``vs_planner``: a learned method does better than the scripted planner: a higher
    success rate, and a shorter path over the successful episodes
    (``path_length_success``), per learned method and task. *Refuted* reads: the
    planner does better.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats as sps

from rruav_bench.suite.stats import CONFIDENCE, aggregate, convergence, difference, episodes, seed_samples

#: claim (a) is shown when at least this share of the successful episodes split and
#: rejoin at the wall (the `gate` learning target, docs/learning-log.md, "gate")
SPLIT_REJOIN_SHARE = 0.8
#: the learned methods of claims (b)-(d), in table order
LEARNED: tuple[str, ...] = ("dmaddpg", "maddpg", "iddpg")
COLUMNS: tuple[str, ...] = ("claim", "task", "method", "statement", "metric", "n", "value", "ci_low",
                            "ci_high", "per_seed", "verdict")


def interval_verdict(low: float, high: float, threshold: float, above: bool, inclusive: bool = False) -> str:
    """The verdict of an interval ``[low, high]`` on a claim that the value lies above (``above``)
    or below ``threshold``; ``inclusive``: the threshold itself is on the claimed side."""
    if not (np.isfinite(low) and np.isfinite(high)):
        return "not shown"
    lo, hi = (low, high) if above else (-high, -low)  # the claim "above", mirrored
    t = threshold if above else -threshold
    if lo > t or (inclusive and lo == t):
        return "shown"
    if hi < t or (not inclusive and hi == t):
        return "refuted"
    return "not shown"


def _row(claim: str, task: str, method: str, statement: str, metric: str, n: int, value: float, low: float,
         high: float, per_seed: str, verdict: str) -> dict[str, object]:
    return dict(zip(COLUMNS, (claim, task, method, statement, metric, n, value, low, high, per_seed, verdict),
                    strict=True))


def split_rejoin_claims(eps: pd.DataFrame) -> list[dict[str, object]]:
    """Claim (a): per method on ``gate``, the share of successful episodes that split and rejoin.

    The interval is the wider of the two-level bootstrap's and the exact (Clopper-Pearson)
    binomial interval of the pooled count: a share that is 1 (or 0) in every success has a
    bootstrap interval of no width however few successes there are (4 of 4 gives [1, 1];
    the binomial interval, [0.40, 1])."""
    rows: list[dict[str, object]] = []
    gate = eps[(eps["task"] == "gate") & (eps["success"] == 1)]
    for method in sorted(eps.loc[eps["task"] == "gate", "method"].unique()):
        mine = gate[gate["method"] == method]
        values = mine["split_rejoin"].to_numpy(dtype=float)
        values = values[np.isfinite(values)]
        agg = aggregate(seed_samples(mine, "split_rejoin"))
        low, high = agg["ci_low"], agg["ci_high"]
        if len(values):
            exact = sps.binomtest(int(values.sum()), len(values)).proportion_ci(CONFIDENCE, method="exact")
            low, high = min(low, exact.low), max(high, exact.high)
        verdict = interval_verdict(low, high, SPLIT_REJOIN_SHARE, above=True, inclusive=True)
        statement = f"successes that split and rejoin at the wall ≥ {SPLIT_REJOIN_SHARE}"
        rows.append(_row("a", "gate", method, statement, "split_rejoin_success", len(values), agg["mean"],
                         low, high, agg["per_seed"], verdict))
    return rows


def _difference_row(claim: str, eps: pd.DataFrame, task: str, a: str, b: str, metric: str, above: bool,
                    statement: str) -> dict[str, object]:
    ga, gb = eps[eps["method"] == a], eps[eps["method"] == b]
    d = difference(seed_samples(ga, metric), seed_samples(gb, metric))
    per_a, per_b = (aggregate(seed_samples(g, metric))["per_seed"] for g in (ga, gb))
    n = sum(int(np.isfinite(g[metric].to_numpy(dtype=float)).sum()) for g in (ga, gb))
    return _row(claim, task, a, statement, metric, n, d["diff"], d["ci_low"], d["ci_high"],
                f"{a}: {per_a or '–'} | {b}: {per_b or '–'}",
                interval_verdict(d["ci_low"], d["ci_high"], 0.0, above))


def switch_claims(eps: pd.DataFrame) -> list[dict[str, object]]:
    """Claim (b): per task, DMADDPG − MADDPG on formation ratio (> 0) and conflict (< 0)."""
    rows = []
    for task, sub in eps.groupby("task", sort=True):
        if {"dmaddpg", "maddpg"} <= set(sub["method"]):
            rows.append(_difference_row("b", sub, str(task), "dmaddpg", "maddpg", "formation_ratio", True,
                                        "formation ratio: dmaddpg − maddpg > 0"))
            rows.append(_difference_row("b", sub, str(task), "dmaddpg", "maddpg", "conflict", False,
                                        "control conflict: dmaddpg − maddpg < 0"))
    return rows


def planner_claims(eps: pd.DataFrame, learned: Sequence[str] = LEARNED) -> list[dict[str, object]]:
    """Claim (d): per task and learned method, the method − the planner on success (> 0) and on
    the path length of the successful episodes (< 0)."""
    rows = []
    eps = eps.assign(path_length_success=eps["path_length"].where(eps["success"] == 1))
    for task, sub in eps.groupby("task", sort=True):
        if "planner" not in set(sub["method"]):
            continue
        for method in (m for m in learned if m in set(sub["method"])):
            rows.append(_difference_row("d", sub, str(task), method, "planner", "success", True,
                                        f"success: {method} − planner > 0"))
            rows.append(_difference_row("d", sub, str(task), method, "planner", "path_length_success", False,
                                        f"path length of the successes: {method} − planner < 0"))
    return rows


def leader_first_claims(conv: pd.DataFrame, method: str = "dmaddpg") -> list[dict[str, object]]:
    """Claim (c): per task, the earliest aux's convergence episode minus the leader's, per seed.

    A gap shorter than the curves' smoothing window (5 % of the training episodes,
    :func:`~rruav_bench.suite.stats.smoothing_window`) is a tie: a moving average over
    that many episodes does not resolve it. Shown when every seed's gap is at least
    its window, refuted when every seed's is at most minus it."""
    rows = []
    for task, sub in conv[conv["method"] == method].groupby("task", sort=True):
        gaps, windows = [], []
        for _, run in sub.groupby("seed", sort=True):
            leader = run.loc[run["agent"] == "leader", "episode"]
            aux = run.loc[run["agent"] != "leader", "episode"]
            gaps.append(float(aux.min() - leader.iloc[0]) if len(leader) and len(aux) else np.nan)
            windows.append(float(run["window"].iloc[0]))
        g, w = np.array(gaps), np.array(windows)
        finite = len(g) > 0 and bool(np.isfinite(g).all())
        verdict = ("shown" if finite and (g >= w).all() else "refuted" if finite and (g <= -w).all()
                   else "not shown")
        some = bool(np.isfinite(g).any())
        value, low, high = ((float(np.nanmean(g)), float(np.nanmin(g)), float(np.nanmax(g))) if some
                            else (np.nan, np.nan, np.nan))
        statement = "leader converges first: earliest aux − leader ≥ the smoothing window on every seed"
        per_seed = ";".join(f"{x:.6g}" for x in g)
        rows.append(_row("c", str(task), method, statement, "convergence_gap", len(g), value, low, high,
                         per_seed, verdict))
    return rows


def claims(root: str | Path, profile: str) -> pd.DataFrame:
    """The long table of ``claims.csv`` (one row per statement; :data:`COLUMNS`)."""
    return claims_of(episodes(root, profile), convergence(root, profile))


def claims_of(eps: pd.DataFrame, conv: pd.DataFrame) -> pd.DataFrame:
    """:func:`claims` from a profile's :func:`~rruav_bench.suite.stats.episodes` and
    :func:`~rruav_bench.suite.stats.convergence` tables."""
    rows = split_rejoin_claims(eps) + switch_claims(eps) + leader_first_claims(conv) + planner_claims(eps)
    return pd.DataFrame(rows, columns=list(COLUMNS))


def claims_markdown(table: pd.DataFrame) -> str:
    """The claims section of ``summary.md``: one row per statement with its verdict."""
    if table.empty:
        return ""

    def number(r: pd.Series) -> str:
        if not np.isfinite(r["value"]):
            return "–"
        if r["claim"] == "c":
            return f"{r['value']:+.0f} episodes (seeds {r['per_seed'].replace(';', ' / ')})"
        return f"{r['value']:+.3g} [{r['ci_low']:.3g}, {r['ci_high']:.3g}]" if r["claim"] != "a" else (
            f"{r['value']:.3g} [{r['ci_low']:.3g}, {r['ci_high']:.3g}] of {r['n']} successes")

    frame = pd.DataFrame({"claim": table["claim"], "task": table["task"], "method": table["method"],
                          "statement": table["statement"],
                          "value [95 % interval]": table.apply(number, axis=1),
                          "verdict": table["verdict"].map(lambda v: f"**{v}**")})
    return ("### The paper's claims (claims.csv; rules in docs/results.md)\n\n"
            + frame.to_markdown(index=False) + "\n")


__all__ = ["COLUMNS", "LEARNED", "SPLIT_REJOIN_SHARE", "claims", "claims_markdown", "claims_of",
           "interval_verdict", "leader_first_claims", "planner_claims", "split_rejoin_claims",
           "switch_claims"]
