"""A run's full configuration (``config.json``), typed and checked.

:class:`RunConfig` is everything that decides a run's results: which run it is
(profile, task, method, seed), the training budget, every hyper-parameter of
the method, every field of the model, the evaluation layouts and the
checkpoint interval. The runner writes it first into every run folder
(``provenance``, the versions and git commit, beside it), and
``rruav-bench train --from-config FILE`` reruns a run from it alone, without
reading ``baselines/``. Reading one checks every key and value: an unknown or
missing key, a wrong type or a value out of range is an error naming the field.
"""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path
from typing import Any

from rruav_bench.algos.base import MethodConfig
from rruav_bench.sim import TASKS, SimConfig, heldout_seeds, validation_seeds
from rruav_bench.suite.results import RUN_FORMAT, RunKey

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


def check_name(value: Any, where: str) -> str:
    """A profile, sweep or cell name: it becomes a folder of ``results/``."""
    if not isinstance(value, str) or not _NAME.match(value):
        raise ValueError(f"{where}: {value!r}; expected a name of letters, digits, '_', '-' and '.'")
    return value


@dataclasses.dataclass(frozen=True)
class EvalSpec(MethodConfig):
    """How a run is evaluated (``config.json``'s ``eval``)."""

    learns = False

    episodes: int = 100
    """Held-out layouts evaluated."""
    layout_seeds: tuple[int, ...] = ()
    """Their seeds, in order (``heldout_seeds(task, episodes)`` in the suite)."""
    trajectory_episodes: int = 2
    """The first layouts recorded step by step in ``trajectories.npz``."""
    num_envs: int = 25
    """Environments stepped together (a learned policy's episodes can depend on it:
    its batched products round differently at another batch size)."""
    validation_episodes: int = 0
    """Validation layouts the deterministic policy is scored on during training
    (``validation.csv``); 0: no held-out learning curve."""
    validation_seeds: tuple[int, ...] = ()
    """Their seeds (``validation_seeds(task, validation_episodes)``: disjoint from the
    training and the test layouts)."""
    validation_every: int = 0
    """Joint transitions (one step of one env) between two validations, from 0 on;
    the budget's end is always scored. 0 without validation."""

    def _check_ranges(self) -> None:
        self.require("episodes", self.episodes >= 1, "[1, inf)")
        self.require("validation_episodes", self.validation_episodes >= 0, "[0, inf)")
        self.require("validation_seeds", len(self.validation_seeds) == self.validation_episodes
                      and not set(self.validation_seeds) & set(self.layout_seeds)
                      and all(0 <= s < 2**63 for s in self.validation_seeds),
                      f"{self.validation_episodes} (= validation_episodes) integers >= 0, "
                      "none a test layout's")
        self.require("validation_every", (self.validation_every >= 1) == (self.validation_episodes >= 1),
                      "[1, inf) with validation_episodes, else 0")
        self.require("layout_seeds", len(self.layout_seeds) == self.episodes
                      and all(0 <= s < 2**63 for s in self.layout_seeds),
                      f"{self.episodes} (= episodes) integers >= 0")
        self.require("trajectory_episodes", 0 <= self.trajectory_episodes <= self.episodes,
                      "[0, episodes]")
        self.require("num_envs", self.num_envs >= 1, "[1, inf)")

    @classmethod
    def heldout(cls, task: str, episodes: int, trajectory_episodes: int, num_envs: int,
                validation_episodes: int = 0, validation_every: int = 0) -> EvalSpec:
        """Evaluation on the first ``episodes`` held-out layouts of ``task``, and
        during training on the first ``validation_episodes`` validation layouts."""
        return cls(episodes=episodes, layout_seeds=tuple(int(s) for s in heldout_seeds(task, episodes)),
                   trajectory_episodes=trajectory_episodes, num_envs=num_envs,
                   validation_episodes=validation_episodes,
                   validation_seeds=tuple(int(s) for s in validation_seeds(task, validation_episodes)),
                   validation_every=validation_every if validation_episodes else 0)

    def validation_points(self, budget: int) -> list[int]:
        """The joint-transition counts at which a run of ``budget`` transitions is
        validated: 0, every, 2 every, ... and ``budget`` (none without validation)."""
        if not self.validation_episodes:
            return []
        return sorted({*range(0, budget, self.validation_every), budget})


