# The scripted planner (rruav_bench/algos/planner.py, registry entry `planner`):
# no learning, so no budget; the keys are PlannerConfig fields. All values are
# ours. The profiles are the same: a scripted method does not need a schedule.

smoke: {}
quick: {}
paper: {}

levers:           # the same planner on the levers' model (its rewards and observation columns)
  sim:                        # the model levers (docs/model.md 29-35), on the task's model
    goal_distance: geodesic
    aux_goal_weight: 1.0
    contact_penalty: 0.3
    contact_slide: true
    observe_path: true
    slot_distance: path_bound
