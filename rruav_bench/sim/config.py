"""`SimConfig`: every number and switch of the R-UAV model (DESIGN.md §1–2).

The defaults are DESIGN §1's table with its eight corrections of the paper;
:meth:`SimConfig.paper_literal` returns the model exactly as printed. A field
is checked when the config is built: a wrong type, a non-finite number, a
value outside its range or an unknown key raises a :class:`ValueError` that
names the field and what is allowed.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from .formation import FORMATIONS, slot_count


def _rng(lo: float | None, hi: float | None, lo_open: bool = False, hi_open: bool = False):
    """Field metadata: a numeric range (``None`` = unbounded)."""
    return {"range": (lo, hi, lo_open, hi_open)}


def _choice(*values: str):
    """Field metadata: one of a fixed set of strings."""
    return {"choices": values}


@dataclass(frozen=True)
class SimConfig:
    """The R-UAV model. Lengths are in arena units (the arena is ``[-1, 1]^2``)."""

    # --- vehicle -------------------------------------------------------------
    n_modules: int = field(default=5, metadata=_rng(2, None))
    """N: modules, the leader (load module) and N-1 aux (paper IV.A: 5)."""
    formation: str = field(default="plus", metadata=_choice(*FORMATIONS))
    """Slot layout around the leader: ``plus`` (N=5), ``square`` (N=4), ``line`` (N=2)."""
    module_radius: float = field(default=0.05, metadata=_rng(0.0, 0.5, lo_open=True))
    """r_u, radius of one module (paper IV.A)."""
    obstacle_radius: float = field(default=0.05, metadata=_rng(0.0, 0.5, lo_open=True))
    """r_o, radius of a cylindrical obstacle (paper IV.A)."""
    sigma: float = field(default=0.05, metadata=_rng(0.0, 0.5))
    """σ, warning margin of the pseudo-collision and obstacle terms (ours)."""

    # --- rewards (DESIGN §2) -------------------------------------------------
    lambda1: float = field(default=0.1, metadata=_rng(0.0, None))
    """λ1, weight of the RPA term dr (aux) and of the goal distance (leader)."""
    lambda2: float = field(default=0.4, metadata=_rng(0.0, None))
    """λ2, weight of the pseudo-collision term pr (aux)."""
    lambda3: float = field(default=0.7, metadata=_rng(0.0, None))
    """λ3, weight of the obstacle term or (aux and leader)."""
    w_dr: float = field(default=1.0, metadata=_rng(0.0, None))
    """Extra multiplier of the aux dr term (0 switches it off)."""
    w_pr: float = field(default=1.0, metadata=_rng(0.0, None))
    """Extra multiplier of the aux pr term (0 switches it off)."""
    w_or_aux: float = field(default=1.0, metadata=_rng(0.0, None))
    """Extra multiplier of the aux obstacle term (0 switches it off)."""
    w_goal: float = field(default=1.0, metadata=_rng(0.0, None))
    """Extra multiplier of the leader's goal-distance term (0 switches it off)."""
    w_or_leader: float = field(default=1.0, metadata=_rng(0.0, None))
    """Extra multiplier of the leader's obstacle term (0 switches it off)."""
    dr_mode: str = field(default="assignment", metadata=_choice("assignment", "min"))
    """``assignment``: dr is the minimum one-to-one aux-to-slot assignment cost
    (correction 1); ``min``: the paper's literal Σ_slots min_aux distance."""
    pr_cancel: str = field(default="combination", metadata=_choice("combination", "near_leader"))
    """``combination``: pseudo-collision cancelled only between modules docked
    together, plus an undocked aux's overlap with the leader (correction 6);
    ``near_leader``: the literal rule (aux-aux terms cancelled while aux i is
    within 4 r_u + σ of the leader, no leader term)."""
    leader_pays_combination: bool = True
    """The leader's obstacle term includes its docked aux's terms (correction 4)."""
    goal_distance: str = field(default="euclidean", metadata=_choice("euclidean", "geodesic"))
    """How the leader's goal term measures its distance: ``euclidean`` (the paper's
    ``dist_l``) or ``geodesic``, along the shortest obstacle-free path of one
    module (a per-layout grid field, :mod:`~rruav_bench.sim.geodesic`): a wall
    across the straight line is then no trap (docs/model.md). The ``reached``
    test stays Euclidean."""
    slot_distance: str = field(default="euclidean", metadata=_choice("euclidean", "path_bound"))
    """How dr measures an aux's distance to a slot: ``euclidean`` (the paper) or
    ``path_bound``, the larger of the straight distance and the difference of the
    aux's and the slot's path lengths to the goal (the goal field of
    ``goal_distance`` ``"geodesic"``): both are lower bounds of the aux's
    obstacle-free path to the slot, and the second sees a wall between an aux and
    a slot that lies ahead of it on the way to the goal, where the straight
    distance pulls the aux into the wall (docs/model.md)."""
    contact_penalty: float = field(default=0.0, metadata=_rng(0.0, None))
    """Every module touching a cylinder (centre distance within ``contact_tol`` of
    ``r_o + r_u``) costs its agent this much per step, and the leader as much for
    each docked member touching one when ``leader_pays_combination``. With hard
    obstacles the warning term alone prices a contact at λ3 σ = 0.035 per step,
    less than a detour, while any contact fails the episode (DESIGN §6); 0: the
    paper's terms only."""
    gap_penalty: float = field(default=0.0, metadata=_rng(0.0, None))
    """Every docked module (an aux in its slot; the leader with one docked at least)
    whose centre is in the throat of a gap the whole formation does not fit costs
    its agent this much per step, and the leader as much for each docked aux there
    when ``leader_pays_combination``. A throat: between two cylinders whose
    surface-to-surface gap is narrower than the formation's extent along the line
    of their centres, strictly between the centres and within ``r_u`` of that line.
    The combination is to come apart before a gap it cannot pass, not in it
    (docs/model.md); 0: the paper's terms only."""
    gap_penalty_scope: str = field(default="docked", metadata=_choice("docked", "whole"))
    """Which combinations pay ``gap_penalty``: ``docked``, any (the leader with one
    aux docked at least); ``whole``, only the whole formation (every aux docked), so
    that releasing a single aux before the throat already avoids it and a partial
    combination crossing a gap it fits never pays (docs/model.md)."""
    apart_penalty: float = field(default=0.0, metadata=_rng(0.0, None))
    """Every agent, the leader included, pays this much per step while the formation
    is not whole (some aux undocked): the paper's vehicle flies "in a combined form"
    (IV.B), and a step apart costs the team the same wherever it is, so assembling
    before the wall, coming apart only to pass it and assembling again at once pay
    (docs/model.md). 0: the paper's terms only."""
    aux_goal_weight: float = field(default=0.0, metadata=_rng(0.0, None))
    """Every aux also pays ``λ1 · aux_goal_weight`` times the leader's goal distance
    (as ``goal_distance`` measures it): the team's progress in each aux's reward,
    so that leaving the combination to let the leader through pays. 0: the
    paper's aux reward (dr, pr, or only)."""
    leader_dr_weight: float = field(default=0.0, metadata=_rng(0.0, None))
    """The leader also pays ``λ1 · leader_dr_weight`` times dr (as ``slot_distance``
    measures it): the team's assembly in the leader's reward, as ``aux_goal_weight``
    puts the team's progress in the aux's, so that gathering the combination before
    flying on pays the leader too (the paper's leader reward has the goal distance
    and the obstacle terms only). 0: the paper's leader reward."""

    # --- kinematics ----------------------------------------------------------
    max_steps: int = field(default=250, metadata=_rng(1, None))
    """Steps per episode (paper IV.B); the episode is truncated there."""
    aux_step: float = field(default=0.02, metadata=_rng(0.0, 1.0, lo_open=True))
    """Displacement of an undocked aux at a unit command, per step (ours)."""
    leader_speed_ratio: float = field(default=0.7, metadata=_rng(0.0, 1.0, lo_open=True))
    """Leader and combination speed as a fraction of the aux speed (correction 3)."""
    lone_leader_speed_ratio: float | None = field(default=None, metadata=_rng(0.0, 1.0, lo_open=True))
    """The leader's speed with no aux docked, as a fraction of the aux speed: with
    k of the N-1 aux docked a combination moves at this plus k/(N-1) of the way to
    ``leader_speed_ratio``, reached when it is whole. The leader is the load module
    (paper I: the larger configurations carry the payload): alone it has the least
    thrust for its load. ``None``: every combination, the lone leader included, at
    ``leader_speed_ratio`` (correction 3; the paper: the aux speed)."""
    hard_obstacles: bool = True
    """Cylinders stop a move at first contact (correction 5); the arena edge is
    hard in both models (docs/model.md)."""
    contact_slide: bool = False
    """With hard obstacles, a move a cylinder or the arena edge cuts short goes on
    along the contact (the cut part's component into it removed, once), as the
    contact forces of physics engines and VMAS let a body slide; the module still
    counts as touching at that step. ``False``: the move stops at the first
    contact (docs/model.md 13, the default and the literal model's choice)."""
    contact_tol: float = field(default=1e-6, metadata=_rng(0.0, 1e-2))
    """Distance within which modules count as touching an obstacle."""

    # --- leader decision switch and magnets ------------------------------------
    leader_switch: bool = True
    """The paper's "multi-way switch" (DMADDPG); ``False`` is vanilla MADDPG's
    conflict model (mean command plus disturbance)."""
    switch_rule: str = field(default="distance", metadata=_choice("distance", "cosine"))
    """``distance``: obey iff |a_i − a_lead| ≤ √(2(1−k)) (correction 2);
    ``cosine``: the paper's eq. 6, obey iff cos(a_i, a_lead) > k."""
    k: float = field(default=0.9, metadata=_rng(-1.0, 1.0))
    """Similarity threshold k ∈ [-1, 1] (paper eq. 6; value ours)."""
    release_threshold: float | None = field(default=1.3, metadata=_rng(0.0, 2.0))
    """Hysteresis: a docked aux stays docked while |a_i − a_lead| ≤ this
    (cosine rule: while cos > 1 − threshold²/2). ``None`` = no hysteresis
    (release as soon as the docking test fails); a value below the docking
    threshold √(2(1−k)) acts as the docking threshold. Correction 8."""
    hover_eps: float = field(default=0.05, metadata=_rng(0.0, 1.0))
    """Cosine rule: commands with norm below this count as hovering."""
    dock_tolerance: float = field(default=0.04, metadata=_rng(0.0, 1.0, lo_open=True))
    """Magnet capture radius around a free slot (correction 7)."""
    conflict_gain: float = field(default=1.0, metadata=_rng(0.0, None))
    """Switch off: disturbance std per axis is conflict_gain · s · aux_step,
    s the spread of the members' commands."""
    magnet_hold: float = field(default=1.0, metadata=_rng(0.0, None, lo_open=True))
    """Switch off: a member whose command differs from the combination's mean
    command by more than this breaks away."""

    # --- observations (DESIGN §3) ---------------------------------------------
    observe_path: bool = False
    """Every agent's observation ends with three more numbers: its module's path
    length to the goal along one module's shortest obstacle-free path and the unit
    direction of that path's first leg (the goal field of ``goal_distance``
    ``"geodesic"``, :func:`~rruav_bench.sim.geodesic.path_features`). The
    simulator knows the arena, the observation alone does not: which gap leads on
    is what a learner on ``gate`` could not find (docs/learning.md, "Path observation"). ``False``:
    the paper's observation (DESIGN §3)."""

    # --- episode -------------------------------------------------------------
    goal_tolerance: float = field(default=0.05, metadata=_rng(0.0, 2.0, lo_open=True))
    """The leader has reached the goal within this centre distance."""
    start_assembled: float = field(default=0.0, metadata=_rng(0.0, 1.0))
    """A curriculum over the training layouts: with this probability an episode of
    the training stream starts with every aux docked in its slot around the leader's
    start (where the whole formation fits clear of every cylinder and the arena
    edge; otherwise as the layout draws it), as the paper's practical experiment
    starts (Fig. 8(a)). Episodes on given layout seeds (evaluation, the held-out
    layouts) always start as drawn. 0: the paper's simulation, every module at its
    drawn start (Fig. 6(a))."""
    terminate_on_collision: bool = False
    """End the episode (terminated) at the first module-obstacle contact."""
    tail_window: int = field(default=50, metadata=_rng(1, 64))
    """Window (steps) of the ``formation_ratio_tail`` metric (last 50 steps); at
    most 64: the kernel keeps the window as the bits of one 64-bit word."""

    # ------------------------------------------------------------------------
    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            _check_field(f, getattr(self, f.name))
        n_slots = slot_count(self.formation)
        if n_slots != self.n_modules - 1:
            fits = [name for name, s in FORMATIONS.items() if len(s) == self.n_modules - 1]
            hint = f"use formation={fits[0]!r}" if fits else (
                "n_modules must be one of "
                + ", ".join(f"{len(s) + 1} ({n})" for n, s in FORMATIONS.items())
            )
            raise ValueError(
                f"SimConfig.formation: {self.formation!r} has {n_slots} slots but "
                f"n_modules-1 = {self.n_modules - 1}; {hint}"
            )

    # --- derived quantities ----------------------------------------------------
    @property
    def dock_distance(self) -> float:
        """Docking (obey) threshold of the distance rule, √(2(1−k))."""
        return math.sqrt(2.0 * (1.0 - self.k))

    @property
    def release_distance(self) -> float:
        """Stay-docked threshold of the distance rule: ``release_threshold``, never
        below the docking threshold (= dock_distance without hysteresis)."""
        if self.release_threshold is None:
            return self.dock_distance
        return max(self.release_threshold, self.dock_distance)

    @property
    def release_cosine(self) -> float:
        """Stay-docked threshold of the cosine rule (= k without hysteresis)."""
        if self.release_threshold is None:
            return self.k
        return min(1.0 - 0.5 * self.release_threshold**2, self.k)

    @property
    def leader_step(self) -> float:
        """Displacement of the leader / a combination at a unit command."""
        return self.leader_speed_ratio * self.aux_step

    @property
    def lone_leader_step(self) -> float:
        """Displacement of the lone leader at a unit command (``lone_leader_speed_ratio``)."""
        if self.lone_leader_speed_ratio is None:
            return self.leader_step
        return self.lone_leader_speed_ratio * self.aux_step

    @property
    def n_aux(self) -> int:
        return self.n_modules - 1

    # --- construction ------------------------------------------------------------
    @classmethod
    def paper_literal(cls, **overrides: Any) -> SimConfig:
        """The model exactly as the paper prints it (DESIGN §1): literal dr,
        cosine switch with a hover threshold and no hysteresis, equal speeds,
        the leader's own obstacle term only, soft obstacles, near-leader
        cancellation of pseudo-collision, dock tolerance 0.02."""
        literal = dict(
            dr_mode="min",
            switch_rule="cosine",
            release_threshold=None,
            leader_speed_ratio=1.0,
            leader_pays_combination=False,
            hard_obstacles=False,
            pr_cancel="near_leader",
            dock_tolerance=0.02,
        )
        literal.update(overrides)
        return cls.from_dict(literal)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SimConfig:
        """Build from a mapping, rejecting unknown keys by name."""
        if not isinstance(data, Mapping):
            raise ValueError(f"SimConfig: expected a mapping of fields, got {type(data).__name__}")
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(
                f"SimConfig: unknown key(s) {', '.join(map(repr, unknown))}; "
                f"allowed: {', '.join(sorted(known))}"
            )
        return cls(**dict(data))

    def replace(self, **changes: Any) -> SimConfig:
        """A copy with some fields changed (validated, unknown keys rejected)."""
        merged = self.to_dict()
        merged.update(changes)
        return type(self).from_dict(merged)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready dict of every field."""
        return dataclasses.asdict(self)


def _check_field(f: dataclasses.Field, value: Any) -> None:
    name = f"SimConfig.{f.name}"
    typ = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
    optional = "None" in typ
    if value is None:
        if optional:
            return
        raise ValueError(f"{name}: None is not allowed; expected {typ}")
    base = typ.replace("| None", "").strip()
    if base == "bool":
        if not isinstance(value, bool):
            raise ValueError(f"{name}: expected true/false, got {value!r}")
        return
    if base == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{name}: expected an integer, got {value!r}")
    elif base == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{name}: expected a number, got {value!r}")
        if not math.isfinite(value):
            raise ValueError(f"{name}: expected a finite number, got {value!r}")
    elif base == "str":
        if not isinstance(value, str):
            raise ValueError(f"{name}: expected a string, got {value!r}")
    choices = f.metadata.get("choices")
    if choices is not None and value not in choices:
        raise ValueError(f"{name}: {value!r} is not allowed; allowed: {', '.join(choices)}")
    rng = f.metadata.get("range")
    if rng is not None:
        lo, hi, lo_open, hi_open = rng
        bad = (lo is not None and (value < lo or (lo_open and value == lo))) or (
            hi is not None and (value > hi or (hi_open and value == hi))
        )
        if bad:
            left = "(" if lo_open else "["
            right = ")" if hi_open else "]"
            lo_s = "-inf" if lo is None else f"{lo:g}"
            hi_s = "inf" if hi is None else f"{hi:g}"
            raise ValueError(f"{name}: {value!r} is out of range; allowed: {left}{lo_s}, {hi_s}{right}")
