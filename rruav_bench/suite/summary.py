"""A profile's summary files: ``summary.csv``, ``differences.csv``, ``improvement.csv``, ``claims.csv``
and ``summary.md``."""

from __future__ import annotations

from pathlib import Path

from rruav_bench.io import atomic_write_csv, atomic_write_text
from rruav_bench.suite.claims import claims_markdown, claims_of
from rruav_bench.suite.results import (
    CLAIMS_CSV,
    DIFFERENCES_CSV,
    IMPROVEMENT_CSV,
    SUMMARY_CSV,
    SUMMARY_MD,
    read_failures,
)
from rruav_bench.suite.stats import (
    all_episodes,
    convergence,
    convergence_markdown,
    differences,
    differences_markdown,
    drop_repeated_seeds,
    failures_markdown,
    improvement_markdown,
    improvements,
    markdown,
    repeated_markdown,
    repeated_seeds,
    split_markdown,
    split_sites,
    summarize_episodes,
    wall_markdown,
    wall_times,
)


def write_summary(root: str | Path, profile: str) -> tuple[Path, Path]:
    """Write ``results/<profile>/summary.csv``, ``differences.csv``, ``improvement.csv``,
    ``claims.csv`` and ``summary.md``; return the paths of the first and the last."""
    every, conv = all_episodes(root, profile), convergence(root, profile)  # each read once
    repeated = repeated_seeds(every)
    eps = drop_repeated_seeds(every, repeated)
    summary, diffs, table = summarize_episodes(eps, profile), differences(eps, profile), claims_of(eps, conv)
    base = Path(root) / profile
    csv = atomic_write_csv(base / SUMMARY_CSV, summary)
    atomic_write_csv(base / DIFFERENCES_CSV, diffs)
    better = improvements(eps, profile)
    atomic_write_csv(base / IMPROVEMENT_CSV, better)
    atomic_write_csv(base / CLAIMS_CSV, table)
    parts = (repeated_markdown(repeated), markdown(summary), differences_markdown(diffs),
             improvement_markdown(better, summary), claims_markdown(table), convergence_markdown(conv),
             split_markdown(split_sites(root, profile)), wall_markdown(wall_times(root, profile)),
             failures_markdown(read_failures(root, profile)))
    md = atomic_write_text(base / SUMMARY_MD, "\n".join(part for part in parts if part))
    return csv, md


__all__ = ["write_summary"]
