"""The R-UAV tasks as a BenchMARL task family (rruav_bench.envs.benchmarl_task): one
member per task, configurations checked, the env BenchMARL builds, and BenchMARL's own
MAPPO and MADDPG running a few iterations on `open` and logging (the CI smoke test);
the episode metrics in each group's info, their means over finished episodes, and
BenchMARL's IPPO logging them for collection and evaluation."""

from __future__ import annotations

import csv
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("benchmarl")

from torchrl.envs.utils import check_env_specs

from rruav_bench.envs.benchmarl_task import CONFIG_DIR, RruavEvalMetrics, RruavTask, RruavTaskConfig
from rruav_bench.envs.torchrl_env import GROUPS
from rruav_bench.sim.layouts import TASKS
from rruav_bench.sim.metrics import metric_names


def test_one_member_and_one_yaml_per_task():
    assert [t.name.lower() for t in RruavTask] == list(TASKS)
    assert sorted(p.stem for p in CONFIG_DIR.glob("*.yaml")) == sorted(TASKS)
    for t in RruavTask:
        task = t.get_from_yaml()
        assert task.config == {"max_steps": 250, "sim": {}}
        assert task.sim_config.n_modules == TASKS[t.name.lower()].n_modules


def test_config_reaches_the_simulator():
    task = RruavTask.GATE.get_task(config={"max_steps": 40, "sim": {"goal_distance": "euclidean"}})
    env = task.get_env_fun(num_envs=3, continuous_actions=True, seed=7, device="cpu")()
    assert env.sim.cfg.max_steps == 40 and env.sim.cfg.goal_distance == "euclidean"
    assert env.batch_size == (3,) and task.max_steps(env) == 40
    assert task.group_map(env) == {"leader": ["leader"], "aux": ["aux_0", "aux_1", "aux_2", "aux_3"]}
    assert set(task.observation_spec(env).keys()) == {"leader", "aux"}
    assert task.observation_spec(env)["aux", "observation"].shape == (4, env.sim.obs_layout.aux_dim)
    assert task.action_spec(env)["leader", "action"].shape == (1, 2)
    assert list(task.observation_spec(env)["aux"].keys()) == ["observation"]  # the info is not observed
    assert list(task.info_spec(env)["aux", "info"].keys()) == metric_names(env.sim.cfg.n_modules)
    assert task.info_spec(env)["leader", "info", "success"].shape == (1,)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env_specs(env)


def test_bad_configurations_are_refused_with_the_field_named():
    with pytest.raises(ValueError, match=r"unknown key.*steps.*allowed: max_steps, sim"):
        RruavTaskConfig.from_dict({"steps": 10})
    with pytest.raises(ValueError, match=r"RruavTaskConfig\.sim"):
        RruavTask.OPEN.get_task(config={"sim": 3})
    with pytest.raises(ValueError, match="not_a_field"):
        RruavTask.OPEN.get_task(config={"sim": {"not_a_field": 1}})
    with pytest.raises(ValueError, match="continuous_actions"):
        RruavTask.OPEN.get_task(config={}).get_env_fun(2, False, 0, "cpu")


def _run(algorithm: str, tmp_path: Path) -> dict[str, list[str]]:
    """BenchMARL's ``algorithm`` for two iterations of 2 x 40 steps on `open`; its CSV logs."""
    from benchmarl.algorithms import MaddpgConfig, MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models import MlpConfig

    cfg = ExperimentConfig.get_from_yaml()
    frames = 80  # 2 envs x 40 steps: each iteration ends every episode once
    cfg.max_n_iters, cfg.max_n_frames = 2, None
    cfg.on_policy_collected_frames_per_batch = cfg.off_policy_collected_frames_per_batch = frames
    cfg.on_policy_n_envs_per_worker = cfg.off_policy_n_envs_per_worker = 2
    cfg.on_policy_minibatch_size, cfg.on_policy_n_minibatch_iters = 40, 2
    cfg.off_policy_train_batch_size, cfg.off_policy_n_optimizer_steps = 32, 2
    cfg.evaluation, cfg.render, cfg.loggers, cfg.create_json = False, False, ["csv"], False
    cfg.save_folder, cfg.checkpoint_interval, cfg.checkpoint_at_end = str(tmp_path), 0, False
    algo = {"mappo": MappoConfig, "maddpg": MaddpgConfig}[algorithm].get_from_yaml()
    exp = Experiment(task=RruavTask.OPEN.get_task(config={"max_steps": 40}), algorithm_config=algo,
                     model_config=MlpConfig.get_from_yaml(), critic_model_config=MlpConfig.get_from_yaml(),
                     seed=0, config=cfg)
    exp.run()
    assert exp.n_iters_performed == 2 and exp.total_frames == 2 * frames
    logs = {p.stem: [row[-1] for row in csv.reader(p.open())] for p in Path(exp.folder_name).rglob("*.csv")}
    return logs


