# BenchMARL task rruav/open: no obstacles: assembly and combined flight only
# (rruav_bench.envs.benchmarl_task.RruavTaskConfig; sim: SimConfig overrides of the task's model)
max_steps: 250
sim: {}
