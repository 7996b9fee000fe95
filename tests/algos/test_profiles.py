"""The profiles of ``baselines/<method>.yaml`` resolve to the values they resolved to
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


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit("usage: PYTHONPATH=. python tests/algos/test_profiles.py --write")
    GOLDEN.parent.mkdir(exist_ok=True)
    GOLDEN.write_text(json.dumps(resolved_all(), indent=1, sort_keys=True) + "\n")
    print(f"wrote {GOLDEN}")
