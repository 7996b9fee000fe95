"""The R-UAV tasks as a BenchMARL task family.

BenchMARL (on TorchRL) runs its algorithms on any ``Task`` enum whose members
build a TorchRL env; VMAS's tasks are such a family. :class:`RruavTask` is ours:
one member per task of :data:`~rruav_bench.sim.layouts.TASKS` (``RruavTask.GATE``,
...), each building the batched :class:`~rruav_bench.envs.torchrl_env.RruavTorchEnv`
with BenchMARL's ``num_envs``, seed and device, the agents in the groups
``leader`` and ``aux``::

    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models import MlpConfig
    from rruav_bench.envs.benchmarl_task import RruavTask

    Experiment(task=RruavTask.OPEN.get_from_yaml(), algorithm_config=MappoConfig.get_from_yaml(),
               model_config=MlpConfig.get_from_yaml(), critic_model_config=MlpConfig.get_from_yaml(),
               seed=0, config=ExperimentConfig.get_from_yaml()).run()

A task's configuration (:class:`RruavTaskConfig`) is read from its YAML file in
``rruav_bench/envs/benchmarl_conf/rruav/`` (``get_from_yaml()``), from another
file (``get_from_yaml(path)``) or given as a dict (``get_task(config={...})``);
unknown keys are refused, and ``sim`` holds :class:`~rruav_bench.sim.SimConfig`
overrides (checked by it). Actions are continuous only (the simulator's
commands); there is no global state (each group's critic sees its group, as on
VMAS) and no rendering. Needs the ``benchmarl`` extra
(``pip install -e ".[benchmarl]"``).

The task's metrics reach BenchMARL's loggers as VMAS's do: each group's
``info`` (declared by :meth:`RruavClass.info_spec`) holds the simulator's
episode metrics (success, reached, obstacle_collisions, formation_ratio, splits,
...; every column of :func:`~rruav_bench.sim.metrics.metric_names`) on the step
an episode ends and 0 on the others (:mod:`~rruav_bench.envs.torchrl_env`).
BenchMARL 1.5 logs ``collection/<group>/info/<key>`` as the mean of the info
over *every* step of the collected batch, which for episode-end values would be
the episodes' mean times the fraction of steps that end one; so
:meth:`RruavClass.log_info`, which BenchMARL applies after it, logs under the
same keys the mean over the episodes that ended in the batch (the same value in
both groups: the team's). NaN values are left out of a mean (``time_to_goal``
is the mean over the episodes that reached the goal, as in the suite's
summaries), and a key is NaN where no episode ended (or, for
``time_to_goal``, none reached). BenchMARL logs no info of its evaluation
episodes; :class:`RruavEvalMetrics`, a BenchMARL callback, logs
``eval/<group>/info/<key>``, the same means over them::

    Experiment(..., callbacks=[RruavEvalMetrics()]).run()
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import torch
import yaml
from benchmarl.environments.common import Task, TaskClass
from benchmarl.experiment import Callback
from tensordict import TensorDictBase
from torchrl.data import Composite
from torchrl.envs import EnvBase

from rruav_bench.envs.torchrl_env import GROUPS, RruavTorchEnv
from rruav_bench.sim.layouts import task_config

__all__ = ["CONFIG_DIR", "RruavClass", "RruavEvalMetrics", "RruavTask", "RruavTaskConfig",
           "finished_episode_means"]

CONFIG_DIR = Path(__file__).parent / "benchmarl_conf" / "rruav"
"""Where each task's default YAML configuration lies (``<task>.yaml``)."""


@dataclasses.dataclass(frozen=True)
class RruavTaskConfig:
    """A BenchMARL R-UAV task's configuration."""

    max_steps: int = 250
    """Episode length in steps (the simulator's ``max_steps``; BenchMARL's evaluation rollout length)."""
    sim: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    """Further :class:`~rruav_bench.sim.SimConfig` overrides of the task's model, e.g.
    ``{goal_distance: geodesic}``."""

    @classmethod
    def from_dict(cls, data: Mapping[str, Any] | None) -> RruavTaskConfig:
        """The configuration in ``data``, refusing unknown keys and a ``sim`` that is no mapping."""
        data = dict(data or {})
        allowed = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(data) - set(allowed))
        if unknown:
            raise ValueError(f"RruavTaskConfig: unknown key(s) {', '.join(unknown)}; "
                             f"allowed: {', '.join(allowed)}")
        if not isinstance(data.get("sim", {}), Mapping):
            raise ValueError(f"RruavTaskConfig.sim: a mapping of SimConfig fields, got {data['sim']!r}")
        return cls(**data)


