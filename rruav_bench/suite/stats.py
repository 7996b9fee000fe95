"""Statistics over seeds: the tables of ``summary.csv``, ``differences.csv`` and ``summary.md``
(:mod:`rruav_bench.suite.summary` writes them).

Each finished run contributes the metric's value on each of its held-out layouts
(``eval.csv``). Per (task, method, metric) we report the per-seed means (the
mean over a seed's layouts), their mean and interquartile mean
(``scipy.stats.trim_mean(x, 0.25)``, what ``rliable``'s ``aggregate_iqm``
computes), and a 95 % interval of the mean from a **two-level bootstrap**: each
of 10 000 resamples draws the seeds with replacement, then, within each drawn
seed, its layouts with replacement, and takes the mean over seeds of the
per-seed means (percentile interval, seeded). A percentile bootstrap over three
per-seed means alone has ten distinct resamples and ignores how uncertain each
seed's own mean is; the second level carries that (docs/results.md). With one
seed the interval is the layouts' bootstrap of that seed; when every episode
gives the same value it is that value.

A difference between two methods is the difference of their means, with the
interval of the two methods resampled independently the same way; it is called a
difference (``verdict`` ``>`` or ``<``) only where that interval excludes zero.
The probability of improvement of ``improvement.csv`` (rliable's, with the held-out
episodes of every seed and layout as the runs) takes its interval from the same
resampling.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats as sps

from rruav_bench.suite.results import (
    TRAJECTORIES_FILE,
    find_runs,
    read_config,
    read_done,
    read_eval,
    read_progress,
    read_trajectories,
    require_runs,
)

#: the metrics of the summary, in table order; ``*_rate`` are derived per episode
METRICS: tuple[str, ...] = (
    "success", "reached", "obstacle_collision_rate", "module_collision_rate", "module_contact_steps",
    "module_penetration", "formation_ratio", "formation_ratio_tail", "docked_fraction", "path_length",
    "time_to_goal", "splits", "merges", "conflict", "return",
)
#: eval.csv columns that runs written before them lack (NaN there: left out of their statistics)
LATER_COLUMNS: tuple[str, ...] = ("split_rejoin", "module_contact_steps", "module_penetration")
#: the columns of the Markdown table: module contact by depth (docs/results.md), not the
#: any-overlap rate, which every method has on nearly every episode
TABLE: tuple[str, ...] = (
    "success", "obstacle_collision_rate", "module_contact_steps", "module_penetration", "formation_ratio",
    "path_length", "time_to_goal", "splits", "conflict", "return",
)
#: the method pairs of ``differences.csv`` (the paper's claims: the switch, learned against scripted)
PAIRS: tuple[tuple[str, str], ...] = (
    ("dmaddpg", "maddpg"), ("dmaddpg", "iddpg"), ("dmaddpg", "planner"), ("maddpg", "planner"),
    ("iddpg", "planner"),
)
BOOTSTRAP_SEED = 0
N_RESAMPLES = 10_000
CONFIDENCE = 0.95


def episodes(root: str | Path, profile: str) -> pd.DataFrame:
    """One row per held-out episode of every finished run: ``task, method, seed``, :data:`METRICS`
    and ``split_rejoin`` (NaN off ``gate`` and in runs written before it), one seed per
    replicate: a seed that repeats an earlier one (:func:`repeated_seeds`) is left out."""
    eps = all_episodes(root, profile)
    return drop_repeated_seeds(eps, repeated_seeds(eps))


def run_episodes(run: Path) -> pd.DataFrame:
    """A finished run's ``eval.csv`` with the summary's per-episode rates
    (``obstacle_collision_rate``, ``module_collision_rate``: a contact on some step) and
    :data:`LATER_COLUMNS` as NaN where the run was written before them."""
    ev = read_eval(run)
    ev = ev.assign(obstacle_collision_rate=(ev["obstacle_collisions"] > 0).astype(float),
                   module_collision_rate=(ev["module_collisions"] > 0).astype(float))
    return ev.assign(**{c: np.nan for c in LATER_COLUMNS if c not in ev})


def all_episodes(root: str | Path, profile: str) -> pd.DataFrame:
    """:func:`episodes` with every seed, repeated or not."""
    frames = []
    for key in require_runs(root, profile):
        ev = run_episodes(key.path(root))
        frames.append(ev[[*METRICS, "split_rejoin"]].assign(task=key.task, method=key.method, seed=key.seed))
    return pd.concat(frames, ignore_index=True)[["task", "method", "seed", *METRICS, "split_rejoin"]]


def repeated_seeds(eps: pd.DataFrame) -> pd.DataFrame:
    """``task, method, seed, same_as``: each seed whose per-layout rows are those of an
    earlier seed of the same method and task, value for value. A scripted method that no
    seed changes (the planner) gives the same episodes on every seed: they are one
    replicate, not three, and counting them as three would shrink the bootstrap's
    second level (each seed's layouts resampled apart) by about √3."""
    rows = []
    columns = [*METRICS, "split_rejoin"]
    for (task, method), group in eps.groupby(["task", "method"], sort=True):
        kept: list[tuple[int, np.ndarray]] = []
        for seed, g in group.groupby("seed", sort=True):
            values = g[columns].to_numpy(dtype=float)
            same = next((s for s, v in kept if v.shape == values.shape
                         and np.array_equal(v, values, equal_nan=True)), None)
            if same is None:
                kept.append((int(seed), values))
            else:
                rows.append({"task": task, "method": method, "seed": int(seed), "same_as": same})
    return pd.DataFrame(rows, columns=["task", "method", "seed", "same_as"])


def drop_repeated_seeds(eps: pd.DataFrame, repeated: pd.DataFrame) -> pd.DataFrame:
    """``eps`` without the seeds of ``repeated`` (:func:`repeated_seeds`)."""
    if repeated.empty:
        return eps
    drop = pd.MultiIndex.from_frame(repeated[["task", "method", "seed"]])
    keys = pd.MultiIndex.from_frame(eps[["task", "method", "seed"]])
    return eps[~keys.isin(drop)].reset_index(drop=True)


def repeated_markdown(repeated: pd.DataFrame) -> str:
    """The line of ``summary.md`` that names the seeds counted once (none: empty)."""
    if repeated.empty:
        return ""
    items = []
    for (task, method, same), g in repeated.groupby(["task", "method", "same_as"], sort=True):
        seeds = ", ".join(str(s) for s in g["seed"])
        items.append(f"{method} on `{task}`: seed{'s' if len(g) > 1 else ''} {seeds} = seed {same}")
    return ("Seeds that gave the same episodes as an earlier seed, value for value, are one replicate "
            "and are counted once in every table below (docs/results.md): " + "; ".join(items) + ".\n")


def _finite(samples: Sequence[np.ndarray]) -> list[np.ndarray]:
    xs = [np.asarray(x, dtype=float) for x in samples]
    xs = [x[np.isfinite(x)] for x in xs]
    return [x for x in xs if len(x)]


def bootstrap_means(samples: Sequence[np.ndarray], rng: np.random.Generator,
                    n_resamples: int = N_RESAMPLES) -> np.ndarray:
    """``n_resamples`` two-level bootstrap replicates of the mean over seeds of per-seed means.

    ``samples`` holds one array per seed (its per-layout values; NaNs dropped, empty seeds
    dropped). Each replicate draws the seeds with replacement, then each drawn seed's
    values with replacement, and averages the per-seed means.
    """
    xs = _finite(samples)
    if not xs:
        return np.full(n_resamples, np.nan)
    pick = rng.integers(0, len(xs), size=(n_resamples, len(xs)))
    means = np.empty(pick.shape)
    for j, x in enumerate(xs):
        rows, cols = np.nonzero(pick == j)
        draws = rng.integers(0, len(x), size=(len(rows), len(x)))
        means[rows, cols] = x[draws].mean(axis=1)
    return means.mean(axis=1)


def _interval(replicates: np.ndarray, confidence: float = CONFIDENCE) -> tuple[float, float]:
    if not np.isfinite(replicates).all():
        return np.nan, np.nan
    tail = 100.0 * (1.0 - confidence) / 2.0
    low, high = np.percentile(replicates, [tail, 100.0 - tail])
    return float(low), float(high)


def percentile_interval(replicates: np.ndarray, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """The percentile interval of bootstrap ``replicates`` at ``confidence`` (the one every table
    of this module uses); ``(nan, nan)`` where a replicate is not finite."""
    return _interval(np.asarray(replicates, dtype=float), confidence)


def two_level_interval(samples: Sequence[np.ndarray], confidence: float = CONFIDENCE,
                       n_resamples: int = N_RESAMPLES, seed: int = BOOTSTRAP_SEED) -> tuple[float, float]:
    """The two-level bootstrap's percentile interval of the mean over seeds (:func:`bootstrap_means`)."""
    return _interval(bootstrap_means(samples, np.random.default_rng(seed), n_resamples), confidence)


def aggregate(samples: Sequence[np.ndarray]) -> dict[str, float | int | str]:
    """``n_seeds, mean, iqm, ci_low, ci_high, per_seed`` of one metric: ``samples`` has one array
    of per-layout values per seed. ``mean`` and ``iqm`` are over the per-seed means; ``per_seed``
    lists them (``;``-separated)."""
    xs = _finite(samples)
    if not xs:
        return {"n_seeds": 0, "mean": np.nan, "iqm": np.nan, "ci_low": np.nan, "ci_high": np.nan,
                "per_seed": ""}
    seed_means = np.array([x.mean() for x in xs])
    low, high = two_level_interval(xs)
    return {"n_seeds": len(xs), "mean": float(seed_means.mean()),
            "iqm": float(sps.trim_mean(seed_means, 0.25)), "ci_low": low, "ci_high": high,
            "per_seed": ";".join(f"{m:.6g}" for m in seed_means)}


def difference(a: Sequence[np.ndarray], b: Sequence[np.ndarray], seed: int = BOOTSTRAP_SEED,
               confidence: float = CONFIDENCE) -> dict[str, float | str]:
    """``diff, ci_low, ci_high, verdict`` of mean(a) - mean(b), both resampled two-level and
    independently; ``verdict`` is ``>`` or ``<`` where the interval excludes zero, else ``=``."""
    xa, xb = _finite(a), _finite(b)
    if not xa or not xb:
        return {"diff": np.nan, "ci_low": np.nan, "ci_high": np.nan, "verdict": ""}
    rng = np.random.default_rng(seed)
    low, high = _interval(bootstrap_means(xa, rng) - bootstrap_means(xb, rng), confidence)
    diff = float(np.mean([x.mean() for x in xa]) - np.mean([x.mean() for x in xb]))
    verdict = ">" if low > 0 else "<" if high < 0 else "="
    return {"diff": diff, "ci_low": low, "ci_high": high, "verdict": verdict}


#: the method whose probability of improvement over each other method ``improvement.csv`` gives
IMPROVEMENT_OF = "dmaddpg"
#: its metrics (higher is better on each): success, and the return, on which it is not the difference
IMPROVEMENT_METRICS: tuple[str, ...] = ("success", "return")


def bootstrap_counts(samples: Sequence[np.ndarray], rng: np.random.Generator,
                     n_resamples: int = N_RESAMPLES) -> np.ndarray:
    """``(n_resamples, n_episodes)``: how often each replicate of the two-level bootstrap draws
    each episode (the seeds' finite values, concatenated in seed order). The draws are those of
    :func:`bootstrap_means` from the same ``rng`` state: where the seeds have equal numbers of
    episodes, ``counts @ x / counts.sum(1)`` is its replicate."""
    xs = _finite(samples)
    sizes = np.array([len(x) for x in xs], dtype=np.int64)
    offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    total = int(sizes.sum())
    counts = np.zeros(n_resamples * total)
    if not xs:
        return counts.reshape(n_resamples, 0)
    pick = rng.integers(0, len(xs), size=(n_resamples, len(xs)))
    for j, n in enumerate(sizes):
        rows, _ = np.nonzero(pick == j)
        draws = rng.integers(0, n, size=(len(rows), n))
        counts += np.bincount((rows[:, None] * total + offsets[j] + draws).ravel(), minlength=len(counts))
    return counts.reshape(n_resamples, total)


def _beats(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``[i, j]``: 1 where ``x[i] > y[j]``, ½ where they are equal, else 0."""
    return (x[:, None] > y[None, :]) + 0.5 * (x[:, None] == y[None, :])


def probability_of_improvement(a: Sequence[np.ndarray], b: Sequence[np.ndarray]) -> float:
    """P(X > Y) + ½ P(X = Y) for an episode X of ``a`` and an episode Y of ``b``, each pooled over
    its seeds and layouts (NaNs dropped): the Mann-Whitney U / (n m), what
    ``rliable.metrics.probability_of_improvement`` gives for one task whose runs are the episodes."""
    xa, xb = _finite(a), _finite(b)
    if not xa or not xb:
        return float("nan")
    return float(_beats(np.concatenate(xa), np.concatenate(xb)).mean())


def improvement(a: Sequence[np.ndarray], b: Sequence[np.ndarray], seed: int = BOOTSTRAP_SEED,
                confidence: float = CONFIDENCE) -> dict[str, float | int | str]:
    """``n_a, n_b, probability, ci_low, ci_high, verdict`` of :func:`probability_of_improvement`
    of ``a`` over ``b`` (``a`` and ``b``: one array of per-layout values per seed). The interval
    resamples both two-level and independently, as :func:`difference` does, and computes the
    probability on each pair of replicates; ``verdict`` is ``>`` or ``<`` where it excludes ½."""
    xa, xb = _finite(a), _finite(b)
    if not xa or not xb:
        return {"n_a": sum(map(len, xa)), "n_b": sum(map(len, xb)), "probability": np.nan,
                "ci_low": np.nan, "ci_high": np.nan, "verdict": ""}
    beats = _beats(np.concatenate(xa), np.concatenate(xb))
    rng = np.random.default_rng(seed)
    ca, cb = bootstrap_counts(xa, rng), bootstrap_counts(xb, rng)
    replicates = ((ca @ beats) * cb).sum(axis=1) / (ca.sum(axis=1) * cb.sum(axis=1))
    low, high = _interval(replicates, confidence)
    verdict = ">" if low > 0.5 else "<" if high < 0.5 else "="
    return {"n_a": beats.shape[0], "n_b": beats.shape[1], "probability": float(beats.mean()),
            "ci_low": low, "ci_high": high, "verdict": verdict}


def improvements(eps: pd.DataFrame, profile: str, of: str = IMPROVEMENT_OF,
                 metrics: Sequence[str] = IMPROVEMENT_METRICS) -> pd.DataFrame:
    """The long table of ``improvement.csv``: per task where ``of`` ran, each other method ``b``
    (those of :data:`PAIRS` first) and metric, :func:`improvement` of ``of`` over ``b``."""
    rows = []
    for task, sub in eps.groupby("task", sort=True):
        present = set(sub["method"])
        if of not in present:
            continue
        paired = [b for a, b in PAIRS if a == of and b in present]
        ga = sub[sub["method"] == of]
        for b in paired + sorted(present - {of, *paired}):
            gb = sub[sub["method"] == b]
            for metric in metrics:
                rows.append({"profile": profile, "task": task, "a": of, "b": b, "metric": metric,
                             **improvement(seed_samples(ga, metric), seed_samples(gb, metric))})
    return pd.DataFrame(rows, columns=["profile", "task", "a", "b", "metric", "n_a", "n_b", "probability",
                                       "ci_low", "ci_high", "verdict"])


def improvement_markdown(table: pd.DataFrame, summary: pd.DataFrame) -> str:
    """Per task, one row per other method: each metric's IQM over seeds of both (``summary``:
    :func:`summarize_episodes`) beside the probability of improvement, bold where its interval
    excludes ½."""
    if table.empty:
        return ""
    iqm = summary.set_index(["task", "method", "metric"])["iqm"]
    parts = ["### Probability of improvement (improvement.csv): P(a > b) + ½ P(a = b), an episode of a "
             "against one of b over every seed and layout (95 % two-level bootstrap interval; **bold**: it "
             "excludes 0.5), beside each method's IQM over seeds\n"]
    for task, sub in table.groupby("task", sort=True):
        rows = {}
        for _, r in sub.iterrows():
            cell = "–" if not np.isfinite(r["probability"]) else (
                f"{r['probability']:.3g} [{r['ci_low']:.3g}, {r['ci_high']:.3g}]")
            row = rows.setdefault(f"{r['a']} vs {r['b']}", {})
            row[f"{r['metric']} IQM (a / b)"] = (f"{iqm.get((task, r['a'], r['metric']), np.nan):.3g} / "
                                                 f"{iqm.get((task, r['b'], r['metric']), np.nan):.3g}")
            row[f"{r['metric']}: P(a > b)"] = f"**{cell}**" if r["verdict"] in (">", "<") else cell
        frame = pd.DataFrame(rows).T
        frame.index.name = task
        parts.append(frame.to_markdown() + "\n")
    return "\n".join(parts)


def seed_samples(group: pd.DataFrame, metric: str) -> list[np.ndarray]:
    """One array per seed (in seed order) of ``metric``'s per-episode values in ``group``."""
    return [g[metric].to_numpy(dtype=float) for _, g in group.groupby("seed", sort=True)]


def summarize(root: str | Path, profile: str) -> pd.DataFrame:
    """The long table of ``summary.csv`` (``docs/results.md``)."""
    return summarize_episodes(episodes(root, profile), profile)


def summarize_episodes(eps: pd.DataFrame, profile: str) -> pd.DataFrame:
    """:func:`summarize` of an :func:`episodes` table."""
    rows = []
    for (task, method), group in eps.groupby(["task", "method"], sort=True):
        for metric in METRICS:
            rows.append({"profile": profile, "task": task, "method": method, "metric": metric,
                         **aggregate(seed_samples(group, metric))})
    return pd.DataFrame(rows)


def differences(eps: pd.DataFrame, profile: str, pairs: Sequence[tuple[str, str]] = PAIRS,
                metrics: Sequence[str] = METRICS) -> pd.DataFrame:
    """The long table of ``differences.csv``: per task, pair ``(a, b)`` of :data:`PAIRS` present
    and metric, :func:`difference` of a minus b."""
    rows = []
    for task, sub in eps.groupby("task", sort=True):
        for a, b in pairs:
            ga, gb = sub[sub["method"] == a], sub[sub["method"] == b]
            if ga.empty or gb.empty:
                continue
            for metric in metrics:
                rows.append({"profile": profile, "task": task, "a": a, "b": b, "metric": metric,
                             **difference(seed_samples(ga, metric), seed_samples(gb, metric))})
    return pd.DataFrame(rows, columns=["profile", "task", "a", "b", "metric", "diff", "ci_low", "ci_high",
                                       "verdict"])


def markdown(summary: pd.DataFrame) -> str:
    """One table per task: methods as rows, ``mean [ci_low, ci_high]`` per metric."""
    parts = []
    for task, sub in summary.groupby("task", sort=True):
        n = int(sub["n_seeds"].max())
        seeds = _seeds_text(sub.groupby("method")["n_seeds"].max())
        parts.append(f"### {task} ({seeds}; mean [95 % two-level bootstrap interval])\n")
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
        if n > 1:
            per = sub[sub["metric"].isin(TABLE)].pivot(index="method", columns="metric", values="per_seed")
            per = per.reindex(columns=list(TABLE)).map(_seed_cell)
            parts.append("Per seed (the mean over each seed's layouts, seeds in order):\n\n"
                         f"{per.to_markdown()}\n")
    return "\n".join(parts)


def _seeds_text(per_method: pd.Series) -> str:
    """``3 seeds``, or each method's count where they differ (a sweep still filling in)."""
    counts = {str(m): int(n) for m, n in per_method.items()}
    if len(set(counts.values())) == 1:
        n = next(iter(counts.values()))
        return f"{n} seed{'s' if n != 1 else ''}"
    return "seeds: " + ", ".join(f"{m} {n}" for m, n in sorted(counts.items()))


def _seed_cell(values: object) -> str:
    if not isinstance(values, str) or not values:
        return "–"
    return " / ".join(f"{float(x):.3g}" for x in values.split(";"))


def differences_markdown(diffs: pd.DataFrame) -> str:
    """Per task, one row per method pair: ``diff [ci_low, ci_high]`` per :data:`TABLE` metric,
    bold where the interval excludes zero."""
    if diffs.empty:
        return ""
    parts = ["### Differences between methods (a - b, 95 % two-level bootstrap interval; "
             "**bold**: it excludes 0)\n"]
    for task, sub in diffs[diffs["metric"].isin(TABLE)].groupby("task", sort=True):
        table = {}
        for _, r in sub.iterrows():
            cell = ("–" if not np.isfinite(r["diff"])
                    else f"{r['diff']:+.3g} [{r['ci_low']:.3g}, {r['ci_high']:.3g}]")
            table.setdefault(f"{r['a']} - {r['b']}", {})[r["metric"]] = (
                f"**{cell}**" if r["verdict"] in (">", "<") else cell)
        frame = pd.DataFrame(table).T.reindex(columns=list(TABLE))
        frame.index.name = task
        parts.append(frame.to_markdown() + "\n")
    return "\n".join(parts)


def smoothing_window(n_episodes: int) -> int:
    """The trailing moving average of :func:`convergence_episode`: 5 % of a curve's length, at least 1."""
    return max(1, n_episodes // 20)


def convergence_episode(returns: np.ndarray, share: float = 0.9, window: int | None = None) -> float:
    """The first training episode at which a return curve, smoothed by a trailing
    moving average (``window``: :func:`smoothing_window`), has covered
    ``share`` of its way from its first to its best smoothed value; NaN when it
    never improves."""
    x = np.asarray(returns, dtype=float)
    if len(x) < 2:
        return float("nan")
    w = window or smoothing_window(len(x))
    smooth = pd.Series(x).rolling(w, min_periods=1).mean().to_numpy()
    start, best = smooth[0], smooth.max()
    if best <= start:
        return float("nan")
    return float(np.argmax(smooth >= start + share * (best - start)))


def convergence(root: str | Path, profile: str) -> pd.DataFrame:
    """Per learned run and agent: the episode its return converged (:func:`convergence_episode`)
    and the curve's smoothing window (``window``)."""
    rows = []
    for key in require_runs(root, profile):
        progress = read_progress(key.path(root))
        if progress.empty:
            continue
        for col in (c for c in progress.columns if c.startswith("return_")):
            rows.append({"task": key.task, "method": key.method, "seed": key.seed,
                         "agent": col.removeprefix("return_"),
                         "episode": convergence_episode(progress[col].to_numpy()),
                         "window": smoothing_window(len(progress))})
    return pd.DataFrame(rows, columns=["task", "method", "seed", "agent", "episode", "window"])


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


def wall_times(root: str | Path, profile: str) -> pd.DataFrame:
    """Per finished run: ``train_seconds``, ``wall_seconds`` (training, evaluation and
    writing) and ``cpu_seconds`` (every thread of its processes; NaN for a run written
    before ``run.json`` recorded it, or resumed from such a checkpoint) of its ``run.json``."""
    columns = ["train_seconds", "wall_seconds", "cpu_seconds"]
    rows = []
    for key in find_runs(root, profile):  # none: an empty table
        done = read_done(key.path(root))
        rows.append({"task": key.task, "method": key.method, "seed": key.seed,
                     **{c: np.nan if done.get(c) is None else float(done[c]) for c in columns}})
    return pd.DataFrame(rows, columns=["task", "method", "seed", *columns])


def wall_markdown(times: pd.DataFrame, by: str = "method") -> str:
    """Per (task, ``by``: the method, or an ablation's cell): the runs and their summed wall
    time; the sum over every run, which is the sweep's time on one machine at ``--jobs 1``
    however many sittings it took; and the CPU hours of the runs that recorded them."""
    if times.empty:
        return ""
    times = times.rename(columns={"method": by})
    g = times.groupby(["task", by], sort=True)
    table = pd.DataFrame({"runs": g["seed"].count(),
                          "wall minutes, summed": (g["wall_seconds"].sum() / 60).round(1),
                          "per run": (g["wall_seconds"].mean() / 60).round(1)}).reset_index()
    total = times["wall_seconds"].sum() / 3600
    cpu = times["cpu_seconds"].dropna()
    cpu_line = ""
    if len(cpu):  # runs written before run.json had cpu_seconds leave the line out
        known = "" if len(cpu) == len(times) else f" (the {len(cpu)} of {len(times)} runs that recorded it)"
        cpu_line = (f" CPU time{known}: {cpu.sum() / 3600:.2f} h (run.json's `cpu_seconds`: every thread "
                    "of each run's processes), whatever the number of runs at once.")
    return ("### Wall time (run.json: training, evaluation and writing; each run on the host that ran it)\n\n"
            + table.to_markdown(index=False)
            + f"\n\nAll {len(times)} runs, summed: {total:.2f} h "
            f"(the sweep's time where they ran one at a time).{cpu_line}\n")


def failures_markdown(failed: dict[str, str]) -> str:
    """The runs whose last attempt failed (``failed.json``), so that no failure hides."""
    if not failed:
        return ""
    lines = [f"- `{run}`: {err}" for run, err in sorted(failed.items())]
    return "### Failed runs (not in the tables above)\n\n" + "\n".join(lines) + "\n"


__all__ = ["IMPROVEMENT_METRICS", "IMPROVEMENT_OF", "LATER_COLUMNS", "METRICS", "NEAR_OBSTACLE", "PAIRS",
           "TABLE", "aggregate", "all_episodes", "bootstrap_counts", "bootstrap_means", "convergence",
           "convergence_episode", "convergence_markdown", "difference", "differences", "differences_markdown",
           "drop_repeated_seeds", "episodes", "failures_markdown", "improvement", "improvement_markdown",
           "improvements", "markdown", "percentile_interval", "probability_of_improvement",
           "repeated_markdown", "repeated_seeds", "run_episodes", "seed_samples", "smoothing_window",
           "split_markdown",
           "split_sites", "summarize", "summarize_episodes", "two_level_interval", "wall_markdown",
           "wall_times"]
