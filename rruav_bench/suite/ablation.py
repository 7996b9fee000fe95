"""Ablation and sweep files: grids of configuration overrides of one learner.

A sweep file (``baselines/ablations/*.yaml``; the format is in the header of
``baselines/ablations/dmaddpg.yaml``) names a learning method, tasks,
per-profile seeds and budgets, and groups of *cells*: each cell is the
method's profile with ``SimConfig`` and method fields overridden (or a grid of
such overrides, one cell per combination). :func:`load_sweep` checks the
whole file — every key, every value, every cell's resulting configuration on
every task — before anything runs, and names the cell and the key of the
first problem.

:func:`expand` turns a file and a profile into :class:`~rruav_bench.suite.runconfig.
RunConfig` objects (one per task, cell and seed) that the runner executes like
any run; their folders are ``results/<name>-<profile>/<task>/<cell>/seed_<n>/``
and their ``config.json`` records the cell (``variant``). Cells whose
configuration is the same as an earlier cell's (the λ grid's default point is
the corrected model) are run once: the later ones are *aliases*. A profile may
name a suite profile to ``reuse``: a cell whose whole configuration and budget on a
task equal a run of that suite profile (the default cell and a comparison's
DMADDPG run, the switch-off cell and its MADDPG run) is not trained again; that run
is the cell (:attr:`Expansion.reused`).
:func:`write_cells` saves the expanded cell table as ``cells.json`` beside the
runs, so that the ablation figures are functions of the results folder alone.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from rruav_bench.algos.registry import (
    BASELINES_DIR,
    PROFILE_ALIASES,
    PROFILES,
    get_method,
    load_profile,
    profile_sim,
    read_yaml,
)
from rruav_bench.io import atomic_write_text
from rruav_bench.sim import TASKS, SimConfig, task_config
from rruav_bench.suite.ablation_stats import CELLS_FILE, read_grid
from rruav_bench.suite.results import RunKey
from rruav_bench.suite.runconfig import (
    Overrides,
    RunConfig,
    RunSettings,
    check_name,
    without_execution,
)

ABLATIONS_DIR = BASELINES_DIR / "ablations"
DEFAULT_ABLATION = ABLATIONS_DIR / "dmaddpg.yaml"
BASES = ("corrected", "literal")
_SIM_FIELDS = frozenset(f.name for f in dataclasses.fields(SimConfig))
#: the metrics a profile's learning targets name -> the profile field that sets them
TARGET_FIELDS = {"success": "target_success", "split_rejoin": "target_split_rejoin"}


@dataclasses.dataclass(frozen=True)
class SweepProfile(RunSettings):
    """One profile of a sweep file: the seeds, evaluation and checkpoints of
    :class:`RunSettings`, and the training budget."""

    trajectory_episodes: int = 0
    """Held-out episodes recorded step by step (none by default: a grid has many cells)."""
    n_timesteps: int | None = None
    """Training budget per run (``None``: the method's profile's)."""
    budgets: tuple[int, ...] = ()
    """Training budget per task, one per task of the file in its order, instead of
    ``n_timesteps`` (empty: ``n_timesteps``)."""
    method_profiles: tuple[str, ...] = ()
    """The block of ``baselines/<method>.yaml`` the cells of each task start from,
    one per task of the file in its order, as the suite's ``method_profiles``
    (empty: the block of this profile's own name)."""
    reuse: str | None = None
    """A profile of ``baselines/suite.yaml`` whose finished runs are cells: where a
    cell's configuration and budget on a task equal one of its runs' (every field
    of ``config.json`` but the run's name), that run is the cell and is not trained
    again (``None``: every cell trains)."""
    target_success: tuple[float, ...] = ()
    """The default cell's learning target on each task, one per task of the file in its
    order: the success it must reach on the held-out test layouts on every seed for the
    budget to be one where the default learns (0: none on that task; empty: none).
    ``cells.json`` records it and ``summary.md`` checks each seed against it."""
    target_split_rejoin: tuple[float, ...] = ()
    """The same for the share of the default's successes that split and rejoin at the
    wall (``differences.csv``'s ``split_rejoin``)."""

    def _check_ranges(self) -> None:
        super()._check_ranges()
        for name in TARGET_FIELDS.values():
            self.require(name, all(0.0 <= t <= 1.0 for t in getattr(self, name)),
                         "a list of numbers in [0, 1]")
        self.require("n_timesteps", self.n_timesteps is None or self.n_timesteps >= 1, "None or [1, inf)")
        self.require("budgets", all(b >= 1 for b in self.budgets), "a list of integers >= 1")
        self.require("budgets", not (self.budgets and self.n_timesteps is not None),
                     "empty where n_timesteps is given (one or the other)")
        known = all(p in PROFILES or p in PROFILE_ALIASES for p in self.method_profiles)
        self.require("method_profiles", known, f"a list of {', '.join(PROFILES)}")

    def targets(self, tasks: tuple[str, ...]) -> dict[str, dict[str, float]]:
        """``task -> {metric: target}`` of the targets it sets (``cells.json``'s ``targets``)."""
        out: dict[str, dict[str, float]] = {}
        for metric, name in TARGET_FIELDS.items():
            for task, target in zip(tasks, getattr(self, name), strict=False):
                if target > 0:
                    out.setdefault(task, {})[metric] = float(target)
        return out

    def per_task(self, field: str, tasks: tuple[str, ...], where: str) -> None:
        """Refuse a per-task list (``budgets``, ``method_profiles``, the targets) that is not
        one per task."""
        values = getattr(self, field)
        if values and len(values) != len(tasks):
            raise ValueError(f"{where}.{field}: {list(values)!r}; expected one per task of the file "
                             f"({', '.join(tasks)}), in that order")


@dataclasses.dataclass(frozen=True)
class Cell:
    """One configuration of the grid."""

    name: str
    group: str
    base: str = "corrected"
    sim: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    method: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    grid: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    """The grid coordinates of a grid cell (field -> value), for the figures."""
    tasks: tuple[str, ...] = ()
    """The tasks of the file the cell runs on (empty: all of them)."""


@dataclasses.dataclass(frozen=True)
class SweepFile:
    """A checked sweep file."""

    path: Path
    name: str
    method: str
    tasks: tuple[str, ...]
    profiles: Mapping[str, SweepProfile]
    cells: tuple[Cell, ...]

    def profile(self, profile: str) -> SweepProfile:
        if PROFILE_ALIASES.get(profile, profile) not in self.profiles:
            raise ValueError(f"{self.path.name}: no profile {profile!r}; it has {', '.join(self.profiles)}")
        return self.profiles[PROFILE_ALIASES.get(profile, profile)]

    def results_profile(self, profile: str) -> str:
        """The profile folder of its runs under ``results/`` (an alias's profile's)."""
        return f"{self.name}-{PROFILE_ALIASES.get(profile, profile)}"

    def cell_tasks(self, cell: Cell) -> tuple[str, ...]:
        """The tasks ``cell`` runs on, in the file's order."""
        return tuple(t for t in self.tasks if not cell.tasks or t in cell.tasks)


# --- reading --------------------------------------------------------------------------------
_TOP_KEYS = ("name", "method", "tasks", "profiles", "groups")
_CELL_KEYS = ("name", "base", "sim", "method", "grid", "tasks")


def load_sweep(path: str | Path = DEFAULT_ABLATION) -> SweepFile:
    """Read and check a sweep file; a ``ValueError`` names the cell and the key."""
    path = Path(path)
    data = read_yaml(path)
    where = path.name
    if not isinstance(data, dict):
        raise ValueError(f"{where}: expected a mapping with keys {', '.join(_TOP_KEYS)}")
    _keys(data, _TOP_KEYS, where, required=_TOP_KEYS)
    name = check_name(data["name"], f"{where}.name")
    method = data["method"]
    spec = get_method(method) if isinstance(method, str) else None
    if spec is None or not spec.learns:
        raise ValueError(f"{where}.method: {method!r}; expected a learning method of the registry")
    tasks = data["tasks"]
    if not isinstance(tasks, list) or not tasks or any(t not in TASKS for t in tasks):
        raise ValueError(f"{where}.tasks: {tasks!r}; expected a non-empty list of {', '.join(TASKS)}")
    profiles = data["profiles"]
    if not isinstance(profiles, dict) or not profiles:
        raise ValueError(f"{where}.profiles: expected a mapping of profile -> settings")
    checked_profiles = {}
    for prof, values in profiles.items():
        if prof in PROFILE_ALIASES:
            raise ValueError(f"{where}.profiles: {prof!r} is an alias; name it {PROFILE_ALIASES[prof]!r}")
        if prof not in PROFILES:
            raise ValueError(f"{where}.profiles: unknown profile {prof!r}; allowed: {', '.join(PROFILES)}")
        checked = SweepProfile.from_dict(values or {}, where=f"{where}.profiles.{prof}")
        checked_profiles[prof] = checked
        for per_task in ("budgets", "method_profiles", *TARGET_FIELDS.values()):
            checked.per_task(per_task, tuple(tasks), f"{where}.profiles.{prof}")
        if checked.reuse is not None:
            _reused_suite(checked.reuse, f"{where}.profiles.{prof}.reuse")
        if checked.torch_threads is not None and not checked.threads_override(spec.config):
            raise ValueError(f"{where}.profiles.{prof}.torch_threads: {method} ({spec.config.__name__}) "
                             "has no torch_threads field; leave it out")
    groups = data["groups"]
    if not isinstance(groups, dict) or not groups:
        raise ValueError(f"{where}.groups: expected a mapping of group -> list of cells")
    cells: list[Cell] = []
    for group, entries in groups.items():
        if not isinstance(entries, list) or not entries:
            raise ValueError(f"{where}.groups.{group}: expected a non-empty list of cells")
        for i, entry in enumerate(entries):
            cells += _cells(entry, str(group), f"{where}.groups.{group}[{i}]")
    for cell in cells:
        off = [t for t in cell.tasks if t not in tasks]
        if off:
            raise ValueError(f"{where}: cell {cell.name!r}: tasks {off!r} not in the file's tasks "
                             f"({', '.join(tasks)})")
    names = [c.name for c in cells]
    dup = next((n for n in names if names.count(n) > 1), None)
    if dup is not None:
        raise ValueError(f"{where}: two cells are named {dup!r}")
    sweep = SweepFile(path, name, method, tuple(tasks), checked_profiles, tuple(cells))
    for prof in checked_profiles:  # every cell's configuration is valid on every task, before any run
        for cell in cells:
            for task in sweep.cell_tasks(cell):
                _cell_config(sweep, cell, task, prof, seed=0)
    return sweep


def _reused_suite(profile: str, where: str) -> Any:
    from rruav_bench.suite.runner import load_suite

    try:
        return load_suite(profile)
    except ValueError as err:
        raise ValueError(f"{where}: {err}") from None


def _keys(data: Mapping[str, Any], allowed: tuple[str, ...], where: str,
          required: tuple[str, ...] = ()) -> None:
    unknown = sorted(set(map(str, data)) - set(allowed))
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {', '.join(map(repr, unknown))}; "
                         f"allowed: {', '.join(allowed)}")
    missing = [k for k in required if k not in data]
    if missing:
        raise ValueError(f"{where}: missing key(s) {', '.join(map(repr, missing))}")


