# The first DMADDPG ablation grid (issue 5), at 60 k transitions per run, where no cell
# learns the task (results/archive/ablate-quick). `rruav-bench sweep
# baselines/ablations/dmaddpg_60k.yaml --profile quick` reruns it; `rruav-bench ablate`
# runs the grid on policies that learned, baselines/ablations/dmaddpg.yaml.
#
# Each cell is the same learner and env with a
# configuration override (the format: baselines/ablations/dmaddpg.yaml's header).
#
#   name      results go to results/<name>-<profile>/<task>/<cell>/seed_<n>/
#   method    a learning method of the registry (its baselines/<method>.yaml
#             profile gives every hyper-parameter a cell does not override)
#   tasks     tasks of rruav_bench.sim.TASKS
#   profiles  per profile: seeds, n_timesteps (default: the method's profile),
#             eval_episodes, trajectory_episodes, checkpoint_every, eval_num_envs
#   groups    group name -> list of cells. A cell is
#               {name: N, base: corrected|literal, sim: {SimConfig fields}, method: {method fields}}
#             or a grid {grid: {field: [values], ...}, sim: {...}, method: {...}}:
#             one cell per combination, named field_value-field_value. Grid
#             fields may be SimConfig or method fields.
name: ablate
method: dmaddpg
tasks: [gate]

profiles:
  smoke:                 # seconds per cell: checks the plumbing
    seeds: [0]
    n_timesteps: 1000
    eval_episodes: 2
    trajectory_episodes: 0
    checkpoint_every: 1000
  quick:                 # about 2 minutes per run on one core of this 2-core machine
    seeds: [0, 1]
    n_timesteps: 60000
    eval_episodes: 50
    trajectory_episodes: 0
    checkpoint_every: 30000
  paper:                 # the method's paper budget (10M transitions per run)
    seeds: [0, 1, 2, 3, 4]
    eval_episodes: 100
    trajectory_episodes: 1
    checkpoint_every: 500000

groups:
  model:                 # DESIGN §1: the literal model, and each of the eight corrections reverted alone
    - {name: corrected}
    - {name: literal, base: literal}
    - {name: revert_dr_assignment, sim: {dr_mode: min}}
    - {name: revert_switch_distance, sim: {switch_rule: cosine}}
    - {name: revert_leader_speed, sim: {leader_speed_ratio: 1.0}}
    - {name: revert_leader_pays, sim: {leader_pays_combination: false}}
    - {name: revert_hard_obstacles, sim: {hard_obstacles: false}}
    - {name: revert_pr_cancel, sim: {pr_cancel: near_leader}}
    - {name: revert_dock_tolerance, sim: {dock_tolerance: 0.02}}
    - {name: revert_hysteresis, sim: {release_threshold: null}}
  switch:                # the leader decision switch (on, distance rule = corrected)
    - {name: switch_off, sim: {leader_switch: false}}
    - {name: rule_cosine, sim: {switch_rule: cosine}}
  terms:                 # each reward term removed in turn
    - {name: no_dr, sim: {w_dr: 0.0}}
    - {name: no_pr, sim: {w_pr: 0.0}}
    - {name: no_or_aux, sim: {w_or_aux: 0.0}}
    - {name: no_or_leader, sim: {w_or_leader: 0.0}}
  lambda:                # the paper's trade-off (§III.B.2), lambda2 = 0.4
    - grid: {lambda1: [0.03, 0.1, 0.3], lambda3: [0.2, 0.7, 2.0]}
      sim: {lambda2: 0.4}
  k:                     # the similarity threshold of the switch
    - grid: {k: [0.0, 0.5, 0.8, 0.9, 0.97]}
  levers:                # the learning work's model levers (docs/model.md 29-40) at the `assembled_release` profile's values (was `release`): all on, and each reverted to its paper value
    - {name: levers_on, sim: &assembled_release {goal_distance: geodesic, aux_goal_weight: 1.0, contact_penalty: 0.3, contact_slide: true, observe_path: true, slot_distance: path_bound, leader_dr_weight: 1.0, lone_leader_speed_ratio: 0.35, start_assembled: 0.5, gap_penalty: 0.3, gap_penalty_scope: whole, apart_penalty: 0.05}}
    - {name: revert_geodesic, sim: {<<: *assembled_release, goal_distance: euclidean}}
    - {name: revert_team_goal, sim: {<<: *assembled_release, aux_goal_weight: 0.0}}
    - {name: revert_contact_penalty, sim: {<<: *assembled_release, contact_penalty: 0.0}}
    - {name: revert_contact_slide, sim: {<<: *assembled_release, contact_slide: false}}
    - {name: revert_observe_path, sim: {<<: *assembled_release, observe_path: false}}
    - {name: revert_slot_distance, sim: {<<: *assembled_release, slot_distance: euclidean}}
    - {name: revert_leader_dr, sim: {<<: *assembled_release, leader_dr_weight: 0.0}}
    - {name: revert_lone_speed, sim: {<<: *assembled_release, lone_leader_speed_ratio: null}}
    - {name: revert_start_assembled, sim: {<<: *assembled_release, start_assembled: 0.0}}
    - {name: revert_gap_penalty, sim: {<<: *assembled_release, gap_penalty: 0.0}}
    - {name: revert_gap_scope, sim: {<<: *assembled_release, gap_penalty_scope: docked}}
    - {name: revert_apart_penalty, sim: {<<: *assembled_release, apart_penalty: 0.0}}
