"""PettingZoo environments over the batched simulator (versioned modules)."""

from . import rruav_nav_v0, rruav_nav_v1

__all__ = ["rruav_nav_v0", "rruav_nav_v1"]
