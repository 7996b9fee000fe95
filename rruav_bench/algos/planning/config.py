"""The planner's options: :class:`PlannerConfig`, a typed method configuration.

It lives apart from :mod:`rruav_bench.algos.planner` so that the planner's pieces
(:mod:`.route`, :mod:`.episode`) can use it without importing the planner back.
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

from ..base import MethodConfig

__all__ = ["PlannerConfig"]


@dataclasses.dataclass(frozen=True)
class PlannerConfig(MethodConfig):
    """Options of the scripted planner (lengths in arena units, times in steps)."""

    learns: ClassVar[bool] = False

    resolution: float = 0.01
    """Grid cell size of the route and of the aux fields (0.01 resolves the gate's
    narrowest gaps, 0.13 surface to surface)."""
    min_clearance: float = 0.003
    """A grid cell is free when its centre is at least this far from contact with
    every cylinder (more than ``safety_margin``)."""
    fit_clearance: float = 0.005
    """The combination passes a route point when every member has this clearance
    from contact (at least ``min_clearance``)."""
    rendezvous_clearance: float = 0.03
    """Clearance from contact of every member where the leader waits for the aux to
    assemble in the first stage (the first route point with it, else the clearest)."""
    rejoin_clearance: float = 0.12
    """The same behind a narrow run: room for an aux coming out of it to pass between
    the waiting vehicle and the cylinders to the far slots."""
    clearance_scale: float = 0.05
    """Cells closer than this to contact cost extra, linearly up to
    ``1 + clearance_weight`` at contact (keeps routes centred in gaps)."""
    clearance_weight: float = 2.0
    """Largest extra cost factor of a cell near a cylinder."""
    narrow_weight: float = 4.0
    """Cost factor of a route cell where only a single module fits (the combination
    must split there); 1 would ignore the combination's footprint."""
    min_combined_run: float = 0.3
    """Shortest route stretch flown assembled between two narrow runs (and before
    the first); a shorter one is merged into the narrow runs around it."""
    split_backoff: float = 0.05
    """The aux split off this far (route length) before a narrow run."""
    lookahead: float = 0.12
    """Pursuit lookahead along the route and the aux fields."""
    safety_margin: float = 0.002
    """Every straight move keeps this distance from contact with every cylinder."""
    direct_radius: float = 0.25
    """A free aux within this distance of its live slot, with a clear line, flies
    straight at it (and docks)."""
    avoid_radius: float = 0.16
    """Centre distance below which an aux gives way to a module of higher priority."""
    dock_margin: float = 0.005
    """Margin inside the capture radius when docking, and outside it when an aux
    must not dock."""
    release_margin: float = 0.05
    """A leaving aux's command is this much beyond the release threshold."""
    time_margin: int = 10
    """Spare steps the leader keeps when it decides to stop waiting for the aux."""
    rendezvous_allowance: int = 30
    """Steps reserved for every later rendezvous in that decision."""

    def _check_ranges(self) -> None:
        positive = "a number > 0"
        self.require("resolution", 0.001 <= self.resolution <= 0.05, "[0.001, 0.05]")
        self.require("safety_margin", 0.0 < self.safety_margin < 0.05, "(0, 0.05)")
        self.require(
            "min_clearance", self.safety_margin < self.min_clearance < 0.05, "(safety_margin, 0.05)"
        )
        self.require(
            "fit_clearance", self.min_clearance <= self.fit_clearance < 0.1, "[min_clearance, 0.1)"
        )
        for name in ("rendezvous_clearance", "rejoin_clearance"):
            self.require(name, self.fit_clearance <= getattr(self, name) < 0.3, "[fit_clearance, 0.3)")
        self.require("clearance_scale", self.clearance_scale > 0.0, positive)
        self.require("clearance_weight", self.clearance_weight >= 0.0, "a number >= 0")
        self.require("narrow_weight", self.narrow_weight >= 1.0, "a number >= 1")
        self.require("min_combined_run", self.min_combined_run >= 0.0, "a number >= 0")
        self.require("split_backoff", 0.0 <= self.split_backoff <= 0.5, "[0, 0.5]")
        self.require("lookahead", 0.0 < self.lookahead <= 1.0, "(0, 1]")
        self.require("direct_radius", self.direct_radius > 0.0, positive)
        self.require("avoid_radius", self.avoid_radius >= 0.0, "a number >= 0")
        self.require("dock_margin", 0.0 <= self.dock_margin < 0.02, "[0, 0.02)")
        self.require("release_margin", 0.0 <= self.release_margin < 0.5, "[0, 0.5)")
        self.require("time_margin", self.time_margin >= 0, "an integer >= 0")
        self.require("rendezvous_allowance", self.rendezvous_allowance >= 0, "an integer >= 0")
