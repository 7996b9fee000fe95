"""A profile block extends another (``extends``, a merge in depth, across files too);
and the profiles of ``baselines/<method>.yaml`` resolve to the values they resolved to
when ``tests/data/profiles.json`` was written: every method, every profile, its
budget, every hyper-parameter and its ``sim`` block, bit for bit.

A change to a profile's values is a change of the runs it trains: rewrite the file
on purpose (``PYTHONPATH=. python tests/algos/test_profiles.py --write``) and say so
in the commit. A change of how the files are written (inheritance, names) must
leave it as it is.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import pytest

from rruav_bench.algos.profiles import deep_merge
from rruav_bench.algos.registry import METHODS, PROFILES, load_profile, profile_sim

GOLDEN = Path(__file__).resolve().parents[1] / "data" / "profiles.json"


def resolved(method: str, profile: str) -> dict[str, Any]:
    """What a profile resolves to, as JSON would write it."""
    cfg, budget = load_profile(method, profile)
    return json.loads(json.dumps({"n_timesteps": budget, "method_config": cfg.to_dict(),
                                  "sim": profile_sim(method, profile)}, allow_nan=False))


def resolved_all() -> dict[str, dict[str, Any]]:
    return {m: {p: resolved(m, p) for p in PROFILES} for m in METHODS}


def test_the_golden_file_covers_every_method_and_profile():
    golden = json.loads(GOLDEN.read_text())
    assert sorted(golden) == sorted(METHODS)
    for method in METHODS:
        assert sorted(golden[method]) == sorted(PROFILES)


@pytest.mark.parametrize("method", list(METHODS))
@pytest.mark.parametrize("profile", PROFILES)
def test_every_profile_resolves_as_recorded(method, profile):
    golden = json.loads(GOLDEN.read_text())
    assert resolved(method, profile) == golden[method][profile]


def test_maddpg_is_dmaddpg_with_the_switch_off():
    for profile in PROFILES:
        assert load_profile("maddpg", profile) == load_profile("dmaddpg", profile)
        assert profile_sim("maddpg", profile) == profile_sim("dmaddpg", profile)


def test_a_merge_in_depth():
    base = {"n": 1, "hidden": [8, 8], "sim": {"a": 1, "b": {"c": 2, "d": 3}}}
    own = {"hidden": [4], "sim": {"b": {"d": 4}, "e": None}}
    assert deep_merge(base, own) == {"n": 1, "hidden": [4], "sim": {"a": 1, "b": {"c": 2, "d": 4}, "e": None}}
    assert base == {"n": 1, "hidden": [8, 8], "sim": {"a": 1, "b": {"c": 2, "d": 3}}}  # not changed


LEVERS = ("levers:\n  n_timesteps: 10\n  gamma: 0.9\n  hidden: [8, 8]\n"
          "  sim: {contact_penalty: 0.3, observe_path: true}\n")


def test_a_block_names_only_what_it_changes(tmp_path):
    (tmp_path / "dmaddpg.yaml").write_text(
        LEVERS + "split:\n  extends: levers\n  hidden: [4]\n  sim: {start_assembled: 0.25}\n"
        "split_dr:\n  extends: split\n  n_timesteps: 20\n  sim: {contact_penalty: 0.1}\n")
    levers, n_levers = load_profile("dmaddpg", "levers", baselines=tmp_path)
    split, n_split = load_profile("dmaddpg", "split_dr", baselines=tmp_path)
    assert (n_levers, n_split) == (10, 20) and split.gamma == levers.gamma == 0.9 and split.hidden == (4,)
    assert profile_sim("dmaddpg", "split_dr", baselines=tmp_path) == {
        "contact_penalty": 0.1, "observe_path": True, "start_assembled": 0.25}


def test_a_block_extends_another_methods(tmp_path):
    (tmp_path / "dmaddpg.yaml").write_text(LEVERS)
    (tmp_path / "maddpg.yaml").write_text("levers:\n  extends: dmaddpg:levers\n  gamma: 0.8\n")
    cfg, budget = load_profile("maddpg", "levers", baselines=tmp_path)
    assert (budget, cfg.gamma, cfg.hidden) == (10, 0.8, (8, 8))
    assert profile_sim("maddpg", "levers", baselines=tmp_path)["observe_path"] is True


@pytest.mark.parametrize(("files", "message"), [
    ({"dmaddpg": "smoke:\n  extends: smoke\n"},
     "dmaddpg.yaml[smoke]: extends in a cycle: dmaddpg.yaml[smoke] -> dmaddpg.yaml[smoke]"),
    ({"dmaddpg": "smoke:\n  extends: quick\nquick:\n  extends: paper\npaper:\n  extends: smoke\n"},
     "dmaddpg.yaml[smoke]: extends in a cycle: dmaddpg.yaml[smoke] -> dmaddpg.yaml[quick] -> "
     "dmaddpg.yaml[paper] -> dmaddpg.yaml[smoke]"),
    ({"dmaddpg": "smoke:\n  extends: maddpg:smoke\n", "maddpg": "smoke:\n  extends: dmaddpg:smoke\n"},
     "dmaddpg.yaml[smoke]: extends in a cycle: dmaddpg.yaml[smoke] -> maddpg.yaml[smoke] -> "
     "dmaddpg.yaml[smoke]"),
    ({"dmaddpg": "smoke:\n  extends: quick\n"},
     "dmaddpg.yaml[smoke]: no block 'quick' in "),
    ({"dmaddpg": "smoke:\n  extends: quick\nquick:\n  extends: maddpg:quick\n", "maddpg": "paper: {}\n"},
     "maddpg.yaml to extend (dmaddpg.yaml[smoke] -> dmaddpg.yaml[quick] -> maddpg.yaml[quick])"),
    ({"dmaddpg": "smoke:\n  extends: quik\n"},
     "dmaddpg.yaml[smoke].extends: unknown profile 'quik'; allowed: smoke, quick"),
    ({"dmaddpg": "smoke:\n  extends: quick\nquick:\n  extends: quik\n"},
     "dmaddpg.yaml[quick].extends: unknown profile 'quik'; allowed: smoke, quick"),
    ({"dmaddpg": "smoke:\n  extends: mappo:smoke\n"},
     "dmaddpg.yaml[smoke].extends: unknown method 'mappo'; allowed: dmaddpg, maddpg, iddpg, planner"),
    ({"dmaddpg": "smoke:\n  extends: [quick]\n"},
     "dmaddpg.yaml[smoke].extends: ['quick']; expected a profile or <method>:<profile>"),
    ({"dmaddpg": "smoke:\n  extends: maddpg:smoke\n"}, "maddpg.yaml: no such file"),
    ({"dmaddpg": "smoke:\n  n_timesteps: 10\nfast:\n  n_timesteps: 20\n"},
     "dmaddpg.yaml: unknown profile block 'fast'; allowed: smoke, quick"),
    ({"dmaddpg": "quick:\n  n_timesteps: 10\n  batchsize: 8\nsmoke:\n  extends: quick\n"},
     "dmaddpg.yaml[smoke]: unknown key(s) 'batchsize'"),
])
def test_a_bad_extends_is_one_line_naming_the_file_the_profile_and_the_chain(tmp_path, files, message):
    for method, text in files.items():
        (tmp_path / f"{method}.yaml").write_text(text)
    with pytest.raises(ValueError) as info:
        load_profile("dmaddpg", "smoke", baselines=tmp_path)
    assert "\n" not in str(info.value) and message in str(info.value), str(info.value)


@pytest.mark.parametrize(("alias", "profile"), [("apart", "assembled"), ("release", "assembled_release")])
def test_a_profile_s_old_name_still_reads(alias, profile):
    from rruav_bench.algos.registry import PROFILE_ALIASES
    from rruav_bench.suite.results import RunKey
    from rruav_bench.suite.runner import SuiteProfile, load_suite, resolve_config

    assert PROFILE_ALIASES[alias] == profile
    for method in METHODS:
        assert load_profile(method, alias) == load_profile(method, profile)
        assert profile_sim(method, alias) == profile_sim(method, profile)
    assert load_suite("apart") == load_suite("assembled")
    quick = load_suite("quick")
    before = SuiteProfile.from_dict({**quick.to_dict(), "method_profiles": ["release", "apart"]})
    for task in quick.tasks:
        key = RunKey("quick", task, "dmaddpg", 0)
        assert resolve_config(key, before) == resolve_config(key, quick)


def test_a_block_is_named_by_its_profile_not_an_alias(tmp_path):
    (tmp_path / "dmaddpg.yaml").write_text("smoke:\n  n_timesteps: 10\nrelease:\n  n_timesteps: 20\n")
    with pytest.raises(ValueError, match=r"dmaddpg\.yaml: the block 'release' is named by an alias; "
                                         r"name it 'assembled_release'"):
        load_profile("dmaddpg", "smoke", baselines=tmp_path)
    with pytest.raises(ValueError, match=r"unknown profile 'huge'; allowed: .*assembled_release "
                                         r"\(aliases: apart = assembled, release = assembled_release\)"):
        load_profile("dmaddpg", "huge")


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit("usage: PYTHONPATH=. python tests/algos/test_profiles.py --write")
    GOLDEN.parent.mkdir(exist_ok=True)
    GOLDEN.write_text(json.dumps(resolved_all(), indent=1, sort_keys=True) + "\n")
    print(f"wrote {GOLDEN}")
