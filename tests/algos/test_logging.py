"""The learners' loggers: nothing written anywhere unless asked (SB3's default
logger makes an empty tempdir/SB3-<time> folder per model and per learn)."""

from __future__ import annotations

import tempfile

import pytest

from rruav_bench.algos.registry import build
from rruav_bench.suite.runner import learn_until


@pytest.mark.parametrize("method", ["dmaddpg", "iddpg"])
def test_training_writes_no_log_folder(tmp_path, monkeypatch, method):
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    model, _, _ = build(method, task="open", profile="smoke", seed=0,
                        overrides={"learning_starts": 64, "buffer_size": 10_000})
    learn_until(model, 400)
    assert model.num_timesteps >= 400
    assert list(tmp_path.iterdir()) == []