@dataclasses.dataclass(frozen=True)
class RunSettings(MethodConfig):
    """What every run of a suite or sweep profile shares: seeds, evaluation, checkpoints."""

    learns = False

    seeds: tuple[int, ...] = (0,)
    """Training seeds (one run per seed of each method / cell and task)."""
    eval_episodes: int = 100
    """Held-out layouts each run is evaluated on (``heldout_seeds(task, n)``)."""
    trajectory_episodes: int = 2
    """Held-out episodes recorded step by step in ``trajectories.npz``."""
    eval_num_envs: int = 25
    """Environments stepped together in evaluation (part of a learned policy's evaluation)."""
    validation_episodes: int = 0
    """Validation layouts (``validation_seeds(task, n)``, disjoint from the test ones) the
    deterministic policy is scored on during training, into ``validation.csv``; 0: none."""
    validation_every: int = 100_000
    """Joint transitions between two validations (from 0; the budget's end always)."""
    checkpoint_every: int = 50_000
    """Training timesteps between checkpoints (the method's unit)."""

    def _check_ranges(self) -> None:
        self.require("seeds", len(self.seeds) > 0 and len(set(self.seeds)) == len(self.seeds)
                      and all(0 <= s < 2**31 for s in self.seeds), "distinct integers in [0, 2^31)")
        self.require("eval_episodes", self.eval_episodes >= 1, "[1, inf)")
        self.require("trajectory_episodes", 0 <= self.trajectory_episodes <= self.eval_episodes,
                      "[0, eval_episodes]")
        self.require("eval_num_envs", self.eval_num_envs >= 1, "[1, inf)")
        self.require("validation_episodes", self.validation_episodes >= 0, "[0, inf)")
        self.require("validation_every", self.validation_every >= 1, "[1, inf)")
        self.require("checkpoint_every", self.checkpoint_every >= 1, "[1, inf)")

    def eval_spec(self, task: str) -> EvalSpec:
        return EvalSpec.heldout(task, self.eval_episodes, self.trajectory_episodes, self.eval_num_envs,
                                self.validation_episodes, self.validation_every)


@dataclasses.dataclass(frozen=True)
class RunConfig:
    """One run's configuration; :meth:`to_dict` is ``config.json`` without ``provenance``.

    A run of the suite is named by its method (``key.method``, the folder
    ``<profile>/<task>/<method>/seed_<n>``). A cell of an ablation or sweep file
    (:mod:`rruav_bench.suite.ablation`) is a *variant*: ``key.method`` is the cell's
    name (its folder), ``method`` the registry method it runs and ``group`` the
    cell's group; ``config.json`` then has ``"variant": {"name", "group"}``.
    """

    key: RunKey
    n_timesteps: int
    method_config: MethodConfig
    sim_config: SimConfig
    eval: EvalSpec
    checkpoint_every: int
    method: str | None = None
    """The registry method, when ``key.method`` names a variant (default: ``key.method``)."""
    group: str | None = None
    """The variant's group in its sweep file."""

    FIELDS = ("format", "profile", "task", "method", "seed", "n_timesteps", "method_config",
              "sim_config", "eval", "checkpoint_every", "variant", "provenance")
    OPTIONAL = ("variant", "provenance")

    @property
    def learner(self) -> str:
        """The registry method this run trains and evaluates."""
        return self.method or self.key.method

    @property
    def is_variant(self) -> bool:
        return self.learner != self.key.method or self.group is not None

    def to_dict(self) -> dict[str, Any]:
        out = {
            "format": RUN_FORMAT,
            "profile": self.key.profile,
            "task": self.key.task,
            "method": self.learner,
            "seed": self.key.seed,
            "n_timesteps": self.n_timesteps,
            "method_config": self.method_config.to_dict(),
            "sim_config": self.sim_config.to_dict(),
            "eval": self.eval.to_dict(),
            "checkpoint_every": self.checkpoint_every,
        }
        if self.is_variant:
            out["variant"] = {"name": self.key.method, "group": self.group or ""}
        return out

    @classmethod
    def from_dict(cls, data: Any, where: str = "config") -> RunConfig:
        """Check and build from ``config.json``'s content (``provenance`` is read
        elsewhere and may be absent)."""
        from rruav_bench.algos.registry import METHODS

        if not isinstance(data, dict):
            raise ValueError(f"{where}: expected a JSON object, got {type(data).__name__}")
        unknown = sorted(set(data) - set(cls.FIELDS))
        if unknown:
            raise ValueError(f"{where}: unknown key(s) {', '.join(map(repr, unknown))}; "
                             f"allowed: {', '.join(cls.FIELDS)}")
        missing = [k for k in cls.FIELDS if k not in data and k not in cls.OPTIONAL]
        if missing:
            raise ValueError(f"{where}: missing key(s) {', '.join(map(repr, missing))}")
        if data["format"] != RUN_FORMAT:
            raise ValueError(f"{where}.format: {data['format']!r}; this version reads {RUN_FORMAT!r}")
        profile, task, method, seed = (data[k] for k in ("profile", "task", "method", "seed"))
        check_name(profile, f"{where}.profile")
        if task not in TASKS:
            raise ValueError(f"{where}.task: unknown task {task!r}; allowed: {', '.join(TASKS)}")
        if method not in METHODS:
            raise ValueError(f"{where}.method: unknown method {method!r}; allowed: {', '.join(METHODS)}")
        _integer(seed, f"{where}.seed", 0, 2**31 - 1)
        spec = METHODS[method]
        budget = _integer(data["n_timesteps"], f"{where}.n_timesteps", 1 if spec.learns else 0, None)
        every = _integer(data["checkpoint_every"], f"{where}.checkpoint_every", 1, None)
        method_data = spec.config.drop_removed(data["method_config"])  # written before an option went
        _complete(method_data, spec.config, f"{where}.method_config")
        _complete(data["sim_config"], SimConfig, f"{where}.sim_config")
        _complete(data["eval"], EvalSpec, f"{where}.eval")
        method_cfg = spec.config.from_dict(method_data, where=f"{where}.method_config")
        sim_cfg = _sim_config(data["sim_config"], f"{where}.sim_config")
        if sim_cfg.n_modules < 2:
            raise ValueError(f"{where}.sim_config.n_modules: a run needs a leader and at least one aux")
        ev = EvalSpec.from_dict(data["eval"], where=f"{where}.eval")
        if "variant" not in data:
            return cls(RunKey(profile, task, method, seed), budget, method_cfg, sim_cfg, ev, every)
        variant = data["variant"]
        if not isinstance(variant, dict) or set(variant) != {"name", "group"} or not all(
                isinstance(v, str) for v in variant.values()) or not _NAME.match(variant["name"]):
            raise ValueError(f"{where}.variant: {variant!r}; expected {{\"name\": cell name, "
                             "\"group\": its group}")
        return cls(RunKey(profile, task, variant["name"], seed), budget, method_cfg, sim_cfg, ev, every,
                   method=method, group=variant["group"] or None)


