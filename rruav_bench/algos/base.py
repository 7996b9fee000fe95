"""What every method shares: typed configs that reject unknown keys, and the
policy interface the evaluation, the runner and the figures use.

Every method acts on the batched observations of
:class:`~rruav_bench.sim.Sim`: ``predict((leader (E, d_l), aux (E, N-1, d_a)),
deterministic=True) -> actions (E, N, 2)`` (leader first), so learned and
scripted controllers are evaluated by the same code on the same layouts.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Callable, Mapping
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
    #: fields removed since configurations were first written, each with the value
    #: that switched it off and the last commit that had it (docs/learning.md), so
    #: that older files that left it off still read and still match their run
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
                    f"(docs/learning.md); only {off!r} (off) still reads: check out {commit} to rerun it")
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
