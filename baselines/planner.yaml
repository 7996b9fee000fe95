# The scripted planner (rruav_bench/algos/planner.py, registry entry `planner`):
# no learning, so no budget; the keys are PlannerConfig fields. All values are
# ours. The profiles are the same: a scripted method does not need a schedule.

smoke: {}
quick: {}
paper: {}
