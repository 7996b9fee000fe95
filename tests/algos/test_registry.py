"""The registry drives everything: every method builds from every profile,
the smoke profile trains, predicts and round-trips; bad files are refused."""

from __future__ import annotations

import numpy as np
import pytest

from rruav_bench.algos import registry
from rruav_bench.algos.maddpg import MaddpgConfig
from rruav_bench.algos.registry import METHODS, PROFILES, build, get_method, load_profile
from rruav_bench.sim import SimConfig, heldout_seeds
from rruav_bench.suite.evaluation import evaluate


def test_registry_matches_the_design_table():
    assert list(METHODS) == ["dmaddpg", "maddpg", "iddpg", "planner"]
    assert METHODS["dmaddpg"].sim_overrides == {"leader_switch": True}
    assert METHODS["maddpg"].sim_overrides == {"leader_switch": False}
    assert METHODS["dmaddpg"].config is METHODS["maddpg"].config  # one learner, two entries
    assert METHODS["dmaddpg"].config.centralized_critic and not METHODS["iddpg"].config.centralized_critic
    assert not METHODS["planner"].learns
    assert [m for m, spec in METHODS.items() if spec.config.per_agent_timesteps] == ["iddpg"]  # SB3's count


@pytest.mark.parametrize("method", list(METHODS))
@pytest.mark.parametrize("profile", PROFILES)
def test_every_profile_loads(method, profile):
    cfg, budget = load_profile(method, profile)
    assert isinstance(cfg, METHODS[method].config)
    assert (budget > 0) is METHODS[method].learns


def test_paper_profile_holds_table_one():
    cfg, budget = load_profile("dmaddpg", "paper")
    assert cfg.hidden == (256, 512, 256, 64) and cfg.actor_output == "none"
    assert (cfg.lr_actor, cfg.lr_critic, cfg.gamma, cfg.buffer_size, cfg.batch_size) == (
        0.01, 0.01, 0.97, 1_000_000, 1256)
    assert budget == 40_000 * 250
    ip, _ = load_profile("iddpg", "paper")
    assert ip.net_arch == (256, 512, 256, 64) and ip.learning_rate == 0.01 and ip.batch_size == 1256


@pytest.mark.parametrize("method", list(METHODS))
def test_smoke_profile_trains_predicts_and_round_trips(method, tmp_path):
    model, sim_cfg, budget = build(method, "open", "smoke", seed=0, sim_overrides={"max_steps": 40})
    assert sim_cfg.leader_switch is METHODS[method].sim_overrides["leader_switch"]
    if METHODS[method].learns:
        model.learn(budget)
    rows = evaluate(model, sim_cfg, "open", heldout_seeds("open", 4), num_envs=4)
    assert len(rows) == 4 and np.isfinite(rows["return"]).all()
    if METHODS[method].learns:
        model.save(tmp_path / "m")
        loaded = type(model).load(tmp_path / "m", task="open", sim_cfg=sim_cfg)
        from rruav_bench.sim import Sim

        obs = Sim(sim_cfg, task="open", num_envs=3, seed=5).reset()[0]
        np.testing.assert_array_equal(model.predict(obs), loaded.predict(obs))


def test_bad_names():
    with pytest.raises(ValueError, match="unknown method 'mappo'; allowed: dmaddpg, maddpg, iddpg, planner"):
        get_method("mappo")
    with pytest.raises(ValueError, match="unknown profile 'huge'; allowed: smoke, quick, paper, levers, spl"):
        load_profile("dmaddpg", "huge")
    with pytest.raises(ValueError, match=r"MaddpgConfig|dmaddpg\.yaml\[smoke\]: unknown key\(s\) 'lr'"):
        load_profile("dmaddpg", "smoke", overrides={"lr": 0.1})
    with pytest.raises(ValueError, match=r"\.gamma: expected a number"):
        load_profile("dmaddpg", "smoke", overrides={"gamma": "high"})


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("smoke:\n  n_timesteps: 10\n  n_timesteps: 20\n", "duplicate key 'n_timesteps' at line 3"),
        ("smoke:\n\tn_timesteps: 10\n", "line 2"),
        ("smoke: [unclosed\n", "dmaddpg.yaml"),
        ("quick: {}\n", "no profile 'smoke'"),
        ("smoke:\n  n_timesteps: -5\n", r"n_timesteps: expected an integer >= 0"),
        ("smoke:\n  n_timesteps: 0\n", "needs n_timesteps > 0"),
        ("smoke:\n  n_timesteps: 10\n  batch_size: 0\n", r"MaddpgConfig\.batch_size: 0 is out of range"),
    ],
)
def test_bad_hyperparameter_files(tmp_path, text, match):
    (tmp_path / "dmaddpg.yaml").write_text(text)
    with pytest.raises(ValueError, match=match):
        load_profile("dmaddpg", "smoke", baselines=tmp_path)


