"""`rruav_nav_v1`: `rruav_nav_v0` with ``infos`` that stock pipelines read.

The same task, spaces, observations and rewards as :mod:`rruav_nav_v0`; only the
``infos`` contract changes (PettingZoo's versioning: a changed contract is a new
version, and v0 keeps working). In v0 the end of an episode puts its metrics under
``infos[agent]["episode"]``, a key SB3's ``Monitor`` and Gymnasium's
``RecordEpisodeStatistics`` reserve for ``{"r", "l", "t"}`` (stock SuperSuit → SB3
then fails with ``KeyError: 'r'``), and the nested dict appears at that step only
(TorchRL's ``PettingZooWrapper`` builds its info spec from the reset's keys and
fails with ``Could not infer dtype of dict``).

In v1 every agent's ``infos``, at the reset and at every step, is the same flat
mapping of numbers, :data:`INFO_KEYS`:

- ``layout_seed``: the seed of the episode's layout (int);
- ``t``: steps taken in the episode (int, 0 at the reset);
- ``obstacle_contact``, ``module_contact``: 1 when a module touched a cylinder or
  two modules not docked together overlapped at this step, else 0 (the
  collision counts of the metrics, step by step).

The metrics of an episode (:func:`rruav_bench.sim.metric_names`: success,
formation ratio, splits, ...) are in :attr:`RruavNavEnv.episode_metrics` once it
has ended, until the next reset.
"""

from __future__ import annotations

from typing import Any, ClassVar

from . import rruav_nav_v0

__all__ = ["INFO_KEYS", "RruavNavEnv", "parallel_env", "raw_env"]

#: the keys of every agent's ``infos`` at a reset and at every step (all numbers)
INFO_KEYS: tuple[str, ...] = ("layout_seed", "t", "obstacle_contact", "module_contact")


class RruavNavEnv(rruav_nav_v0.RruavNavEnv):
    """The v0 env (arguments as :class:`rruav_nav_v0.RruavNavEnv`) with flat,
    fixed ``infos`` (:data:`INFO_KEYS`) and the episode's metrics in
    :attr:`episode_metrics`."""

    metadata: ClassVar[dict[str, Any]] = {**rruav_nav_v0.RruavNavEnv.metadata, "name": "rruav_nav_v1"}

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        #: the metrics of the episode that ended last, ``None`` until it has ended
        self.episode_metrics: dict[str, float] | None = None

    def _reset_infos(self, info: dict[str, Any]) -> dict[str, dict]:
        self.episode_metrics = None
        return self._infos(0, 0, 0)

    def _step_infos(self, info: dict[str, Any]) -> dict[str, dict]:
        if len(info["done_envs"]):
            self.episode_metrics = {k: float(v[0]) for k, v in info["metrics"].items()}
        return self._infos(int(self.sim.state.t[0]), int(info["obstacle_contact"][0]),
                           int(info["module_contact"][0]))

    def _infos(self, t: int, obstacle: int, module: int) -> dict[str, dict]:
        values = (int(self.sim.layout_seed[0]), t, obstacle, module)
        return {a: dict(zip(INFO_KEYS, values, strict=True)) for a in self.agents}


def parallel_env(task: str = "paper", render_mode: str | None = None, **overrides: Any) -> RruavNavEnv:
    """The parallel env (see :class:`RruavNavEnv`)."""
    return RruavNavEnv(task=task, render_mode=render_mode, **overrides)


def raw_env(task: str = "paper", render_mode: str | None = None, **overrides: Any):
    """The AEC form, through PettingZoo's standard conversion."""
    from pettingzoo.utils.conversions import parallel_to_aec

    return parallel_to_aec(parallel_env(task, render_mode, **overrides))


env = raw_env
