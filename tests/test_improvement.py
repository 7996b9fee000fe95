"""The probability of improvement of improvement.csv: by hand on tiny inputs, against
rliable's and scipy's, its two-level bootstrap (the draws of the summary's), and the
table summary.md prints."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import stats as sps

from rruav_bench.suite.results import RunKey
from rruav_bench.suite.stats import (
    METRICS,
    bootstrap_counts,
    bootstrap_means,
    difference,
    improvement,
    improvement_markdown,
    improvements,
    probability_of_improvement,
    summarize_episodes,
)
from rruav_bench.suite.summary import write_summary
from tests.run_folders import episodes_frame, seeds_of, write_run


def bernoulli(rng: np.random.Generator, *rates: float, n: int = 100) -> list[np.ndarray]:
    return [(rng.random(n) < p).astype(float) for p in rates]


def test_by_hand():
    # success 1, 0 against 0, 0, 1: the 1 beats two and ties one, the 0 ties two: (2.5 + 1) / 6
    assert probability_of_improvement(seeds_of([1, 0]), seeds_of([0, 0, 1])) == pytest.approx(7 / 12)
    # the same episodes split over seeds: pooled, the same pairs
    assert probability_of_improvement(seeds_of([1], [0]), seeds_of([0, 0], [1])) == pytest.approx(7 / 12)
    # on a 0/1 metric it is 1/2 + (difference of the success rates) / 2
    assert 0.5 + (1 / 2 - 1 / 3) / 2 == pytest.approx(7 / 12)
    assert probability_of_improvement(seeds_of([3, 1]), seeds_of([2, 2, 0])) == pytest.approx(4 / 6)
    assert probability_of_improvement(seeds_of([2]), seeds_of([2, 1])) == pytest.approx(0.75)
    assert probability_of_improvement(seeds_of([1, np.nan]), seeds_of([0])) == 1.0  # NaNs drop out
    assert np.isnan(probability_of_improvement(seeds_of([np.nan]), seeds_of([0])))


def test_it_is_rliables_with_the_episodes_as_runs():
    """For one task, rliable's probability of improvement of a (runs x 1) matrix of every episode
    of every seed against another; over tasks, rliable's is the mean of the tasks' values."""
    metrics = pytest.importorskip("rliable.metrics")
    rng = np.random.default_rng(4)
    cases = [
        (bernoulli(rng, 0.9, 0.8, 0.85), bernoulli(rng, 0.3, 0.4, 0.35)),  # 0/1 success, many ties
        (bernoulli(rng, 0.5, n=20), bernoulli(rng, 0.5, n=20)),
        ([rng.normal(0, 1, 100) for _ in range(3)], [rng.normal(0.3, 1, 100)]),  # the planner: one seed
        ([rng.integers(0, 4, 7).astype(float), rng.integers(0, 4, 5).astype(float)],
         [rng.integers(0, 4, 9).astype(float)]),
        ([np.ones(10)], [np.ones(12)]),  # every pair ties
    ]
    same = bernoulli(rng, 0.6, 0.7)
    cases.append((same, [x.copy() for x in same]))  # identical: rliable's own 1/2 branch
    for a, b in cases:
        x, y = np.concatenate(a), np.concatenate(b)
        ours = probability_of_improvement(a, b)
        theirs = float(metrics.probability_of_improvement(x[:, None], y[:, None]))
        assert ours == pytest.approx(theirs, abs=1e-12)
        u = sps.mannwhitneyu(x, y, alternative="greater").statistic
        assert ours == pytest.approx(u / (len(x) * len(y)), abs=1e-12)
    xs = np.stack([np.concatenate(cases[0][0]), rng.normal(0.0, 1.0, 300)], axis=1)  # 300 runs, 2 tasks
    ys = np.stack([np.concatenate(cases[0][1])[:200], rng.normal(0.2, 1.0, 200)], axis=1)
    per_task = [probability_of_improvement([xs[:, m]], [ys[:, m]]) for m in range(2)]
    assert np.mean(per_task) == pytest.approx(float(metrics.probability_of_improvement(xs, ys)), abs=1e-12)


def test_the_counts_are_the_summarys_bootstrap_draws():
    rng = np.random.default_rng(1)
    xs = [rng.normal(size=50) for _ in range(3)]
    counts = bootstrap_counts(xs, np.random.default_rng(0), 2000)
    assert counts.shape == (2000, 150) and (counts.sum(axis=1) == 150).all()
    means = bootstrap_means(xs, np.random.default_rng(0), 2000)
    np.testing.assert_allclose(counts @ np.concatenate(xs) / 150, means, rtol=0, atol=1e-12)
    uneven = bootstrap_counts(seeds_of([1, 2], [3, 4, 5, np.nan]), np.random.default_rng(0), 500)
    assert uneven.shape == (500, 5) and set(uneven.sum(axis=1)) <= {4.0, 5.0, 6.0}  # NaN dropped
    one = bootstrap_counts(seeds_of([1, 2, 3]), np.random.default_rng(0), 10)
    assert (one.sum(axis=1) == 3).all()  # one seed: its layouts' bootstrap


def test_on_success_the_interval_is_the_difference_interval_rescaled():
    """On a 0/1 metric each replicate's probability is 1/2 + (difference of its means) / 2, and the
    draws are those of differences.csv: the interval is the difference's, halved and shifted."""
    rng = np.random.default_rng(2)
    for a, b in ((bernoulli(rng, 0.9, 0.92, 0.95), bernoulli(rng, 0.05, 0.06)),
                 (bernoulli(rng, 0.5, 0.55, 0.45), bernoulli(rng, 0.5, 0.52, 0.48)),
                 (bernoulli(rng, 0.7, 0.8), bernoulli(rng, 0.99))):
        imp, diff = improvement(a, b), difference(a, b)
        assert imp["probability"] == pytest.approx(0.5 + diff["diff"] / 2, abs=1e-12)
        assert imp["ci_low"] == pytest.approx(0.5 + diff["ci_low"] / 2, abs=1e-12)
        assert imp["ci_high"] == pytest.approx(0.5 + diff["ci_high"] / 2, abs=1e-12)
        assert imp["verdict"] == diff["verdict"]


