# The comparison suite (`rruav-bench reproduce --profile P`): which runs a
# profile holds and how each is evaluated. The methods' own hyper-parameters
# and training budgets are in baselines/<method>.yaml under the same profile
# name, or under the block `method_profiles` names for each task. Keys are the
# fields of rruav_bench.suite.runner.SuiteProfile. A profile's old name (`apart`,
# `release`: PROFILE_ALIASES in rruav_bench/algos/profiles.py) still reads, here
# and on the command line; a run's config.json records the suite profile, not
# the method blocks it resolved.

smoke:            # the plumbing end to end in a few minutes on 2 cores (not learning)
  tasks: [gate]
  methods: [dmaddpg, maddpg, iddpg, planner]
  seeds: [0]
  eval_episodes: 4
  trajectory_episodes: 1
  validation_episodes: 2      # the held-out learning curve's layouts (validation.csv)
  validation_every: 1000      # joint transitions between two of its points
  checkpoint_every: 2000

quick:            # four methods x 5 seeds on gate and paper at the learning work's settings (docs/learning.md, "The setting that learns"): hours on 2 cores, see `--estimate`
  tasks: [gate, paper]
  method_profiles: [assembled_release, assembled]   # baselines/<method>.yaml's block per task: gate trains with `assembled_release` (was `release`), paper with `assembled` (was `apart`)
  methods: [dmaddpg, maddpg, iddpg, planner]
  seeds: [0, 1, 2, 3, 4]  # 5 seeds (3 until results/archive/quick-3seeds); the planner's are one replicate
  eval_episodes: 100
  trajectory_episodes: 2
  validation_episodes: 50     # the held-out learning curve: 50 validation layouts (none a test layout) ...
  validation_every: 130000    # ... every 130 k joint transitions, 21 points over the 2.6 M of a run
  checkpoint_every: 200000    # about 5 minutes of a run here; each checkpoint writes the replay buffer (GBs)
  torch_threads: 1            # every MADDPG run on one torch thread, two runs at once (--jobs 2): 1.38x sooner here than one two-thread run at a time, the same numbers (docs/ablations.md, "How the grid runs"); runs trained at two threads are these runs

paper:            # the paper's schedule (hours per run on 2 cores: a GPU or a cluster)
  tasks: [gate, paper]
  methods: [dmaddpg, maddpg, iddpg, planner]
  seeds: [0, 1, 2, 3, 4]
  eval_episodes: 100
  trajectory_episodes: 3
  validation_episodes: 50
  validation_every: 500000    # 21 points over the 10 M transitions of a run
  checkpoint_every: 500000

levers:           # the methods on the learning work's model levers (baselines/<method>.yaml[levers])
  tasks: [gate, paper]
  methods: [dmaddpg, maddpg, iddpg, planner]
  seeds: [0, 1, 2]
  eval_episodes: 100
  trajectory_episodes: 2
  checkpoint_every: 50000

split:            # the methods on the split's model levers (baselines/<method>.yaml[split])
  tasks: [gate, paper]
  methods: [dmaddpg, maddpg, iddpg, planner]
  seeds: [0, 1, 2]
  eval_episodes: 100
  trajectory_episodes: 2
  checkpoint_every: 50000

split_dr:         # the methods on split_dr's model levers (baselines/<method>.yaml[split_dr])
  tasks: [gate, paper]
  methods: [dmaddpg, maddpg, iddpg, planner]
  seeds: [0, 1, 2]
  eval_episodes: 100
  trajectory_episodes: 2
  checkpoint_every: 50000

assembled:        # the methods on assembled's model levers (baselines/<method>.yaml[assembled]; was `apart`)
  tasks: [gate, paper]
  methods: [dmaddpg, maddpg, iddpg, planner]
  seeds: [0, 1, 2]
  eval_episodes: 100
  trajectory_episodes: 2
  checkpoint_every: 50000
