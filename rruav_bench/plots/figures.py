"""The paper's figures and the comparison plot, each a function of ``results/`` only.

Every figure reads the files of ``docs/results.md`` through :mod:`rruav_bench.suite.results`
and writes one PNG atomically (a temporary file in ``out_dir``, then ``os.replace``):

- :func:`fig5_reward_curves`: ``fig5_reward_curves.png`` (Fig. 5, DMADDPG's training
  reward, mean over agents and per agent) and ``fig5_reward_curves_methods.png`` (the
  mean reward of every learned method);
- :func:`fig6_trajectories`: ``fig6_trajectories.png`` (Fig. 6, four moments of a
  held-out DMADDPG episode) and ``fig6_trajectories_<method>.png`` for the other methods;
- :func:`comparison`: ``comparison.png``, bars per task, metric and method from
  ``summary.csv``;
- :func:`~rruav_bench.plots.sample_efficiency.sample_efficiency`:
  ``sample_efficiency.png``, the held-out learning curves (``validation.csv``);
- :func:`make_figures`: all of them, drawing what the folder allows.

Tasks are taken in the order of :data:`rruav_bench.sim.layouts.TASKS` (unknown names
after, alphabetically), methods in :data:`METHOD_ORDER`. matplotlib (Agg canvas) is
imported inside the functions.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from rruav_bench.plots.canvas import DEFAULT_DPI, METHOD_ORDER, new_figure, ordered, save_png, seed_band
from rruav_bench.plots.sample_efficiency import sample_efficiency
from rruav_bench.sim.config import SimConfig
from rruav_bench.sim.crossing import WALL_TASKS, wall_events
from rruav_bench.sim.layouts import TASKS
from rruav_bench.sim.metrics import agent_names
from rruav_bench.suite.results import (
    SUMMARY_CSV,
    RunKey,
    read_config,
    read_progress,
    read_trajectories,
    require_runs,
)

PAPER_METHOD = "dmaddpg"
SMOOTH_FRACTION = 0.02
"""Fig. 5 smoothing: a trailing moving average over ``max(1, round(0.02 · L))`` episodes,
L the number of episodes of the (shortest) curve — 800 for the paper's 40000."""
FIG6_EVENTS: tuple[str, ...] = ("start", "assembled", "split", "reassembled")
FIG6_FALLBACK: dict[str, int] = {"start": 0, "assembled": 50, "split": 90, "reassembled": 140}
"""The paper's Fig. 6 times, used for an event the episode does not show."""
FIG6_LABELS = {"start": "start", "assembled": "full assembly", "split": "split",
               "reassembled": "reassembly"}
SUMMARY_HINT = "`rruav-bench figs --profile {profile}` (it writes the summary first)"
AGENT_COLORS = ("tab:red", "tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:cyan")
"""Fig. 5 bottom: the leader in red (as in the paper), the aux in other colours."""


# --- helpers -------------------------------------------------------------------------------
def _tasks(keys: list[RunKey]) -> list[str]:
    return ordered((k.task for k in keys), TASKS)


def _methods(keys: list[RunKey]) -> list[str]:
    return ordered((k.method for k in keys), METHOD_ORDER)


def _prefer(tasks: list[str], preferred: str) -> str:
    """``preferred`` if among ``tasks`` (non-empty), else the first."""
    return preferred if preferred in tasks else tasks[0]


# --- Fig. 5: reward curves -------------------------------------------------------------------
def smooth(y: np.ndarray, window: int) -> np.ndarray:
    """Trailing moving average along the last axis (the first points average what exists)."""
    y = np.asarray(y, dtype=np.float64)
    c = np.cumsum(y, axis=-1)
    out = c.copy()
    out[..., window:] = c[..., window:] - c[..., :-window]
    count = np.minimum(np.arange(1, y.shape[-1] + 1), window)
    return out / count


def smooth_window(length: int) -> int:
    """The moving-average window of a curve of ``length`` episodes (:data:`SMOOTH_FRACTION`)."""
    return max(1, round(SMOOTH_FRACTION * length))


