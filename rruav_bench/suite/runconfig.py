"""A run's full configuration (``config.json``), typed and checked.

:class:`RunConfig` is everything that decides a run's results: which run it is
(profile, task, method, seed), the training budget, every hyper-parameter of
the method, every field of the model, the evaluation layouts and the
checkpoint interval. The runner writes it first into every run folder
(``provenance``, the versions and git commit, beside it), and
``rruav-bench train --from-config FILE`` reruns a run from it alone, without
reading ``baselines/``. Reading one checks every key and value: an unknown or
missing key, a wrong type or a value out of range is an error naming the field.

:class:`Overrides` are the command line's changes to a resolved run (``--set``:
learner fields and the budget, ``--sim``: model fields): applied by
:meth:`Overrides.apply`, checked by the same dataclasses as the YAML, recorded
in ``config.json`` (``overrides``) and given a profile folder of their own
(:meth:`Overrides.folder`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import re
from collections.abc import Mapping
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


#: an overridden run's profile folder: the profile's name, then ``+`` and its overrides
#: as ``key=value`` joined by ``+`` (model fields as ``sim.key=value``), or ``~`` and a
#: hash of them where that text would not be a safe or short name (:meth:`Overrides.folder`)
READABLE, HASHED = "+", "~"
#: the characters of a readable suffix (after the profile's name and ``+``)
_SUFFIX = re.compile(r"^[A-Za-z0-9_.,=+-]+$")
#: the longest readable suffix; a longer one is a hash
SUFFIX_MAX = 96
HASH_DIGITS = 10
_OVERRIDDEN = re.compile(rf"^{_NAME.pattern[1:-1]}(\+[A-Za-z0-9_.,=+-]+|~[0-9a-f]{{{HASH_DIGITS}}})$")


def split_overridden(name: str) -> tuple[str, str] | None:
    """``(profile, suffix)`` of an overridden run's profile folder
    (``quick+lr_actor=0.0003``: ``("quick", "+lr_actor=0.0003")``); None for any other name."""
    if not isinstance(name, str) or not _OVERRIDDEN.match(name):
        return None
    cut = min(i for i in (name.find(READABLE), name.find(HASHED)) if i >= 0)
    return name[:cut], name[cut:]


def _text(value: Any) -> str | None:
    """A value as the folder name writes it (None: it has no short form)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    if isinstance(value, (int, float, str)):
        return repr(value) if isinstance(value, float) else str(value)
    if isinstance(value, (list, tuple)) and value and all(
            isinstance(v, (int, float, str)) and not isinstance(v, bool) for v in value):
        return ",".join(_text(v) or "" for v in value)
    return None