def _cells(entry: Any, group: str, where: str) -> list[Cell]:
    if not isinstance(entry, dict):
        raise ValueError(f"{where}: expected a mapping with keys among {', '.join(_CELL_KEYS)}")
    _keys(entry, _CELL_KEYS, where)
    base = entry.get("base", "corrected")
    if base not in BASES:
        raise ValueError(f"{where}.base: {base!r}; allowed: {', '.join(BASES)}")
    sim, method = (entry.get(k) or {} for k in ("sim", "method"))
    tasks = entry.get("tasks") or []
    if not isinstance(tasks, list) or any(not isinstance(x, str) for x in tasks):
        raise ValueError(f"{where}.tasks: {tasks!r}; expected a list of the file's tasks")
    for key, value in (("sim", sim), ("method", method)):
        if not isinstance(value, dict):
            raise ValueError(f"{where}.{key}: expected a mapping of fields")
    grid = entry.get("grid")
    if grid is None:
        name = check_name(entry.get("name"), f"{where}.name")
        return [Cell(name, group, base, dict(sim), dict(method), tasks=tuple(tasks))]
    if "name" in entry:
        raise ValueError(f"{where}: a grid entry names its cells itself; drop 'name'")
    if not isinstance(grid, dict) or not grid or any(not isinstance(v, list) or not v for v in grid.values()):
        raise ValueError(f"{where}.grid: expected a mapping of field -> non-empty list of values")
    out = []
    for values in itertools.product(*grid.values()):
        point = dict(zip(grid, values, strict=True))
        name = "-".join(f"{k}_{v}" for k, v in point.items())
        sim_point = {k: v for k, v in point.items() if k in _SIM_FIELDS}
        method_point = {k: v for k, v in point.items() if k not in _SIM_FIELDS}
        out.append(Cell(name, group, base, {**sim, **sim_point}, {**method, **method_point}, point,
                        tuple(tasks)))
    return out