def _curves(root: Path, keys: list[RunKey], task: str, method: str) -> pd.DataFrame | None:
    """The (seed, episode) progress of ``method`` on ``task``, seeds truncated to the
    shortest, as one frame with a ``seed`` column; None when no seed has a row."""
    frames = []
    for key in keys:
        if key.task == task and key.method == method:
            prog = read_progress(key.path(root))
            if len(prog):
                frames.append(prog.sort_values("episode").reset_index(drop=True).assign(seed=key.seed))
    if not frames:
        return None
    length = min(len(f) for f in frames)
    return pd.concat([f.iloc[:length] for f in frames], ignore_index=True)


def _plot_curve(ax: Any, data: pd.DataFrame, column: str, label: str, color: Any,
                band_in_label: bool = False) -> str:
    """Smoothed mean over seeds of ``column`` with its band; returns what the band is."""
    curves = np.stack([g[column].to_numpy(float) for _, g in data.groupby("seed")])
    window = smooth_window(curves.shape[1])
    mean, low, high, band = seed_band(smooth(curves, window))
    band = f"{band}; moving average over {window} episode(s)"
    x = np.arange(curves.shape[1])
    ax.plot(x, mean, color=color, lw=1.2, label=f"{label}: {band}" if band_in_label else label)
    if curves.shape[0] > 1:
        ax.fill_between(x, low, high, color=color, alpha=0.2, lw=0)
    return band


def _reward_figures(root: Path, profile: str, out_dir: Path, dpi: int, need_paper: bool) -> list[Path]:
    keys = require_runs(root, profile)
    where = root / profile
    learned = {(t, m): d for t in _tasks(keys) for m in _methods(keys)
               if (d := _curves(root, keys, t, m)) is not None}
    paper_tasks = [t for t, m in learned if m == PAPER_METHOD]
    written: list[Path] = []
    if paper_tasks:
        task = _prefer(paper_tasks, "paper")
        data = learned[(task, PAPER_METHOD)]
        fig, axes = new_figure((7.0, 6.0), 2, 1, sharex=True)
        top, bottom = axes[:, 0]
        band = _plot_curve(top, data, "return", "mean over agents", "k")
        agents = agent_names(sum(c.startswith("return_") for c in data.columns))
        for i, agent in enumerate(agents):
            _plot_curve(bottom, data, f"return_{agent}", agent, AGENT_COLORS[i % len(AGENT_COLORS)])
        top.set_ylabel("mean reward over agents")
        bottom.set_ylabel("reward per agent")
        bottom.set_xlabel("training episode")
        top.legend(title=band, fontsize=7, title_fontsize=7, loc="lower right")
        bottom.legend(fontsize=7, ncol=len(agents), loc="lower right")
        fig.suptitle(f"Fig. 5: training reward of {PAPER_METHOD} on {task} "
                     f"({data['seed'].nunique()} seed(s))", fontsize=10)
        written.append(save_png(fig, out_dir / "fig5_reward_curves.png", dpi))
    elif need_paper:
        raise ValueError(f"{where}: no finished {PAPER_METHOD} runs with training progress; make them "
                         f"with `rruav-bench reproduce --profile {profile}`")
    else:
        warnings.warn(f"{where}: no {PAPER_METHOD} training progress; skipping fig5_reward_curves.png",
                      stacklevel=3)
    if learned:
        task = _prefer(paper_tasks or ordered((t for t, _ in learned), TASKS), "paper")
        fig, axes = new_figure((7.0, 3.6))
        ax = axes[0, 0]
        for i, method in enumerate(ordered((m for t, m in learned if t == task), METHOD_ORDER)):
            _plot_curve(ax, learned[(task, method)], "return", method, f"C{i}", band_in_label=True)
        ax.set_xlabel("training episode")
        ax.set_ylabel("mean reward over agents")
        ax.legend(fontsize=6)
        ax.set_title(f"training reward (mean over agents and seeds) on {task}", fontsize=9)
        written.append(save_png(fig, out_dir / "fig5_reward_curves_methods.png", dpi))
    return written


