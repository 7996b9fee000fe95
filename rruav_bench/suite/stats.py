"""Statistics over seeds: ``summary.csv`` and ``summary.md`` of a profile.

Each finished run contributes one number per metric, the mean over its
held-out layouts (``eval.csv``); over the seeds of a (task, method) we report
the mean, the interquartile mean (``scipy.stats.trim_mean(x, 0.25)``) and a
95 % bootstrap confidence interval of the mean (``scipy.stats.bootstrap``,
percentile method, 10 000 resamples, seeded). With one seed, or when every
seed gives the same value, the interval is that value (no spread to resample).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats as sps

from rruav_bench.io import atomic_write_csv, atomic_write_text
from rruav_bench.suite.results import (
    SUMMARY_CSV,
    SUMMARY_MD,
    TRAJECTORIES_FILE,
    read_config,
    read_eval,
    read_failures,
    read_progress,
    read_trajectories,
    require_runs,
)

#: the metrics of the summary, in table order; ``*_rate`` are derived per episode
METRICS: tuple[str, ...] = (
    "success", "reached", "obstacle_collision_rate", "module_collision_rate", "formation_ratio",
    "formation_ratio_tail", "docked_fraction", "path_length", "time_to_goal", "splits", "merges",
    "conflict", "return",
)
#: the columns of the Markdown table (the issue's list)
TABLE: tuple[str, ...] = (
    "success", "obstacle_collision_rate", "module_collision_rate", "formation_ratio", "path_length",
    "time_to_goal", "splits", "conflict", "return",
)
BOOTSTRAP_SEED = 0


def per_seed(root: str | Path, profile: str) -> pd.DataFrame:
    """One row per finished run: ``task, method, seed`` and each metric's mean over layouts."""
    rows = []
    for key in require_runs(root, profile):
        ev = read_eval(key.path(root))
        ev = ev.assign(obstacle_collision_rate=(ev["obstacle_collisions"] > 0).astype(float),
                       module_collision_rate=(ev["module_collisions"] > 0).astype(float))
        means = ev[list(METRICS)].mean()  # time_to_goal: over the episodes that reached the goal
        rows.append({"task": key.task, "method": key.method, "seed": key.seed, **means.to_dict()})
    return pd.DataFrame(rows)


def aggregate(values: np.ndarray) -> dict[str, float]:
    """``n_seeds, mean, iqm, ci_low, ci_high`` of per-seed values (NaNs dropped)."""
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if len(x) == 0:
        return {"n_seeds": 0, "mean": np.nan, "iqm": np.nan, "ci_low": np.nan, "ci_high": np.nan}
    mean = float(x.mean())
    if len(x) < 2 or np.ptp(x) == 0:
        low = high = mean
    else:
        ci = sps.bootstrap((x,), np.mean, confidence_level=0.95, n_resamples=10_000, method="percentile",
                           rng=np.random.default_rng(BOOTSTRAP_SEED)).confidence_interval
        low, high = float(ci.low), float(ci.high)
    return {"n_seeds": len(x), "mean": mean, "iqm": float(sps.trim_mean(x, 0.25)),
            "ci_low": low, "ci_high": high}


def summarize(root: str | Path, profile: str) -> pd.DataFrame:
    """The long table of ``summary.csv`` (``docs/results.md``)."""
    seeds = per_seed(root, profile)
    rows = []
    for (task, method), group in seeds.groupby(["task", "method"], sort=True):
        for metric in METRICS:
            rows.append({"profile": profile, "task": task, "method": method, "metric": metric,
                         **aggregate(group[metric].to_numpy())})
    return pd.DataFrame(rows)


def markdown(summary: pd.DataFrame) -> str:
    """One table per task: methods as rows, ``mean [ci_low, ci_high]`` per metric."""
    parts = []
    for task, sub in summary.groupby("task", sort=True):
        n = int(sub["n_seeds"].max())
        parts.append(f"### {task} ({n} seed{'s' if n != 1 else ''}; mean [95 % bootstrap CI] over seeds)\n")
        table = {}
        for (method, metric), r in sub.set_index(["method", "metric"]).iterrows():
            if metric in TABLE:
                cell = "–" if not np.isfinite(r["mean"]) else (
                    f"{r['mean']:.3g}" if r["ci_low"] == r["ci_high"]
                    else f"{r['mean']:.3g} [{r['ci_low']:.3g}, {r['ci_high']:.3g}]")
                table.setdefault(method, {})[metric] = cell
        frame = pd.DataFrame(table).T.reindex(columns=list(TABLE))
        frame.index.name = "method"
        parts.append(frame.to_markdown() + "\n")
    return "\n".join(parts)