def test_a_merge_key_reads_and_the_own_keys_win(tmp_path):
    path = tmp_path / "grid.yaml"
    path.write_text("base: &b {w_pr: 1.0, k: 0.9}\ncell: {<<: *b, k: 0.5}\n")
    assert registry.read_yaml(path) == {"base": {"w_pr": 1.0, "k": 0.9}, "cell": {"w_pr": 1.0, "k": 0.5}}
    path.write_text("base: &b {k: 0.9}\ncell: {<<: *b, k: 0.5, k: 0.6}\n")
    with pytest.raises(ValueError, match=r"grid\.yaml: duplicate key 'k' at line 2"):
        registry.read_yaml(path)


def test_baselines_dir_is_the_repository_folder():
    assert (registry.BASELINES_DIR / "dmaddpg.yaml").is_file()


def test_the_levers_profile_trains_with_its_sim_block():
    from rruav_bench.algos.registry import profile_sim
    from rruav_bench.suite.results import RunKey
    from rruav_bench.suite.runner import load_suite, resolve_config

    levers = {"goal_distance": "geodesic", "aux_goal_weight": 1.0, "contact_penalty": 0.3,
              "contact_slide": True, "observe_path": True, "slot_distance": "path_bound"}
    for method in METHODS:
        assert profile_sim(method, "levers") == levers
        assert profile_sim(method, "quick") == {}
    rc = resolve_config(RunKey("levers", "gate", "maddpg", 1), load_suite("levers"))
    sim = rc.sim_config
    assert sim.observe_path and sim.slot_distance == "path_bound" and sim.leader_switch is False
    assert rc.method_config.shield_margin == 0.005 and rc.method_config.demo_episodes == 400
    smoke = resolve_config(RunKey("smoke", "gate", "dmaddpg", 0), load_suite("smoke"))
    assert smoke.sim_config.observe_path is False
    _, built, _ = build("iddpg", "open", "levers", sim_overrides={"contact_penalty": 0.1})
    assert built.goal_distance == "geodesic" and built.contact_penalty == 0.1  # the caller's overrides win


@pytest.mark.parametrize("method", list(METHODS))
def test_the_quick_suite_trains_each_task_with_the_learning_works_setting(method):
    """``quick`` names a block per task (``SuiteProfile.method_profiles``): ``gate``
    trains with ``assembled_release`` (gap penalty 0.3), ``paper`` with ``assembled``
    (0.1), its MADDPG runs on the suite's one torch thread; its results stay under
    ``quick/``."""
    from rruav_bench.algos.registry import profile_sim
    from rruav_bench.suite.results import RunKey
    from rruav_bench.suite.runner import load_suite, resolve_config

    suite = load_suite("quick")
    assert suite.tasks == ("gate", "paper") and suite.method_profiles == ("assembled_release", "assembled")
    for task, block, gap in (("gate", "assembled_release", 0.3), ("paper", "assembled", 0.1)):
        key = RunKey("quick", task, method, 2)
        rc = resolve_config(key, suite)
        threads = {"torch_threads": 1} if method in ("dmaddpg", "maddpg") else {}  # the suite's, MADDPG only
        cfg, budget = load_profile(method, block, overrides=threads)
        assert rc.key == key and rc.method_config == cfg and rc.n_timesteps == budget
        assert rc.sim_config == get_method(method).sim_config(task, **profile_sim(method, block))
        assert rc.sim_config.gap_penalty == gap and rc.sim_config.goal_distance == "geodesic"
    with pytest.raises(ValueError) as info:
        suite.method_profile(RunKey("quick", "open", method, 0))
    assert str(info.value) == "task 'open' is not in the suite profile 'quick'; allowed: gate, paper"


def test_the_split_profile_is_levers_with_the_split_levers():
    from rruav_bench.algos.registry import profile_sim

    for method in METHODS:
        split_levers = {"lone_leader_speed_ratio": 0.35, "start_assembled": 0.25}
        assert profile_sim(method, "split") == {**profile_sim(method, "levers"), **split_levers}
        if method != "planner":
            levers, n_levers = load_profile(method, "levers")
            split, n_split = load_profile(method, "split")
            assert split == levers and n_split == round(n_levers * 2.6 / 0.8)  # 60 minutes against 20


