"""The gate's split-and-rejoin event on hand-built trajectories: one that splits at
the wall and reassembles behind it, one that crosses without splitting, one that
never rejoins, one that splits far from the wall; read from positions and from
the observations, and on the planner's episodes through `evaluate`."""

from __future__ import annotations

import numpy as np
import pytest

from rruav_bench.algos.planner import Planner
from rruav_bench.sim import SimConfig, State, heldout_seeds, observations, slot_offsets, task_config
from rruav_bench.sim.crossing import (
    STAGES,
    CrossingTracker,
    crossing_times,
    recorded_stages,
    split_rejoin,
    wall_distances,
    wall_events,
)
from rruav_bench.sim.observations import ObsLayout
from rruav_bench.suite.evaluation import evaluate, record_episodes

# a vertical wall along x = 0 (bottom to top), the leader starting on the left
WALL = np.stack([np.zeros(12), np.linspace(-0.9, 0.9, 12)], axis=1)
OFFSETS = slot_offsets("plus", 0.05)
ASSEMBLED, FREE = [0, 1, 2, 3], [-1, -1, -1, -1]


def trajectory(steps: list[tuple[float, bool]]) -> tuple[np.ndarray, np.ndarray]:
    """``(pos (T+1, 5, 2), slot_of (T+1, 4))`` from (leader x, assembled) per step:
    assembled, the aux sit on their slots; free, they fly 0.3 above the leader."""
    pos, slots = [], []
    for x, whole in steps:
        lead = np.array([x, 0.0])
        aux = lead + (OFFSETS if whole else np.array([[0.0, 0.3 + 0.12 * i] for i in range(4)]))
        pos.append(np.vstack([lead, aux]))
        slots.append(ASSEMBLED if whole else FREE)
    return np.array(pos), np.array(slots)


SPLIT_AND_REJOIN = [(-0.6, False), (-0.5, True), (-0.3, True), (-0.15, True), (-0.15, False),
                    (0.2, False), (0.4, False), (0.4, True), (0.5, True)]
NO_SPLIT = [(-0.6, False), (-0.5, True), (-0.2, True), (0.2, True), (0.5, True)]
NEVER_REJOINS = [(-0.6, False), (-0.5, True), (-0.15, True), (-0.15, False), (0.3, False), (0.5, False)]
SPLIT_FAR = [(-0.6, False), (-0.5, True), (-0.4, False), (0.3, False), (0.4, True)]
CASES = [(SPLIT_AND_REJOIN, True), (NO_SPLIT, False), (NEVER_REJOINS, False), (SPLIT_FAR, False)]


def test_wall_distances_are_signed_towards_the_leaders_start():
    pos, _ = trajectory(SPLIT_AND_REJOIN)
    d = wall_distances(pos, WALL)
    assert d[0, 0] == pytest.approx(0.6)
    assert d[-1, 0] == pytest.approx(-0.5)
    assert d[-1, 1] == pytest.approx(-0.6)  # the E slot, 0.1 beyond the leader
    assert wall_distances(pos, WALL[::-1]) == pytest.approx(d)  # the wall's direction does not matter


@pytest.mark.parametrize(("steps", "expected"), CASES, ids=["splits-and-rejoins", "no-split", "never-rejoins",
                                                             "splits-far-from-the-wall"])
def test_split_rejoin_on_hand_built_trajectories(steps, expected):
    pos, slots = trajectory(steps)
    assert split_rejoin(pos, slots, WALL) is expected
    # read from the observations, as evaluate does
    lay = ObsLayout(5, len(WALL))
    tracker = CrossingTracker(lay, 1)
    cfg = SimConfig()
    for p, s in zip(pos, slots, strict=True):
        st = State(pos=p[None], obstacles=WALL[None], goal=np.array([[0.8, 0.0]]), slot_of=s[None])
        tracker.observe(*observations(st, cfg))
    assert tracker.finish(np.array([0])).tolist() == [float(expected)]


#: a release and re-dock on the way (step 2, 0.4 from the wall), then the split at the wall
REDOCKS_FIRST = [(-0.6, False), (-0.5, True), (-0.4, False), (-0.35, True), (-0.3, True), (-0.15, True),
                 (-0.15, False), (0.2, False), (0.4, False), (0.4, True), (0.5, True)]


def test_the_event_steps_are_the_release_at_the_wall_and_the_assembly_behind_it():
    from rruav_bench.plots.figures import detect_events

    pos, slots = trajectory(REDOCKS_FIRST)
    assert split_rejoin(pos, slots, WALL)
    assert wall_events(pos, slots, WALL) == {"start": 0, "assembled": 3, "split": 6, "reassembled": 9}
    # the first split after the first assembly is the re-dock's, not the wall's
    assert detect_events(slots, len(slots) - 1) == {"start": 0, "assembled": 1, "split": 2, "reassembled": 3}
    pos, slots = trajectory(SPLIT_AND_REJOIN)
    assert wall_events(pos, slots, WALL) == {"start": 0, "assembled": 1, "split": 4, "reassembled": 7}
    assert wall_events(pos, slots, WALL, length=6) is None  # cut before it reassembles
    for steps in (NO_SPLIT, NEVER_REJOINS, SPLIT_FAR):
        assert wall_events(*trajectory(steps), WALL) is None


