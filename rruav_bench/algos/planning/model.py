"""The simulator's model as the planner sees it: the constants of a
:class:`~rruav_bench.sim.config.SimConfig` it uses (radii, step lengths, the arena's
limits, the switch's thresholds, the episode length), read once per planner.
"""

from __future__ import annotations

import dataclasses

from ...sim.config import SimConfig


@dataclasses.dataclass(frozen=True)
class Model:
    """Constants of the simulator's model the planner uses (from the SimConfig)."""

    n_aux: int
    module_radius: float
    contact: float  # r_o + r_u
    lim: float  # 1 − r_u: largest |coordinate| of a module centre
    lim_obstacle: float  # 1 − r_o: largest |coordinate| of a cylinder centre (layouts)
    aux_step: float
    leader_step: float
    capture: float
    switch: bool
    cosine: bool
    dock_dist: float
    dock_cos: float
    release_dist: float
    release_cos: float
    hover_eps: float
    magnet_hold: float
    max_steps: int

    @classmethod
    def of(cls, cfg: SimConfig) -> Model:
        return cls(
            n_aux=cfg.n_aux,
            module_radius=cfg.module_radius,
            contact=cfg.obstacle_radius + cfg.module_radius,
            lim=1.0 - cfg.module_radius,
            lim_obstacle=1.0 - cfg.obstacle_radius,
            aux_step=cfg.aux_step,
            leader_step=cfg.leader_step,
            capture=cfg.dock_tolerance,
            switch=cfg.leader_switch,
            cosine=cfg.switch_rule == "cosine",
            dock_dist=cfg.dock_distance,
            dock_cos=cfg.k,
            release_dist=cfg.release_distance,
            release_cos=cfg.release_cosine,
            hover_eps=cfg.hover_eps,
            magnet_hold=cfg.magnet_hold,
            max_steps=cfg.max_steps,
        )