# --- expanding ------------------------------------------------------------------------------
def _cell_config(sweep: SweepFile, cell: Cell, task: str, profile: str, seed: int) -> RunConfig:
    where = f"{sweep.path.name}: cell {cell.name!r}"
    prof = sweep.profile(profile)
    spec = get_method(sweep.method)
    index = sweep.tasks.index(task)
    block = prof.method_profiles[index] if prof.method_profiles else profile
    threads = prof.threads_override(spec.config)
    try:
        method_cfg, budget = load_profile(sweep.method, block, overrides={**threads, **cell.method})
    except ValueError as err:
        raise ValueError(f"{where}: {err}") from None
    base = SimConfig.paper_literal() if cell.base == "literal" else None
    try:  # the cell's overrides win over the method's fixed fields (a switch-off cell of dmaddpg),
        # which win over the method profile's sim block
        sim_cfg = task_config(task, base=base,
                              **{**profile_sim(sweep.method, block), **spec.sim_overrides, **cell.sim})
    except (TypeError, ValueError) as err:
        raise ValueError(f"{where}: {err}") from None
    key = RunKey(sweep.results_profile(profile), task, cell.name, seed)
    budget = prof.budgets[index] if prof.budgets else prof.n_timesteps or budget
    return RunConfig(key, budget, method_cfg, sim_cfg, prof.eval_spec(task),
                     prof.checkpoint_every, method=sweep.method, group=cell.group)