def _integer(value: Any, name: str, lo: int, hi: int | None) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < lo or (hi is not None and value > hi):
        allowed = f"[{lo}, {hi}]" if hi is not None else f"[{lo}, inf)"
        raise ValueError(f"{name}: {value!r}; expected an integer in {allowed}")
    return value


def _complete(data: Any, cls: type, where: str) -> None:
    """Every field of ``cls`` is given: a run must not depend on this version's defaults."""
    if isinstance(data, dict):
        missing = [f.name for f in dataclasses.fields(cls) if f.name not in data]
        if missing:
            raise ValueError(f"{where}: missing key(s) {', '.join(map(repr, missing))}")


def _sim_config(data: Any, where: str) -> SimConfig:
    if not isinstance(data, dict):
        raise ValueError(f"{where}: expected a JSON object, got {type(data).__name__}")
    try:
        return SimConfig.from_dict(data)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{where}: {err}") from None


def read_run_config(path: str | Path) -> tuple[RunConfig, dict[str, Any]]:
    """``(config, provenance)`` of a ``config.json`` file."""
    path = Path(path)
    try:
        text = path.read_text()
        if not text.strip():
            raise ValueError("empty file")
        data = json.loads(text, parse_constant=_no_constant, object_pairs_hook=_no_duplicates)
    except FileNotFoundError:
        raise ValueError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise ValueError(f"{path}: is a folder; give its config.json") from None
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not a text file") from None
    except json.JSONDecodeError as err:
        raise ValueError(f"{path}: not valid JSON (line {err.lineno}: {err.msg})") from None
    except ValueError as err:  # NaN / Infinity, a duplicate key, an empty file
        raise ValueError(f"{path}: {err}") from None
    prov = data.get("provenance", {}) if isinstance(data, dict) else {}
    return RunConfig.from_dict(data, where=path.name), prov if isinstance(prov, dict) else {}


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a number JSON allows")


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"duplicate key {key!r}")
        out[key] = value
    return out


__all__ = ["EvalSpec", "RunConfig", "RunSettings", "check_name", "read_run_config"]
