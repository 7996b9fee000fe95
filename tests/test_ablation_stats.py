"""The ablation grid's statistics (issue 39): cells against the default, paired by seed and
layout, on hand-built grids whose differences are known exactly."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from rruav_bench.suite.ablation_stats import (
    CELLS_FILE,
    ablation_claims,
    all_verdict,
    cell_differences,
    cell_episodes,
    paired_difference,
    seed_scores,
    success_verdict,
    target_check,
    write_ablation_summary,
)
from rruav_bench.suite.stats import difference
from tests.ablation_grids import LAYOUTS, PROFILE, cell, flat, write_grid


def row(diffs: pd.DataFrame, task: str, name: str, metric: str) -> dict[str, object]:
    part = diffs[(diffs["task"] == task) & (diffs["cell"] == name) & (diffs["metric"] == metric)]
    assert len(part) == 1, (task, name, metric)
    return part.iloc[0].to_dict()


def plain(task: str, name: str, seed: int) -> pd.DataFrame:
    """Every cell alike: success on every layout, formation ratio varying by layout and seed."""
    frame = flat(task, name, seed, success=1.0, time_to_goal=50.0 + seed)
    frame["formation_ratio"] = [0.1 * i + 0.01 * seed for i in range(len(frame))]
    return frame


def test_a_cell_equal_to_the_default_differs_by_exactly_zero(tmp_path):
    alias = cell("alias", "mechanism", ["gate"], runs={"gate": f"{PROFILE}/gate/default"})
    write_grid(tmp_path, [cell("default", "mechanism", ["gate"]), cell("k_0.5", "mechanism", ["gate"]),
                          alias], plain)
    diffs = cell_differences(cell_episodes(tmp_path, PROFILE))
    assert set(diffs["cell"]) == {"k_0.5", "alias"}
    for name in ("k_0.5", "alias"):
        for metric in ("success", "formation_ratio", "time_to_goal"):
            r = row(diffs, "gate", name, metric)
            assert (r["diff"], r["ci_low"], r["ci_high"], r["n_seeds"]) == (0.0, 0.0, 0.0, 3)
            assert r["per_seed"] == "0;0;0"
        assert row(diffs, "gate", name, "success")["verdict"] == "no measurable effect"


def test_success_one_lower_on_every_layout_is_needed_and_one_higher_hurts(tmp_path):
    def episodes(task: str, name: str, seed: int) -> pd.DataFrame:
        return flat(task, name, seed, success={"default": 1.0, "no_dr": 0.0}.get(name, 1.0))

    write_grid(tmp_path, [cell("default", "mechanism", ["gate"]), cell("no_dr", "terms", ["gate"])], episodes)
    r = row(cell_differences(cell_episodes(tmp_path, PROFILE)), "gate", "no_dr", "success")
    assert (r["diff"], r["ci_low"], r["ci_high"], r["verdict"]) == (-1.0, -1.0, -1.0, "needed")
    assert r["per_seed"] == "-1;-1;-1" and r["group"] == "terms" and r["against"] == "default"
    flipped = paired_difference([np.ones(4)] * 3, [np.zeros(4)] * 3)
    assert (flipped["diff"], flipped["ci_low"], flipped["ci_high"]) == (1.0, 1.0, 1.0)


def test_the_verdict_needs_the_interval_off_zero():
    assert success_verdict(-0.3, -0.01) == "needed" and success_verdict(0.01, 0.2) == "hurts"
    assert success_verdict(-0.1, 0.0) == success_verdict(0.0, 0.0) == "no measurable effect"
    assert success_verdict(np.nan, np.nan) == "not testable"


def test_pairing_removes_the_layouts_spread_that_the_unpaired_difference_keeps():
    rng = np.random.default_rng(3)
    default = [rng.uniform(0, 20, 100) for _ in range(3)]
    cell_values = [x + 0.5 for x in default]
    paired = paired_difference(cell_values, default)
    assert paired["diff"] == pytest.approx(0.5)
    assert paired["ci_low"] == pytest.approx(0.5, abs=1e-12)
    assert paired["ci_high"] == pytest.approx(0.5, abs=1e-12)
    unpaired = difference(cell_values, default)
    assert unpaired["ci_low"] < 0.0 < 1.0 < unpaired["ci_high"]  # wide: it cannot tell 0.5 from 0


def test_a_seed_with_no_finite_value_on_one_side_drops_out():
    nan = np.full(4, np.nan)
    a = [np.array([10.0, np.nan, 20.0, np.nan]), nan, np.array([1.0, 1.0, 1.0, 1.0])]
    b = [np.array([5.0, 5.0, np.nan, 5.0]), np.ones(4), np.zeros(4)]
    out = paired_difference(a, b)
    assert out["diff"] == pytest.approx((10.0 + 1.0) / 2)  # seed 0: 15 − 5; seed 2: 1 − 0; seed 1 out
    assert out["per_seed"] == "10;nan;1"
    assert np.isfinite(out["ci_low"]) and out["ci_low"] <= out["ci_high"]
    none = paired_difference([nan], [np.ones(4)])
    assert np.isnan(none["diff"]) and np.isnan(none["ci_low"]) and np.isnan(none["ci_high"])


def test_the_same_seed_gives_the_same_interval():
    rng = np.random.default_rng(5)
    a, b = [rng.random(100) for _ in range(3)], [rng.random(100) for _ in range(3)]
    first, again = paired_difference(a, b, seed=7), paired_difference(a, b, seed=7)
    assert first == again
    other = paired_difference(a, b, seed=8)
    assert (other["ci_low"], other["ci_high"]) != (first["ci_low"], first["ci_high"])
    assert other["diff"] == first["diff"]


def test_unaligned_inputs_are_refused_naming_what_differs(tmp_path):
    with pytest.raises(ValueError, match="a has 3 seed"):
        paired_difference([np.ones(4)] * 3, [np.ones(4)] * 2)
    with pytest.raises(ValueError, match=r"seed 1 .*a has 4 layouts, b has 3"):
        paired_difference([np.ones(4)] * 3, [np.ones(4), np.ones(3), np.ones(4)])

    def episodes(task: str, name: str, seed: int) -> pd.DataFrame:
        layouts = (11, 12, 13, 99) if (name, seed) == ("no_pr", 1) else LAYOUTS
        return flat(task, name, seed, layouts, success=1.0)

    write_grid(tmp_path, [cell("default", "mechanism", ["gate"]), cell("no_pr", "terms", ["gate"])], episodes)
    with pytest.raises(ValueError, match=r"gate, seed 1: cells 'no_pr' and 'default' .*only no_pr: \[99\]; "
                                         r"only default: \[14\]"):
        cell_differences(cell_episodes(tmp_path, PROFILE))


def test_an_unfinished_or_missing_seed_is_skipped_and_reported(tmp_path):
    base = write_grid(tmp_path, [cell("default", "mechanism", ["gate"]), cell("no_pr", "terms", ["gate"])],
                      plain)
    (base / "gate" / "no_pr" / "seed_2" / "run.json").unlink()  # still training
    eps = cell_episodes(tmp_path, PROFILE)
    assert eps.attrs["skipped"] == [("gate", "no_pr", 2)]
    assert set(eps.loc[eps["cell"] == "no_pr", "seed"]) == {0, 1}
    assert list(eps.columns[:5]) == ["task", "cell", "group", "seed", "layout_seed"]
    assert len(eps) == 5 * len(LAYOUTS)
    assert row(cell_differences(eps), "gate", "no_pr", "success")["n_seeds"] == 2
    md = write_ablation_summary(tmp_path, PROFILE)[-1]
    assert "Some seeds not finished: `gate/no_pr` (seed 2)." in md.read_text().splitlines()[-1]


def test_runs_are_read_where_cells_json_points_and_only_on_its_tasks(tmp_path):
    def episodes(task: str, name: str, seed: int) -> pd.DataFrame:
        return flat(task, name, seed, success=0.0 if name == "no_shield" else 1.0, obstacle_collisions=3.0)

    cells = [cell("default", "mechanism", ["gate", "paper"], runs={"paper": "quick/paper/dmaddpg"}),
             cell("no_shield", "additions", ["paper"])]
    write_grid(tmp_path, cells, episodes)
    eps = cell_episodes(tmp_path, PROFILE)
    assert set(map(tuple, eps[["task", "cell"]].drop_duplicates().to_numpy())) == {
        ("gate", "default"), ("paper", "default"), ("paper", "no_shield")}
    assert (eps["obstacle_collision_rate"] == 1.0).all()  # a count of steps, read as a flag per episode
    diffs = cell_differences(eps)
    assert set(diffs["task"]) == {"paper"} and row(diffs, "paper", "no_shield", "success")["diff"] == -1.0


def claim_grid(tmp_path, with_lambda1: bool = True):
    """``paper``: λ1 = 0.3 with the shield off touches obstacles on every episode, the shield off
    alone never; λ3 = 2.0 holds the '+' 0.2 less and splits once more, shield on or off."""
    def episodes(task: str, name: str, seed: int) -> pd.DataFrame:
        lambda3 = name.startswith("lambda3")
        return flat(task, name, seed, success=1.0, formation_ratio=0.6 - 0.2 * lambda3 + 0.01 * seed,
                    splits=1.0 + lambda3, obstacle_collisions=4.0 if name.startswith("lambda1") else 0.0)

    cells = [cell("default", "mechanism", ["gate", "paper"]), cell("no_shield", "additions", ["paper"]),
             cell("lambda3_2.0", "lambda", ["paper"]), cell("lambda3_2.0-no_shield", "shield", ["paper"])]
    if with_lambda1:
        cells.append(cell("lambda1_0.3-no_shield", "shield", ["paper"]))
    write_grid(tmp_path, cells, episodes)
    eps = cell_episodes(tmp_path, PROFILE)
    return ablation_claims(cell_differences(eps), eps)


def test_the_claims_by_hand(tmp_path):
    claims = claim_grid(tmp_path).set_index(["claim", "task", "cell", "metric"])
    lambda1 = claims.loc[("lambda1", "paper", "lambda1_0.3-no_shield", "obstacle_collision_rate")]
    assert lambda1[["against", "value", "ci_low", "ci_high"]].tolist() == ["no_shield", 1, 1, 1]
    assert lambda1["verdict"] == "shown" and lambda1["n"] == 3
    for name, against in (("lambda3_2.0", "default"), ("lambda3_2.0-no_shield", "no_shield")):
        ratio = claims.loc[("lambda3", "paper", name, "formation_ratio")]
        assert ratio["against"] == against and ratio["value"] == pytest.approx(-0.2)
        assert ratio["verdict"] == "shown"
        splits = claims.loc[("lambda3", "paper", name, "splits")]
        assert splits[["value", "verdict"]].tolist() == [1.0, "shown"]
        assert claims.loc[("lambda3", "paper", name, "formation_ratio+splits")]["verdict"] == "shown"
    gate = claims.loc[("lambda3", "gate", "lambda3_2.0")]  # the grid has λ3 = 2.0 on paper only
    assert set(gate["verdict"]) == {"not testable"}


def test_a_claim_whose_cell_is_absent_is_not_testable(tmp_path):
    claims = claim_grid(tmp_path, with_lambda1=False)
    lambda1 = claims[claims["claim"] == "lambda1"]
    assert len(lambda1) == 1 and lambda1["verdict"].iloc[0] == "not testable"
    assert np.isnan(lambda1["value"].iloc[0]) and lambda1["n"].iloc[0] == 0
    assert set(claims.loc[claims["task"] == "paper", "verdict"]) == {"shown", "not testable"}


def test_the_rule_for_statements_that_must_all_hold():
    assert all_verdict(["shown", "shown"]) == "shown"
    assert all_verdict(["shown", "refuted"]) == all_verdict(["not shown", "refuted"]) == "refuted"
    assert all_verdict(["shown", "not shown"]) == "not shown"
    assert all_verdict(["not testable", "not testable"]) == "not testable"


def test_the_summary_files(tmp_path):
    claim_grid(tmp_path)
    diffs_csv, claims_csv, scores_csv, md = write_ablation_summary(tmp_path, PROFILE)
    assert {p.parent for p in (diffs_csv, claims_csv, scores_csv, md)} == {tmp_path / PROFILE}
    diffs = pd.read_csv(diffs_csv)
    assert set(diffs["metric"]) == {"success", "split_rejoin", "formation_ratio", "obstacle_collision_rate",
                                    "module_contact_steps", "conflict", "time_to_goal"}
    assert set(diffs.loc[diffs["metric"] != "success", "verdict"].fillna("")) == {""}
    assert set(pd.read_csv(claims_csv)["claim"]) == {"lambda1", "lambda3"}
    text = md.read_text()
    order = [text.index(s) for s in ("### paper: each cell against `default` on success",
                                     "### The paper's claims", "### Each cell's own scores",
                                     "### Every metric", "All runs of the grid")]
    assert order == sorted(order)
    assert "| lambda3_2.0 " in text and "**+1 [1, 1]**" in text  # the λ3 cell's splits, bold


def test_the_cells_file_is_the_one_the_sweep_writes():
    from rruav_bench.suite import ablation

    assert CELLS_FILE == ablation.CELLS_FILE


def loop_paired_difference(a, b, seed, n_resamples, confidence=0.95):
    """The bootstrap of :func:`paired_difference` written as plain loops over the same draws."""
    lengths = np.array([len(x) for x in a])
    width = lengths.max()
    rng = np.random.default_rng(seed)
    rows = rng.integers(0, len(a), size=(n_resamples, len(a)))
    cols = rng.integers(0, lengths[rows][..., None], size=(n_resamples, len(a), width))
    replicates = []
    for r in range(n_resamples):
        per_seed = []
        for k, j in enumerate(rows[r]):
            pick = cols[r, k, : lengths[j]]
            xa, xb = a[j][pick], b[j][pick]
            if np.isfinite(xa).any() and np.isfinite(xb).any():
                per_seed.append(np.nanmean(xa) - np.nanmean(xb))
        if per_seed:
            replicates.append(np.mean(per_seed))
    tail = 100 * (1 - confidence) / 2
    return np.percentile(replicates, [tail, 100 - tail])


def test_the_vectorised_bootstrap_is_the_plain_loop():
    rng = np.random.default_rng(11)
    a = [rng.random(n) for n in (7, 5, 6)]  # seeds of different lengths, NaNs on both sides
    b = [rng.random(n) for n in (7, 5, 6)]
    a[0][[1, 4]] = np.nan
    b[2][:] = np.nan  # seed 2 drops out of every replicate that draws it
    b[1][3] = np.nan
    out = paired_difference(a, b, seed=4, n_resamples=300)
    low, high = loop_paired_difference(a, b, seed=4, n_resamples=300)
    assert (out["ci_low"], out["ci_high"]) == pytest.approx((low, high), abs=1e-12)
    expected = np.mean([np.nanmean(a[j]) - np.nanmean(b[j]) for j in (0, 1)])
    assert out["diff"] == pytest.approx(expected)


def test_ten_thousand_resamples_of_three_seeds_by_a_hundred_layouts_are_fast():
    import time

    rng = np.random.default_rng(2)
    a, b = [rng.random(100) for _ in range(3)], [rng.random(100) for _ in range(3)]
    a[1][5] = np.nan  # the masked path, not the all-finite one
    started = time.process_time()
    paired_difference(a, b, seed=123)  # a seed no other test uses: the draws are not cached yet
    assert time.process_time() - started < 1.0


def test_a_grid_with_nothing_finished_yet_still_writes_its_summary(tmp_path):
    claim_grid(tmp_path)
    for done in tmp_path.glob("*/*/*/seed_*/run.json"):
        done.unlink()
    diffs_csv, claims_csv, scores_csv, md = write_ablation_summary(tmp_path, PROFILE)
    assert md.parent == tmp_path / PROFILE and pd.read_csv(diffs_csv).empty and pd.read_csv(scores_csv).empty
    assert set(pd.read_csv(claims_csv)["verdict"]) == {"not testable"}
    text = md.read_text()
    assert "No cell has a finished run" in text
    assert "Left out, not finished (no run.json) or missing: 18 run(s)." in text
    assert "No seed finished (6): `gate/default`, `paper/default`, " in text
    assert "`paper/lambda1_0.3-no_shield`." in text and "Some seeds" not in text


def test_split_and_rejoin_is_counted_on_the_successes_only(tmp_path):
    """eval.csv scores ``split_rejoin`` 0 on a failed episode; the difference is of the
    share of the *successes* that split and rejoin (the learning target, claim (a)): the
    default succeeds on 2 of 4 layouts and splits on both (share 1), the cell succeeds on
    all 4 and splits on 2 (share 0.5), so −0.5, not the all-episode 0.5 − 0.5 = 0."""
    def episodes(task: str, name: str, seed: int) -> pd.DataFrame:
        frame = flat(task, name, seed)
        if name == "default":
            frame["success"], frame["split_rejoin"] = [1.0, 1.0, 0.0, 0.0], [1.0, 1.0, 0.0, 0.0]
        else:
            frame["success"], frame["split_rejoin"] = [1.0, 1.0, 1.0, 1.0], [1.0, 0.0, 1.0, 0.0]
        return frame

    write_grid(tmp_path, [cell("default", "mechanism", ["gate"]), cell("no_pr", "terms", ["gate"])], episodes)
    d = row(cell_differences(cell_episodes(tmp_path, PROFILE)), "gate", "no_pr", "split_rejoin")
    assert d["diff"] == pytest.approx(-0.5)


def table_rows(markdown: str) -> list[list[str]]:
    """The rows of every table in ``markdown``, each a list of its stripped cells."""
    return [[c.strip() for c in line.strip().strip("|").split("|")]
            for line in markdown.splitlines() if line.startswith("|")]


def target_grid(tmp_path):
    """The default on `gate`: seed 0 succeeds on 4 of 4 layouts and splits on all 4; seed 1
    succeeds on 3 (0.75 < 0.80) and splits on 2 of them (2/3); seed 2 has not finished.
    `paper`'s target is met by every seed (success 1 against 0.70)."""
    def episodes(task: str, name: str, seed: int) -> pd.DataFrame:
        frame = flat(task, name, seed, success=1.0)
        frame["split_rejoin"] = 1.0
        if (task, name, seed) == ("gate", "default", 1):
            frame["success"], frame["split_rejoin"] = [1.0, 1.0, 1.0, 0.0], [1.0, 1.0, 0.0, 0.0]
        return frame

    targets = {"gate": {"success": 0.8, "split_rejoin": 0.7}, "paper": {"success": 0.7}}
    write_grid(tmp_path, [cell("default", "mechanism", ["gate", "paper"]), cell("no_pr", "terms", ["gate"])],
               episodes, targets=targets)
    (tmp_path / PROFILE / "gate" / "default" / "seed_2" / "run.json").unlink()