def test_verdicts_and_edge_cases():
    rng = np.random.default_rng(3)
    good = [rng.normal(1.0, 1.0, 100) for _ in range(3)]
    poor = [rng.normal(0.0, 1.0, 100) for _ in range(3)]
    out = improvement(good, poor)
    assert out["verdict"] == ">" and 0.5 < out["ci_low"] < out["probability"] < out["ci_high"] < 1
    assert out["n_a"] == out["n_b"] == 300
    assert improvement(poor, good)["verdict"] == "<"
    assert improvement(good, [x + 1e-9 for x in good])["verdict"] == "="
    sure = improvement(seeds_of([1] * 50, [1] * 50), seeds_of([0] * 40))
    assert (sure["probability"], sure["ci_low"], sure["ci_high"], sure["verdict"]) == (1.0, 1.0, 1.0, ">")
    tie = improvement(seeds_of([1] * 5), seeds_of([1] * 7))
    assert (tie["probability"], tie["ci_low"], tie["ci_high"], tie["verdict"]) == (0.5, 0.5, 0.5, "=")
    empty = improvement(seeds_of([np.nan]), seeds_of([1.0]))
    assert np.isnan(empty["probability"]) and empty["verdict"] == "" and empty["n_b"] == 1
    assert improvement(good, poor) == improvement(good, poor)  # seeded


def episodes_of(rows: list[tuple[str, str, int, list[float]]]) -> pd.DataFrame:
    """An episodes table (stats.episodes): ``success`` as given, ``return`` success - 1, the rest 0."""
    frames = [pd.DataFrame({m: np.zeros(len(v)) for m in METRICS})
              .assign(success=v, task=t, method=m, seed=s) for t, m, s, v in rows]
    eps = pd.concat(frames, ignore_index=True)
    return eps.assign(**{"return": eps["success"] - 1.0})