@dataclasses.dataclass(frozen=True)
class Overrides:
    """The command line's changes to a run: ``learner`` (``--set``: fields of the
    method's config dataclass, and ``n_timesteps``, the training budget) and ``sim``
    (``--sim``: fields of :class:`SimConfig`), over the resolved run of a profile
    (``base``: that profile's folder, filled by :meth:`apply`)."""

    learner: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    sim: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    base: str = ""

    def __bool__(self) -> bool:
        return bool(self.learner or self.sim)

    def __hash__(self) -> int:  # the mappings are not hashable; their JSON is
        return hash(json.dumps(self.to_dict(), sort_keys=True))

    def to_dict(self) -> dict[str, Any]:
        """``config.json``'s ``overrides``: ``{"base", "set", "sim"}``, keys sorted."""
        return {"base": self.base, "set": dict(sorted(self.learner.items())),
                "sim": dict(sorted(self.sim.items()))}

    def suffix(self) -> str:
        """What :meth:`folder` adds to the profile's name ("" without overrides)."""
        if not self:
            return ""
        texts = [(k, _text(v)) for k, v in sorted(self.learner.items())]
        texts += [(f"sim.{k}", _text(v)) for k, v in sorted(self.sim.items())]
        readable = "+".join(f"{k}={t}" for k, t in texts)
        if all(t is not None for _, t in texts) and len(readable) <= SUFFIX_MAX and _SUFFIX.match(readable):
            return READABLE + readable
        canonical = json.dumps({"set": self.to_dict()["set"], "sim": self.to_dict()["sim"]},
                               sort_keys=True, separators=(",", ":"))
        return HASHED + hashlib.sha256(canonical.encode()).hexdigest()[:HASH_DIGITS]

    def folder(self, profile: str) -> str:
        """The profile folder of the runs of ``profile`` with these overrides:
        ``profile`` itself without any, else ``<profile>+<key>=<value>+...`` (learner
        keys sorted, then ``sim.<key>=<value>`` sorted; a number as Python writes it,
        ``true``/``false``/``null``, a list as its items joined by ``,``), or
        ``<profile>~<hash>`` (10 hex digits of the SHA-256 of the overrides as sorted
        JSON) where that text would hold another character than letters, digits and
        ``_.,=+-`` or be longer than :data:`SUFFIX_MAX`."""
        return profile + self.suffix()

    def apply(self, rc: RunConfig) -> RunConfig:
        """``rc`` with these overrides: its method config and budget changed by
        ``learner``, its model by ``sim`` (both checked by their dataclasses: an
        unknown key or a bad value is an error naming it), its profile folder
        :meth:`folder`'s, and the overrides recorded. A model field the task
        (``n_modules``, ``formation``) or the method (``leader_switch``) fixes is refused."""
        if not self:
            return rc
        from rruav_bench.algos.registry import BUDGET_KEY, METHODS

        if rc.overrides:
            raise ValueError(f"{rc.key}: already overridden")
        spec = METHODS[rc.learner]
        learner, budget = dict(self.learner), rc.n_timesteps
        if BUDGET_KEY in learner:
            if not spec.learns:
                raise ValueError(f"--set {BUDGET_KEY}: {rc.learner} does not learn (no training budget); "
                                 "leave it out of --methods")
            budget = _integer(learner.pop(BUDGET_KEY), f"--set {BUDGET_KEY}", 1, None)
        fields = sorted(f.name for f in dataclasses.fields(spec.config))
        unknown = sorted(set(learner) - set(fields))
        if unknown:
            raise ValueError(f"--set: unknown key(s) {', '.join(map(repr, unknown))} for {rc.learner} "
                             f"({spec.config.__name__}); allowed: {', '.join([BUDGET_KEY, *fields])}")
        method_cfg = (spec.config.from_dict({**rc.method_config.to_dict(), **learner}, where="--set")
                      if learner else rc.method_config)
        fixed = {"n_modules": f"the task {rc.key.task}", "formation": f"the task {rc.key.task}",
                 **{k: f"the method {rc.learner}" for k in spec.sim_overrides}}
        for k in sorted(self.sim):
            if k in fixed:
                raise ValueError(f"--sim {k}: fixed by {fixed[k]} ({k}={getattr(rc.sim_config, k)!r}): "
                                 "choose the task or method that has the value instead")
        try:
            sim_cfg = rc.sim_config.replace(**self.sim) if self.sim else rc.sim_config
        except (TypeError, ValueError) as err:
            raise ValueError(f"--sim: {err}") from None
        key = dataclasses.replace(rc.key, profile=self.folder(rc.key.profile))
        recorded = dataclasses.replace(self, base=rc.key.profile)
        return dataclasses.replace(rc, key=key, n_timesteps=budget, method_config=method_cfg,
                                   sim_config=sim_cfg, overrides=recorded)

    @classmethod
    def from_record(cls, data: Any, rc: RunConfig, where: str) -> Overrides:
        """``config.json``'s ``overrides``, checked against the configuration beside it
        (each overridden field has the recorded value)."""
        from rruav_bench.algos.registry import BUDGET_KEY

        parts = ("set", "sim")
        if not isinstance(data, dict) or set(data) != {"base", *parts} or not all(
                isinstance(data[k], dict) and all(isinstance(x, str) for x in data[k]) for k in parts):
            raise ValueError(f"{where}: {data!r}; expected {{\"base\": profile, \"set\": {{field: value}}, "
                             "\"sim\": {field: value}}")
        check_name(data["base"], f"{where}.base")
        if not (data["set"] or data["sim"]):
            raise ValueError(f"{where}: no override; drop the key")
        now = {**rc.method_config.to_dict(), BUDGET_KEY: rc.n_timesteps}
        for part, values in (("set", now), ("sim", rc.sim_config.to_dict())):
            for k, v in data[part].items():
                if k not in values or json.loads(json.dumps(values[k])) != v:
                    raise ValueError(f"{where}.{part}.{k}: {v!r}, but the configuration has "
                                     f"{values.get(k, '<missing>')!r}")
        return cls(dict(data["set"]), dict(data["sim"]), data["base"])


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