@pytest.mark.parametrize("algorithm", ["mappo", "maddpg"])
def test_benchmarl_runs_and_logs_on_open(algorithm, tmp_path):
    logs = _run(algorithm, tmp_path)
    for group in ("leader", "aux"):
        for name in (f"collection_{group}_reward_episode_reward_mean", f"train_{group}_loss_actor" if
                     algorithm == "maddpg" else f"train_{group}_loss_objective"):
            assert name in logs, sorted(logs)
            assert len(logs[name]) == 2 and all(float(v) == float(v) for v in logs[name])  # two finite rows


def test_log_info_gives_the_means_over_the_finished_episodes():
    task = RruavTask.GATE.get_task(config={"max_steps": 20})
    env = task.get_env_fun(num_envs=3, continuous_actions=True, seed=1, device="cpu")()
    keys = metric_names(env.sim.cfg.n_modules)
    logged = task.log_info(env.rollout(50, break_when_any_done=False))  # two episodes ended in each env
    assert set(logged) == {f"collection/{g}/info/{k}" for g in GROUPS for k in keys}
    assert len(env.episode_metrics) == 6
    for k in keys:
        ended = [m[k] for m in env.episode_metrics if not math.isnan(m[k])]  # NaN left out (time_to_goal)
        want = float(np.mean(ended)) if ended else math.nan
        for g in GROUPS:
            assert logged[f"collection/{g}/info/{k}"] == pytest.approx(want, rel=1e-12, nan_ok=True), (g, k)
    assert logged["collection/aux/info/steps"] == 20  # a mean over episodes, not over steps
    none_ended = task.log_info(env.rollout(5, break_when_any_done=False))
    assert all(math.isnan(v) for v in none_ended.values())  # no episode: NaN, not 0


def test_benchmarl_logs_the_episode_metrics_of_collection_and_evaluation(tmp_path):
    """IPPO with tiny networks, one iteration of 2 envs x 20 steps on `gate` and one evaluation episode:
    the metrics are in the CSV logs, the means over the episodes (both groups the team's)."""
    import torch
    from benchmarl.algorithms import IppoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models import MlpConfig

    cfg = ExperimentConfig.get_from_yaml()
    cfg.max_n_iters, cfg.max_n_frames, cfg.on_policy_collected_frames_per_batch = 1, None, 40
    cfg.on_policy_n_envs_per_worker, cfg.on_policy_minibatch_size, cfg.on_policy_n_minibatch_iters = 2, 40, 1
    cfg.evaluation, cfg.evaluation_interval, cfg.evaluation_episodes = True, 40, 1
    cfg.render, cfg.loggers, cfg.create_json = False, ["csv"], False
    cfg.save_folder, cfg.checkpoint_interval, cfg.checkpoint_at_end = str(tmp_path), 0, False
    tiny = MlpConfig(num_cells=[8], layer_class=torch.nn.Linear, activation_class=torch.nn.Tanh)
    exp = Experiment(task=RruavTask.GATE.get_task(config={"max_steps": 20}),
                     algorithm_config=IppoConfig.get_from_yaml(), model_config=tiny, critic_model_config=tiny,
                     seed=0, config=cfg, callbacks=[RruavEvalMetrics()])
    exp.run()
    logs = {p.stem: [float(row[-1]) for row in csv.reader(p.open())]
            for p in Path(exp.folder_name).rglob("*.csv")}
    for phase in ("collection", "eval"):
        for g in GROUPS:
            for k in ("success", "reached", "obstacle_collisions", "formation_ratio", "splits", "steps"):
                name = f"{phase}_{g}_info_{k}"
                assert name in logs, sorted(logs)
                assert len(logs[name]) == 1 and math.isfinite(logs[name][0]), (name, logs[name])
                assert logs[name] == logs[f"{phase}_leader_info_{k}"]  # the team's value in each group
            assert 0 <= logs[f"{phase}_{g}_info_success"][0] <= logs[f"{phase}_{g}_info_reached"][0] <= 1
            assert logs[f"{phase}_{g}_info_steps"] == [20.0]  # every episode 20 steps: means over episodes