def test_each_seeds_own_scores_and_the_defaults_targets_by_hand(tmp_path):
    target_grid(tmp_path)
    scores = seed_scores(cell_episodes(tmp_path, PROFILE))
    gate = scores[(scores["task"] == "gate") & (scores["cell"] == "default")].set_index("seed")
    assert list(gate.index) == [0, 1]  # seed 2 is not finished
    assert gate.loc[1, "success"] == 0.75 and gate.loc[1, "split_rejoin"] == pytest.approx(2 / 3)
    assert list(scores.loc[scores["cell"] == "no_pr", "group"]) == ["terms"] * 3
    doc = json.loads((tmp_path / PROFILE / CELLS_FILE).read_text())
    check = target_check(scores, doc).set_index(["task", "seed", "metric"])
    assert check.loc[("gate", 0, "success"), "met"] == "yes"
    assert check.loc[("gate", 1, "success"), ["value", "target", "met"]].tolist() == [0.75, 0.8, "no"]
    assert check.loc[("gate", 1, "split_rejoin"), "met"] == "no"
    unfinished = check.loc[("gate", 2, "success")]
    assert unfinished["met"] == "" and np.isnan(unfinished["value"])
    assert set(check.loc["paper", "met"]) == {"yes"} and ("paper", 0, "split_rejoin") not in check.index


