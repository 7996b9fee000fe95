"""Reconstruction slots ("formations"): the only copy of the slot-offset rule.

A slot is a fixed offset from the leader's centre, modules touching (DESIGN §1).
The formation does not rotate. Offsets are given in units of one module
diameter (2 r_u) and scaled by :func:`slot_offsets`.
"""

from __future__ import annotations

import numpy as np

#: Slot offsets in module diameters, in slot order (DESIGN §1).
FORMATIONS: dict[str, tuple[tuple[float, float], ...]] = {
    # the paper's "+": E, N, W, S
    "plus": ((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0)),
    # the practical experiment: leader at the south-west corner; E, N, NE
    "square": ((1.0, 0.0), (0.0, 1.0), (1.0, 1.0)),
    # two modules side by side: E
    "line": ((1.0, 0.0),),
}


def slot_count(formation: str) -> int:
    """Number of slots of ``formation`` (= number of aux modules it holds)."""
    return len(FORMATIONS[formation])


def slot_offsets(formation: str, module_radius: float) -> np.ndarray:
    """Slot offsets from the leader, shape ``(N-1, 2)``, float64."""
    return np.asarray(FORMATIONS[formation], dtype=np.float64) * (2.0 * module_radius)


def footprint_offsets(formation: str, module_radius: float) -> np.ndarray:
    """Centres of every member of the fully assembled vehicle relative to the
    leader, leader first: shape ``(N, 2)``."""
    return np.vstack([np.zeros((1, 2)), slot_offsets(formation, module_radius)])
