"""`HomingPolicy`: a hand-written controller beside the model (VMAS style).

The leader flies straight at the goal and stops there; each aux takes the
slot of the minimum-cost one-to-one assignment (the same assignment as the
RPA term dr) and flies to it, adding its estimate of the leader's command
(the leader's observed velocity over the leader speed) so that its command
stays close to the leader's and the switch keeps it docked. It ignores
obstacles: it is a reference for assembly and combined flight (`open`), and
the smoke run's policy, not the scripted planner of the method comparison.
It reads observations through :class:`ObsLayout` only.
"""

from __future__ import annotations

import numpy as np

from .config import SimConfig
from .kernels import model_arrays
from .observations import ObsLayout


class HomingPolicy:
    """Batched hand controller: ``act((leader_obs, aux_obs)) -> actions (E, N, 2)``.

    Args:
        cfg: the model (speeds, capture radius).
        n_obstacles: K of the task (fixes the observation layout).
        near_gain: the largest correction an aux within two capture radii of
            its slot adds to the leader's command (keeps it inside the docking
            threshold √(2(1−k)) while it closes in).
    """

    def __init__(self, cfg: SimConfig, n_obstacles: int, near_gain: float = 0.4) -> None:
        self.cfg = cfg
        self.layout = ObsLayout.of(cfg, n_obstacles)
        self._perms = model_arrays(cfg)[1]
        self.near_gain = near_gain

    def act(self, obs: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
        lead, aux = obs
        cfg, lay = self.cfg, self.layout
        e, n_aux = aux.shape[:2]
        to_goal = -lead[:, lay.goal].astype(np.float64)
        dist = np.linalg.norm(to_goal, axis=-1, keepdims=True)
        lead_cmd = to_goal / np.maximum(dist, 1e-9) * np.minimum(1.0, dist / cfg.leader_step)
        # aux-to-slot vectors R_f - A_i, shape (E, n_aux, n_slots, 2)
        to_slot = -aux[..., lay.slots].reshape(e, n_aux, n_aux, 2).astype(np.float64)
        cost = np.linalg.norm(to_slot, axis=-1)
        totals = cost[:, np.arange(n_aux)[None, :], self._perms].sum(-1)  # (E, P)
        assign = self._perms[totals.argmin(-1)]  # (E, n_aux): slot of each aux
        target = np.take_along_axis(to_slot, assign[..., None, None], axis=2)[:, :, 0]
        lead_est = lead[:, None, lay.own_vel].astype(np.float64) / cfg.leader_speed_ratio
        corr = target / cfg.aux_step
        norm = np.linalg.norm(corr, axis=-1, keepdims=True)
        near = np.linalg.norm(target, axis=-1, keepdims=True) <= 2 * cfg.dock_tolerance
        cap = np.where(near, self.near_gain, 1.0)
        corr = corr * np.minimum(1.0, cap / np.maximum(norm, 1e-12))
        acts = np.empty((e, n_aux + 1, 2))
        acts[:, 0] = lead_cmd
        acts[:, 1:] = lead_est + corr
        return acts
