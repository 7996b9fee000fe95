"""The statistics of summary.csv and differences.csv: per-seed values, the two-level
bootstrap (seeds, then layouts within each seed) on data whose spread is known, the
differences' verdicts, and the IQM against rliable's."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy import stats as sps

from rruav_bench.suite.results import CONFIG_FILE, DONE_FILE, RunKey
from rruav_bench.suite.stats import (
    METRICS,
    aggregate,
    bootstrap_means,
    difference,
    drop_repeated_seeds,
    markdown,
    repeated_markdown,
    repeated_seeds,
    summarize_episodes,
    two_level_interval,
    wall_markdown,
    wall_times,
)
from tests.run_folders import seeds_of


def test_aggregate_by_hand():
    out = aggregate(seeds_of([1, 1], [2, 2], [3, 3], [4, 4]))
    assert out["n_seeds"] == 4 and out["mean"] == 2.5 and out["iqm"] == 2.5 and out["per_seed"] == "1;2;3;4"
    assert 1.0 <= out["ci_low"] < 2.5 < out["ci_high"] <= 4.0
    one = aggregate(seeds_of([0.7]))
    assert one["ci_low"] == one["ci_high"] == one["mean"] == 0.7
    same = aggregate(seeds_of([0.5, 0.5], [0.5], [0.5, 0.5, 0.5]))
    assert (same["ci_low"], same["ci_high"]) == (0.5, 0.5)
    # NaN episodes (time_to_goal of an episode that never reached) and empty seeds drop out
    nan = aggregate(seeds_of([np.nan], [1.0, np.nan, 3.0], [3.0]))
    assert nan["n_seeds"] == 2 and nan["mean"] == 2.5 and nan["per_seed"] == "2;3"
    iqm = aggregate(seeds_of(*[[v] for v in (0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 100.0)]))["iqm"]
    assert iqm == 3.5  # the middle half, 2..5
    assert aggregate([])["n_seeds"] == 0 and np.isnan(aggregate([np.array([np.nan])])["mean"])


def test_one_seed_is_the_layout_bootstrap_of_that_seed():
    x = np.random.default_rng(3).normal(0.0, 1.0, 200)
    reps = bootstrap_means([x], np.random.default_rng(0), 4000)
    se = x.std() / np.sqrt(len(x))  # the plain bootstrap's standard error of a mean
    assert reps.std() == pytest.approx(se, rel=0.05)


def test_the_bootstrap_variance_is_the_two_level_formula():
    """Over its resamples the two-level bootstrap of the grand mean has variance
    (1/S) var(seed means) + (1/S^2) sum_j var_j / n_j (both with ddof 0): the seeds'
    spread and each seed's own uncertainty. Measured on unequal seeds, within 5 %."""
    rng = np.random.default_rng(11)
    shapes = ((0.0, 1.0, 40), (1.0, 3.0, 10), (0.5, 0.5, 80), (2.0, 2.0, 25))  # mean, sd, layouts
    xs = [rng.normal(mu, sd, n) for mu, sd, n in shapes]
    s = len(xs)
    m = np.array([x.mean() for x in xs])
    expected = m.var() / s + sum(x.var() / len(x) for x in xs) / s**2
    reps = bootstrap_means(xs, np.random.default_rng(0), 20_000)
    assert reps.mean() == pytest.approx(m.mean(), abs=0.02)
    assert reps.var() == pytest.approx(expected, rel=0.05)


def test_the_interval_covers_the_true_spread_of_the_grand_mean():
    """Seeds whose means scatter with sd 1 around 0, 20 layouts each with sd 2: the grand
    mean of 100 seeds has sd sqrt(1/100 + 4/2000) = 0.110; the 95 % interval is about
    2 x 1.96 of it wide (the bootstrap also counts the layouts' noise in the seeds' spread
    once more: + 8 % expected)."""
    rng = np.random.default_rng(5)
    xs = [rng.normal(mu, 2.0, 20) for mu in rng.normal(0.0, 1.0, 100)]
    low, high = two_level_interval(xs, n_resamples=4000)
    assert (high - low) == pytest.approx(2 * 1.96 * np.sqrt(1 / 100 + 4 / 2000), rel=0.2)
    assert low < 0.0 < high


