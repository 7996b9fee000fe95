"""rruav-bench: multi-agent RL on reconfigurable UAVs (DMADDPG and baselines)."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("rruav-bench")
except PackageNotFoundError:  # running from a source tree without installing
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
