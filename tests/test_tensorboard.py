"""``--tensorboard DIR``: both learners write their training scalars through SB3's
logger as TensorBoard events, and the run's results do not change."""

from __future__ import annotations

import pytest

pytest.importorskip("tensorboard")
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from rruav_bench.cli import main
from rruav_bench.suite.results import RunKey


def scalars(folder) -> set[str]:
    acc = EventAccumulator(str(folder))
    acc.Reload()
    return set(acc.Tags()["scalars"])


@pytest.mark.parametrize("method, expected", [
    ("dmaddpg", {"train/critic_loss", "train/actor_loss", "train/n_updates", "rollout/return",
                 "rollout/reached", "rollout/formation_ratio"}),
    ("iddpg", {"train/critic_loss", "train/actor_loss", "rollout/return", "rollout/reached"}),
])
def test_train_writes_the_learners_scalars(tmp_path, method, expected):
    key = RunKey("smoke", "open", method, 0)
    assert main(["train", "--method", method, "--task", "open", "--results", str(tmp_path / "a"),
                 "--tensorboard", str(tmp_path / "tb")]) == 0
    folder = tmp_path / "tb" / "smoke" / "open" / method / "seed_0"
    assert list(folder.glob("events.out.tfevents.*"))
    assert expected <= scalars(folder)
    # the same run without --tensorboard: the same evaluation, byte for byte
    assert main(["train", "--method", method, "--task", "open", "--results", str(tmp_path / "b")]) == 0
    assert (key.path(tmp_path / "a") / "eval.csv").read_bytes() == \
        (key.path(tmp_path / "b") / "eval.csv").read_bytes()
