"""PettingZoo environments over the batched simulator (versioned modules); the batched
TorchRL env is :mod:`rruav_bench.envs.torchrl_env` (imported on its own: it needs torchrl)."""

from . import rruav_nav_v0, rruav_nav_v1

__all__ = ["rruav_nav_v0", "rruav_nav_v1"]