def test_the_table_and_its_markdown():
    eps = episodes_of([
        ("gate", "dmaddpg", 0, [1, 1, 1, 0]), ("gate", "dmaddpg", 1, [1, 1, 0, 0]),
        ("gate", "planner", 0, [1, 1, 1, 1]), ("gate", "iddpg", 0, [0, 0, 0, 0]),
        ("gate", "maddpg", 0, [1, 0, 0, 0]), ("gate", "other", 0, [0, 0, 0, 0]),
        ("open", "maddpg", 0, [1, 1, 1, 1]),  # no dmaddpg on open: no row
    ])
    table = improvements(eps, "p")
    assert list(table.columns) == ["profile", "task", "a", "b", "metric", "n_a", "n_b", "probability",
                                   "ci_low", "ci_high", "verdict"]
    assert list(dict.fromkeys(table["b"])) == ["maddpg", "iddpg", "planner", "other"]  # PAIRS' order first
    assert set(table["task"]) == {"gate"} and list(table["metric"][:2]) == ["success", "return"]
    got = table.set_index(["b", "metric"])
    # dmaddpg's success 5/8 against iddpg's 0/4: 1/2 + 5/16; against the planner's 4/4: 1/2 - 3/16
    assert got.loc[("iddpg", "success"), "probability"] == pytest.approx(0.5 + 5 / 16)
    assert got.loc[("planner", "success"), "probability"] == pytest.approx(0.5 - 3 / 16)
    assert got.loc[("planner", "return"), "probability"] == got.loc[("planner", "success"), "probability"]
    assert got.loc[("iddpg", "success"), ["n_a", "n_b"]].tolist() == [8, 4]
    text = improvement_markdown(table, summarize_episodes(eps, "p"))
    assert text.startswith("### Probability of improvement (improvement.csv)")
    rows = [line for line in text.splitlines() if line.startswith("| dmaddpg vs")]
    lines = {line.split("|")[1].strip(): line for line in rows}
    assert set(lines) == {"dmaddpg vs maddpg", "dmaddpg vs iddpg", "dmaddpg vs planner", "dmaddpg vs other"}
    assert "| 0.625 / 0 " in lines["dmaddpg vs iddpg"]  # the success IQMs over seeds, a / b
    assert "success IQM (a / b)" in text and "return: P(a > b)" in text
    assert improvement_markdown(table.iloc[:0], summarize_episodes(eps, "p")) == ""


def test_write_summary_writes_it_with_the_planner_counted_once(tmp_path):
    layouts = list(range(10))
    wins = [1.0] * 9 + [0.0]
    for seed in (0, 1, 2):
        write_run(tmp_path, RunKey("p", "gate", "dmaddpg", seed),  # its seeds differ in their return
                  episodes_frame(layouts, success=wins, **{"return": np.full(10, -seed)}))
        # the planner gives the same episodes on every seed: one replicate of 10 episodes
        write_run(tmp_path, RunKey("p", "gate", "planner", seed),
                  episodes_frame(layouts, success=[1.0] * 5 + [0.0] * 5), n_timesteps=0)
    write_summary(tmp_path, "p")
    table = pd.read_csv(tmp_path / "p" / "improvement.csv")
    success = table[table["metric"] == "success"].iloc[0]
    assert (success["a"], success["b"], success["n_a"], success["n_b"]) == ("dmaddpg", "planner", 30, 10)
    assert success["probability"] == pytest.approx(0.5 + (0.9 - 0.5) / 2)
    assert success["verdict"] == ">"
    md = (tmp_path / "p" / "summary.md").read_text()
    assert "### Probability of improvement" in md and "| dmaddpg vs planner |" in md
    where = [md.index(f"### {title}") for title in ("Differences", "Probability of improvement", "The paper")]
    assert where == sorted(where)
