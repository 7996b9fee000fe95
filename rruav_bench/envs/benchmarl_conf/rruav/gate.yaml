# BenchMARL task rruav/gate: a near-vertical wall of cylinders whose gaps pass one module but not the '+'
# (rruav_bench.envs.benchmarl_task.RruavTaskConfig; sim: SimConfig overrides of the task's model)
max_steps: 250
sim: {}