def convergence_episode(returns: np.ndarray, share: float = 0.9, window: int | None = None) -> float:
    """The first training episode at which a return curve, smoothed by a trailing
    moving average (``window``: 5 % of its length, at least 1), has covered
    ``share`` of its way from its first to its best smoothed value; NaN when it
    never improves."""
    x = np.asarray(returns, dtype=float)
    if len(x) < 2:
        return float("nan")
    w = window or max(1, len(x) // 20)
    smooth = pd.Series(x).rolling(w, min_periods=1).mean().to_numpy()
    start, best = smooth[0], smooth.max()
    if best <= start:
        return float("nan")
    return float(np.argmax(smooth >= start + share * (best - start)))


def convergence(root: str | Path, profile: str) -> pd.DataFrame:
    """Per learned run and agent: the episode its return converged (:func:`convergence_episode`)."""
    rows = []
    for key in require_runs(root, profile):
        progress = read_progress(key.path(root))
        if progress.empty:
            continue
        for col in (c for c in progress.columns if c.startswith("return_")):
            rows.append({"task": key.task, "method": key.method, "seed": key.seed,
                         "agent": col.removeprefix("return_"),
                         "episode": convergence_episode(progress[col].to_numpy())})
    return pd.DataFrame(rows, columns=["task", "method", "seed", "agent", "episode"])


def convergence_markdown(conv: pd.DataFrame) -> str:
    """Mean over seeds of the convergence episode, agents as columns."""
    if conv.empty:
        return ""
    table = conv.pivot_table(index=["task", "method"], columns="agent", values="episode", aggfunc="mean")
    agents = sorted(table.columns, key=lambda a: (a != "leader", a))
    return ("### Training episode at which each agent's return reached 90 % of its improvement "
            "(mean over seeds)\n\n" + table[agents].round(0).to_markdown() + "\n")


#: a release counts as "at the obstacles" when the leader is this close to an obstacle surface
#: (the "+" reaches 0.15 from the leader's centre; 0.1 more for the approach)
NEAR_OBSTACLE = 0.25


def split_sites(root: str | Path, profile: str) -> pd.DataFrame:
    """Where the recorded held-out episodes (``trajectories.npz``) split: per run,
    the releases (an aux leaving its slot), the share of them with the leader
    within :data:`NEAR_OBSTACLE` of an obstacle surface, and the share of
    episodes with a release that were fully assembled again afterwards."""
    rows = []
    for key in require_runs(root, profile):
        folder = key.path(root)
        if not (folder / TRAJECTORIES_FILE).is_file():
            continue
        r_o = read_config(folder)["sim_config"]["obstacle_radius"]
        traj = read_trajectories(folder)
        releases = near = episodes_split = rejoined = 0
        for m, length in enumerate(traj["length"]):
            docked = traj["slot_of"][m, : length + 1] >= 0  # (T+1, N-1)
            released = np.flatnonzero((docked[:-1] & ~docked[1:]).any(axis=1)) + 1
            if len(released) == 0:
                continue
            episodes_split += 1
            rejoined += bool(docked[released[0]:].all(axis=1).any())
            obstacles = traj["obstacles"][m]
            for t in released:
                releases += 1
                if len(obstacles):
                    gap = np.linalg.norm(obstacles - traj["pos"][m, t, 0], axis=1).min() - r_o
                    near += bool(gap <= NEAR_OBSTACLE)
        rows.append({"task": key.task, "method": key.method, "seed": key.seed,
                     "episodes": len(traj["length"]), "releases": releases,
                     "near_obstacles": near / releases if releases else np.nan,
                     "episodes_with_split": episodes_split,
                     "reassembled": rejoined / episodes_split if episodes_split else np.nan})
    return pd.DataFrame(rows, columns=["task", "method", "seed", "episodes", "releases", "near_obstacles",
                                       "episodes_with_split", "reassembled"])


def split_markdown(sites: pd.DataFrame) -> str:
    """Totals over seeds of :func:`split_sites`."""
    if sites.empty:
        return ""
    g = sites.groupby(["task", "method"], sort=True)
    table = pd.DataFrame({
        "recorded episodes": g["episodes"].sum(),
        "releases": g["releases"].sum(),
        f"share with the leader within {NEAR_OBSTACLE} of an obstacle": g["near_obstacles"].mean().round(2),
        "episodes with a split": g["episodes_with_split"].sum(),
        "of those, reassembled after": g["reassembled"].mean().round(2),
    })
    return ("### Where the combination splits (the recorded held-out episodes of trajectories.npz)\n\n"
            + table.to_markdown() + "\n")


def write_summary(root: str | Path, profile: str) -> tuple[Path, Path]:
    """Write ``results/<profile>/summary.csv`` and ``summary.md``."""
    summary = summarize(root, profile)
    base = Path(root) / profile
    csv = atomic_write_csv(base / SUMMARY_CSV, summary)
    md = atomic_write_text(base / SUMMARY_MD,
                           "\n".join(part for part in (markdown(summary),
                                                        convergence_markdown(convergence(root, profile)),
                                                        split_markdown(split_sites(root, profile)),
                                                        failures_markdown(read_failures(root, profile)))
                                      if part))
    return csv, md


def failures_markdown(failed: dict[str, str]) -> str:
    """The runs whose last attempt failed (``failed.json``), so that no failure hides."""
    if not failed:
        return ""
    lines = [f"- `{run}`: {err}" for run, err in sorted(failed.items())]
    return "### Failed runs (not in the tables above)\n\n" + "\n".join(lines) + "\n"


__all__ = ["METRICS", "NEAR_OBSTACLE", "TABLE", "aggregate", "convergence", "convergence_episode", "markdown",
           "per_seed", "split_sites", "summarize", "write_summary"]
