# The scripted planner (rruav_bench/algos/planner.py, registry entry `planner`):
# no learning, so no budget; the keys are PlannerConfig fields. All values are
# ours. The profiles are the same: a scripted method does not need a schedule.
# The blocks from `levers` on hold only a `sim` block, the model the learners of
# the same profile train on; a block with `extends: P` is block P with its own
# `sim` merged in field by field (the format in baselines/dmaddpg.yaml's header;
# `assembled` and `assembled_release` were `apart` and `release`, still aliases).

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

split:            # levers plus the model levers of the split (G15 in docs/learning-log.md, "gate"; bench/learning.py --profile split)
  extends: levers
  sim:                        # levers' model levers and these two (docs/model.md 36-37)
    lone_leader_speed_ratio: 0.35   # the load module alone at half the whole vehicle's speed (docs/model.md 37)
    start_assembled: 0.25       # a quarter of the training starts assembled (docs/model.md 36)

split_dr:         # split with the leader also paid for the team's assembly (G16 in docs/learning-log.md, "gate"; bench/learning.py --profile split_dr)
  extends: split
  sim:
    leader_dr_weight: 1.0       # the leader also pays λ1·dr, the team's assembly (docs/model.md 35)

assembled:        # split_dr with the "+" kept whole: half the training starts assembled, the team paid for every step apart and the whole "+" for a gap it does not fit (G22 in docs/learning-log.md, "gate", where it was `apart`, still its alias; bench/learning.py --profile assembled)
  extends: split_dr
  sim:                        # split_dr's model levers and these (docs/model.md 36, 38-40)
    start_assembled: 0.5        # half the training starts assembled (docs/model.md 36)
    gap_penalty: 0.1            # a docked module in a gap the "+" does not fit pays (docs/model.md 38)
    gap_penalty_scope: whole    # ... only in the whole "+" (docs/model.md 39)
    apart_penalty: 0.05         # every agent pays while the "+" is not whole (docs/model.md 40)

assembled_release: # assembled with the gap penalty of the whole "+" at 0.3: the "+" releases before its front arm enters a gap it does not fit (G24 in docs/learning-log.md, "gate", where it was `release`, still its alias; bench/learning.py --profile assembled_release)
  extends: assembled
  sim:
    gap_penalty: 0.3            # assembled's 0.1 at 0.3 (docs/model.md 38)
