"""`rruav_nav_v0`: the R-UAV navigation task as a PettingZoo ``ParallelEnv``.

A thin adapter over one environment of :class:`~rruav_bench.sim.Sim`: the
model lives there only. Agents are ``leader`` and ``aux_0`` … ``aux_{N-2}``;
each acts with a velocity command ``Box(-1, 1, (2,))`` and observes the
vector of DESIGN §3 (leader and aux observations differ in size). Episodes
are truncated (not terminated) at ``max_steps``; with
``terminate_on_collision`` an obstacle contact terminates them. At the end
of an episode every agent's ``infos`` holds ``{"episode": metrics}``.

Bump the version (``rruav_nav_v1``) whenever observations or rewards change
meaning.
"""

from __future__ import annotations

import functools
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from rruav_bench.sim import Sim, layouts
from rruav_bench.sim.formation import slot_offsets

__all__ = ["RruavNavEnv", "parallel_env", "raw_env"]


class RruavNavEnv(ParallelEnv):
    """PettingZoo parallel env over a one-environment :class:`Sim`.

    Args:
        task: a task of :data:`rruav_bench.sim.TASKS`.
        render_mode: ``None`` or ``"rgb_array"``.
        layout_seeds: evaluation: take layouts from these seeds in order
            (see :class:`Sim`); ``None`` draws training layouts.
        **overrides: :class:`~rruav_bench.sim.SimConfig` fields
            (e.g. ``leader_switch=False``); unknown keys raise ``ValueError``.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["rgb_array"],
        "name": "rruav_nav_v0",
        "render_fps": 20,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        task: str = "paper",
        render_mode: str | None = None,
        layout_seeds: Any = None,
        **overrides: Any,
    ) -> None:
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(
                f"render_mode: {render_mode!r} is not supported; allowed: None, 'rgb_array'"
            )
        cfg = layouts.task_config(task, **overrides)
        self.render_mode = render_mode
        self.sim = Sim(cfg, task=task, num_envs=1, seed=0, layout_seeds=layout_seeds,
                       autoreset=False)
        self.cfg = cfg
        self.task = task
        self.possible_agents = list(self.sim.agents)
        self.agents: list[str] = []
        self._obs_spaces = _observation_spaces(self.sim)
        self._action_space = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
        self._seeded = False
        self._trail: list[np.ndarray] = []
        self._fig = None
        lay = self.sim.obs_layout
        self.state_space = spaces.Box(-np.inf, np.inf, (lay.leader_dim + (cfg.n_modules - 1) * lay.aux_dim,),
                                      dtype=np.float32)

    # --- spaces ------------------------------------------------------------------
    @functools.cache  # noqa: B019  (one env, a handful of agents)
    def observation_space(self, agent: str) -> spaces.Box:
        return self._obs_spaces[self._index(agent)]

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> spaces.Box:
        self._index(agent)
        return self._action_space

    def _index(self, agent: str) -> int:
        try:
            return self.possible_agents.index(agent)
        except ValueError:
            raise ValueError(
                f"unknown agent {agent!r}; agents: {', '.join(self.possible_agents)}"
            ) from None

    # --- ParallelEnv -----------------------------------------------------------------
    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is None and not self._seeded:
            seed = int(np.random.SeedSequence().generate_state(1)[0])
        (lead, aux), info = self.sim.reset(seed=seed)
        self._seeded = True
        self.agents = list(self.possible_agents)
        self._trail = [self.sim.state.pos[0].copy()]
        self._last = (lead, aux)
        return self._split(lead, aux), self._reset_infos(info)

    def step(self, actions: dict[str, Any]):
        if not self.agents:
            raise RuntimeError("step() called on a finished episode: call reset() first")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"step: no action for agent(s) {', '.join(missing)}")
        unknown = [a for a in actions if a not in self.possible_agents]
        if unknown:
            raise ValueError(f"step: unknown agent(s) {', '.join(map(repr, unknown))}")
        a = np.empty((1, len(self.possible_agents), 2))
        for i, name in enumerate(self.possible_agents):
            act = np.asarray(actions[name], dtype=np.float64)
            if act.shape != (2,):
                raise ValueError(f"step: action of {name!r} must have shape (2,), got {act.shape}")
            a[0, i] = act
        (lead, aux), rew, term, trunc, info = self.sim.step(a)
        self._trail.append(self.sim.state.pos[0].copy())
        self._last = (lead, aux)
        obs = self._split(lead, aux)
        agents = self.agents
        rewards = {n: float(rew[0, i]) for i, n in enumerate(self.possible_agents)}
        terminations = dict.fromkeys(agents, bool(term[0]))
        truncations = dict.fromkeys(agents, bool(trunc[0]))
        infos = self._step_infos(info)
        if len(info["done_envs"]):
            self.agents = []
        return obs, rewards, terminations, truncations, infos

    def _reset_infos(self, info: dict[str, Any]) -> dict[str, dict]:
        """Every agent's ``infos`` at a reset, from the Sim's reset ``info``."""
        return {a: {"layout_seed": int(info["layout_seed"][0])} for a in self.agents}

    def _step_infos(self, info: dict[str, Any]) -> dict[str, dict]:
        """Every live agent's ``infos`` after a step, from the Sim's step ``info``:
        ``{"episode": metrics}`` at the episode's end, else empty."""
        if not len(info["done_envs"]):
            return {n: {} for n in self.agents}
        episode = {k: float(v[0]) for k, v in info["metrics"].items()}
        return {n: {"episode": episode} for n in self.agents}

    def state(self) -> np.ndarray:
        """Global state: the leader's and every aux's observation, concatenated."""
        lead, aux = self._last
        return np.concatenate([lead[0], aux[0].reshape(-1)])

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            return None
        import matplotlib

        matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt

        from .render import draw_scene, scene_to_rgb

        if self._fig is None:
            self._fig, self._ax = plt.subplots(figsize=(4, 4), dpi=100)
            self._fig.subplots_adjust(0.02, 0.02, 0.98, 0.92)
        st = self.sim.state
        draw_scene(self._ax, st.pos[0], st.slot_of[0], st.obstacles[0], st.goal[0], self.cfg,
                   trails=np.asarray(self._trail), title=f"{self.task}  t={int(st.t[0])}")
        return scene_to_rgb(self._fig)

    def close(self) -> None:
        if self._fig is not None:
            import matplotlib.pyplot as plt

            plt.close(self._fig)
            self._fig = None

    # ------------------------------------------------------------------------
    def _split(self, lead: np.ndarray, aux: np.ndarray) -> dict[str, np.ndarray]:
        obs = {"leader": lead[0].copy()}
        for i in range(aux.shape[1]):
            obs[f"aux_{i}"] = aux[0, i].copy()
        return obs


