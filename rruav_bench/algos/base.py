"""What every method shares: typed configs that reject unknown keys, the
policy interface the evaluation, the runner and the figures use, and the one
contract of the learners (:class:`Learner`) with their one checkpoint layout.

Every method acts on the batched observations of
:class:`~rruav_bench.sim.Sim`: ``predict((leader (E, d_l), aux (E, N-1, d_a)),
deterministic=True) -> actions (E, N, 2)`` (leader first), so learned and
scripted controllers are evaluated by the same code on the same layouts.
"""

from __future__ import annotations

import abc
import dataclasses
import json
import math
import typing
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, ClassVar, Protocol, TypeVar

import numpy as np

Obs = tuple[np.ndarray, np.ndarray]
C = TypeVar("C", bound="MethodConfig")


class NonFiniteError(RuntimeError):
    """Training met a NaN or inf (a loss, a network output, an observation or a
    reward); the message names the agent and the timestep."""


#: the phases of a learner's training, in the order they come, each announced through
#: its :attr:`PhaseReporting.on_phase` hook as it starts: the planner's
#: ``demonstrations`` (``demo_episodes``), ``pretraining`` on them alone
#: (``demo_pretrain_updates``), the ``warm-up`` (random actions, no update, until
#: ``learning_starts``) and ``training``; ``warm-up`` or ``training`` is announced again
#: at the start of every ``learn`` call
LEARNER_PHASES = ("demonstrations", "pretraining", "warm-up", "training")
#: ``on_phase(phase, detail)``: ``phase`` of :data:`LEARNER_PHASES`, ``detail`` a few words on it
PhaseHook = Callable[[str, str], None]


class PhaseReporting:
    """A learner that says which phase of its training begins: set :attr:`on_phase`
    (the runner does, for its progress lines); the learner calls it and nothing
    else changes (no random draw, no state)."""

    on_phase: PhaseHook | None = None

    def announce_phase(self, phase: str, detail: str = "") -> None:
        if self.on_phase is not None:
            self.on_phase(phase, detail)


class Policy(Protocol):
    """Anything that maps batched observations to batched actions."""

    def predict(self, obs: Obs, deterministic: bool = True) -> np.ndarray: ...


#: the files of a training checkpoint (:meth:`Learner.save_checkpoint`), the same for
#: every learner: what it is, the networks, the training state, the env, the buffer
CHECKPOINT_META = "checkpoint.json"
CHECKPOINT_WEIGHTS = "weights.pt"
CHECKPOINT_TRAINING = "training.pt"
CHECKPOINT_ENV = "env.npz"
CHECKPOINT_BUFFER = "buffer.npz"
#: ``checkpoint.json``'s ``format``; bump it when the layout changes
CHECKPOINT_LAYOUT = "rruav-bench/checkpoint/1"
#: the files only a checkpoint of an older layout has (before :data:`CHECKPOINT_META`): MADDPG's
#: ``model.json``, IDDPG's ``config.json``, both with ``training.pt`` beside them
OLD_CHECKPOINT_FILES = ("model.json", "config.json")


