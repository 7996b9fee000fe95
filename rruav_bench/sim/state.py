"""`State`: the physical state of E environments, batch axis first."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class State:
    """Arrays of E environments with N modules (leader first) and K obstacles.

    Args:
        pos: ``(E, N, 2)`` float64 module centres, leader first.
        obstacles: ``(E, K, 2)`` float64 obstacle centres (K may be 0).
        goal: ``(E, 2)`` float64 goal of the leader.
        vel: ``(E, N, 2)`` float64 observed velocities (last step's move / aux_step);
            zeros when omitted.
        slot_of: ``(E, N-1)`` int64 slot index of each aux, −1 when undocked;
            all undocked when omitted.
        t: ``(E,)`` int64 steps taken in the current episode; zeros when omitted.
        armed: ``(E, N-1)`` bool, the aux's magnet may dock (switch-off model: false
            after a break-away until the aux is clear of every slot); all true
            when omitted.

    The arrays are converted to the dtypes above (copies only where needed) and
    their shapes are checked against each other.
    """

    pos: np.ndarray
    obstacles: np.ndarray
    goal: np.ndarray
    vel: np.ndarray | None = None
    slot_of: np.ndarray | None = None
    t: np.ndarray | None = None
    armed: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.pos = _as(self.pos, np.float64, "pos")
        if self.pos.ndim != 3 or self.pos.shape[2] != 2 or self.pos.shape[1] < 2:
            raise ValueError(f"State.pos: expected shape (E, N, 2) with N >= 2, got {self.pos.shape}")
        e, n = self.pos.shape[:2]
        self.obstacles = _as(self.obstacles, np.float64, "obstacles")
        if self.obstacles.ndim == 2 and self.obstacles.shape[0] == 0:
            self.obstacles = self.obstacles.reshape(e, 0, 2)
        _expect(self.obstacles, (e, None, 2), "obstacles")
        self.goal = _as(self.goal, np.float64, "goal")
        _expect(self.goal, (e, 2), "goal")
        self.vel = np.zeros_like(self.pos) if self.vel is None else _as(self.vel, np.float64, "vel")
        _expect(self.vel, (e, n, 2), "vel")
        if self.slot_of is None:
            self.slot_of = np.full((e, n - 1), -1, dtype=np.int64)
        else:
            self.slot_of = _as(self.slot_of, np.int64, "slot_of")
        _expect(self.slot_of, (e, n - 1), "slot_of")
        self.t = np.zeros(e, dtype=np.int64) if self.t is None else _as(self.t, np.int64, "t")
        _expect(self.t, (e,), "t")
        if self.armed is None:
            self.armed = np.ones((e, n - 1), dtype=np.bool_)
        else:
            self.armed = _as(self.armed, np.bool_, "armed")
        _expect(self.armed, (e, n - 1), "armed")

    @property
    def num_envs(self) -> int:
        return self.pos.shape[0]

    @property
    def n_modules(self) -> int:
        return self.pos.shape[1]

    @property
    def n_obstacles(self) -> int:
        return self.obstacles.shape[1]

    @property
    def is_docked(self) -> np.ndarray:
        """``(E, N-1)`` bool: aux docked in a slot."""
        return self.slot_of >= 0

    def copy(self) -> State:
        return State(
            pos=self.pos.copy(),
            obstacles=self.obstacles.copy(),
            goal=self.goal.copy(),
            vel=self.vel.copy(),
            slot_of=self.slot_of.copy(),
            t=self.t.copy(),
            armed=self.armed.copy(),
        )


def _as(a, dtype, name: str) -> np.ndarray:
    arr = np.ascontiguousarray(np.asarray(a), dtype=dtype)
    if arr.dtype.kind == "f" and not np.isfinite(arr).all():
        raise ValueError(f"State.{name}: contains NaN or inf")
    return arr


def _expect(arr: np.ndarray, shape: tuple, name: str) -> None:
    ok = arr.ndim == len(shape) and all(s is None or s == a for s, a in zip(shape, arr.shape, strict=False))
    if not ok:
        want = "(" + ", ".join("K" if s is None else str(s) for s in shape) + ")"
        raise ValueError(f"State.{name}: expected shape {want}, got {arr.shape}")