def _observation_spaces(sim: Sim) -> list[spaces.Box]:
    """Boxes with the true bounds of each component (DESIGN §3)."""
    cfg, lay = sim.cfg, sim.obs_layout
    reach = 2.0 + float(np.abs(slot_offsets(cfg.formation, cfg.module_radius)).max())
    # velocities: an aux's lies in [-1, 1]; switch off, the disturbance is unbounded
    vmax = 1.0 if cfg.leader_switch else np.inf

    def box(leader: bool) -> spaces.Box:
        high = np.full(lay.leader_dim if leader else lay.aux_dim, reach, dtype=np.float32)
        high[lay.own_vel] = vmax
        for j in range(cfg.n_modules):
            high[lay.module_vel(j)] = vmax
        low = -high
        if lay.path:  # observe_path: a path length (unbounded detours) and a unit direction
            cols = lay.path_cols(leader)
            low[cols], high[cols] = (0.0, -1.0, -1.0), (np.inf, 1.0, 1.0)
        return spaces.Box(low, high, dtype=np.float32)

    return [box(True)] + [box(False) for _ in range(cfg.n_modules - 1)]


def parallel_env(task: str = "paper", render_mode: str | None = None, **overrides: Any) -> RruavNavEnv:
    """The parallel env (see :class:`RruavNavEnv`)."""
    return RruavNavEnv(task=task, render_mode=render_mode, **overrides)


def raw_env(task: str = "paper", render_mode: str | None = None, **overrides: Any):
    """The AEC form, through PettingZoo's standard conversion."""
    from pettingzoo.utils.conversions import parallel_to_aec

    return parallel_to_aec(parallel_env(task, render_mode, **overrides))


env = raw_env