class Learner(PhaseReporting, abc.ABC):
    """The one contract of the learning methods (SB3's ``BaseAlgorithm`` is the model:
    learn / predict / save / load), all the runner, the evaluation and the tests ask
    of :class:`~rruav_bench.algos.maddpg.Maddpg` (``dmaddpg``, ``maddpg``) and
    :class:`~rruav_bench.algos.iddpg.Iddpg` (``iddpg``):

    - :attr:`num_timesteps`, :attr:`n_agents` and :attr:`timesteps_per_transition`
      (the learner's timesteps in one joint transition, one step of one env: 1 for
      MADDPG, N for SB3, which counts every agent's step);
    - :meth:`learn` (the learner's own call, SB3 style) and :meth:`learn_until`
      (the same for every learner: train until a count, a plain hook after every
      simulator step), :meth:`finished_episodes` (the metrics rows of the training
      episodes finished since the last call), :meth:`set_logger` (an SB3 logger for
      the training scalars) and :attr:`on_phase` (:class:`PhaseReporting`);
    - :meth:`predict` (:class:`Policy`);
    - :meth:`save` / :meth:`load` (the final model, ``model/``),
      :meth:`save_checkpoint` / :meth:`load_checkpoint` (everything training carries
      along, to resume it bit for bit, in the one layout of :data:`CHECKPOINT_META`)
      and :meth:`save_policy` / :meth:`load_policy` (the actors alone,
      :mod:`~rruav_bench.algos.policy_files`).
    """

    #: the learner's name in ``checkpoint.json`` (``dmaddpg`` and ``maddpg`` share ``maddpg``)
    kind: ClassVar[str]
    #: the learner's timesteps so far
    num_timesteps: int
    #: N, agents per env
    n_agents: int

    @property
    @abc.abstractmethod
    def timesteps_per_transition(self) -> int:
        """The learner's timesteps in one joint transition (one step of one env)."""

    @abc.abstractmethod
    def learn(self, total_timesteps: int, callback: Any = None, progress_bar: bool = False) -> Learner:
        """The learner's own training call (its own callback type; MADDPG's total is the
        count to reach, SB3's the count to add): :meth:`learn_until` is the common one."""

    @abc.abstractmethod
    def learn_until(self, target: int, on_step: Callable[[], None] | None = None) -> Learner:
        """Train until ``num_timesteps >= target`` (nothing when it is already there),
        calling ``on_step()`` after every simulator step; continues exactly where the
        last call stopped."""

    @abc.abstractmethod
    def finished_episodes(self) -> list[dict[str, float]]:
        """The metrics rows (:func:`rruav_bench.sim.metrics.metric_names` and
        ``timesteps``, the count when it finished) of the training episodes finished
        since the last call, in the order they finished."""

    @abc.abstractmethod
    def set_logger(self, logger: Any) -> None:
        """Write the training scalars through this SB3 logger."""

    @abc.abstractmethod
    def predict(self, obs: Obs, deterministic: bool = True) -> np.ndarray:
        """``(E, N, 2)`` actions for the Sim's batched observations."""

    @abc.abstractmethod
    def save(self, path: str | Path) -> Path:
        """The model (the networks and what rebuilds it) under ``path``."""

    @classmethod
    @abc.abstractmethod
    def load(cls, path: str | Path, task: str | None = None, sim_cfg: Any = None) -> Learner:
        """The model :meth:`save` wrote (``task`` / ``sim_cfg``: refuse another task or agent count)."""

    @abc.abstractmethod
    def save_checkpoint(self, path: str | Path, include_buffer: bool = True) -> Path:
        """A training checkpoint under ``path``: :data:`CHECKPOINT_META` (:meth:`write_checkpoint_meta`),
        :data:`CHECKPOINT_WEIGHTS`, :data:`CHECKPOINT_TRAINING`, :data:`CHECKPOINT_ENV` and, with
        ``include_buffer``, :data:`CHECKPOINT_BUFFER`."""

    @classmethod
    @abc.abstractmethod
    def load_checkpoint(cls, path: str | Path, task: str | None = None, sim_cfg: Any = None) -> Learner:
        """The learner :meth:`save_checkpoint` saved, ready to go on learning exactly as it would have."""

    @abc.abstractmethod
    def save_policy(self, path: str | Path) -> Path:
        """The deterministic policy alone (it acts, it cannot train)."""

    @classmethod
    @abc.abstractmethod
    def load_policy(cls, path: str | Path, task: str | None = None, sim_cfg: Any = None) -> Learner:
        """A learner acting as the one :meth:`save_policy` saved."""

    # --- the one checkpoint layout ---------------------------------------------------------------
    def write_checkpoint_meta(self, path: Path, learner: Mapping[str, Any]) -> None:
        """``path/checkpoint.json``: the layout, the learner's :attr:`kind`, the count and
        ``learner`` (what rebuilds it: its configs, the task, the dimensions)."""
        from rruav_bench.io import atomic_write_text

        meta = {"format": CHECKPOINT_LAYOUT, "method": self.kind, "num_timesteps": int(self.num_timesteps),
                "learner": dict(learner)}
        atomic_write_text(path / CHECKPOINT_META, json.dumps(meta, indent=2, allow_nan=False) + "\n")

    @classmethod
    def read_checkpoint_meta(cls, path: Path) -> dict[str, Any]:
        """``checkpoint.json`` of the checkpoint ``path``, checked to be this layout and this
        learner's; a checkpoint of an older layout is refused by name, never misread."""
        from rruav_bench.io import read_format_json

        file = path / CHECKPOINT_META
        if not file.is_file() and any((path / old).is_file() for old in OLD_CHECKPOINT_FILES):
            raise ValueError(f"{path}: a checkpoint of an older layout (no {CHECKPOINT_META}): retrain "
                             "the run, or resume it with the version that wrote it")
        meta = read_format_json(file, CHECKPOINT_LAYOUT,
                                f"{path}: not a training checkpoint ({CHECKPOINT_META} missing)")
        if meta.get("method") != cls.kind:
            raise ValueError(f"{path}: a checkpoint of the {meta.get('method')!r} learner, "
                             f"not of {cls.kind!r}")
        for key, kind in (("num_timesteps", int), ("learner", dict)):
            if not isinstance(meta.get(key), kind) or isinstance(meta.get(key), bool):
                raise ValueError(f"{file}: {key}: {meta.get(key)!r} is not {kind.__name__}")
        return meta


