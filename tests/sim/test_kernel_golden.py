"""The step kernel's numbers, bit for bit: sha256 digests of seeded rollouts against a
golden file (tests/data/kernel_golden.json) recorded before the kernel was split
into stages (issue 40.3).

Every task of :data:`~rruav_bench.sim.TASKS` with the leader switch on and off, and a
few configs that turn on the other branches of the kernel (the reward levers paid
after the step, the literal model, contact_slide, collision termination, the
parallel kernel), each runs seeded actions (a homing controller's commands, jittered,
and now and then uniform noise, so that aux dock, stay and break away) on a small
batch with autoreset. Digested per rollout, each on its own: the state after every
step, the observations, rewards, flags, the info of the envs that finished (final
observations, positions, slots, layout seeds), their episode metrics, the Sim's
episode accumulators, and the pure functions :func:`~rruav_bench.sim.step`,
:func:`~rruav_bench.sim.rewards` and :func:`~rruav_bench.sim.reward_terms` on the
states passed through.

The digests hold on the numpy / numba versions and the machine they were recorded on
(the golden file names them; elsewhere the test is skipped: a libm or LLVM of another
platform may round differently). A change of the model that is meant to change the
numbers records them again::

    PYTHONPATH=. python tests/sim/test_kernel_golden.py --record
"""

from __future__ import annotations

import hashlib
import json
import platform
import sys
from pathlib import Path

import numba
import numpy as np
import pytest

from rruav_bench.sim import TASKS, Sim, SimConfig, reward_terms, rewards, step, task_config
from rruav_bench.sim.heuristic import HomingPolicy
from rruav_bench.sim.kernels import PARALLEL_MIN_ENVS

GOLDEN = Path(__file__).resolve().parents[1] / "data" / "kernel_golden.json"
STEPS = 300
NUM_ENVS = 8
#: the reward levers of the learning work (every one the kernel's callers add to the step)
LEVERS = dict(goal_distance="geodesic", aux_goal_weight=0.5, contact_penalty=0.2, slot_distance="path_bound",
              leader_dr_weight=0.7, gap_penalty=0.3, apart_penalty=0.05, observe_path=True)


def rollouts() -> dict[str, tuple[str, SimConfig, int, int]]:
    """name -> (task, config, num_envs, steps)."""
    out = {}
    for task in TASKS:
        for switch in (True, False):
            out[f"{task}/switch_{'on' if switch else 'off'}"] = (
                task, task_config(task, leader_switch=switch), NUM_ENVS, STEPS)
    for switch in (True, False):
        sw = "on" if switch else "off"
        out[f"gate/levers/switch_{sw}"] = ("gate", task_config("gate", leader_switch=switch, **LEVERS),
                                           NUM_ENVS, STEPS)
        out[f"paper/literal/switch_{sw}"] = ("paper", task_config("paper", SimConfig.paper_literal(),
                                                                  leader_switch=switch), NUM_ENVS, STEPS)
        out[f"forest/slide/switch_{sw}"] = ("forest", task_config(
            "forest", leader_switch=switch, contact_slide=True, terminate_on_collision=True,
            lone_leader_speed_ratio=0.4, start_assembled=0.5, max_steps=120), NUM_ENVS, STEPS)
    out["paper/levers_whole"] = ("paper", task_config(
        "paper", gap_penalty=0.3, gap_penalty_scope="whole", contact_penalty=0.2, aux_goal_weight=0.5,
        apart_penalty=0.05, leader_dr_weight=0.3), NUM_ENVS, STEPS)
    out["lab/min_near_cosine"] = ("lab", task_config(
        "lab", dr_mode="min", pr_cancel="near_leader", leader_pays_combination=False, switch_rule="cosine",
        release_threshold=0.8), NUM_ENVS, STEPS)
    out["paper/parallel"] = ("paper", task_config(
        "paper", max_steps=20, contact_penalty=0.2, aux_goal_weight=0.5, gap_penalty=0.3),
        PARALLEL_MIN_ENVS, 45)
    out["paper/parallel_switch_off"] = ("paper", task_config("paper", max_steps=20, leader_switch=False),
                                        PARALLEL_MIN_ENVS, 45)
    return out


