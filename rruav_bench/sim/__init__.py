"""The batched R-UAV simulator (DESIGN §1-4): config, state, pure reward and
observation functions, seeded layouts and the stateful :class:`Sim`."""

from .config import SimConfig
from .formation import FORMATIONS, footprint_offsets, slot_offsets
from .layouts import TASKS, Layout, heldout_seeds, make_layout, task_config, task_spec, validation_seeds
from .metrics import agent_names, metric_names
from .observations import ObsLayout, observations
from .rewards import RewardTerms, reward_terms, rewards
from .simulator import NonFiniteActions, Sim
from .state import State
from .step import StepEvents, step

__all__ = [
    "FORMATIONS",
    "TASKS",
    "Layout",
    "NonFiniteActions",
    "ObsLayout",
    "RewardTerms",
    "Sim",
    "SimConfig",
    "State",
    "StepEvents",
    "agent_names",
    "footprint_offsets",
    "heldout_seeds",
    "make_layout",
    "metric_names",
    "observations",
    "reward_terms",
    "rewards",
    "slot_offsets",
    "step",
    "task_config",
    "task_spec",
    "validation_seeds",
]
