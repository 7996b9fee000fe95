"""Reproducibility (issue 6.2): a run's config.json holds everything needed to
rerun it, and `rruav-bench train --from-config` reruns it from that file alone."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from rruav_bench.cli import main
from rruav_bench.suite.results import RunKey

KEY = RunKey("smoke", "open", "dmaddpg", 0)
#: the committed results
RESULTS = Path(__file__).resolve().parents[1] / "results"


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
    (docs/learning-log.md, "Options removed from the learner")."""
    from rruav_bench.suite.runconfig import read_run_config

    paths = _committed_run_configs()
    assert len(paths) > 50
    for path in paths:
        read_run_config(path)


#: results/archive/README.md: the block of baselines/<method>.yaml each task's runs of a
#: superseded comparison trained with (its suite profile has other settings since)
ARCHIVED = {
    "archive/quick": {"gate": "quick", "paper": "quick"},
    "archive/quick-3seeds/quick": {"gate": "assembled_release", "paper": "assembled"},  # `release`, `apart`
}


def _committed_run_configs() -> list[Path]:
    """Every run's own ``config.json`` under ``results/``; a saved model's (a ``model/`` or
    ``checkpoints/`` folder a local run leaves, never committed) is the learner's, another format."""
    from rruav_bench.suite.runner import CHECKPOINTS, MODEL_DIR

    return sorted(p for p in RESULTS.rglob("config.json")
                  if not {MODEL_DIR, CHECKPOINTS} & set(p.relative_to(RESULTS).parts))


def test_every_committed_run_resolves_from_baselines_as_committed():
    """Every committed run's configuration is the one this version resolves from
    ``baselines/`` for it, the way the sweep decides whether a finished run matches
    (:func:`~rruav_bench.suite.runner.check_folder`): a suite run from
    ``suite.yaml`` (where it still defines the run's profile), an ablation cell from
    its sweep file; an archived comparison's runs, whose suite profile has moved on,
    in their budget, learner and model, from the blocks :data:`ARCHIVED` names."""
    from rruav_bench.algos.registry import BASELINES_DIR, get_method, load_profile, profile_sim, read_yaml
    from rruav_bench.suite.ablation import ABLATIONS_DIR, expand, load_sweep
    from rruav_bench.suite.runner import check_folder, load_suite, resolve_config

    sweeps = {s.name: s for s in map(load_sweep, sorted(ABLATIONS_DIR.glob("*.yaml")))}
    suite = read_yaml(BASELINES_DIR / "suite.yaml")
    expanded: dict[str, dict] = {}
    checked = 0
    for path in _committed_run_configs():
        cfg = json.loads(path.read_text())
        key = RunKey(cfg["profile"], cfg["task"], path.parent.parent.name, cfg["seed"])
        folder = path.parent.relative_to(RESULTS).parents[2].as_posix()  # <folder>/<task>/<method>/seed_<n>
        assert f"seed_{key.seed}" == path.parent.name and key.task == path.parent.parent.parent.name, path
        if folder in ARCHIVED:
            block = ARCHIVED[folder][key.task]
            spec = get_method(cfg["method"])
            method_cfg, budget = load_profile(cfg["method"], block)
            sim_cfg = spec.sim_config(key.task, **profile_sim(cfg["method"], block))
            now = json.loads(json.dumps({"n_timesteps": budget, "method_config": method_cfg.to_dict(),
                                         "sim_config": sim_cfg.to_dict()}))
            then = {**cfg, "method_config": spec.config.drop_removed(cfg["method_config"])}  # as check_folder
            assert {k: then[k] for k in now} == now, f"{path}: not the {block!r} block of {cfg['method']}"
        elif "variant" in cfg:
            name, _, profile = key.profile.rpartition("-")
            if key.profile not in expanded:
                expanded[key.profile] = {r.key: r for r in expand(sweeps[name], profile).runs}
            check_folder(path.parent, expanded[key.profile][key].to_dict())  # raises naming the field
        else:
            assert folder == key.profile, f"{path}: outside results/<profile>/, not in ARCHIVED"
            if key.profile not in suite:
                continue
            check_folder(path.parent, resolve_config(key, load_suite(key.profile)).to_dict())
        checked += 1
    assert checked > 50


def test_the_retrained_quick_runs_give_the_archived_runs_episodes_again():
    """results/archive/README.md: every run of the archived 3-seed comparison that the
    5-seed ``results/quick`` has trained again scores the same episodes, value for value,
    in every column the two ``eval.csv`` share (the new code added columns, the learning
    curve, kept policies and one torch thread instead of two; none of it changed what a
    run computes)."""
    import pandas as pd

    archived = RESULTS / "archive" / "quick-3seeds" / "quick"
    compared = 0
    for old_path in sorted(archived.glob("*/*/seed_*/eval.csv")):
        new_path = RESULTS / "quick" / old_path.relative_to(archived)
        if not new_path.is_file():
            continue  # not retrained yet
        old, new = pd.read_csv(old_path), pd.read_csv(new_path)
        shared = [c for c in old.columns if c in new.columns]
        assert len(shared) >= 20 and len(old) == len(new) == 100, new_path
        for column in shared:
            pd.testing.assert_series_equal(old[column], new[column], check_exact=True,
                                           obj=f"{new_path}: {column}")
        compared += 1
    assert compared >= 24  # the runs landed when this test was last raised


def test_the_grids_gate_default_and_switch_off_are_the_comparisons_runs_cut_at_its_budget():
    """docs/ablations.md, "Status": on `gate` the grid's default and switch-off cells differ
    from results/quick's DMADDPG and MADDPG runs by the budget alone (2.08 M against 2.6 M)
    and by the thread count (one against two for the comparison's DMADDPG), so their
    held-out learning curves are the comparison runs' to 2.08 M, point for point and layout
    for layout, in every column both have; only what follows the budget differs."""
    import pandas as pd

    grid = RESULTS / "ablate-learned-quick" / "gate"
    compared = 0
    for cell, method in (("default", "dmaddpg"), ("switch_off", "maddpg")):
        for path in sorted((grid / cell).glob("seed_*/validation.csv")):
            if not (path.parent / "run.json").is_file():
                continue  # still training
            mine = pd.read_csv(path)
            theirs = pd.read_csv(RESULTS / "quick" / "gate" / method / path.parent.name / "validation.csv")
            theirs = theirs[theirs["transitions"] <= mine["transitions"].max()].reset_index(drop=True)
            shared = [c for c in mine.columns if c in theirs.columns]
            assert mine["transitions"].max() == 2_080_000 and len(shared) >= 20, path
            pd.testing.assert_frame_equal(mine[shared], theirs[shared], check_exact=True, obj=str(path))
            compared += 1
    assert compared >= 6  # the runs landed when this test was written
