"""The one registry of methods (DESIGN §5) and their hyper-parameter profiles.

The CLI, the runner and the tests iterate :data:`METHODS`; a method's
hyper-parameters come from ``baselines/<method>.yaml`` (one block per
profile, rl-zoo style; a block's ``sim`` mapping holds the model levers the
profile trains with; a block may extend another, :mod:`rruav_bench.algos.profiles`).
DMADDPG and vanilla MADDPG are one learner with two entries: the env's leader
switch on or off (:attr:`MethodSpec.sim_overrides`, applied last), so
``baselines/maddpg.yaml`` extends ``dmaddpg.yaml`` block by block.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rruav_bench.algos.base import MethodConfig
from rruav_bench.algos.profiles import (
    EXTENDS_KEY,
    PROFILE_ALIASES,
    PROFILES,
    canonical_profile,
    profile_block,
    read_yaml,
)
from rruav_bench.sim import SimConfig, task_config

#: where the hyper-parameter files live (the repository's ``baselines/``)
BASELINES_DIR = Path(__file__).resolve().parents[2] / "baselines"
#: the key of a profile that is not a hyper-parameter: the training budget
BUDGET_KEY = "n_timesteps"
#: the key of a profile that holds ``SimConfig`` overrides (the model levers it trains with)
SIM_KEY = "sim"


@dataclass(frozen=True)
class MethodSpec:
    """One method: its config class, how the env is set for it, how to build it.

    Attributes:
        name: registry key.
        description: one line.
        config: its :class:`MethodConfig` subclass.
        sim_overrides: ``SimConfig`` fields the method fixes (``leader_switch``).
        factory: ``(config, sim_cfg, task, seed) -> model`` with ``predict`` (and
            ``learn`` / ``save`` / ``load`` when the method learns).
        loader: ``(path, task, sim_cfg, resume=False) -> model`` rebuilding a saved
            model (``resume``: from a training checkpoint, ready to go on
            learning); ``None`` for a method that does not learn.
        policy_loader: ``(path, task, sim_cfg) -> model`` rebuilding a kept policy
            (``save_policy``: the actors alone; it acts, it cannot train).
    """

    name: str
    description: str
    config: type[MethodConfig]
    sim_overrides: Mapping[str, Any]
    factory: Callable[[Any, SimConfig, str, int], Any] = field(repr=False)
    loader: Callable[..., Any] | None = field(default=None, repr=False)
    policy_loader: Callable[..., Any] | None = field(default=None, repr=False)

    @property
    def learns(self) -> bool:
        return self.config.learns

    def sim_config(self, task: str, base: SimConfig | None = None, **overrides: Any) -> SimConfig:
        """The task's SimConfig with this method's fixed fields applied last."""
        return task_config(task, base=base, **{**overrides, **self.sim_overrides})


def _maddpg(cfg, sim_cfg, task, seed):
    from rruav_bench.algos.maddpg import Maddpg

    return Maddpg(cfg, sim_cfg, task, seed=seed)


def _iddpg(cfg, sim_cfg, task, seed):
    from rruav_bench.algos.iddpg import Iddpg

    return Iddpg(dataclasses.replace(cfg, seed=seed), sim_cfg, task)


def _load_maddpg(path, task, sim_cfg, resume=False):
    from rruav_bench.algos.maddpg import Maddpg

    return (Maddpg.load_checkpoint if resume else Maddpg.load)(path, task=task, sim_cfg=sim_cfg)


def _load_iddpg(path, task, sim_cfg, resume=False):
    from rruav_bench.algos.iddpg import Iddpg

    return (Iddpg.load_checkpoint if resume else Iddpg.load)(path, task=task, sim_cfg=sim_cfg)


def _maddpg_policy(path, task, sim_cfg):
    from rruav_bench.algos.maddpg import Maddpg

    return Maddpg.load_policy(path, task=task, sim_cfg=sim_cfg)


def _iddpg_policy(path, task, sim_cfg):
    from rruav_bench.algos.iddpg import Iddpg

    return Iddpg.load_policy(path, task=task, sim_cfg=sim_cfg)


def _planner(cfg, sim_cfg, task, seed):
    from rruav_bench.algos.planner import Planner
    from rruav_bench.sim import task_spec

    return Planner(sim_cfg, task_spec(task).n_obstacles, **cfg.to_dict())


def _specs() -> dict[str, MethodSpec]:
    from rruav_bench.algos.iddpg import IddpgConfig
    from rruav_bench.algos.maddpg import MaddpgConfig
    from rruav_bench.algos.planner import PlannerConfig

    return {
        "dmaddpg": MethodSpec("dmaddpg", "MADDPG, centralized critics, leader switch on (the paper)",
                              MaddpgConfig, {"leader_switch": True}, _maddpg, _load_maddpg, _maddpg_policy),
        "maddpg": MethodSpec("maddpg", "the same learner with the switch off: mean command + disturbance",
                             MaddpgConfig, {"leader_switch": False}, _maddpg, _load_maddpg, _maddpg_policy),
        "iddpg": MethodSpec("iddpg", "Stable-Baselines3 DDPG, one policy shared by all agents",
                            IddpgConfig, {"leader_switch": True}, _iddpg, _load_iddpg, _iddpg_policy),
        "planner": MethodSpec("planner", "scripted: Hungarian slots, grid paths, split and rejoin",
                              PlannerConfig, {"leader_switch": True}, _planner),
    }


METHODS: dict[str, MethodSpec] = _specs()


def get_method(name: str) -> MethodSpec:
    """The registry entry of ``name``; a clear error listing the methods otherwise."""
    try:
        return METHODS[name]
    except KeyError:
        raise ValueError(f"unknown method {name!r}; allowed: {', '.join(METHODS)}") from None


def _profile_values(method: str, profile: str, baselines: Path) -> tuple[dict[str, Any], Path, str]:
    """The mapping of a method's profile (its ``extends`` resolved), its file and the
    profile's name (an alias's profile)."""
    get_method(method)
    profile = canonical_profile(profile)
    return *profile_block(baselines, method, profile, METHODS), profile


def load_profile(method: str, profile: str, overrides: Mapping[str, Any] | None = None,
                 baselines: Path = BASELINES_DIR) -> tuple[MethodConfig, int]:
    """``(config, n_timesteps)`` of a method's profile, with ``overrides`` applied
    (the profile's ``sim`` block is :func:`profile_sim`'s)."""
    spec = get_method(method)
    values, path, profile = _profile_values(method, profile, baselines)
    values.pop(SIM_KEY, None)
    values.update(overrides or {})
    budget = values.pop(BUDGET_KEY, 0)
    if isinstance(budget, bool) or not isinstance(budget, int) or budget < 0:
        raise ValueError(f"{path}[{profile}].{BUDGET_KEY}: expected an integer >= 0, got {budget!r}")
    if spec.learns and budget == 0:
        raise ValueError(f"{path}[{profile}]: a learning method needs {BUDGET_KEY} > 0")
    return spec.config.from_dict(values, where=f"{path.name}[{profile}]"), budget


def profile_sim(method: str, profile: str, baselines: Path = BASELINES_DIR) -> dict[str, Any]:
    """The ``SimConfig`` overrides of a method's profile (its ``sim`` block; ``{}``
    without one): applied to the task's model under the method's fixed fields
    (``leader_switch``). A key that is not a ``SimConfig`` field, or a value out of
    its range, is an error naming the file and the field."""
    values, path, profile = _profile_values(method, profile, baselines)
    sim = values.get(SIM_KEY) or {}
    if not isinstance(sim, dict):
        raise ValueError(f"{path}[{profile}].{SIM_KEY}: expected a mapping of SimConfig fields, "
                         f"got {type(sim).__name__}")
    try:
        SimConfig().replace(**sim)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{path}[{profile}].{SIM_KEY}: {err}") from None
    return dict(sim)


def build(method: str, task: str, profile: str, seed: int = 0,
          overrides: Mapping[str, Any] | None = None,
          sim_overrides: Mapping[str, Any] | None = None,
          sim_base: SimConfig | None = None) -> tuple[Any, SimConfig, int]:
    """``(model, sim_cfg, n_timesteps)`` for a method on a task (the model: the
    task's, the profile's ``sim`` block, then ``sim_overrides``)."""
    spec = get_method(method)
    cfg, budget = load_profile(method, profile, overrides)
    levers = {**profile_sim(method, profile), **(sim_overrides or {})}
    sim_cfg = spec.sim_config(task, base=sim_base, **levers)
    return spec.factory(cfg, sim_cfg, task, seed), sim_cfg, budget


__all__ = ["BASELINES_DIR", "BUDGET_KEY", "EXTENDS_KEY", "METHODS", "PROFILES", "PROFILE_ALIASES",
           "SIM_KEY", "MethodSpec", "build", "canonical_profile", "get_method", "load_profile",
           "profile_sim", "read_yaml"]
