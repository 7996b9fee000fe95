"""The ablation grid's statistics: each cell against the default, paired by seed and layout.

Every run of the grid is scored on the same held-out layouts of its task (``eval.csv``),
and every cell trains the same seeds as the default. So a cell and the default are
compared **paired**: a seed's difference is taken layout by layout, and the bootstrap
resamples seeds and then layouts with the *same* draw for both sides. Where layouts
differ in difficulty much more than a cell changes a layout's outcome, this interval is
much narrower than :func:`rruav_bench.suite.stats.difference`'s, which resamples the two
independently.

:func:`cell_episodes` reads the runs through ``cells.json``'s ``runs`` (a cell's folder
on each of its tasks; a reused comparison run or an alias's cell lives elsewhere);
:func:`cell_differences` is ``differences.csv``; :func:`ablation_claims` is ``claims.csv``;
:func:`seed_scores` is ``scores.csv``, each seed's own score, which :func:`target_check`
holds against the default's learning targets; :func:`write_ablation_summary` writes the
three and ``summary.md``.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from rruav_bench.io import atomic_write_csv, atomic_write_text
from rruav_bench.suite.ablation_markdown import ablation_markdown
from rruav_bench.suite.claims import interval_verdict
from rruav_bench.suite.results import (
    CLAIMS_CSV,
    DIFFERENCES_CSV,
    DONE_FILE,
    SUMMARY_MD,
    read_failures,
)
from rruav_bench.suite.stats import (
    BOOTSTRAP_SEED,
    CONFIDENCE,
    N_RESAMPLES,
    percentile_interval,
    run_episodes,
    wall_markdown,
    wall_times,
)

#: the cell table of a grid, beside its runs (:func:`rruav_bench.suite.ablation.write_cells`)
CELLS_FILE = "cells.json"
KEYS: tuple[str, ...] = ("task", "cell", "group", "seed", "layout_seed")
#: the metrics of ``differences.csv``: obstacle contact is the summary's episode rate
#: (``obstacle_collisions > 0``: the episode touched an obstacle on some step)
ABLATION_METRICS: tuple[str, ...] = ("success", "split_rejoin", "formation_ratio", "obstacle_collision_rate",
                                     "module_contact_steps", "conflict", "time_to_goal")
DIFFERENCE_COLUMNS: tuple[str, ...] = ("task", "cell", "group", "against", "metric", "n_seeds", "diff",
                                       "ci_low", "ci_high", "per_seed", "verdict")
CLAIM_COLUMNS: tuple[str, ...] = ("claim", "task", "cell", "against", "statement", "metric", "n", "value",
                                  "ci_low", "ci_high", "per_seed", "verdict")
#: each finished seed's own scores, beside the differences (:func:`seed_scores`)
SCORES_CSV = "scores.csv"
SCORE_COLUMNS: tuple[str, ...] = ("task", "cell", "group", "seed", *ABLATION_METRICS)
TARGET_COLUMNS: tuple[str, ...] = ("task", "seed", "metric", "value", "target", "met")


# --- reading ---------------------------------------------------------------------------------
def read_grid(root: str | Path, results_profile: str) -> dict[str, Any]:
    """``<root>/<results_profile>/cells.json`` as written, or a ValueError naming it."""
    path = Path(root) / results_profile / CELLS_FILE
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise ValueError(f"{path}: no such file (run the sweep first)") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise ValueError(f"{path}: not valid JSON ({err})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("cells"), list):
        raise ValueError(f"{path}: not a cell table (no list 'cells')")
    return doc


def locates_runs(doc: dict[str, Any]) -> bool:
    """Whether ``cells.json`` names each cell's run folders (``default``, and ``runs`` per cell);
    the grids written before (results/archive/ablate-quick) keep theirs under the profile folder."""
    return "default" in doc and all(isinstance(c, dict) and "runs" in c for c in doc["cells"])


def _run_episodes(run: Path) -> pd.DataFrame:
    """A run's ``eval.csv`` with the summary's per-episode rates, and ``split_rejoin`` on its
    successes only (NaN on the others), so that its mean is the share of the successes that
    split and rejoin at the wall, as the learning target and claim (a) count it."""
    ev = run_episodes(run)
    return ev.assign(split_rejoin=ev["split_rejoin"].where(ev["success"] > 0))


def _grid_seeds(doc: dict[str, Any], folder: Path) -> list[int]:
    if "seeds" in doc:
        return [int(s) for s in doc["seeds"]]
    found = (p.name.removeprefix("seed_") for p in folder.glob("seed_*"))
    return sorted(int(s) for s in found if s.isdigit())


def cell_episodes(root: str | Path, results_profile: str) -> pd.DataFrame:
    """One row per (task, cell, group, seed, layout_seed) of every finished run of the grid
    (:data:`KEYS`, then the ``eval.csv`` columns and the summary's ``*_rate`` of each episode).

    The runs are ``<root>/<runs[task]>/seed_<n>/`` for each cell, each task it lists and each
    of the file's ``seeds``. A seed without ``run.json`` (missing or unfinished) is skipped,
    never fatal: ``attrs["skipped"]`` lists each as ``(task, cell, seed)``."""
    doc = read_grid(root, results_profile)
    if not locates_runs(doc):
        raise ValueError(f"{Path(root) / results_profile / CELLS_FILE}: names no run folders "
                         "('default', 'runs'): a grid written before them (plots.ablation reads it)")
    frames, skipped = [], []
    for cell in doc["cells"]:
        for task in cell["tasks"]:
            folder = Path(root) / cell["runs"].get(task, f"<no run folder for {task}>")
            for seed in _grid_seeds(doc, folder):
                run = folder / f"seed_{seed}"
                if not (run / DONE_FILE).is_file():
                    skipped.append((task, cell["name"], seed))
                    continue
                keys = {"task": task, "cell": cell["name"], "group": cell["group"], "seed": seed}
                frames.append(_run_episodes(run).assign(**keys))
    eps = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=[*KEYS, *ABLATION_METRICS])
    eps = eps[[*KEYS, *(c for c in eps.columns if c not in KEYS)]]
    eps.attrs["skipped"] = skipped
    return eps


# --- the paired bootstrap --------------------------------------------------------------------
def _stack(a: Sequence[np.ndarray], b: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, lengths)``: ``(S, L_max)`` arrays padded with NaN; refuses unaligned inputs."""
    if len(a) != len(b):
        raise ValueError(f"paired_difference: a has {len(a)} seed(s), b has {len(b)}; pair the same seeds")
    xa, xb = [np.asarray(x, dtype=float).ravel() for x in a], [np.asarray(x, dtype=float).ravel() for x in b]
    for j, (x, y) in enumerate(zip(xa, xb, strict=True)):
        if len(x) != len(y):
            raise ValueError(f"paired_difference: seed {j} (position in a and b): a has {len(x)} layouts, "
                             f"b has {len(y)}; pair the same layouts in the same order")
    lengths = np.array([len(x) for x in xa], dtype=np.int64)
    width = max(1, int(lengths.max(initial=0)))
    pad = np.full((2, len(xa), width), np.nan)
    for j, (x, y) in enumerate(zip(xa, xb, strict=True)):
        pad[0, j, : len(x)], pad[1, j, : len(y)] = x, y
    return pad[0], pad[1], lengths


@functools.lru_cache(maxsize=4)
def _draws(lengths: tuple[int, ...], seed: int, n_resamples: int) -> tuple[np.ndarray, np.ndarray | None]:
    """``(index, drawn)`` of ``n_resamples`` two-level draws over seeds of these ``lengths``:
    ``index`` ``(R, S, L_max)`` flat positions in an ``(S, L_max)`` array (drawn seed, then its
    drawn layouts), ``drawn`` the mask of the positions a shorter seed fills (None: every seed
    has ``L_max``). Seeded, so the same for every metric and pair of the same shape (cached)."""
    n = np.array(lengths, dtype=np.int64)
    width = max(1, int(n.max()))
    rng = np.random.default_rng(seed)
    rows = rng.integers(0, len(n), size=(n_resamples, len(n)))
    drawn_length = n[rows][..., None]
    cols = rng.integers(0, np.maximum(drawn_length, 1), size=(n_resamples, len(n), width))
    index = rows[..., None] * width + cols
    drawn = None if (n == width).all() else np.arange(width) < drawn_length
    for array in (index, drawn):
        if array is not None:
            array.flags.writeable = False
    return index, drawn


def _seed_means(x: np.ndarray, index: np.ndarray, drawn: np.ndarray | None) -> np.ndarray:
    """``(R, S)``: the mean of each drawn seed's drawn, finite layouts (NaN where none is)."""
    v = x.ravel()[index]
    if drawn is None and np.isfinite(x).all():
        return v.mean(axis=-1)
    ok = np.isfinite(v) if drawn is None else drawn & np.isfinite(v)
    n = ok.sum(axis=-1)
    return np.divide(np.where(ok, v, 0.0).sum(axis=-1), n, out=np.full(n.shape, np.nan), where=n > 0)


def _mean_difference(xa: np.ndarray, xb: np.ndarray, index: np.ndarray,
                     drawn: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """``(per replicate, per drawn seed)``: a seed with no finite value on one side drops out."""
    d = _seed_means(xa, index, drawn) - _seed_means(xb, index, drawn)
    ok = np.isfinite(d)
    n = ok.sum(axis=1)
    mean = np.divide(np.where(ok, d, 0.0).sum(axis=1), n, out=np.full(n.shape, np.nan), where=n > 0)
    return mean, d


def paired_difference(a: Sequence[np.ndarray], b: Sequence[np.ndarray], seed: int = BOOTSTRAP_SEED,
                      confidence: float = CONFIDENCE, n_resamples: int = N_RESAMPLES) -> dict[str, Any]:
    """``diff, ci_low, ci_high, per_seed`` of ``a`` − ``b``, paired by seed and by layout.

    ``a`` and ``b`` hold one array per seed of its per-layout values, aligned: the same seeds
    and the same layouts in the same order (a ValueError names the seed whose lengths differ).
    The statistic is the mean over seeds of (nanmean of a's layouts − nanmean of b's), so that
    metrics defined on successes only (``time_to_goal``, ``split_rejoin``) work; a seed with no
    finite value on one side drops out. ``per_seed`` is each seed's difference, ``;``-joined.

    The interval is a **two-level paired bootstrap** (percentile, ``n_resamples``, seeded by
    ``seed``): each replicate draws seed indices with replacement, the same for a and b, then
    within each drawn seed layout indices with replacement, the same for a and b, and takes the
    statistic on the draw; a replicate in which every drawn seed drops out is left out.
    ``scipy.stats.bootstrap`` does not do this: its ``paired=True`` resamples one level of
    paired observations, not seeds and then layouts within them.
    """
    xa, xb, lengths = _stack(a, b)
    if not len(lengths):
        return {"diff": np.nan, "ci_low": np.nan, "ci_high": np.nan, "per_seed": ""}
    every = np.arange(xa.size).reshape(1, *xa.shape)  # the sample itself, each seed once
    diff, per_seed = _mean_difference(xa, xb, every, np.arange(xa.shape[1]) < lengths[None, :, None])
    replicates, _ = _mean_difference(xa, xb, *_draws(tuple(int(n) for n in lengths), seed, n_resamples))
    replicates = replicates[np.isfinite(replicates)]
    low, high = percentile_interval(replicates, confidence) if len(replicates) else (np.nan, np.nan)
    return {"diff": float(diff[0]), "ci_low": low, "ci_high": high,
            "per_seed": ";".join(f"{x:.6g}" for x in per_seed[0])}


# --- cells against the default ---------------------------------------------------------------
def paired_runs(eps: pd.DataFrame, task: str, a: str, b: str) -> list[tuple[pd.DataFrame, pd.DataFrame]]:
    """Per seed both cells have on ``task`` (in seed order), their episodes sorted by layout;
    a ValueError names the task, cells, seed and layouts where the two were not scored alike."""
    mine = eps[eps["task"] == task]
    ga, gb = mine[mine["cell"] == a], mine[mine["cell"] == b]
    pairs = []
    for s in sorted(set(ga["seed"]) & set(gb["seed"])):
        xa, xb = (g[g["seed"] == s].sort_values("layout_seed") for g in (ga, gb))
        la, lb = xa["layout_seed"].tolist(), xb["layout_seed"].tolist()
        if la != lb:
            only_a, only_b = sorted(set(la) - set(lb)), sorted(set(lb) - set(la))
            raise ValueError(f"{task}, seed {s}: cells {a!r} and {b!r} were scored on different layouts "
                             f"(only {a}: {only_a or 'none'}; only {b}: {only_b or 'none'}; "
                             f"{len(la)} against {len(lb)} rows)")
        pairs.append((xa, xb))
    return pairs


def pair_metric(pairs: list[tuple[pd.DataFrame, pd.DataFrame]], metric: str) -> dict[str, Any]:
    """``n_seeds`` and :func:`paired_difference` of one metric over :func:`paired_runs`' pairs."""
    a = [xa[metric].to_numpy(dtype=float) for xa, _ in pairs]
    b = [xb[metric].to_numpy(dtype=float) for _, xb in pairs]
    return {"n_seeds": len(pairs), **paired_difference(a, b)}


def success_verdict(low: float, high: float) -> str:
    """``needed`` (removing it lowers success: the interval below 0), ``hurts`` (above 0),
    ``no measurable effect``; ``not testable`` without an interval (no seed both have)."""
    if not (np.isfinite(low) and np.isfinite(high)):
        return "not testable"
    return "needed" if high < 0 else "hurts" if low > 0 else "no measurable effect"


def cell_differences(eps: pd.DataFrame, default: str = "default",
                     metrics: Sequence[str] = ABLATION_METRICS) -> pd.DataFrame:
    """The long table of ``differences.csv`` (:data:`DIFFERENCE_COLUMNS`): per task, each cell
    other than ``default`` on it (in ``eps``' order) and metric, the paired difference cell −
    default over the seeds both have; ``verdict`` (:func:`success_verdict`) on ``success`` only."""
    rows = []
    for task in sorted(eps["task"].unique()):
        here = eps[eps["task"] == task]
        if default not in set(here["cell"]):
            continue
        for cell in (c for c in pd.unique(here["cell"]) if c != default):
            group = here.loc[here["cell"] == cell, "group"].iloc[0]
            pairs = paired_runs(eps, task, cell, default)
            for metric in metrics:
                d = pair_metric(pairs, metric)
                verdict = success_verdict(d["ci_low"], d["ci_high"]) if metric == "success" else ""
                rows.append({"task": task, "cell": cell, "group": group, "against": default,
                             "metric": metric, **d, "verdict": verdict})
    return pd.DataFrame(rows, columns=list(DIFFERENCE_COLUMNS))


# --- each cell's own scores, and the default's targets ----------------------------------------
def seed_scores(eps: pd.DataFrame) -> pd.DataFrame:
    """``scores.csv`` (:data:`SCORE_COLUMNS`): one row per task, cell and finished seed, in
    ``eps``' order, with each metric of :data:`ABLATION_METRICS` averaged over its held-out
    layouts (``split_rejoin`` over its successes: NaN where it has none)."""
    if eps.empty:
        return pd.DataFrame(columns=list(SCORE_COLUMNS))
    keys = ["task", "cell", "group", "seed"]
    return eps.groupby(keys, sort=False)[list(ABLATION_METRICS)].mean().reset_index()[list(SCORE_COLUMNS)]


def target_check(scores: pd.DataFrame, doc: dict[str, Any]) -> pd.DataFrame:
    """The default's learning targets (``cells.json``'s ``targets``: the rule the budget was
    chosen by) on each seed of the grid (:data:`TARGET_COLUMNS`): the seed's score, the
    target and ``met``, ``yes`` where the score reaches it, ``no`` where it does not (a
    split-and-rejoin share without a success does not), ``""`` where the seed has not finished."""
    rows = []
    default = str(doc["default"])
    for task, targets in doc.get("targets", {}).items():
        mine = scores[(scores["task"] == task) & (scores["cell"] == default)].set_index("seed")
        for seed in doc.get("seeds", sorted(mine.index)):
            done = seed in mine.index
            for metric, target in targets.items():
                value = float(mine.at[seed, metric]) if done else np.nan
                met = ("yes" if value >= target else "no") if done else ""
                rows.append({"task": task, "seed": seed, "metric": metric, "value": value,
                             "target": float(target), "met": met})
    return pd.DataFrame(rows, columns=list(TARGET_COLUMNS))


# --- the paper's claims ----------------------------------------------------------------------
def _claim_row(claim: str, task: str, a: str, b: str, metric: str, above: bool, statement: str,
               diffs: pd.DataFrame, eps: pd.DataFrame) -> dict[str, Any]:
    here = eps[eps["task"] == task]["cell"]
    row = {"claim": claim, "task": task, "cell": a, "against": b, "statement": statement, "metric": metric}
    if not {a, b} <= set(here):
        return {**row, "n": 0, "value": np.nan, "ci_low": np.nan, "ci_high": np.nan, "per_seed": "",
                "verdict": "not testable"}
    known = diffs[(diffs["task"] == task) & (diffs["cell"] == a) & (diffs["against"] == b)
                  & (diffs["metric"] == metric)]
    d = known.iloc[0].to_dict() if len(known) else pair_metric(paired_runs(eps, task, a, b), metric)
    return {**row, "n": d["n_seeds"], "value": d["diff"], "ci_low": d["ci_low"], "ci_high": d["ci_high"],
            "per_seed": d["per_seed"], "verdict": interval_verdict(d["ci_low"], d["ci_high"], 0.0, above)}


def all_verdict(verdicts: Sequence[str]) -> str:
    """The verdict of statements that must all hold: not testable where one is, refuted where
    one is, shown where every one is, else not shown."""
    return ("not testable" if "not testable" in verdicts else "refuted" if "refuted" in verdicts
            else "shown" if set(verdicts) == {"shown"} else "not shown")


def _both(rows: list[dict[str, Any]], statement: str) -> dict[str, Any]:
    return {**rows[0], "statement": statement, "metric": "+".join(r["metric"] for r in rows),
            "n": min(r["n"] for r in rows), "value": np.nan, "ci_low": np.nan, "ci_high": np.nan,
            "per_seed": "", "verdict": all_verdict([r["verdict"] for r in rows])}


def _lambda3_rows(task: str, a: str, b: str, diffs: pd.DataFrame, eps: pd.DataFrame) -> list[dict[str, Any]]:
    rows = [_claim_row("lambda3", task, a, b, "formation_ratio", False,
                       f"formation ratio: {a} − {b} < 0", diffs, eps),
            _claim_row("lambda3", task, a, b, "splits", True, f"splits: {a} − {b} > 0", diffs, eps)]
    return [*rows, _both(rows, f"λ3 = 2.0 against 0.7 holds the '+' less ({a} against {b}): both")]


def ablation_claims(diffs: pd.DataFrame, eps: pd.DataFrame, default: str = "default") -> pd.DataFrame:
    """The paper's two §III.B.2 sentences as claims (:data:`CLAIM_COLUMNS`, those of
    :mod:`rruav_bench.suite.claims` with ``cell`` and ``against`` for its ``method``).

    Each row is a paired difference ``cell − against`` (:func:`paired_difference`; ``n``: the
    seeds both have; ``per_seed``: each seed's difference). Its verdict is claims.py's:
    **shown** where the interval lies wholly on the claimed side of zero, **refuted** where it
    lies wholly on the other (an interval of exactly [0, 0] refutes a strict claim), **not
    shown** otherwise; **not testable** where a cell has no finished run on the task.

    - ``lambda1``, "λ1 = 0.3 against 0.1 has more obstacle contact": on ``paper`` with the
      shield off, so that the contact is the policy's own, ``lambda1_0.3-no_shield`` −
      ``no_shield`` on the obstacle-contact rate (the summary's: episodes with any contact) > 0.
    - ``lambda3``, "λ3 = 2.0 against 0.7 holds the '+' less": on each task, ``lambda3_2.0`` −
      ``default``, and on ``paper`` also ``lambda3_2.0-no_shield`` − ``no_shield``: formation
      ratio < 0 and splits > 0, one row each, then a row for both: shown where both are,
      refuted where either is, not testable where either is, else not shown.

    Rows against the default are read from ``diffs`` where it has the metric (the numbers of
    ``differences.csv``), the others computed from ``eps`` (:func:`cell_episodes`).
    """
    rows = [_claim_row("lambda1", "paper", "lambda1_0.3-no_shield", "no_shield", "obstacle_collision_rate",
                       True, "obstacle contact (episode rate): lambda1_0.3-no_shield − no_shield > 0 "
                       "(λ1 = 0.3 against 0.1, shield off)", diffs, eps)]
    for task in sorted(set(eps["task"]) | {"paper"}):
        rows += _lambda3_rows(task, "lambda3_2.0", default, diffs, eps)
        if task == "paper":
            rows += _lambda3_rows(task, "lambda3_2.0-no_shield", "no_shield", diffs, eps)
    return pd.DataFrame(rows, columns=list(CLAIM_COLUMNS))


# --- the files -------------------------------------------------------------------------------
def write_ablation_summary(root: str | Path, results_profile: str) -> tuple[Path, Path, Path, Path]:
    """Write ``differences.csv``, ``claims.csv``, ``scores.csv`` and ``summary.md`` into
    ``<root>/<results_profile>/`` (atomically) and return their paths."""
    doc = read_grid(root, results_profile)
    eps = cell_episodes(root, results_profile)
    default = str(doc["default"])
    diffs = cell_differences(eps, default)
    claims = ablation_claims(diffs, eps, default)
    scores = seed_scores(eps)
    base = Path(root) / results_profile
    paths = (atomic_write_csv(base / DIFFERENCES_CSV, diffs), atomic_write_csv(base / CLAIMS_CSV, claims),
             atomic_write_csv(base / SCORES_CSV, scores))
    # the runs this grid trained (a cell reusing another profile's runs is timed there)
    times = wall_markdown(wall_times(root, results_profile), by="cell")
    text = ablation_markdown(doc, diffs, claims, eps.attrs["skipped"], read_failures(root, results_profile),
                             times=times, scores=scores, targets=target_check(scores, doc))
    return (*paths, atomic_write_text(base / SUMMARY_MD, text))


__all__ = ["ABLATION_METRICS", "CLAIM_COLUMNS", "DIFFERENCE_COLUMNS", "KEYS", "SCORES_CSV", "SCORE_COLUMNS",
           "TARGET_COLUMNS", "ablation_claims", "all_verdict", "cell_differences", "cell_episodes",
           "locates_runs", "pair_metric", "paired_difference", "paired_runs", "read_grid", "seed_scores",
           "success_verdict", "target_check", "write_ablation_summary"]