def test_the_split_dr_profile_is_split_with_the_leader_paid_for_dr():
    from rruav_bench.algos.registry import profile_sim

    for method in METHODS:
        assert profile_sim(method, "split_dr") == {**profile_sim(method, "split"), "leader_dr_weight": 1.0}
        if method != "planner":
            assert load_profile(method, "split_dr") == load_profile(method, "split")


def test_the_assembled_profile_is_split_dr_with_the_gap_and_apart_penalties():
    from rruav_bench.algos.registry import profile_sim

    for method in METHODS:
        levers = {"start_assembled": 0.5, "gap_penalty": 0.1, "gap_penalty_scope": "whole",
                  "apart_penalty": 0.05}
        assert profile_sim(method, "assembled") == {**profile_sim(method, "split_dr"), **levers}
        if method != "planner":
            assert load_profile(method, "assembled") == load_profile(method, "split_dr")


def test_the_assembled_release_profile_is_assembled_with_a_heavier_gap_penalty():
    from rruav_bench.algos.registry import profile_sim

    for method in METHODS:
        heavier = {**profile_sim(method, "assembled"), "gap_penalty": 0.3}
        assert profile_sim(method, "assembled_release") == heavier
        if method != "planner":
            assert load_profile(method, "assembled_release") == load_profile(method, "assembled")


@pytest.mark.parametrize("profile, attempt", [
    ("split", "attempt_g15_60min_seed0.json"),     # G15, the run the profile is named for
    ("split_dr", "attempt_g16_60min_seed1.json"),  # G16: --profile split --sim leader_dr_weight=1
    ("split_dr", "attempt_g16_60min_seed2.json"),  # --profile split_dr itself
    ("assembled", "attempt_g22_60min_seed2.json"),          # G22, the run the profile was named for (`apart`)
    ("assembled", "attempt_g23_60min_seed0.json"),          # --profile apart itself
    ("assembled_release", "attempt_g24_60min_seed0.json"),  # G24: --profile apart --sim gap_penalty=0.3
    ("assembled_release", "attempt_g25_60min_seed1.json"),  # G25: the same on seed 1
    ("assembled_release", "attempt_g26_60min_seed2.json"),  # G26: --profile release itself, seed 2
])
def test_the_split_profiles_are_the_recorded_settings(profile, attempt):
    import json

    recorded = json.loads((registry.BASELINES_DIR.parent / "results/learning_gate" / attempt).read_text())
    cfg, _ = load_profile("dmaddpg", profile)
    assert cfg == MaddpgConfig.from_dict(MaddpgConfig.drop_removed(recorded["config"]))  # removed options
    sim = METHODS["dmaddpg"].sim_config("gate", **registry.profile_sim("dmaddpg", profile))
    assert sim == SimConfig.from_dict(recorded["sim_config"])


def test_the_levers_profile_is_the_recorded_setting():
    # results/learning_gate/attempt_g10_seed0.json: what bench/learning.py trained
    import json

    recorded = json.loads((registry.BASELINES_DIR.parent / "results/learning_gate/attempt_g10_seed0.json")
                          .read_text())
    cfg, _ = load_profile("dmaddpg", "levers")
    assert cfg == MaddpgConfig.from_dict(MaddpgConfig.drop_removed(recorded["config"]))  # removed options
    sim = METHODS["dmaddpg"].sim_config("gate", **registry.profile_sim("dmaddpg", "levers"))
    assert sim == SimConfig.from_dict(recorded["sim_config"])


@pytest.mark.parametrize(("block", "match"), [
    ("  sim: [1, 2]\n", r"levers\]\.sim: expected a mapping of SimConfig fields, got list"),
    ("  sim: {observe_paths: true}\n", r"levers\]\.sim: SimConfig: unknown key\(s\) 'observe_paths'"),
    ("  sim: {contact_penalty: -1}\n", r"levers\]\.sim: SimConfig\.contact_penalty: -1 is out of range"),
])
def test_a_bad_sim_block_names_the_field(tmp_path, block, match):
    from rruav_bench.algos.registry import profile_sim

    (tmp_path / "dmaddpg.yaml").write_text("levers:\n  n_timesteps: 10\n" + block)
    load_profile("dmaddpg", "levers", baselines=tmp_path)  # the hyper-parameters alone are fine
    with pytest.raises(ValueError, match=match):
        profile_sim("dmaddpg", "levers", baselines=tmp_path)
