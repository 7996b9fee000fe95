"""What the throughput benches share: the machine they ran on, robust statistics of
repeated timings, the met / missed verdict, and a Markdown report that is printed
as it grows and written atomically at the end.

``bench/`` is on ``sys.path`` when one of its scripts is run, so they
``import benchlib``.
"""

from __future__ import annotations

import datetime as dt
import importlib.metadata
import os
import platform
import statistics
import sys
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from rruav_bench.io import atomic_write_text

__all__ = [
    "Report",
    "Samples",
    "command_line",
    "cpu_flags",
    "cpu_model",
    "load_average",
    "usable_cores",
    "verdict",
    "versions",
]


# ----------------------------------------------------------------------------------
# the machine
# ----------------------------------------------------------------------------------
def cpuinfo_field(key: str) -> str:
    """The first ``key: value`` line of /proc/cpuinfo, '' where there is none."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith(key):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return ""


def cpu_model() -> str:
    return cpuinfo_field("model name") or platform.processor() or platform.machine() or "unknown"


def cpu_flags() -> set[str]:
    return set(cpuinfo_field("flags").split())


def usable_cores() -> int:
    """The cores this process may run on (its affinity), not the machine's."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def load_average() -> str:
    """The 1 / 5 / 15 minute load: other processes on the machine disturb the timings."""
    if not hasattr(os, "getloadavg"):
        return "unknown"
    return " / ".join(f"{v:.2f}" for v in os.getloadavg()) + " (1 / 5 / 15 min)"


def versions(dists: Iterable[str]) -> str:
    """``python X, dist Y, ...``, naming the distributions that are not installed."""
    out = [f"python {platform.python_version()}"]
    for dist in dists:
        try:
            out.append(f"{dist} {importlib.metadata.version(dist)}")
        except importlib.metadata.PackageNotFoundError:
            out.append(f"{dist} (not installed)")
    return ", ".join(out)


def command_line() -> str:
    """How this bench was started, as a user would type it."""
    return "python " + " ".join([Path(sys.argv[0]).as_posix(), *sys.argv[1:]])


# ----------------------------------------------------------------------------------
# timings and verdicts
# ----------------------------------------------------------------------------------
@dataclass
class Samples:
    """Repeated timings of one thing (seconds per call, one per round)."""

    values: list[float] = field(default_factory=list)

    def add(self, seconds: float) -> None:
        self.values.append(seconds)

    @property
    def median(self) -> float:
        return statistics.median(self.values)

    @property
    def best(self) -> float:
        """The fastest round: the least disturbed by other jobs."""
        return min(self.values)

    @property
    def half_iqr(self) -> float:
        """Half the interquartile range relative to the median; 0 below two rounds."""
        if len(self.values) < 2:
            return 0.0
        q1, _, q3 = statistics.quantiles(self.values, n=4, method="inclusive")
        return (q3 - q1) / 2 / self.median

    @property
    def slowest_over_fastest(self) -> float:
        return max(self.values) / self.best


def verdict(value: float, goal: float | None) -> str:
    """``met`` / ``missed`` against a lower bound, ``n/a`` for a value not measured
    (NaN), '' without a goal."""
    if goal is None:
        return ""
    if value != value:  # NaN
        return "n/a"
    return "met" if value >= goal else "missed"


# ----------------------------------------------------------------------------------
# the report
# ----------------------------------------------------------------------------------
@dataclass
class Report:
    """Markdown lines, printed as they are added (a long bench shows its progress)."""

    lines: list[str] = field(default_factory=list)
    echo: Callable[[str], None] = lambda line: print(line, flush=True)

    def __call__(self, line: str = "") -> None:
        self.lines.append(line)
        self.echo(line)

    def extend(self, lines: Sequence[str]) -> None:
        for line in lines:
            self(line)

    def header(self, extra: Sequence[str] = (), load_at_start: str | None = None) -> None:
        """Date, command, CPU and load: what a reader needs to weigh the numbers
        (``load_at_start``: :func:`load_average` taken before the timings, if the
        header is written after them)."""
        self(f"- date: {dt.datetime.now().astimezone():%Y-%m-%d %H:%M %Z}")
        self(f"- command: `{command_line()}`")
        self(f"- CPU: {cpu_model()}; {os.cpu_count() or 1} logical cores ({usable_cores()} usable)")
        self.extend(extra)
        self(f"- load average at start: {load_at_start or load_average()}")

    def write(self, path: Path | None) -> None:
        """Write the report atomically (nothing half-written on a crash)."""
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_text(path, "\n".join(self.lines) + "\n")
