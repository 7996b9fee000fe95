"""PettingZoo environments over the batched simulator (versioned modules)."""

from . import rruav_nav_v0

__all__ = ["rruav_nav_v0"]