NEVER_CROSSES = [(-0.6, False), (-0.5, True), (-0.3, True)]
#: per case, which of STAGES it meets, in their order
STAGE_CASES = [(SPLIT_AND_REJOIN, (1, 1, 1, 1)), (NO_SPLIT, (1, 1, 0, 1)), (NEVER_REJOINS, (1, 1, 1, 0)),
               (SPLIT_FAR, (1, 1, 0, 1)), (NEVER_CROSSES, (0, 0, 0, 0))]


STAGE_IDS = ["splits-and-rejoins", "no-split", "never-rejoins", "splits-far", "never-crosses"]


@pytest.mark.parametrize(("steps", "expected"), STAGE_CASES, ids=STAGE_IDS)
def test_the_stages_say_which_condition_fails(steps, expected):
    pos, slots = trajectory(steps)
    stages = recorded_stages(pos, slots, WALL)
    assert tuple(stages) == STAGES
    assert tuple(int(v) for v in stages.values()) == expected
    assert split_rejoin(pos, slots, WALL) is all(expected)
    tracker = CrossingTracker(ObsLayout(5, len(WALL)), 1)
    for p, s in zip(pos, slots, strict=True):
        st = State(pos=p[None], obstacles=WALL[None], goal=np.array([[0.8, 0.0]]), slot_of=s[None])
        tracker.observe(*observations(st, SimConfig()))
    assert tracker.finish_stages(np.array([0])).tolist() == [[*map(float, expected), float(all(expected))]]


@pytest.mark.parametrize(("steps", "expected"), [(SPLIT_AND_REJOIN, (5, 4)), (NO_SPLIT, (3, None)),
                                                 (SPLIT_FAR, (3, 2)), (NEVER_CROSSES, (None, None))],
                         ids=["splits-and-rejoins", "no-split", "splits-far", "never-crosses"])
def test_crossing_times_are_the_first_step_across_and_the_last_release_before_it(steps, expected):
    pos, slots = trajectory(steps)
    assert crossing_times(wall_distances(pos, WALL), (slots >= 0).all(axis=1)) == expected


def test_assembled_before_the_wall_needs_every_module_on_the_start_side():
    steps = [(-0.6, False), (-0.05, True), (0.3, True)]  # whole only with its E module across
    pos, slots = trajectory(steps)
    assert not recorded_stages(pos, slots, WALL)["assembled_before_wall"]
    assert recorded_stages(pos, slots, WALL)["rejoined_after_wall"]


def test_split_rejoin_needs_the_whole_vehicle_before_the_wall():
    steps = [(-0.6, False), (-0.12, True), (-0.12, False), (0.3, False), (0.4, True)]
    pos, slots = trajectory(steps)
    assert split_rejoin(pos, slots, WALL)  # the E module at x = -0.02 when it was last assembled
    pos[1, 1, 0] = 0.02  # now it is already across there
    assert not split_rejoin(pos, slots, WALL)


def test_length_cuts_the_episode():
    pos, slots = trajectory(SPLIT_AND_REJOIN)
    assert not split_rejoin(pos, slots, WALL, length=6)  # ends before the reassembly
    assert split_rejoin(pos, slots, WALL, length=7)


def test_evaluate_scores_the_planners_gate_episodes_as_split_and_rejoin():
    cfg = task_config("gate")
    seeds = heldout_seeds("gate", 3)
    planner = Planner(cfg, 12)
    ev = evaluate(planner, cfg, "gate", seeds, num_envs=2, stages=True)
    assert list(ev.columns[-5:]) == [*STAGES, "split_rejoin"]
    assert (ev[list(STAGES)] == 1.0).all().all()
    rec = record_episodes(planner, cfg, "gate", seeds)
    from_positions = [split_rejoin(rec["pos"][m], rec["slot_of"][m], rec["obstacles"][m], rec["length"][m])
                      for m in range(len(seeds))]
    assert ev["split_rejoin"].tolist() == [1.0, 1.0, 1.0] == [float(x) for x in from_positions]


def test_tasks_without_a_wall_score_nan():
    cfg = task_config("open")
    ev = evaluate(Planner(cfg, 0), cfg, "open", heldout_seeds("open", 2), stages=True)
    assert ev["split_rejoin"].isna().all() and ev[list(STAGES)].isna().all().all()
    assert STAGES[0] not in evaluate(Planner(cfg, 0), cfg, "open", heldout_seeds("open", 2))