@dataclasses.dataclass(frozen=True)
class Expansion:
    """A sweep file's runs for one profile (:func:`expand`)."""

    runs: list[RunConfig]
    """The runs to train: tasks x distinct cells x seeds, in the file's order, less the reused."""
    aliases: dict[str, str]
    """``alias -> cell`` for cells whose configuration an earlier cell already has."""
    folders: dict[tuple[str, str], str]
    """``(cell, task) -> folder`` of the ``seed_<n>/`` runs that are the cell on the task,
    relative to the results root (an alias's: its cell's)."""
    reused: frozenset[tuple[str, str]] = frozenset()
    """The ``(cell, task)`` whose runs are a suite profile's (the profile's ``reuse``)."""


#: the fields of ``config.json`` that name a run rather than configure it
_NAMING_FIELDS = ("profile", "method", "variant", "overrides")


def _signature(rc: RunConfig, naming: tuple[str, ...] = ("variant", "group")) -> str:
    """What a run computes: its configuration less the ``naming`` fields and the
    thread count (:data:`~rruav_bench.suite.runconfig.EXECUTION_FIELD`): a cell of one
    torch thread is a suite run of two."""
    return json.dumps(without_execution({k: v for k, v in rc.to_dict().items() if k not in naming}),
                      sort_keys=True)


def _folder(key: RunKey) -> str:
    return f"{key.profile}/{key.task}/{key.method}"


def expand(sweep: SweepFile, profile: str, tasks: tuple[str, ...] | None = None,
           overrides: Overrides | None = None) -> Expansion:
    """The runs of ``profile`` (with the command line's ``overrides`` on every one):
    tasks x distinct cells x seeds. A cell whose configuration an earlier cell already
    has is an alias and runs once; a cell equal on a task, seed for seed and field for
    field, to runs of the profile's ``reuse`` suite profile (with the same overrides)
    is those runs, not trained again."""
    tasks = tasks or sweep.tasks
    bad = [t for t in tasks if t not in sweep.tasks]
    if bad:
        raise ValueError(f"{sweep.path.name}: task(s) {', '.join(bad)} not in the file's tasks "
                         f"({', '.join(sweep.tasks)})")
    prof = sweep.profile(profile)
    over = overrides or Overrides()
    reusable = _reusable_runs(sweep, prof, over)
    runs: list[RunConfig] = []
    aliases: dict[str, str] = {}
    folders: dict[tuple[str, str], str] = {}
    reused: set[tuple[str, str]] = set()
    seen: dict[str, str] = {}
    for cell in sweep.cells:
        cell_tasks = sweep.cell_tasks(cell)
        signature = json.dumps([_signature(_cell_config(sweep, cell, t, profile, seed=0))
                                for t in cell_tasks])
        if signature in seen:
            aliases[cell.name] = seen[signature]
            folders.update({(cell.name, t): folders[seen[signature], t] for t in cell_tasks})
            continue
        seen[signature] = cell.name
        for task in cell_tasks:
            own = [over.apply(_cell_config(sweep, cell, task, profile, seed)) for seed in prof.seeds]
            keys = [reusable.get(_signature(rc, _NAMING_FIELDS)) for rc in own]
            if all(keys) and len({_folder(k) for k in keys if k}) == 1:
                folders[cell.name, task] = _folder(keys[0])  # type: ignore[arg-type]
                reused.add((cell.name, task))
                continue
            folders[cell.name, task] = _folder(own[0].key)
            if task in tasks:
                runs += own
    return Expansion(runs, aliases, folders, frozenset(reused))


