"""``policy/``: a kept policy is read back as written, and every damaged or foreign one
is refused naming its file."""

from __future__ import annotations

import json

import pytest
import torch

from rruav_bench.algos.policy_files import POLICY_META, POLICY_WEIGHTS, read_policy, write_policy

FMT = "rruav-bench/test-policy/1"


def test_a_policy_is_read_back_as_written(tmp_path):
    weights = {"actor": {"w": torch.arange(6.0).reshape(2, 3), "b": torch.tensor([0.5, -1.0])}}
    write_policy(tmp_path, FMT, weights, {"task": "gate", "n_agents": 5})
    meta, back = read_policy(tmp_path, FMT, task="gate")
    assert meta == {"format": FMT, "task": "gate", "n_agents": 5}
    assert set(back) == {"actor"}
    assert all(torch.equal(back["actor"][k], v) for k, v in weights["actor"].items())
    assert sorted(p.name for p in tmp_path.iterdir()) == [POLICY_WEIGHTS, POLICY_META]  # no temporary left


@pytest.mark.parametrize(("damage", "message"), [
    (lambda d: (d / POLICY_META).unlink(), "no policy.json; not a kept policy"),
    (lambda d: (d / POLICY_META).write_text("{"), r"policy\.json: not valid JSON"),
    (lambda d: (d / POLICY_META).write_text(json.dumps({"format": "other/1", "task": "gate"})),
     r"policy\.json: format 'other/1', expected 'rruav-bench/test-policy/1'"),
    (lambda d: (d / POLICY_WEIGHTS).write_bytes(b"not a zip"), r"actor\.pt: cannot load"),
])
def test_a_damaged_policy_is_refused_by_name(tmp_path, damage, message):
    write_policy(tmp_path, FMT, {"actor": {"w": torch.zeros(2)}}, {"task": "gate"})
    damage(tmp_path)
    with pytest.raises(ValueError, match=message):
        read_policy(tmp_path, FMT)


def test_a_policy_of_another_task_is_refused(tmp_path):
    write_policy(tmp_path, FMT, {"actor": {"w": torch.zeros(2)}}, {"task": "gate"})
    with pytest.raises(ValueError, match="a policy for task 'gate', not 'paper'"):
        read_policy(tmp_path, FMT, task="paper")
