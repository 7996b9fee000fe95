"""The R-UAV tasks as a BenchMARL task family (rruav_bench.envs.benchmarl_task): one
member per task, configurations checked, the env BenchMARL builds, and BenchMARL's own
MAPPO and MADDPG running a few iterations on `open` and logging (the CI smoke test)."""

from __future__ import annotations

import csv
import warnings
from pathlib import Path

import pytest

pytest.importorskip("benchmarl")

from torchrl.envs.utils import check_env_specs

from rruav_bench.envs.benchmarl_task import CONFIG_DIR, RruavTask, RruavTaskConfig
from rruav_bench.sim.layouts import TASKS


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