def _reusable_runs(sweep: SweepFile, prof: SweepProfile, overrides: Overrides) -> dict[str, RunKey]:
    """``signature -> key`` of every run of the ``reuse`` suite profile (with ``overrides``)
    that trains the sweep's learner: the same factory and configuration class (a
    ``dmaddpg`` grid reuses ``dmaddpg`` and ``maddpg`` runs)."""
    if prof.reuse is None:
        return {}
    from rruav_bench.suite.runner import resolve_config

    suite = _reused_suite(prof.reuse, f"{sweep.path.name}: reuse")
    spec = get_method(sweep.method)
    out = {}
    for key in suite.keys(prof.reuse):
        other = get_method(key.method)
        if key.task in sweep.tasks and other.factory is spec.factory and other.config is spec.config:
            rc = overrides.apply(resolve_config(key, suite))
            out[_signature(rc, _NAMING_FIELDS)] = rc.key
    return out


def write_cells(sweep: SweepFile, profile: str, root: str | Path, expansion: Expansion,
                overrides: Overrides | None = None) -> Path:
    """``results/<name>-<profile>/cells.json``: every cell with its group, base,
    overrides, grid point, tasks, (for an alias) the cell whose runs it shares and,
    per task, the folder of its runs relative to ``root`` (``runs``: a reused suite
    run's folder, or an alias's cell's); the default cell (the file's first), the
    seeds, each task's budget and the default's learning targets (``task -> {metric:
    target}``: :meth:`SweepProfile.targets`). ``overrides``: the command line's over every cell
    (``--set``, ``--sim``): the file goes to their folder (:meth:`Overrides.folder`)
    and records them."""
    folder = sweep.results_profile(profile)
    if overrides:
        folder = overrides.folder(folder)
    prof = sweep.profile(profile)
    table = [{"name": c.name, "group": c.group, "base": c.base, "sim": dict(c.sim), "method": dict(c.method),
              "grid": dict(c.grid), "alias_of": expansion.aliases.get(c.name),
              "tasks": list(sweep.cell_tasks(c)),
              "runs": {t: expansion.folders[c.name, t] for t in sweep.cell_tasks(c)},
              "reused": sorted(t for t in sweep.cell_tasks(c)
                               if (expansion.aliases.get(c.name, c.name), t) in expansion.reused)}
             for c in sweep.cells]
    over = overrides or Overrides()  # a --set n_timesteps=... changes every cell's budget
    budgets = {t: over.apply(_cell_config(sweep, sweep.cells[0], t, profile, seed=0)).n_timesteps
               for t in sweep.tasks}
    doc: dict[str, Any] = {"file": sweep.path.name, "method": sweep.method, "profile": profile,
                           "default": sweep.cells[0].name, "seeds": list(prof.seeds),
                           "n_timesteps": budgets, "targets": prof.targets(sweep.tasks), "cells": table}
    if overrides:
        doc["overrides"] = {k: v for k, v in overrides.to_dict().items() if k != "base"}
    return atomic_write_text(Path(root) / folder / CELLS_FILE,
                             json.dumps(doc, indent=2, allow_nan=False) + "\n")


def read_cells(root: str | Path, results_profile: str) -> list[dict[str, Any]]:
    """The cell table :func:`write_cells` saved (:func:`~rruav_bench.suite.ablation_stats.read_grid`'s)."""
    return read_grid(root, results_profile)["cells"]


__all__ = ["DEFAULT_ABLATION", "TARGET_FIELDS", "Cell", "Expansion", "SweepFile", "SweepProfile", "expand",
           "load_sweep", "read_cells", "write_cells"]
