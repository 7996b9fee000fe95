"""The leader switch as the planner uses it: the margins it keeps from the switch's
thresholds and the command nearest a wanted one that the docking test accepts, under
the distance rule (a disc around the leader's command, cut to the unit disc) or the
cosine rule (a cone around it). The switch's own similarity test, which the command
filter calls, is :func:`~.moves._similar` (kept with the filter for numba's cache).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .moves import NEAR_ZERO

if TYPE_CHECKING:
    from .model import Model

OBEY_MARGIN = 0.02
"""Margin (command units) of the distance rule's thresholds: inside when docking,
outside when an aux must not dock."""
COS_MARGIN = 0.05
"""The same for the cosine rule's cosine thresholds."""
ANGLE_MARGIN = math.radians(3.0)
"""Margin inside the cosine rule's docking cone."""


def obeying(want: np.ndarray, a_lead: np.ndarray, m: Model) -> np.ndarray:
    """The command nearest ``want`` that passes the switch's docking test (with margin)."""
    if m.cosine:
        half = math.acos(max(-1.0, min(1.0, m.dock_cos))) - ANGLE_MARGIN
        return _in_cone(want, a_lead, half, m.hover_eps)
    rho = m.dock_dist - OBEY_MARGIN
    d = want - a_lead
    nd = float(np.linalg.norm(d))
    c = want if nd <= rho else a_lead + d * (rho / nd)
    if np.linalg.norm(c) > 1.0:  # back toward a_lead until inside the unit disc
        c = a_lead + _to_unit_circle(a_lead, c - a_lead) * (c - a_lead)
    return c


def _to_unit_circle(a: np.ndarray, d: np.ndarray) -> float:
    """Largest λ in [0, 1] with ``|a + λ d| <= 1`` (``|a| <= 1``), a hair inside."""
    qa, qb, qc = float(d @ d), 2.0 * float(a @ d), float(a @ a) - 1.0
    if qa < NEAR_ZERO:
        return 0.0
    lam = (-qb + math.sqrt(max(qb * qb - 4.0 * qa * qc, 0.0))) / (2.0 * qa)
    return max(0.0, min(1.0, lam * (1.0 - 1e-9)))


def _in_cone(want: np.ndarray, a_lead: np.ndarray, half_angle: float, hover_eps: float) -> np.ndarray:
    """Cosine rule: the command nearest ``want`` within ``half_angle`` of the leader's
    direction, not hovering (both hovering when the leader hovers)."""
    nl = float(np.linalg.norm(a_lead))
    nw = float(np.linalg.norm(want))
    if nl < hover_eps:
        return want * min(1.0, 0.9 * hover_eps / max(nw, NEAR_ZERO))
    base = math.atan2(a_lead[1], a_lead[0])
    ang = (math.atan2(want[1], want[0]) - base + math.pi) % (2.0 * math.pi) - math.pi
    ang = max(-half_angle, min(half_angle, ang))
    r = min(1.0, max(nw, 1.1 * hover_eps))
    return r * np.array([math.cos(base + ang), math.sin(base + ang)])