def test_with_three_seeds_it_is_wider_than_the_seed_bootstrap():
    """Three seeds of 100 Bernoulli(0.5)-like episodes whose means are 0.48, 0.50, 0.52: the
    percentile bootstrap of the three means stays inside [0.48, 0.52] (ten distinct
    resamples); the layouts' own noise (sd of each seed's mean about 0.05) widens it."""
    xs = [np.r_[np.ones(k), np.zeros(100 - k)] for k in (48, 50, 52)]
    means = np.array([x.mean() for x in xs])
    seed_only = sps.bootstrap((means,), np.mean, n_resamples=10_000, method="percentile",
                              rng=np.random.default_rng(0)).confidence_interval
    assert 0.48 <= seed_only.low and seed_only.high <= 0.52
    low, high = two_level_interval(xs)
    assert low < 0.46 and high > 0.54
    assert (high - low) > 2 * (seed_only.high - seed_only.low)


def test_difference_verdicts():
    rng = np.random.default_rng(2)
    good = [(rng.random(100) < p).astype(float) for p in (0.9, 0.88, 0.92)]
    poor = [(rng.random(100) < p).astype(float) for p in (0.5, 0.55, 0.45)]
    like = [(rng.random(100) < p).astype(float) for p in (0.89, 0.9, 0.91)]
    d = difference(good, poor)
    assert d["verdict"] == ">" and d["ci_low"] > 0
    assert d["diff"] == pytest.approx(np.mean([x.mean() for x in good]) - np.mean([x.mean() for x in poor]))
    assert difference(poor, good)["verdict"] == "<"
    same = difference(good, like)
    assert same["verdict"] == "=" and same["ci_low"] < 0 < same["ci_high"]
    assert difference(good, [np.array([np.nan])])["verdict"] == ""


def test_seeded():
    xs = seeds_of([0, 1, 1, 0], [1, 1, 1, 0], [0, 0, 1])
    assert two_level_interval(xs) == two_level_interval(xs)
    assert two_level_interval(xs, seed=1) != two_level_interval(xs)


def test_iqm_is_rliables():
    metrics = pytest.importorskip("rliable.metrics")
    rng = np.random.default_rng(9)
    for n in (1, 3, 5, 8, 10):
        per_seed = rng.normal(0.0, 1.0, n)
        ours = aggregate([np.array([v]) for v in per_seed])["iqm"]
        assert ours == pytest.approx(float(metrics.aggregate_iqm(per_seed[:, None])), abs=1e-12)


def test_the_table_header_counts_each_methods_seeds_while_a_sweep_fills_in():
    import pandas as pd

    def summary(seeds: dict[str, int]) -> pd.DataFrame:
        return pd.DataFrame([dict(task="gate", method=m, metric="success", mean=0.5, ci_low=0.5, ci_high=0.5,
                                  n_seeds=n, per_seed=";".join(["0.5"] * n)) for m, n in seeds.items()])

    header = markdown(summary({"planner": 3, "dmaddpg": 1})).splitlines()[0]
    assert header == "### gate (seeds: dmaddpg 1, planner 3; mean [95 % two-level bootstrap interval])"
    assert markdown(summary({"planner": 3, "dmaddpg": 3})).startswith("### gate (3 seeds; mean")
    assert markdown(summary({"planner": 1})).startswith("### gate (1 seed; mean")


