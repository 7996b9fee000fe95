# BenchMARL task rruav/forest: a denser random field
# (rruav_bench.envs.benchmarl_task.RruavTaskConfig; sim: SimConfig overrides of the task's model)
max_steps: 250
sim: {}
