# BenchMARL task rruav/lab: the practical experiment: 7 cylinders in a band
# (rruav_bench.envs.benchmarl_task.RruavTaskConfig; sim: SimConfig overrides of the task's model)
max_steps: 250
sim: {}
