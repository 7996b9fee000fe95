"""The scripted planner's supporting pieces (the algorithm: :mod:`rruav_bench.algos.planner`).

:mod:`.frames` reads the observations into the goal frame and :mod:`.model` the
simulator's constants; :mod:`.geometry` holds vector helpers, clearances and the
arena region; :mod:`.grid` the planning grid and its Dijkstra fields; :mod:`.route`
what is planned once per episode (the leader's route and stages, the aux fields, the
slot assignment); :mod:`.moves` the numba kernels that test and choose straight moves
(the command filter among them); :mod:`.switch` the commands the leader switch
accepts; :mod:`.episode` one env's plan and per-step control; :mod:`.config` the
options (:class:`~.config.PlannerConfig`).
"""
