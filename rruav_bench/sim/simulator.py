"""`Sim`: E environments of one task, stepped together by the fused kernel.

The only stateful object of :mod:`rruav_bench.sim`. It holds the config, the
:class:`State`, the episode accumulators and two seeded generators (one for
the stream of training layouts, one for the vanilla model's disturbance).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from . import kernels, layouts
from .config import SimConfig
from .geodesic import grid_cells
from .metrics import agent_names, episode_metrics
from .observations import ObsLayout, write_path
from .rewards import goal_fields, uses_fields
from .state import State

Obs = tuple[np.ndarray, np.ndarray]
_STATE_FIELDS = ("pos", "obstacles", "goal", "vel", "slot_of", "t", "armed")
#: the Sim's own arrays that carry over from one step to the next (accumulators, scratch, flags)
_RUN_ARRAYS = ("layout_seed", "_acc", "_ret", "_tail", "_cmd", "_old", "_or", "_pr", "_dmat", "_flags",
               "_needs_reset")


class NonFiniteActions(ValueError):
    """:meth:`Sim.step` was given a NaN or inf action (a diverged policy); the
    message names the first env and agent."""


class Sim:
    """A batch of ``num_envs`` R-UAV environments of one task.

    Args:
        cfg: the model; ``None`` gives the task's default
            (:func:`~rruav_bench.sim.layouts.task_config`).
        task: one of :data:`~rruav_bench.sim.layouts.TASKS`.
        num_envs: E, environments stepped together.
        seed: seeds the training-layout stream and the disturbance.
        layout_seeds: evaluation mode: episodes take their layouts from this
            sequence, in the order they start (env order within a step),
            cycling when exhausted; ``None`` draws training layouts.
        autoreset: reset an env as soon as its episode ends (its last
            observation is returned in ``info["final_obs"]``); with ``False`` a
            finished env must be reset with :meth:`reset` before it is stepped
            again.

    ``step`` returns ``(obs, rewards, terminated, truncated, info)`` with
    ``obs = (leader (E, d_l), aux (E, N-1, d_a))`` float32, ``rewards (E, N)``
    float32 (leader first) and flags ``(E,)`` bool. ``info["done_envs"]``
    lists the envs whose episode ended this step; when it is not empty,
    ``info["final_obs"]`` holds their last observations, ``info["metrics"]``
    their episode metrics (:mod:`~rruav_bench.sim.metrics`, arrays aligned
    with ``done_envs``), ``info["layout_seed"]`` their layouts' seeds and
    ``info["final_pos"]`` / ``info["final_slot_of"]`` their last positions and
    slots (the state itself already holds the next episode's under autoreset).
    """

    def __init__(
        self,
        cfg: SimConfig | None = None,
        task: str = "paper",
        num_envs: int = 1,
        seed: int = 0,
        layout_seeds: Sequence[int] | None = None,
        autoreset: bool = True,
    ) -> None:
        self.spec = layouts.task_spec(task)
        self.task = task
        self.cfg = layouts.task_config(task) if cfg is None else cfg
        if not isinstance(self.cfg, SimConfig):
            raise ValueError(f"Sim.cfg: expected a SimConfig, got {type(self.cfg).__name__}")
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"Sim.num_envs: expected an integer >= 1, got {num_envs!r}")
        layouts.check_seed(seed, "Sim.seed")
        if layout_seeds is not None:
            layout_seeds = np.asarray(layout_seeds)
            if layout_seeds.ndim != 1 or len(layout_seeds) == 0 or layout_seeds.dtype.kind not in "iu":
                raise ValueError("Sim.layout_seeds: expected a non-empty 1-D sequence of integers")
        self.num_envs = int(num_envs)
        self.autoreset = bool(autoreset)
        self.agents = agent_names(self.cfg.n_modules)
        self.obs_layout = ObsLayout.of(self.cfg, self.spec.n_obstacles)
        self._params = kernels.kernel_params(self.cfg)
        self._offsets, self._perms = kernels.model_arrays(self.cfg)
        self._eval_seeds = layout_seeds
        self._layout_cache: dict[int, layouts.Layout] = {}

        e, n, k = self.num_envs, self.cfg.n_modules, self.spec.n_obstacles
        self.state = State(
            pos=np.zeros((e, n, 2)), obstacles=np.zeros((e, k, 2)), goal=np.zeros((e, 2))
        )
        self.layout_seed = np.zeros(e, dtype=np.int64)
        self._acc = np.zeros((e, kernels.N_ACC))
        self._ret = np.zeros((e, n))
        self._tail = np.zeros(e, dtype=np.uint64)
        self._cmd = np.zeros((e, n, 2))
        self._old = np.zeros((e, n, 2))
        self._or = np.zeros((e, n))
        self._pr = np.zeros((e, n - 1))
        self._dmat = np.zeros((e, n - 1, n - 1))
        self._flags = np.zeros((e, kernels.N_FLAGS), dtype=np.int8)
        self._zero_noise = np.zeros((e, 2))
        self._needs_reset = np.ones(e, dtype=bool)
        # the goal fields of goal_distance="geodesic", observe_path and slot_distance, one per env
        # (derived from the layout); the step kernel is given (E, 0) where the model uses none
        self._fields = None
        self._no_fields = np.zeros((e, 0), dtype=np.float32)
        if uses_fields(self.cfg):
            self._fields = np.zeros((e, grid_cells()[0] ** 2), dtype=np.float32)
        self._field_cache: dict[int, np.ndarray] = {}
        self._seed(seed)

    # ------------------------------------------------------------------------
    def _seed(self, seed: int) -> None:
        layout_ss, noise_ss, start_ss = np.random.SeedSequence(seed).spawn(3)  # the first two as before
        self._layout_rng = np.random.Generator(np.random.PCG64(layout_ss))
        self._noise_rng = np.random.Generator(np.random.PCG64(noise_ss))
        self._start_rng = np.random.Generator(np.random.PCG64(start_ss))  # start_assembled's draws
        self._eval_cursor = 0
        self._seed_value = seed
        # evaluation mode, switch off: each env's disturbance from its layout's own stream
        self._env_noise: list[np.random.Generator | None] | None = (
            [None] * self.num_envs if self._eval_seeds is not None and not self.cfg.leader_switch else None)

    def _next_layout_seeds(self, count: int) -> np.ndarray:
        if self._eval_seeds is None:
            return np.asarray(layouts.training_seed(self._layout_rng, count), dtype=np.int64)
        idx = (self._eval_cursor + np.arange(count)) % len(self._eval_seeds)
        self._eval_cursor += count
        return self._eval_seeds[idx].astype(np.int64)

    def _layout(self, seed: int) -> layouts.Layout:
        if self._eval_seeds is None:
            return layouts.make_layout(self.task, seed, self.cfg)
        lay = self._layout_cache.get(seed)
        if lay is None:
            lay = self._layout_cache[seed] = layouts.make_layout(self.task, seed, self.cfg)
        return lay

    def _reset_rows(self, rows: np.ndarray) -> None:
        st = self.state
        seeds = self._next_layout_seeds(len(rows))
        for e, s in zip(rows, seeds, strict=True):
            lay = self._layout(int(s))
            st.pos[e] = lay.starts
            st.obstacles[e] = lay.obstacles
            st.goal[e] = lay.goal
        st.vel[rows] = 0.0
        st.slot_of[rows] = -1
        st.armed[rows] = True
        st.t[rows] = 0
        if self.cfg.start_assembled > 0 and self._eval_seeds is None:
            self._assemble(rows[self._start_rng.random(len(rows)) < self.cfg.start_assembled])
        self.layout_seed[rows] = seeds
        if self._env_noise is not None:
            self._seed_env_noise(rows)
        if self._fields is not None:
            self._set_fields(rows)
        self._acc[rows] = 0.0
        self._acc[rows, kernels.ACC_TIME_TO_GOAL] = -1.0
        self._acc[rows, kernels.ACC_FIRST_CONTACT] = -1.0
        self._ret[rows] = 0.0
        self._tail[rows] = 0
        self._needs_reset[rows] = False

    def _seed_env_noise(self, rows: np.ndarray) -> None:
        """Evaluation mode with the switch off: the disturbance of each of ``rows``
        from a stream of its episode's own, seeded by ``(seed, layout seed)``, so that
        a layout's episode is the same whatever the batch and the env it lands in."""
        for e in rows:
            ss = np.random.SeedSequence([self._seed_value, int(self.layout_seed[e])])
            self._env_noise[e] = np.random.Generator(np.random.PCG64(ss))

    def _draw_noise(self) -> np.ndarray:
        """The disturbance's standard normal draws ``(E, 2)`` of this step."""
        if self._env_noise is None:
            return self._noise_rng.standard_normal((self.num_envs, 2))
        return np.stack([g.standard_normal(2) for g in self._env_noise])  # type: ignore[union-attr]

    def _assemble(self, rows: np.ndarray) -> None:
        """Dock every aux of ``rows`` in its slot around the leader's start, where the
        formation fits clear of the cylinders and inside the arena (``start_assembled``)."""
        st, cfg = self.state, self.cfg
        lim, clear = 1.0 - cfg.module_radius, cfg.obstacle_radius + cfg.module_radius + cfg.contact_tol
        lead = st.pos[:, 0]
        fits = [layouts.formation_fits(lead[e, 0], lead[e, 1], self._offsets, st.obstacles[e], lim, clear)
                for e in rows]
        rows = rows[np.asarray(fits, dtype=bool)]
        st.pos[rows, 1:] = st.pos[rows, :1] + self._offsets[None]
        st.slot_of[rows] = np.arange(cfg.n_aux)

    def _set_fields(self, rows: np.ndarray) -> None:
        """The goal fields of ``rows``' layouts (cached per seed in evaluation mode)."""
        st, cache = self.state, self._field_cache if self._eval_seeds is not None else None
        todo = []
        for e in rows:
            field = None if cache is None else cache.get(int(self.layout_seed[e]))
            if field is None:
                todo.append(e)
            else:
                self._fields[e] = field
        if todo:  # one batch over the cores
            built = goal_fields(st.obstacles[todo], st.goal[todo], self.cfg)
            self._fields[todo] = built
            if cache is not None:
                cache.update(zip(self.layout_seed[todo].tolist(), built, strict=True))

    def _empty_obs(self) -> Obs:
        e, n = self.num_envs, self.cfg.n_modules
        lay = self.obs_layout
        return (
            np.empty((e, lay.leader_dim), dtype=np.float32),
            np.empty((e, n - 1, lay.aux_dim), dtype=np.float32),
        )

    # ------------------------------------------------------------------------
    def reset(self, seed: int | None = None) -> tuple[Obs, dict[str, Any]]:
        """Start a new episode in every env. With ``seed``, reseed first (the
        same seed then gives the same layouts and the same trajectories)."""
        if seed is not None:
            layouts.check_seed(seed, "Sim.reset(seed)")
            self._seed(seed)
        self._reset_rows(np.arange(self.num_envs))
        obs = self._empty_obs()
        st = self.state
        kernels.obs_batch(st.pos, st.vel, st.obstacles, st.goal, self._offsets, *obs)
        self._write_path(obs)
        return obs, {"layout_seed": self.layout_seed.copy()}

    def reset_envs(self, rows: Sequence[int], obs: Obs) -> None:
        """Start a new episode in the envs ``rows`` only (their next layouts from
        the stream, as an autoreset draws them) and write their first
        observations into ``obs``, the other envs' rows untouched (a batched
        env's partial reset)."""
        rows = np.asarray(rows, dtype=np.int64)
        if rows.size == 0:
            return
        if rows.min() < 0 or rows.max() >= self.num_envs:
            raise ValueError(f"Sim.reset_envs: rows must be in [0, {self.num_envs}), got {rows.tolist()[:8]}")
        self._reset_rows(rows)
        st = self.state
        kernels.obs_rows(rows, st.pos, st.vel, st.obstacles, st.goal, self._offsets, *obs)
        self._write_path(obs, rows)

    def _write_path(self, obs: Obs, rows: np.ndarray | None = None) -> None:
        """The path columns of ``obs`` (``observe_path``; all envs or ``rows``)."""
        if self.obs_layout.path:
            st = self.state
            write_path(*obs, st.pos, st.obstacles, st.goal, self.cfg, self.obs_layout, self._fields, rows)

    def step(
        self, actions: np.ndarray
    ) -> tuple[Obs, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Advance every env by one step with ``actions (E, N, 2)`` (leader
        first; each command's norm is clipped to 1)."""
        actions = self._check_actions(actions)
        if self._needs_reset.any():
            bad = np.flatnonzero(self._needs_reset)
            raise RuntimeError(
                f"Sim.step: env(s) {bad.tolist()[:8]} need reset() first "
                "(never reset, or finished with autoreset=False)"
            )
        st = self.state
        if self.cfg.leader_switch:
            noise = self._zero_noise
        else:
            noise = self._draw_noise()
        obs = self._empty_obs()
        rew = np.empty((self.num_envs, self.cfg.n_modules), dtype=np.float32)
        kernels.step_batch(kernels.StepArrays(
            pos=st.pos, vel=st.vel, slot_of=st.slot_of, armed=st.armed, t=st.t, obstacles=st.obstacles,
            goal=st.goal, actions=actions, noise=noise, offsets=self._offsets, perms=self._perms,
            fields=self._no_fields if self._fields is None else self._fields, acc=self._acc, ret=self._ret,
            tail=self._tail, cmd=self._cmd, old=self._old, or_mod=self._or, pr=self._pr, dmat=self._dmat,
            lead_obs=obs[0], aux_obs=obs[1], rew=rew, flags=self._flags,
        ), self._params)
        self._write_path(obs)
        terminated = self._flags[:, kernels.FLAG_TERMINATED].astype(bool)
        truncated = self._flags[:, kernels.FLAG_TRUNCATED].astype(bool)
        info: dict[str, Any] = {
            "obstacle_contact": self._flags[:, kernels.FLAG_OBSTACLE_CONTACT].astype(bool),
            "module_contact": self._flags[:, kernels.FLAG_MODULE_CONTACT].astype(bool),
        }
        done = np.flatnonzero(terminated | truncated)
        info["done_envs"] = done
        if len(done):
            info["final_obs"] = (obs[0][done].copy(), obs[1][done].copy())
            info["metrics"] = episode_metrics(
                self._acc[done], self._ret[done], self._tail[done], st.t[done],
                st.slot_of[done], self.cfg.tail_window,
            )
            info["layout_seed"] = self.layout_seed[done].copy()
            info["final_pos"] = st.pos[done].copy()  # the episodes' last states, before any reset
            info["final_slot_of"] = st.slot_of[done].copy()
            if self.autoreset:
                self._reset_rows(done)
                kernels.obs_rows(done, st.pos, st.vel, st.obstacles, st.goal, self._offsets, *obs)
                self._write_path(obs, done)
            else:
                self._needs_reset[done] = True
        return obs, rew, terminated, truncated, info

    # ------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """Everything that decides the steps to come, for a checkpoint: ``arrays``
        (the physical state, the episode accumulators and layout seeds, which envs
        need a reset; numpy arrays, for ``np.savez``) and ``meta`` (the generators'
        states, the per-env disturbance streams of evaluation mode among them, and
        the evaluation cursor; JSON-able). A Sim of the same
        construction given it by :meth:`load_state_dict` steps exactly as this one."""
        arrays = {f"state.{name}": getattr(self.state, name).copy() for name in _STATE_FIELDS}
        arrays.update({name: getattr(self, name).copy() for name in _RUN_ARRAYS})
        meta = {"task": self.task, "num_envs": self.num_envs, "n_modules": self.cfg.n_modules,
                "layout_rng": self._layout_rng.bit_generator.state,
                "noise_rng": self._noise_rng.bit_generator.state, "eval_cursor": self._eval_cursor,
                "start_rng": self._start_rng.bit_generator.state}
        if self._env_noise is not None:
            meta["env_noise"] = [None if g is None else g.bit_generator.state for g in self._env_noise]
        return {"arrays": arrays, "meta": meta}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict`'s output (a ``ValueError`` names what does not fit)."""
        arrays, meta = state["arrays"], state["meta"]
        mine = (self.task, self.num_envs, self.cfg.n_modules)
        theirs = (meta.get("task"), meta.get("num_envs"), meta.get("n_modules"))
        if mine != theirs:
            raise ValueError(f"Sim.load_state_dict: saved for (task, num_envs, n_modules) = {theirs}, "
                             f"this Sim is {mine}")
        for key, target in self._state_targets():
            if key not in arrays:
                raise ValueError(f"Sim.load_state_dict: {key!r} missing")
            value = np.asarray(arrays[key])
            if value.shape != target.shape or value.dtype != target.dtype:
                raise ValueError(f"Sim.load_state_dict: {key!r} is {value.dtype}{value.shape}, "
                                 f"expected {target.dtype}{target.shape}")
            target[...] = value
        self._layout_rng.bit_generator.state = meta["layout_rng"]
        self._noise_rng.bit_generator.state = meta["noise_rng"]
        self._eval_cursor = int(meta["eval_cursor"])
        if "start_rng" in meta:  # checkpoints written before start_assembled have none
            self._start_rng.bit_generator.state = meta["start_rng"]
        if self._env_noise is not None and "env_noise" in meta:
            for e, state in enumerate(meta["env_noise"]):
                gen = None
                if state is not None:
                    gen = np.random.Generator(np.random.PCG64(0))  # its state replaced at once
                    gen.bit_generator.state = state
                self._env_noise[e] = gen
        if self._fields is not None:  # derived from the restored layouts
            self._set_fields(np.arange(self.num_envs))

    def _state_targets(self) -> list[tuple[str, np.ndarray]]:
        return ([(f"state.{name}", getattr(self.state, name)) for name in _STATE_FIELDS]
                + [(name, getattr(self, name)) for name in _RUN_ARRAYS])

    # ------------------------------------------------------------------------
    def _check_actions(self, actions: Any) -> np.ndarray:
        want = (self.num_envs, self.cfg.n_modules, 2)
        try:
            a = np.asarray(actions, dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise ValueError(f"Sim.step: actions must be a numeric array of shape {want}") from err
        if a.shape != want:
            raise ValueError(f"Sim.step: actions must have shape {want} (E, N, 2), got {a.shape}")
        finite = np.isfinite(a)
        if not finite.all():
            e, m, _ = np.argwhere(~finite)[0]
            raise NonFiniteActions(
                f"Sim.step: actions contain NaN or inf (first at env {e}, agent {self.agents[m]!r})"
            )
        return np.ascontiguousarray(a)
