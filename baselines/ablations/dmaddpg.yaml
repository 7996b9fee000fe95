# DMADDPG ablations on policies that learned (issue 39): each cell is one change from
# the default, the setting of the `quick` comparison (docs/learning.md, "The setting
# that learns"). `rruav-bench ablate --profile quick` runs this file, `rruav-bench
# sweep FILE --profile P` any file of this form; `--estimate` prints the training time
# still to do on this machine.
#
#   name      results go to results/<name>-<profile>/<task>/<cell>/seed_<n>/
#   method    a learning method of the registry (its baselines/<method>.yaml
#             profile gives every hyper-parameter a cell does not override)
#   tasks     tasks of rruav_bench.sim.TASKS
#   profiles  per profile: the fields of rruav_bench.suite.ablation.SweepProfile:
#             seeds, eval_episodes, trajectory_episodes, eval_num_envs,
#             validation_episodes, validation_every, checkpoint_every, and the
#             budget: n_timesteps (every task) or budgets (one per task, in the
#             order of `tasks`); method_profiles: the block of
#             baselines/<method>.yaml each task's cells start from (one per task;
#             default: the block of the profile's own name); reuse: a profile of
#             baselines/suite.yaml whose runs are the cells they equal, field for
#             field and budget included (then that run is the cell: nothing is
#             trained twice; cells.json says where each cell's runs are);
#             target_success, target_split_rejoin: the default cell's learning
#             targets, one per task (0: none), which summary.md checks on each seed
#   groups    group name -> list of cells. A cell is
#               {name: N, base: corrected|literal, sim: {SimConfig fields},
#                method: {method fields}, tasks: [a subset of the file's tasks]}
#             or a grid {grid: {field: [values], ...}, sim: {...}, method: {...}}:
#             one cell per combination, named field_value-field_value. Grid
#             fields may be SimConfig or method fields. The first cell is the
#             default the others are compared with.
name: ablate-learned
method: dmaddpg
tasks: [gate, paper]

profiles:
  smoke:                 # seconds per cell: checks the plumbing (the methods' smoke blocks, no levers)
    seeds: [0]
    n_timesteps: 1000
    eval_episodes: 2
    trajectory_episodes: 0
    checkpoint_every: 1000
  quick:                 # the comparison's setting; the budgets from its held-out learning curves
    seeds: [0, 1, 2]
    method_profiles: [assembled_release, assembled]   # as baselines/suite.yaml's quick
    # gate: 2.08 M transitions, the first validation point from which the default
    # meets the targets (success >= 0.80, split-and-rejoin >= 0.70 of the successes)
    # at every later point on each of seeds 0-2 of results/quick (validation.csv, 50
    # validation layouts: 0.90 / 0.90 / 0.92 and 0.93 / 0.84 / 0.83 there; 1.69 M met
    # them once, and 1.82 M missed on seed 1). paper: 2.6 M, the comparison's budget,
    # by the same rule (success >= 0.70): seed 1's curve drops to 0.56 at 2.47 M, so
    # no earlier point holds on each seed; 0.77 / 0.80 / 0.77 on the 100 test layouts
    # (results/quick; the table in docs/ablations.md).
    budgets: [2080000, 2600000]
    target_success: [0.80, 0.70]        # the budgets' rule: the default meets these on each seed,
    target_split_rejoin: [0.70, 0.0]    # on the 100 test layouts (issue 39; split and rejoin: of the successes)
    reuse: quick         # paper: the default is quick's dmaddpg runs, switch_off its maddpg runs
    eval_episodes: 100   # every evaluation field as quick's (reuse needs the whole configuration equal)
    trajectory_episodes: 2
    validation_episodes: 50
    validation_every: 130000
    checkpoint_every: 200000
    torch_threads: 1     # two one-thread runs at once (--jobs 2) finish the grid 1.38x sooner here, with the same numbers (docs/ablations.md, "How the grid runs")
  paper:                 # the paper's schedule on the same setting: 10 M transitions, 5 seeds (a GPU or a cluster)
    seeds: [0, 1, 2, 3, 4]
    method_profiles: [assembled_release, assembled]
    budgets: [10000000, 10000000]
    eval_episodes: 100
    trajectory_episodes: 3
    validation_episodes: 50
    validation_every: 500000
    checkpoint_every: 500000

groups:
  mechanism:             # the paper's leader mechanism
    - {name: default}
    - {name: switch_off, sim: {leader_switch: false}}          # vanilla MADDPG's model
    - {name: rule_cosine, sim: {switch_rule: cosine}}          # the switch as printed (eq. 6)
    - grid: {k: [0.5, 0.97]}                                   # the similarity threshold (default 0.9)
  terms:                 # the paper's reward terms (eqs. 7-8)
    - {name: no_dr, sim: {w_dr: 0.0, leader_dr_weight: 0.0}}   # dr for every agent: the aux's term and the leader's share of it (the leader_dr_weight lever)
    - {name: no_pr, sim: {w_pr: 0.0}}                          # the pseudo-collision term
    - {name: no_or, sim: {w_or_aux: 0.0, w_or_leader: 0.0}}    # the obstacle terms of the aux and the leader (the contact_penalty lever stays)
  lambda:                # §III.B.2's trade-off, one at a time (the paper's values: 0.1, 0.4, 0.7)
    - {name: lambda1_0.3, sim: {lambda1: 0.3}}
    - {name: lambda3_2.0, sim: {lambda3: 2.0}}
  additions:             # the project's own additions, each removed alone
    - {name: no_demos, method: {demo_episodes: 0, demo_bc: 0.0, demo_pretrain_updates: 0}}
    - {name: no_shield, method: {shield_margin: null}}
    - {name: no_geodesic, sim: {goal_distance: euclidean}}
    - {name: no_team_goal, sim: {aux_goal_weight: 0.0}}
    - {name: no_contact_penalty, sim: {contact_penalty: 0.0}}
    - {name: no_contact_slide, sim: {contact_slide: false}}
    - {name: no_observe_path, sim: {observe_path: false}}
    - {name: no_slot_path_bound, sim: {slot_distance: euclidean}}
    - {name: no_leader_dr, sim: {leader_dr_weight: 0.0}}
    - {name: no_lone_speed, sim: {lone_leader_speed_ratio: null}}
    - {name: no_start_assembled, sim: {start_assembled: 0.0}}
    - {name: no_gap_penalty, sim: {gap_penalty: 0.0}}
    - {name: gap_scope_docked, sim: {gap_penalty_scope: docked}}
    - {name: no_apart_penalty, sim: {apart_penalty: 0.0}}
    - {name: switch_off_no_demos, sim: {leader_switch: false}, method: {demo_episodes: 0, demo_bc: 0.0, demo_pretrain_updates: 0}}
  shield:                # paper: λ without the shield, which removes the crash the λ1 sentence is about (no_shield above is the default's)
    - {name: lambda1_0.3-no_shield, sim: {lambda1: 0.3}, method: {shield_margin: null}, tasks: [paper]}
    - {name: lambda3_2.0-no_shield, sim: {lambda3: 2.0}, method: {shield_margin: null}, tasks: [paper]}
