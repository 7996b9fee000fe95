# BenchMARL task rruav/paper: the paper's random dense layouts
# (rruav_bench.envs.benchmarl_task.RruavTaskConfig; sim: SimConfig overrides of the task's model)
max_steps: 250
sim: {}