def test_the_wall_time_sums_each_finished_runs_run_json(tmp_path):
    for task, method, seed, wall in (("gate", "dmaddpg", 0, 3000.0), ("gate", "dmaddpg", 1, 2400.0),
                                     ("paper", "planner", 0, 12.0), ("paper", "iddpg", 0, None)):
        run = RunKey("p", task, method, seed).path(tmp_path)
        run.mkdir(parents=True)
        (run / CONFIG_FILE).write_text("{}")
        if wall is not None:  # the IDDPG run is unfinished: no run.json, not counted
            (run / DONE_FILE).write_text(json.dumps({"train_seconds": wall - 10, "wall_seconds": wall}))
    times = wall_times(tmp_path, "p")
    assert list(times["wall_seconds"]) == [3000.0, 2400.0, 12.0] and times["train_seconds"].iloc[0] == 2990.0
    text = wall_markdown(times)
    assert "| gate   | dmaddpg  |      2 |                   90   |      45   |" in text
    assert "All 3 runs, summed: 1.50 h" in text  # (3000 + 2400 + 12) s
    assert "CPU time" not in text  # no run recorded its cpu_seconds
    assert wall_markdown(times.iloc[:0]) == ""


def test_the_cpu_time_sums_the_runs_that_recorded_it(tmp_path):
    for seed, cpu in ((0, 7200.0), (1, 3600.0), (2, None)):  # seed 2: resumed from an older checkpoint
        run = RunKey("p", "gate", "dmaddpg", seed).path(tmp_path)
        run.mkdir(parents=True)
        (run / CONFIG_FILE).write_text("{}")
        (run / DONE_FILE).write_text(json.dumps({"train_seconds": 3500.0, "wall_seconds": 3600.0,
                                                 "cpu_seconds": cpu}))
    times = wall_times(tmp_path, "p")
    assert list(times["cpu_seconds"].fillna(-1.0)) == [7200.0, 3600.0, -1.0]
    text = wall_markdown(times)
    assert "CPU time (the 2 of 3 runs that recorded it): 3.00 h" in text
    assert "CPU time: 2.00 h" in wall_markdown(times.iloc[:1])



def test_a_seed_that_repeats_another_is_one_replicate():
    """A scripted method gives the same episodes on every seed: those seeds are one
    replicate (its interval is the one seed's layout bootstrap, not a third of its
    variance); seeds that differ anywhere stay, a learned method's included."""
    import pandas as pd

    rng = np.random.default_rng(5)
    layouts = rng.uniform(0, 1, (40, len(METRICS) + 1))

    def seed_rows(method: str, seed: int, values: np.ndarray) -> pd.DataFrame:
        frame = pd.DataFrame(values, columns=[*METRICS, "split_rejoin"])
        return frame.assign(task="gate", method=method, seed=seed)

    other = layouts.copy()
    other[7, 0] += 1e-9  # one value of one layout differs: another replicate
    eps = pd.concat([seed_rows("planner", s, layouts) for s in (0, 1, 2)]
                    + [seed_rows("dmaddpg", 0, layouts), seed_rows("dmaddpg", 1, other)], ignore_index=True)
    repeated = repeated_seeds(eps)
    assert repeated.to_dict("records") == [{"task": "gate", "method": "planner", "seed": 1, "same_as": 0},
                                           {"task": "gate", "method": "planner", "seed": 2, "same_as": 0}]
    kept = drop_repeated_seeds(eps, repeated)
    assert sorted(set(zip(kept["method"], kept["seed"], strict=True))) == [
        ("dmaddpg", 0), ("dmaddpg", 1), ("planner", 0)]
    table = summarize_episodes(kept, "p").set_index(["method", "metric"])
    one = aggregate([layouts[:, 0]])
    assert table.loc[("planner", METRICS[0]), "n_seeds"] == 1
    assert table.loc[("planner", METRICS[0]), "ci_low"] == one["ci_low"]
    assert table.loc[("dmaddpg", METRICS[0]), "n_seeds"] == 2
    three = aggregate([layouts[:, 0]] * 3)  # what counting the copies would report: narrower
    assert three["ci_high"] - three["ci_low"] < 0.7 * (one["ci_high"] - one["ci_low"])
    assert repeated_markdown(repeated).endswith("planner on `gate`: seeds 1, 2 = seed 0.\n")
    assert repeated_markdown(repeated.iloc[:0]) == "" and drop_repeated_seeds(eps, repeated.iloc[:0]) is eps