class RruavClass(TaskClass):
    """One R-UAV task for BenchMARL: builds :class:`RruavTorchEnv` from :attr:`config`."""

    def __init__(self, name: str, config: Mapping[str, Any] | None) -> None:
        checked = RruavTaskConfig.from_dict(config)
        super().__init__(name, dataclasses.asdict(checked))
        self.task = name.lower()
        self.sim_config = task_config(self.task, max_steps=checked.max_steps, **dict(checked.sim))

    def get_env_fun(self, num_envs: int, continuous_actions: bool, seed: int | None,
                    device: Any) -> Callable[[], EnvBase]:
        if not continuous_actions:
            raise ValueError("RruavTask: continuous_actions must be True "
                             "(the modules' commands are continuous)")
        cfg, task, seed = self.sim_config, self.task, 0 if seed is None else seed
        return lambda: RruavTorchEnv(task, num_envs=num_envs, cfg=cfg, seed=seed, device=device)

    def supports_continuous_actions(self) -> bool:
        return True

    def supports_discrete_actions(self) -> bool:
        return False

    def has_render(self, env: EnvBase) -> bool:
        return False

    def max_steps(self, env: EnvBase) -> int:
        return self.sim_config.max_steps

    def group_map(self, env: EnvBase) -> dict[str, list[str]]:
        agents = list(env.sim.agents)
        return {"leader": agents[:1], "aux": agents[1:]}

    def observation_spec(self, env: EnvBase) -> Composite:
        spec = env.full_observation_spec_unbatched.clone()
        return Composite({g: Composite(observation=spec[g, "observation"], shape=spec[g].shape)
                          for g in GROUPS})

    def info_spec(self, env: EnvBase) -> Composite | None:
        """Each group's ``info``: the episode metrics, one entry per column (see the module's docstring)."""
        spec = env.full_observation_spec_unbatched.clone()
        return Composite({g: Composite(info=spec[g, "info"], shape=spec[g].shape) for g in GROUPS})

    @staticmethod
    def log_info(batch: TensorDictBase) -> dict[str, float]:
        """``collection/<group>/info/<key>``: the means over the episodes that ended in ``batch``,
        replacing BenchMARL's means over all its steps."""
        return finished_episode_means([batch], "collection")

    def state_spec(self, env: EnvBase) -> Composite | None:
        return None

    def action_spec(self, env: EnvBase) -> Composite:
        return env.full_action_spec_unbatched

    def action_mask_spec(self, env: EnvBase) -> Composite | None:
        return None

    @staticmethod
    def env_name() -> str:
        return "rruav"


class RruavTask(Task):
    """The R-UAV tasks for BenchMARL, one per :data:`~rruav_bench.sim.layouts.TASKS` entry."""

    PAPER = None
    GATE = None
    OPEN = None
    FOREST = None
    LAB = None

    @staticmethod
    def associated_class() -> type[TaskClass]:
        return RruavClass

    def get_from_yaml(self, path: str | None = None) -> TaskClass:
        """The task with the configuration in ``path`` (default: its file in :data:`CONFIG_DIR`)."""
        file = Path(path) if path is not None else CONFIG_DIR / f"{self.name.lower()}.yaml"
        with open(file) as f:
            return self.get_task(config=yaml.safe_load(f) or {})


def finished_episode_means(rollouts: Iterable[TensorDictBase], prefix: str) -> dict[str, float]:
    """``{prefix}/<group>/info/<key>``: the mean of each group's info entry over the steps of
    ``rollouts`` that end an episode (``("next", "done")``), over the group's agents and then the
    episodes, NaN left out; NaN where none is left. Empty for rollouts without info."""
    values: dict[tuple[str, str], list[torch.Tensor]] = {}
    for td in rollouts:
        done = td.get(("next", "done")).squeeze(-1)
        for g in GROUPS:
            info = td.get(("next", g, "info"), None)
            for key, value in ({} if info is None else info.items()):
                values.setdefault((g, key), []).append(value[done].to(torch.float64).mean(-1))
    return {f"{prefix}/{g}/info/{key}": torch.cat(v).nanmean().item() for (g, key), v in values.items()}


class RruavEvalMetrics(Callback):
    """A BenchMARL callback logging ``eval/<group>/info/<key>``: the means of the episode metrics
    over each evaluation's episodes (:func:`finished_episode_means`), at the evaluation's step."""

    def on_evaluation_end(self, rollouts: list[TensorDictBase]) -> None:
        # BenchMARL has cut each rollout at its first done: one episode each
        exp = self.experiment
        exp.logger.log(finished_episode_means(rollouts, "eval"), step=exp.n_iters_performed)