def fig5_reward_curves(root: str | Path, profile: str, out_dir: str | Path,
                       dpi: int = DEFAULT_DPI) -> list[Path]:
    """The paper's Fig. 5 for DMADDPG, and the mean reward of every learned method.

    Top panel: the mean reward over agents per training episode (``return``); bottom:
    each agent's (``return_leader``, ``return_aux_i``). Each curve is the mean over seeds
    (aligned by episode index, truncated to the shortest seed) of the smoothed per-seed
    curves (:func:`smooth_window`), with the band of :func:`seed_band`. Task ``paper``
    if it has DMADDPG progress, else the first such task.

    Writes ``fig5_reward_curves.png`` and ``fig5_reward_curves_methods.png`` (same task,
    every method whose ``progress.csv`` has rows).

    Raises:
        ValueError: no finished runs, or no DMADDPG run with training progress.
    """
    return _reward_figures(Path(root), profile, Path(out_dir), dpi, need_paper=True)


# --- Fig. 6: trajectories --------------------------------------------------------------------
def detect_events(slot_of: np.ndarray, length: int) -> dict[str, int | None]:
    """The Fig. 6 events of one episode, ``None`` where absent.

    Args:
        slot_of: ``(T+1, N-1)`` slot of each aux per step (−1 undocked).
        length: steps the episode ran; steps ``0..length`` are searched.

    Returns:
        ``start`` (0); ``assembled``: the first step with every aux docked; ``split``:
        the first step after it with some aux undocked; ``reassembled``: the first full
        assembly after that split.
    """
    full = np.all(np.asarray(slot_of)[: length + 1] >= 0, axis=-1)
    events: dict[str, int | None] = {"start": 0, "assembled": None, "split": None, "reassembled": None}
    t = 0
    for name, want in (("assembled", True), ("split", False), ("reassembled", True)):
        hits = np.flatnonzero(full[t:] == want)
        if not hits.size:
            break
        t = t + int(hits[0])
        events[name] = t
    return events


def fig6_events(slot_of: np.ndarray, length: int) -> dict[str, int]:
    """The step of each Fig. 6 panel: :func:`detect_events`, an absent event replaced by
    the paper's time (:data:`FIG6_FALLBACK`: 0, 50, 90, 140) clipped to ``length``."""
    found = detect_events(slot_of, length)
    return {k: (min(FIG6_FALLBACK[k], length) if v is None else v) for k, v in found.items()}


def _episode_cfg(root: Path, key: RunKey) -> tuple[dict[str, np.ndarray], SimConfig]:
    run = key.path(root)
    return read_trajectories(run), SimConfig.from_dict(read_config(run)["sim_config"])


def _fig6_one(root: Path, key: RunKey, path: Path, dpi: int) -> Path:
    traj, cfg = _episode_cfg(root, key)
    return fig6_figure(traj, cfg, path, f"{key.method} on {key.task}", f"seed {key.seed}", dpi, task=key.task)