@dataclasses.dataclass(frozen=True)
class MethodConfig:
    """Base of the methods' hyper-parameter dataclasses.

    Subclasses declare typed fields with defaults and a docstring under each.
    Every value is checked against its type when the config is built (lists
    become tuples); ``from_dict`` also rejects unknown keys. Subclasses add
    range checks in :meth:`_check_ranges` with :meth:`require`. Errors name
    the field and what is allowed.
    """

    #: capability flags (BenchMARL style), read by the registry and the tests
    learns: ClassVar[bool] = True
    centralized_critic: ClassVar[bool] = False
    #: its ``n_timesteps`` count every agent's step (SB3's VecEnv: N per joint transition), not
    #: joint transitions; what the export reads for a run without ``transitions`` in its files
    per_agent_timesteps: ClassVar[bool] = False
    #: fields removed since configurations were first written, each with the value
    #: that switched it off and the last commit that had it (docs/learning-log.md,
    #: "Options removed from the learner"), so that older files that left it off still
    #: read and still match their run
    removed: ClassVar[Mapping[str, tuple[Any, str]]] = {}

    @classmethod
    def drop_removed(cls, data: Any) -> Any:
        """``data`` without the :attr:`removed` fields; a removed option that is on is
        refused with the commit that had it. Anything that is not a mapping is returned
        as is, for the checks to name."""
        if not isinstance(data, Mapping):
            return data
        for name, (off, commit) in cls.removed.items():
            if name in data and data[name] != off:
                raise ValueError(
                    f"{cls.__name__}.{name}: {data[name]!r} is an option removed after commit {commit} "
                    f"(docs/learning-log.md, 'Options removed from the learner'); only {off!r} (off) "
                    f"still reads: check out {commit} to rerun it")
        return {k: v for k, v in data.items() if k not in cls.removed}

    @classmethod
    def from_dict(cls: type[C], data: Mapping[str, Any], where: str = "") -> C:
        """Build from a mapping; ``where`` names the source in errors (e.g. a file)."""
        source, where = where, where or cls.__name__
        if not isinstance(data, Mapping):
            raise ValueError(f"{where}: expected a mapping, got {type(data).__name__}")
        fields = {f.name: f for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - set(fields))
        if unknown:
            raise ValueError(
                f"{where}: unknown key(s) {', '.join(map(repr, unknown))}; "
                f"allowed: {', '.join(sorted(fields))}"
            )
        try:
            return cls(**dict(data))
        except ValueError as err:  # a bad value: name the source too
            raise ValueError(f"{source}: {err}" if source else str(err)) from None

    def __post_init__(self) -> None:
        hints = typing.get_type_hints(type(self))
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            _check_type(f"{type(self).__name__}.{f.name}", value, hints[f.name])
            if isinstance(value, list):
                object.__setattr__(self, f.name, tuple(value))
        self._check_ranges()

    def _check_ranges(self) -> None:
        """Range checks of a subclass (types are already checked)."""

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def require(self, name: str, ok: bool, allowed: str) -> None:
        if not ok:
            raise ValueError(
                f"{type(self).__name__}.{name}: {getattr(self, name)!r} is out of range; "
                f"allowed: {allowed}"
            )


def _check_type(name: str, value: Any, hint: Any) -> None:
    """Check ``value`` against a simple type hint (int, float, bool, str,
    tuple[int | str | float, ...], X | None, Literal[...])."""
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if origin in (typing.Union, getattr(__import__("types"), "UnionType", None)):
        if value is None and type(None) in args:
            return
        hint = next(a for a in args if a is not type(None))
        origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is typing.Literal:
        if value not in args:
            raise ValueError(f"{name}: {value!r} is not allowed; allowed: {', '.join(map(str, args))}")
        return
    if origin is tuple:
        item = args[0] if args else int
        what = {int: "integers", str: "strings", float: "numbers"}.get(item, "values")
        if not isinstance(value, (list, tuple)):
            raise ValueError(f"{name}: expected a list of {what}, got {value!r}")
        for v in value:
            try:
                _check_type(name, v, item)
            except ValueError:
                raise ValueError(f"{name}: expected a list of {what}, got {value!r}") from None
        return
    if hint is bool:
        if not isinstance(value, bool):
            raise ValueError(f"{name}: expected true/false, got {value!r}")
    elif hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{name}: expected an integer, got {value!r}")
    elif hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{name}: expected a number, got {value!r}")
        if not math.isfinite(value):
            raise ValueError(f"{name}: expected a finite number, got {value!r}")
    elif hint is str and not isinstance(value, str):
        raise ValueError(f"{name}: expected a string, got {value!r}")