class _Digests:
    def __init__(self) -> None:
        self.parts: dict = {}

    def add(self, part: str, name: str, value) -> None:
        h = self.parts.setdefault(part, hashlib.sha256())
        a = np.ascontiguousarray(value)
        h.update(f"{name}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())

    def hexdigests(self) -> dict[str, str]:
        return {k: h.hexdigest() for k, h in sorted(self.parts.items())}


def rollout_digests(task: str, cfg: SimConfig, num_envs: int, steps: int) -> dict[str, str]:
    """The digests of one rollout, by part (state, obs, rewards, flags, info, metrics,
    accumulators, pure)."""
    d = _Digests()
    sim = Sim(cfg, task=task, num_envs=num_envs, seed=11, autoreset=True)
    obs, info = sim.reset()
    d.add("obs", "reset", obs[0])
    d.add("obs", "reset", obs[1])
    d.add("info", "reset.layout_seed", info["layout_seed"])
    homing = HomingPolicy(cfg, sim.spec.n_obstacles)
    rng = np.random.default_rng(5)
    shape = (num_envs, cfg.n_modules, 2)
    for k in range(steps):
        acts = homing.act(obs) + rng.normal(0.0, 0.3, shape)
        wild = rng.random(num_envs) < 0.15
        acts[wild] = rng.uniform(-1.5, 1.5, shape)[wild]
        before = sim.state.copy()
        obs, rew, term, trunc, info = sim.step(acts)
        st = sim.state
        for name in ("pos", "vel", "slot_of", "t", "armed", "obstacles", "goal"):
            d.add("state", name, getattr(st, name))
        d.add("obs", "lead", obs[0])
        d.add("obs", "aux", obs[1])
        d.add("rewards", "rew", rew)
        d.add("flags", "terminated", term)
        d.add("flags", "truncated", trunc)
        d.add("flags", "obstacle_contact", info["obstacle_contact"])
        d.add("flags", "module_contact", info["module_contact"])
        d.add("info", "done_envs", info["done_envs"])
        if len(info["done_envs"]):
            d.add("info", "final_obs.lead", info["final_obs"][0])
            d.add("info", "final_obs.aux", info["final_obs"][1])
            for name in ("layout_seed", "final_pos", "final_slot_of"):
                d.add("info", name, info[name])
            for name in sorted(info["metrics"]):
                d.add("metrics", name, info["metrics"][name])
        run = sim.state_dict()["arrays"]  # the episode accumulators among them
        d.add("accumulators", "acc", run["_acc"])
        d.add("accumulators", "ret", run["_ret"])
        d.add("accumulators", "tail", run["_tail"])
        if k % 25 == 0:  # the pure functions on the state before this step and after it
            noise = rng.standard_normal((num_envs, 2))
            new, ev = step(before, acts, cfg, noise)
            for name in ("pos", "vel", "slot_of", "t", "armed"):
                d.add("pure", f"step.{name}", getattr(new, name))
            d.add("pure", "step.obs.lead", ev.obs[0])
            d.add("pure", "step.obs.aux", ev.obs[1])
            for name in ("rewards", "obstacle_contact", "module_contact", "module_contact_deep",
                         "module_penetration", "released", "docked", "spread"):
                d.add("pure", f"step.{name}", getattr(ev, name))
            d.add("pure", "rewards", rewards(st, cfg))
            terms = reward_terms(st, cfg)
            for name in ("dr", "pr", "or_", "goal_dist"):
                d.add("pure", f"terms.{name}", getattr(terms, name))
    return d.hexdigests()


def environment() -> dict[str, str]:
    return {"numpy": np.__version__, "numba": numba.__version__, "machine": platform.machine(),
            "system": platform.system()}


def _golden() -> dict:
    return json.loads(GOLDEN.read_text())


@pytest.mark.parametrize("name", sorted(rollouts()))
def test_rollout_digests_match_the_golden_file(name: str) -> None:
    golden = _golden()
    if golden["environment"] != environment():
        pytest.skip(f"golden digests recorded on {golden['environment']}, this is {environment()}")
    assert rollout_digests(*rollouts()[name]) == golden["digests"][name]


def main(argv: list[str]) -> int:
    """``--record``: write the golden file; ``--check``: print each rollout's verdict."""
    runs = rollouts()
    digests = {name: rollout_digests(*runs[name]) for name in sorted(runs)}
    if "--record" in argv:
        GOLDEN.write_text(json.dumps({"environment": environment(), "digests": digests}, indent=1) + "\n")
        print(f"wrote {GOLDEN} ({len(digests)} rollouts)")
        return 0
    golden = _golden()["digests"]
    bad = 0
    for name, parts in digests.items():
        diff = [p for p in parts if golden.get(name, {}).get(p) != parts[p]]
        bad += bool(diff)
        print(f"{name:32s} {'identical' if not diff else 'DIFFERS: ' + ', '.join(diff)}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
