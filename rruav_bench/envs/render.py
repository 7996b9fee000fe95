"""Drawing one scene of the R-UAV world with matplotlib, to scale.

Used by the PettingZoo env's ``render_mode="rgb_array"`` and by the figures;
matplotlib is imported lazily so that the simulator never needs it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rruav_bench.sim.config import SimConfig
from rruav_bench.sim.formation import slot_offsets

LEADER_COLOR = "tab:red"
AUX_COLOR = "tab:blue"
DOCKED_COLOR = "tab:purple"
OBSTACLE_COLOR = "0.35"
GOAL_COLOR = "tab:green"


def draw_scene(
    ax: Any,
    pos: np.ndarray,
    slot_of: np.ndarray,
    obstacles: np.ndarray,
    goal: np.ndarray,
    cfg: SimConfig,
    trails: np.ndarray | None = None,
    title: str | None = None,
) -> None:
    """Draw one env on a matplotlib axes.

    Args:
        ax: the axes (cleared first).
        pos: ``(N, 2)`` module centres, leader first.
        slot_of: ``(N-1,)`` slot of each aux, −1 when undocked.
        obstacles: ``(K, 2)`` cylinder centres.
        goal: ``(2,)`` goal of the leader.
        cfg: the model (radii, formation, goal tolerance).
        trails: ``(T, N, 2)`` past positions; the leader's is drawn in red.
        title: axes title.
    """
    from matplotlib.patches import Circle

    ax.clear()
    ax.set_xlim(-1, 1)
    ax.set_ylim(-1, 1)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.add_patch(Circle(tuple(goal), cfg.goal_tolerance, color=GOAL_COLOR, alpha=0.3, lw=0))
    ax.plot(*goal, marker="*", color=GOAL_COLOR, ms=12, zorder=5)
    for c in obstacles:
        ax.add_patch(Circle(tuple(c), cfg.obstacle_radius, color=OBSTACLE_COLOR, zorder=2))
    for off in slot_offsets(cfg.formation, cfg.module_radius):
        ax.add_patch(
            Circle(tuple(pos[0] + off), cfg.module_radius, fill=False, ls=":", ec="0.5", zorder=1)
        )
    if trails is not None and len(trails) > 1:
        for m in range(pos.shape[0]):
            color = LEADER_COLOR if m == 0 else AUX_COLOR
            ax.plot(trails[:, m, 0], trails[:, m, 1], color=color, lw=1.5 if m == 0 else 0.8,
                    alpha=0.9 if m == 0 else 0.5, zorder=3)
    for m, p in enumerate(pos):
        if m == 0:
            color = LEADER_COLOR
        else:
            color = DOCKED_COLOR if slot_of[m - 1] >= 0 else AUX_COLOR
        ax.add_patch(Circle(tuple(p), cfg.module_radius, color=color, alpha=0.85, zorder=4))
    if title:
        ax.set_title(title, fontsize=9)


def scene_to_rgb(fig: Any) -> np.ndarray:
    """The figure's pixels as ``(H, W, 3)`` uint8."""
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
