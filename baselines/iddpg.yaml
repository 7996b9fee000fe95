# IDDPG: Stable-Baselines3 DDPG, one policy shared by all agents, observations
# padded plus a one-hot agent id (rruav_bench/algos/iddpg.py, registry entry
# `iddpg`), on the env with the leader switch on. Keys are IddpgConfig fields
# plus `n_timesteps`, counted as SB3 counts them: one step of E envs with N
# agents is E x N timesteps (N times MADDPG's joint transitions). A block
# with `extends: P` is block P with its own keys merged in, its `sim` field by
# field (the format in baselines/dmaddpg.yaml's header): levers -> split ->
# split_dr -> assembled -> assembled_release below (the last two once `apart`
# and `release`, names that still read as aliases).
# "paper" marks a value of the paper; every other value is ours.

smoke:
  n_timesteps: 8000
  net_arch: [32, 32]
  num_envs: 4
  batch_size: 64
  buffer_size: 20000
  learning_starts: 1000
  device: cpu

quick:
  n_timesteps: 1000000        # 200k joint transitions x 5 agents, as MADDPG's quick (and as many updates)
  net_arch: [128, 128]
  learning_rate: 0.001
  gamma: 0.97                 # paper
  tau: 0.005
  buffer_size: 1000000        # paper
  batch_size: 512
  learning_starts: 100000
  train_freq: 1
  gradient_steps: 1
  noise_sigma: 0.1
  num_envs: 32
  route: direct
  device: cpu

paper:
  n_timesteps: 50000000       # paper: 40 000 episodes x 250 steps x 5 agents
  net_arch: [256, 512, 256, 64]  # paper (SB3's actor ends in tanh: the paper's linear output is not available here)
  learning_rate: 0.01         # paper
  gamma: 0.97                 # paper
  buffer_size: 1000000        # paper
  batch_size: 1256            # paper
  tau: 0.005                  # ours: not given
  noise_sigma: 0.1            # ours: not given
  learning_starts: 100000     # ours
  train_freq: 1               # ours
  gradient_steps: 1           # ours
  num_envs: 32                # ours
  route: direct               # ours: the SuperSuit route is equivalent and about 10-300x slower
  device: auto

levers:           # the learning work's levers for IDDPG: the same model, demonstrations and shield (docs/learning.md, "The setting that learns")
  n_timesteps: 4000000        # 800k joint transitions x 5 agents, as dmaddpg's levers
  net_arch: [128, 128]
  learning_rate: 0.001
  gamma: 0.99
  tau: 0.005
  buffer_size: 1000000
  batch_size: 512
  learning_starts: 100000
  train_freq: 1
  gradient_steps: 1
  noise_sigma: 0.1
  num_envs: 32
  route: direct               # the shield is refused on the SuperSuit route
  device: cpu
  demo_episodes: 400
  shield_margin: 0.005
  sim:                        # the model levers (docs/model.md 29-35), on the task's model
    goal_distance: geodesic
    aux_goal_weight: 1.0
    contact_penalty: 0.3
    contact_slide: true
    observe_path: true
    slot_distance: path_bound

split:            # levers plus the model levers of the split (G15 in docs/learning-log.md, "gate"; bench/learning.py --profile split)
  extends: levers
  n_timesteps: 13000000       # 2.6 M joint transitions x 5 agents, as dmaddpg's split (and the blocks that extend it)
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
