# DMADDPG: MADDPG with centralized critics on the env with the leader decision
# switch on (rruav_bench/algos/maddpg.py, registry entry `dmaddpg`).
# One file per method, one block per profile (rl-zoo style). Keys are
# MaddpgConfig fields plus `n_timesteps` (transitions, summed over envs), `sim`
# (SimConfig fields set on the task's model: the model the profile trains on)
# and `extends`. A block with `extends: P` is this file's block P with the
# block's own keys merged in (`extends: M:P`: block P of baselines/M.yaml): a key
# it names replaces P's, its `sim` merges into P's field by field, so a block
# names only what it changes (below: levers -> split -> split_dr -> assembled ->
# assembled_release). `assembled` and `assembled_release` were `apart` and
# `release` (G22 and G24 in docs/learning-log.md, "gate"); those names still read wherever a
# profile is named (PROFILE_ALIASES in rruav_bench/algos/profiles.py), but a
# block is named by its profile's name.
# "paper" marks a value of the paper (Table I, §III.B.3, §IV.B); every other
# value is ours.

smoke:            # seconds: checks the plumbing, not learning
  n_timesteps: 3000
  hidden: [32, 32]
  num_envs: 8
  batch_size: 64
  buffer_size: 10000
  learning_starts: 500

quick:            # about 6 minutes per run on one core of this 2-core machine (the suite runs 2 at once)
  n_timesteps: 200000
  hidden: [128, 128]
  actor_output: tanh          # ours: a linear output saturates (DESIGN §5)
  lr_actor: 0.001
  lr_critic: 0.001
  gamma: 0.97                 # paper
  tau: 0.01
  buffer_size: 1000000        # paper
  batch_size: 512
  num_envs: 32
  learning_starts: 20000
  train_freq: 1
  gradient_steps: 1
  noise_sigma: 0.1
  max_grad_norm: 10.0
  action_l2_docked: 0.02      # ours: keeps a docked aux's command where its critic is flat (docs/learning.md, "Actor-loss terms and returns")

paper:
  n_timesteps: 10000000       # paper: 40 000 episodes x 250 steps
  hidden: [256, 512, 256, 64] # paper: 4 hidden layers, ReLU
  actor_output: none          # paper: no output activation (the env clips); measured to saturate
  lr_actor: 0.01              # paper: Adam, 0.01
  lr_critic: 0.01             # paper
  gamma: 0.97                 # paper
  buffer_size: 1000000        # paper: 1e6 (about 2.2 GB for N=5)
  batch_size: 1256            # paper
  tau: 0.01                   # ours: not given
  noise_sigma: 0.1            # ours: not given
  num_envs: 32                # ours
  learning_starts: 20000      # ours: "until the buffer reaches a certain threshold"
  train_freq: 1               # ours: not given
  gradient_steps: 1           # ours
  max_grad_norm: 10.0         # ours: not given
  torch_threads: 0            # ours: all cores at paper sizes

levers:           # the learning work's setting on gate and paper (docs/learning.md, "The setting that learns"; bench/learning.py --profile levers)
  n_timesteps: 800000         # about 20 minutes on 2 cores (G10: 0.83 M transitions in 20 minutes)
  # MaddpgConfig defaults (128-128 tanh actors, lr 1e-3, batch 512, 32 envs) and:
  learning_starts: 20000
  gamma: 0.99
  n_step: 3
  actor_smoothing: 0.2
  action_l2_docked: 0.02
  action_smoothness: 0.02
  actor_average_tau: 0.001
  torch_threads: 2
  demo_episodes: 400          # the planner's demonstrations (BC + Q-filter): not the paper's method
  demo_bc: 1.0
  demo_pretrain_updates: 2000
  obs_sort_obstacles: true
  release_explore: 0.05
  shield_margin: 0.005        # the cylinder shield (rruav_bench/algos/shield.py): not the paper's method
  sim:                        # the model levers (docs/model.md 29-35), on the task's model
    goal_distance: geodesic
    aux_goal_weight: 1.0
    contact_penalty: 0.3
    contact_slide: true
    observe_path: true
    slot_distance: path_bound

split:            # levers plus the model levers of the split (G15 in docs/learning-log.md, "gate"; bench/learning.py --profile split)
  extends: levers
  n_timesteps: 2600000        # about 60 minutes on 2 cores (G15 at 60 minutes; the blocks that extend split: G16)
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
