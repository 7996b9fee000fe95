"""Reproducibility (issue 6.2): a run's config.json holds everything needed to
rerun it, and `rruav-bench train --from-config` reruns it from that file alone."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from rruav_bench.cli import main
from rruav_bench.suite.results import RunKey

KEY = RunKey("smoke", "open", "dmaddpg", 0)


@pytest.fixture(scope="module")
def original(tmp_path_factory):
    root = tmp_path_factory.mktemp("original")
    assert main(["train", "--method", "dmaddpg", "--task", "open", "--results", str(root)]) == 0
    return root


def test_config_json_holds_versions_commit_hyperparameters_and_seeds(original):
    cfg = json.loads((KEY.path(original) / "config.json").read_text())
    assert set(cfg["provenance"]) >= {"rruav_bench", "git_commit", "python", "numpy", "torch"}
    assert cfg["seed"] == 0 and len(cfg["eval"]["layout_seeds"]) == cfg["eval"]["episodes"]
    assert cfg["method_config"]["hidden"] == [32, 32] and cfg["n_timesteps"] == 3000
    assert "leader_switch" in cfg["sim_config"] and "lambda1" in cfg["sim_config"]


def test_train_from_config_reruns_it_identically(original, tmp_path):
    config = KEY.path(original) / "config.json"
    assert main(["train", "--from-config", str(config), "--results", str(tmp_path)]) == 0
    for name in ("eval.csv", "progress.csv", "trajectories.npz"):
        assert (KEY.path(tmp_path) / name).read_bytes() == (KEY.path(original) / name).read_bytes(), name
    # and rerunning it into the same folder skips it
    assert main(["train", "--from-config", str(config), "--results", str(tmp_path)]) == 0


def test_train_from_config_uses_the_file_not_baselines(original, tmp_path):
    cfg = json.loads((KEY.path(original) / "config.json").read_text())
    cfg["n_timesteps"] = 1000
    cfg["method_config"]["hidden"] = [16]
    cfg["profile"] = "mine"
    path = tmp_path / "edited.json"
    path.write_text(json.dumps(cfg))
    assert main(["train", "--from-config", str(path), "--results", str(tmp_path / "r")]) == 0
    run_dir = tmp_path / "r" / "mine" / "open" / "dmaddpg" / "seed_0"
    meta = json.loads((run_dir / "model" / "model.json").read_text())
    assert meta["maddpg"]["hidden"] == [16] and meta["num_timesteps"] == 1000


@pytest.mark.parametrize(("edit", "message"), [
    (lambda c: c.update(extra=1), "unknown key(s) 'extra'"),
    (lambda c: c.pop("eval"), "missing key(s) 'eval'"),
    (lambda c: c.update(seed=-1), "seed: -1; expected an integer in [0, 2147483647]"),
    (lambda c: c["method_config"].update(batch_size="big"), "MaddpgConfig.batch_size: expected an integer"),
    (lambda c: c["eval"].update(episodes=5), "EvalSpec.layout_seeds"),
])
def test_train_from_a_bad_config_names_the_field(original, tmp_path, capsys, edit, message):
    cfg = json.loads((KEY.path(original) / "config.json").read_text())
    edit(cfg)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(cfg))
    assert main(["train", "--from-config", str(path), "--results", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize(("section", "field"), [("method_config", "shield_margin"), ("method_config", "tau"),
                                              ("sim_config", "apart_penalty"), ("sim_config", "k")])
def test_a_config_without_a_field_is_refused_with_the_field_named(original, tmp_path, section, field):
    """A ``config.json`` lacking a field, one added late (``shield_margin``,
    ``apart_penalty``) or one of the first, does not read: nothing stands in for it."""
    from rruav_bench.suite.runconfig import read_run_config

    cfg = json.loads((KEY.path(original) / "config.json").read_text())
    del cfg[section][field]
    path = tmp_path / "config.json"
    path.write_text(json.dumps(cfg))
    with pytest.raises(ValueError, match=f"{section}: missing key\\(s\\) '{field}'"):
        read_run_config(path)


def test_every_committed_run_configuration_reads():
    """Every ``config.json`` under ``results/`` reads with this version: those written
    before a field existed had it written in when ``absent_means`` went
    (docs/learning.md, "Options removed from the learner")."""
    from rruav_bench.suite.runconfig import read_run_config
    from rruav_bench.suite.runner import CHECKPOINTS, MODEL_DIR

    root = Path(__file__).resolve().parents[1] / "results"
    # a run's own config.json; a saved model's (a model/ or checkpoints/ folder a local
    # run leaves, never committed) is the learner's, another format
    saved = {MODEL_DIR, CHECKPOINTS}
    paths = sorted(p for p in root.rglob("config.json") if not saved & set(p.relative_to(root).parts))
    assert len(paths) > 50
    for path in paths:
        read_run_config(path)
