"""The paper's claims as data (``claims.csv``): each rule on hand-built episodes and
convergence tables whose verdict is known, and the file and section a summary writes."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from rruav_bench.suite.claims import (
    COLUMNS,
    claims_markdown,
    interval_verdict,
    leader_first_claims,
    planner_claims,
    split_rejoin_claims,
    switch_claims,
)


def eps_of(task: str, method: str, seeds: list[dict[str, list[float]]]) -> pd.DataFrame:
    """An ``episodes`` table: one dict of per-episode columns per seed."""
    frames = [pd.DataFrame(cols).assign(task=task, method=method, seed=s) for s, cols in enumerate(seeds)]
    return pd.concat(frames, ignore_index=True)


def test_an_interval_is_shown_refuted_or_neither():
    assert interval_verdict(0.1, 0.3, 0.0, above=True) == "shown"
    assert interval_verdict(-0.3, -0.1, 0.0, above=True) == "refuted"
    assert interval_verdict(-0.1, 0.3, 0.0, above=True) == "not shown"
    assert interval_verdict(-0.3, -0.1, 0.0, above=False) == "shown"  # the claim "below"
    assert interval_verdict(0.1, 0.3, 0.0, above=False) == "refuted"
    assert interval_verdict(0.8, 1.0, 0.8, above=True) == "not shown"  # strict: the threshold is not above it
    assert interval_verdict(0.8, 1.0, 0.8, above=True, inclusive=True) == "shown"  # "at least"
    assert interval_verdict(0.0, 0.0, 0.0, above=True) == "refuted"  # surely equal: "a − b > 0" is false
    assert interval_verdict(np.nan, np.nan, 0.0, above=True) == "not shown"


def test_split_and_rejoin_counts_the_successes_only():
    # every success splits and rejoins; the failures (which never do) do not count
    good = eps_of("gate", "dmaddpg", [{"success": [1, 1, 0, 0], "split_rejoin": [1, 1, 0, 0]}] * 3)
    # half the successes cross without splitting: 0.5, wholly below 0.8
    half = eps_of("gate", "maddpg", [{"success": [1] * 40, "split_rejoin": [1, 0] * 20}] * 3)
    never = eps_of("gate", "iddpg", [{"success": [0, 0], "split_rejoin": [0, 0]}])
    other = eps_of("paper", "dmaddpg", [{"success": [1], "split_rejoin": [np.nan]}])  # no wall there
    # 60 of 60 successes split and rejoin, on three seeds: shown
    many = eps_of("gate", "planner", [{"success": [1] * 20, "split_rejoin": [1] * 20}] * 3)
    rows = {r["method"]: r for r in split_rejoin_claims(pd.concat([good, half, never, other, many]))}
    assert set(rows) == {"dmaddpg", "maddpg", "iddpg", "planner"}
    # 6 of 6: the bootstrap says [1, 1]; the exact binomial interval of 6 of 6 reaches 0.025^(1/6)
    dm = rows["dmaddpg"]
    assert (dm["value"], dm["ci_high"], dm["n"], dm["verdict"]) == (1.0, 1.0, 6, "not shown")
    assert dm["ci_low"] == pytest.approx(0.025 ** (1 / 6))  # 0.54, below 0.8
    assert dm["per_seed"] == "1;1;1" and dm["task"] == "gate"
    pl = rows["planner"]
    assert pl["ci_low"] == pytest.approx(0.025 ** (1 / 60)) and pl["ci_low"] > 0.8
    assert pl["verdict"] == "shown"
    assert rows["maddpg"]["value"] == 0.5 and rows["maddpg"]["ci_high"] < 0.8 and rows["maddpg"]["n"] == 120
    assert rows["maddpg"]["verdict"] == "refuted"
    assert np.isnan(rows["iddpg"]["value"]) and rows["iddpg"]["verdict"] == "not shown"  # no success


def test_the_switch_claim_needs_both_differences_and_each_has_its_sign():
    rng = np.random.default_rng(0)
    same = [0.4, 0.6] * 25  # the same conflicts in both: a difference of 0, resampled both ways
    d = eps_of("gate", "dmaddpg", [{"formation_ratio": rng.uniform(0.6, 0.8, 50), "conflict": same}
                                   for _ in range(3)])
    m = eps_of("gate", "maddpg", [{"formation_ratio": rng.uniform(0.1, 0.3, 50), "conflict": same}
                                  for _ in range(3)])
    alone = eps_of("paper", "dmaddpg", [{"formation_ratio": [0.5], "conflict": [0.1]}])  # no maddpg there
    rows = switch_claims(pd.concat([d, m, alone]))
    assert [(r["task"], r["metric"]) for r in rows] == [("gate", "formation_ratio"), ("gate", "conflict")]
    formation, conflict = rows
    assert formation["verdict"] == "shown" and formation["ci_low"] > 0.3
    assert formation["value"] == pytest.approx(d["formation_ratio"].mean() - m["formation_ratio"].mean())
    assert conflict["value"] == 0.0 and conflict["ci_low"] < 0 < conflict["ci_high"]
    assert conflict["verdict"] == "not shown"
    assert formation["per_seed"].startswith("dmaddpg: ") and " | maddpg: " in formation["per_seed"]


def test_the_planner_comparison_takes_the_path_length_of_successes():
    # the learned method's successes fly 5.0 against the planner's 6.0; its failures wander 20.0
    learned = eps_of("gate", "dmaddpg", [{"success": [1, 1, 0, 0], "path_length": [5.0, 5.0, 20.0, 20.0]}
                                         for _ in range(3)])
    planner = eps_of("gate", "planner", [{"success": [1, 1, 1, 1], "path_length": [6.0] * 4}] * 3)
    success, path = planner_claims(pd.concat([learned, planner]))
    assert success["metric"] == "success" and success["value"] == -0.5 and success["verdict"] == "refuted"
    assert path["metric"] == "path_length_success" and path["value"] == -1.0
    assert (path["ci_low"], path["ci_high"], path["verdict"]) == (-1.0, -1.0, "shown")
    assert planner_claims(learned) == []  # no planner: nothing to compare with


def conv_of(gaps: list[float], window: int = 50, task: str = "gate") -> pd.DataFrame:
    """Convergence rows: per seed the leader at 100, the aux at 100 + gap (the earliest) and later."""
    rows = []
    for seed, gap in enumerate(gaps):
        for agent, ep in (("leader", 100.0), ("aux_0", 100.0 + gap), ("aux_1", 100.0 + gap + 30)):
            rows.append({"task": task, "method": "dmaddpg", "seed": seed, "agent": agent, "episode": ep,
                         "window": window})
    return pd.DataFrame(rows)


@pytest.mark.parametrize(("gaps", "verdict"), [
    ([60.0, 70.0, 80.0], "shown"),
    ([-60.0, -70.0, -80.0], "refuted"),
    ([60.0, 10.0, 80.0], "not shown"),  # one seed inside the smoothing window: a tie there
    ([-1.0], "not shown"),  # together, within the window: neither first
    ([60.0, np.nan], "not shown"),  # a curve that never improved
])
def test_the_leader_first_rule_is_every_seed_beyond_the_window(gaps, verdict):
    (row,) = leader_first_claims(conv_of(gaps))
    assert row["verdict"] == verdict
    assert row["per_seed"] == ";".join(f"{g:.6g}" for g in gaps)
    if np.isfinite(gaps).any():
        assert row["value"] == pytest.approx(np.nanmean(gaps))
    assert leader_first_claims(conv_of(gaps), method="maddpg") == []


def test_the_markdown_section_has_one_row_per_statement():
    rows = leader_first_claims(conv_of([60.0, 70.0, 80.0])) + split_rejoin_claims(
        eps_of("gate", "planner", [{"success": [1] * 40, "split_rejoin": [1] * 40}]))
    text = claims_markdown(pd.DataFrame(rows, columns=list(COLUMNS)))
    assert text.startswith("### The paper's claims")
    assert "+70 episodes (seeds 60 / 70 / 80)" in text and "1 [0.912, 1] of 40 successes" in text
    assert text.count("**shown**") == 2
    assert claims_markdown(pd.DataFrame(columns=list(COLUMNS))) == ""