def fig6_figure(traj: dict[str, np.ndarray], cfg: SimConfig, path: str | Path, what: str, run: str,
                dpi: int = DEFAULT_DPI, episode: int = 0, task: str | None = None) -> Path:
    """Fig. 6 of one recorded episode (``trajectories.npz``'s arrays, ``episode`` of
    them): the four panels of :func:`fig6_events`; ``what`` and ``run`` name the
    method, task and run in the title. On a ``task`` with a wall
    (:data:`~rruav_bench.sim.crossing.WALL_TASKS`), where the episode splits and
    rejoins at it, the panels are that event's steps
    (:func:`~rruav_bench.sim.crossing.wall_events`: the assembly released at the
    wall, the release, the reassembly behind it) rather than the first split."""
    from rruav_bench.envs.render import draw_scene

    if len(traj["length"]) <= episode:
        raise ValueError(f"trajectories hold {len(traj['length'])} episode(s), not episode {episode}")
    length = int(traj["length"][episode])
    found: dict[str, int | None]
    at_wall = wall_events(traj["pos"][episode], traj["slot_of"][episode], traj["obstacles"][episode],
                          length) if task in WALL_TASKS else None
    if at_wall is not None:
        found, steps = dict(at_wall), at_wall
    else:
        found = detect_events(traj["slot_of"][episode], length)
        steps = fig6_events(traj["slot_of"][episode], length)
    fig, axes = new_figure((12.0, 3.4), 1, 4)
    for ax, name, letter in zip(axes[0], FIG6_EVENTS, "abcd", strict=True):
        t = steps[name]
        note = (FIG6_LABELS[name] if found[name] is not None
                else f"no {FIG6_LABELS[name]} (paper's t={FIG6_FALLBACK[name]})")
        draw_scene(ax, traj["pos"][episode, t], traj["slot_of"][episode, t], traj["obstacles"][episode],
                   traj["goal"][episode], cfg, trails=traj["pos"][episode, : t + 1],
                   title=f"({letter}) t={t}, {note}")
    fig.suptitle(f"Fig. 6: {what}, held-out layout {int(traj['layout_seed'][episode])} ({run}); "
                 "leader's path in red", fontsize=10)
    return save_png(fig, Path(path), dpi)


def fig6_trajectories(root: str | Path, profile: str, out_dir: str | Path,
                      dpi: int = DEFAULT_DPI) -> list[Path]:
    """The paper's Fig. 6 on the first episode of ``trajectories.npz`` (lowest seed).

    Four panels, each :func:`draw_scene` with the trails so far: the start, the first full
    assembly, the split after it and the reassembly (:func:`fig6_events`). Task ``gate``
    if present, else the first task. Writes ``fig6_trajectories.png`` for DMADDPG and
    ``fig6_trajectories_<method>.png`` for every other method of that task.

    Raises:
        ValueError: no finished runs, or no trajectory episode to draw.
    """
    root, out_dir = Path(root), Path(out_dir)
    keys = require_runs(root, profile)
    task = _prefer(_tasks(keys), "gate")
    written, skipped = [], []
    for method in _methods([k for k in keys if k.task == task]):
        key = min(k for k in keys if k.task == task and k.method == method)
        name = "fig6_trajectories" + ("" if method == PAPER_METHOD else f"_{method}") + ".png"
        try:
            written.append(_fig6_one(root, key, out_dir / name, dpi))
        except ValueError as err:
            skipped.append(f"{name} skipped: {err}")
    if not written:
        raise ValueError("; ".join(skipped))
    for msg in skipped:
        warnings.warn(msg, stacklevel=2)
    return written


# --- comparison ----------------------------------------------------------------------------
def comparison_panels(metrics: Iterable[str]) -> list[tuple[str, str]]:
    """``(metric, label)`` of the four comparison panels given the metrics of summary.csv:
    the obstacle-collision rate of the episodes when present, else its contact steps; module
    contact by depth (``module_contact_steps``, docs/results.md) when present, else the
    any-overlap rate, else its steps (summaries written before them)."""
    metrics = set(metrics)
    panels = [("success", "success rate")]
    panels.append(("obstacle_collision_rate", "obstacle-collision rate (episodes)")
                  if "obstacle_collision_rate" in metrics else
                  ("obstacle_collisions", "obstacle-contact steps / episode"))
    if "module_contact_steps" in metrics:
        panels.append(("module_contact_steps", "deep module-contact steps / episode"))
    elif "module_collision_rate" in metrics:
        panels.append(("module_collision_rate", "module-collision rate (episodes)"))
    else:
        panels.append(("module_collisions", "module-contact steps / episode"))
    panels.append(("formation_ratio", "formation ratio"))
    return panels


def read_summary(root: str | Path, profile: str) -> pd.DataFrame:
    """``results/<profile>/summary.csv`` (rows of that profile), or a clear ValueError."""
    path = Path(root) / profile / SUMMARY_CSV
    if not path.is_file():
        raise ValueError(f"{path}: missing; write it with {SUMMARY_HINT.format(profile=profile)}")
    frame = pd.read_csv(path)
    need = {"task", "method", "metric", "n_seeds", "mean", "ci_low", "ci_high"}
    if missing := sorted(need - set(frame.columns)):
        raise ValueError(f"{path}: not a summary (missing column(s) {', '.join(missing)})")
    if "profile" in frame.columns:
        frame = frame[frame["profile"].astype(str) == profile]
    if frame.empty:
        raise ValueError(f"{path}: no rows for profile {profile!r}; write it with "
                         f"{SUMMARY_HINT.format(profile=profile)}")
    return frame