#: the method field that says how a run executes, not what it computes: torch's
#: thread count, which leaves every number of a run as it is (``bench/sweep_threads.py``
#: found each file of a ``quick`` run byte-identical at one and two threads). A finished
#: run and a configuration that differ only in it are the same run
#: (:func:`~rruav_bench.suite.runner.check_folder`; an ablation's reuse)
EXECUTION_FIELD = "torch_threads"


def without_execution(cfg: dict[str, Any]) -> dict[str, Any]:
    """``config.json``'s content less :data:`EXECUTION_FIELD`: what the run computes."""
    method_cfg = cfg.get("method_config")
    if not isinstance(method_cfg, dict) or EXECUTION_FIELD not in method_cfg:
        return cfg
    return {**cfg, "method_config": {k: v for k, v in method_cfg.items() if k != EXECUTION_FIELD}}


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
    torch_threads: int | None = None
    """Threads of torch's CPU kernels in every run of the profile whose method has
    the field (the method's ``torch_threads``, recorded in each ``config.json``;
    ``None``: the method profile's). How a run executes, not what it computes (see
    :data:`EXECUTION_FIELD`): two one-thread runs at once (``--jobs 2``) finish a
    sweep 1.38x sooner on 2 cores than one two-thread run at a time
    (``bench/sweep_threads.py``; docs/ablations.md, "How the grid runs")."""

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
        self.require("torch_threads", self.torch_threads is None or self.torch_threads >= 0,
                     "None or [0, inf)")

    def threads_override(self, config: type) -> dict[str, int]:
        """``{"torch_threads": n}`` for a method config class with the field when the
        profile sets it, else ``{}``: the override its runs are built with."""
        if self.torch_threads is None or EXECUTION_FIELD not in {f.name for f in dataclasses.fields(config)}:
            return {}
        return {EXECUTION_FIELD: self.torch_threads}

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
    overrides: Overrides | None = None
    """The command line's overrides it was made with (:meth:`Overrides.apply`)."""

    FIELDS = ("format", "profile", "task", "method", "seed", "n_timesteps", "method_config",
              "sim_config", "eval", "checkpoint_every", "overrides", "variant", "provenance")
    OPTIONAL = ("overrides", "variant", "provenance")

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
        if self.overrides:
            out["overrides"] = self.overrides.to_dict()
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
        if "overrides" in data and split_overridden(profile) is not None:
            pass  # an overridden run's folder: <profile>+<overrides> or <profile>~<hash>
        else:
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
        out = cls(RunKey(profile, task, method, seed), budget, method_cfg, sim_cfg, ev, every)
        if "overrides" in data:
            out = dataclasses.replace(out, overrides=Overrides.from_record(data["overrides"], out,
                                                                           f"{where}.overrides"))
        if "variant" not in data:
            return out
        variant = data["variant"]
        if not isinstance(variant, dict) or set(variant) != {"name", "group"} or not all(
                isinstance(v, str) for v in variant.values()) or not _NAME.match(variant["name"]):
            raise ValueError(f"{where}.variant: {variant!r}; expected {{\"name\": cell name, "
                             "\"group\": its group}")
        return dataclasses.replace(out, key=RunKey(profile, task, variant["name"], seed), method=method,
                                   group=variant["group"] or None)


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


__all__ = ["EvalSpec", "Overrides", "RunConfig", "RunSettings", "check_name", "read_run_config",
           "split_overridden"]