def test_the_summary_says_first_whether_the_default_meets_its_targets(tmp_path):
    target_grid(tmp_path)
    text = write_ablation_summary(tmp_path, PROFILE)[-1].read_text()
    assert text.index("### The default against its learning targets") < text.index("### gate: each cell")
    assert ("`gate`: **missed** on seed(s) 1: the cells' differences on `gate` are measured from a default "
            "that does not learn at this budget.") in text
    assert "`paper`: met on each of the 3 seeds." in text
    rows = table_rows(text)
    assert ["0", "1", "1", "yes"] in rows and ["1", "0.75", "0.667", "no"] in rows
    assert ["2", "–", "–", "not finished"] in rows
    # each cell's own scores: gate's default over its 2 finished seeds (split_rejoin 1 and 2/3)
    assert ["default", "2", "0.875", "0.833", "0", "0", "1 / 0.75"] in rows
    assert ["no_pr", "3", "1", "1", "0", "0", "1 / 1 / 1"] in rows


def test_a_grid_whose_finished_seeds_meet_the_targets_says_which_are_still_open(tmp_path):
    target_grid(tmp_path)
    bad = tmp_path / PROFILE / "gate" / "default" / "seed_1" / "run.json"
    bad.unlink()
    text = write_ablation_summary(tmp_path, PROFILE)[-1].read_text()
    assert "`gate`: met on 1 of 3 seeds so far; not finished: seed(s) 1, 2." in text
    assert "missing: 2 run(s). Some seeds not finished: `gate/default` (seed 1, 2).\n" in text