def comparison(root: str | Path, profile: str, out_dir: str | Path, dpi: int = DEFAULT_DPI) -> Path:
    """``comparison.png``: per task (rows) a bar panel per metric of :func:`comparison_panels`,
    one bar per method (the mean over seeds) with its 95 % two-level bootstrap interval as error bars.

    Raises:
        ValueError: ``summary.csv`` missing, malformed or without rows of ``profile``.
    """
    summary = read_summary(root, profile)
    tasks = ordered(summary["task"].astype(str), TASKS)
    methods = ordered(summary["method"].astype(str), METHOD_ORDER)
    fig, axes = new_figure((13.0, 2.8 * len(tasks) + 0.4), len(tasks), 4)
    for row, task in zip(axes, tasks, strict=True):
        part = summary[summary["task"].astype(str) == task]
        for ax, (metric, label) in zip(row, comparison_panels(part["metric"]), strict=True):
            rows = (part[part["metric"] == metric].drop_duplicates("method", keep="last")
                    .set_index("method").reindex(methods))
            mean = rows["mean"].to_numpy(float)
            err = np.clip(np.vstack([mean - rows["ci_low"].to_numpy(float),
                                     rows["ci_high"].to_numpy(float) - mean]), 0.0, None)
            x = np.arange(len(methods))
            ax.bar(x, np.nan_to_num(mean), yerr=np.nan_to_num(err), capsize=3,
                   color=[f"C{i}" for i in range(len(methods))])
            ticks = [m if np.isnan(n) else f"{m}\n(n={int(n)})" for m, n in zip(methods, rows["n_seeds"],
                                                                               strict=True)]
            ax.set_xticks(x, ticks, fontsize=7)
            ax.set_title(f"{task}: {label}", fontsize=8)
            if np.all(np.isnan(mean)):
                ax.text(0.5, 0.5, f"{metric}: not in summary.csv", ha="center", va="center",
                        transform=ax.transAxes, fontsize=7)
    fig.suptitle(f"{profile}: mean over seeds, 95 % two-level bootstrap interval (seeds, then layouts)",
                 fontsize=10)
    return save_png(fig, Path(out_dir) / "comparison.png", dpi)


# --- all -----------------------------------------------------------------------------------
def make_figures(root: str | Path, profile: str, out_dir: str | Path, dpi: int = DEFAULT_DPI) -> list[Path]:
    """Every figure the folder allows; a figure that cannot be drawn is skipped with a
    warning. Raises ValueError (the reasons, on one line) only when none can be drawn."""
    root, out_dir = Path(root), Path(out_dir)
    written: list[Path] = []
    errors: list[str] = []
    jobs = (lambda: _reward_figures(root, profile, out_dir, dpi, need_paper=False),
            lambda: fig6_trajectories(root, profile, out_dir, dpi),
            lambda: [comparison(root, profile, out_dir, dpi)],
            lambda: [sample_efficiency(root, profile, out_dir, dpi)])
    for job in jobs:
        try:
            written += job()
        except ValueError as err:
            if str(err) not in errors:
                errors.append(str(err))
    if not written:
        raise ValueError("; ".join(errors))
    for msg in errors:
        warnings.warn(f"figure skipped: {msg}", stacklevel=2)
    return written


__all__ = [
    "FIG6_EVENTS", "FIG6_FALLBACK", "METHOD_ORDER", "SMOOTH_FRACTION", "comparison",
    "comparison_panels", "detect_events", "fig5_reward_curves", "fig6_events", "fig6_trajectories",
    "make_figures", "read_summary", "seed_band", "smooth", "smooth_window",
]
