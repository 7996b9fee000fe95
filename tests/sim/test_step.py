"""One step of DESIGN §1 on constructed states: docking, the switch with and
without hysteresis, the switch-off conflict model, hard obstacles and walls,
speeds and collision counting. Expected positions are computed by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rruav_bench.sim import SimConfig, step
from tests.conftest import actions, make_state

FAR = [(-0.6, 0.6), (-0.6, -0.6)]  # parked aux, far from everything
E, N, W, S = 0, 1, 2, 3
STILL = (0.0, 0.0)


def pos_of(state, m):
    return state.pos[0, m]


# --- speeds -------------------------------------------------------------------------
def test_leader_aux_and_combination_speeds(cfg, literal):
    st = make_state([(0, 0), (0.5, 0), (0.5, 0.5), *FAR])
    a = actions((1, 0), (0, 1), (3, 4), STILL, STILL)
    new, _ = step(st, a, cfg)
    np.testing.assert_allclose(pos_of(new, 0), (0.014, 0), atol=1e-15)  # 0.7 · 0.02
    np.testing.assert_allclose(pos_of(new, 1), (0.5, 0.02), atol=1e-15)
    np.testing.assert_allclose(pos_of(new, 2), (0.512, 0.516), atol=1e-15)  # norm clipped to 1
    np.testing.assert_allclose(new.vel[0, :3], [(0.7, 0), (0, 1), (0.6, 0.8)], atol=1e-12)
    new_l, _ = step(st, a, literal)
    np.testing.assert_allclose(pos_of(new_l, 0), (0.02, 0), atol=1e-15)
    # a docked aux moves with the leader, at the combination speed
    docked = make_state([(0, 0), (0.1, 0), (0.5, 0.5), *FAR], slot_of=[E, -1, -1, -1])
    new, ev = step(docked, actions((0, 1), (0.1, 0.9), STILL, STILL, STILL), cfg)
    np.testing.assert_allclose(pos_of(new, 0), (0, 0.014), atol=1e-15)
    np.testing.assert_allclose(pos_of(new, 1), (0.1, 0.014), atol=1e-15)
    assert new.slot_of[0, 0] == E and not ev.released[0]


# --- docking --------------------------------------------------------------------------
@pytest.mark.parametrize(("docked", "speed"), [(0, 0.3), (1, 0.4), (2, 0.5), (4, 0.7)])
def test_a_lone_leader_flies_at_its_own_speed_and_gains_with_each_docked_aux(docked, speed):
    cfg = SimConfig(lone_leader_speed_ratio=0.3)
    slots = [E, N, W, S][:docked] + [-1] * (4 - docked)
    offsets = {E: (0.1, 0), N: (0, 0.1), W: (-0.1, 0), S: (0, -0.1)}
    starts = [(0, 0)] + [offsets[s] if s >= 0 else (-0.6, 0.6 - 0.3 * i) for i, s in enumerate(slots)]
    st = make_state(starts, slot_of=slots)
    new, ev = step(st, actions((0, 1), *([(0, 1)] * 4)), cfg)
    assert not ev.released[0]
    np.testing.assert_allclose(pos_of(new, 0), (0, 0.02 * speed), atol=1e-15)  # 0.3 + (0.7 − 0.3)·k/4
    for m in range(1, 5):
        moved = 0.02 * (speed if slots[m - 1] >= 0 else 1.0)
        np.testing.assert_allclose(pos_of(new, m) - st.pos[0, m], (0, moved), atol=1e-15)


def test_without_a_lone_speed_every_combination_flies_at_the_leader_speed(cfg):
    assert cfg.lone_leader_speed_ratio is None and cfg.lone_leader_step == cfg.leader_step
    with pytest.raises(ValueError, match="lone_leader_speed_ratio"):
        SimConfig(lone_leader_speed_ratio=0.0)


def test_docking_event_snaps_to_the_free_slot(cfg):
    # aux_0 at x=0.13 flies right at 0.8: x=0.146; leader flies right: slot E at 0.114
    st = make_state([(0, 0), (0.13, 0), *FAR, (0.5, -0.3)])
    a = actions((1, 0), (0.8, 0), STILL, STILL, STILL)
    new, ev = step(st, a, cfg)
    assert ev.docked[0] and new.slot_of[0].tolist() == [E, -1, -1, -1]
    np.testing.assert_allclose(pos_of(new, 1), (0.114, 0.0), atol=1e-15)
    np.testing.assert_allclose(new.vel[0, 1], (0.8, 0), atol=1e-12)  # the snap is not a velocity


def test_no_docking_when_not_obeying_or_out_of_reach(cfg):
    st = make_state([(0, 0), (0.13, 0), *FAR, (0.5, -0.3)])
    # |(-1,0) - (1,0)| = 2 > √0.2: disobeys, although it ends 0.004 from the slot
    new, ev = step(st, actions((1, 0), (-1, 0), STILL, STILL, STILL), cfg)
    assert not ev.docked[0] and new.slot_of[0, 0] == -1
    np.testing.assert_allclose(pos_of(new, 1), (0.11, 0), atol=1e-15)
    # obeying but 0.046 from the slot: outside the 0.04 capture radius
    far = make_state([(0, 0), (0.16, 0), *FAR, (0.5, -0.3)])
    _, ev = step(far, actions((1, 0), STILL, STILL, STILL, STILL), cfg.replace(k=-1.0))
    assert not ev.docked[0]


def test_literal_capture_radius_is_0_02(literal):
    # 0.03 from slot E after the move, everyone hovering (similar under the hover rule)
    st = make_state([(0, 0), (0.13, 0), *FAR, (0.5, -0.3)])
    a = actions(STILL, STILL, STILL, STILL, STILL)
    assert not step(st, a, literal)[1].docked[0]
    assert step(st, a, literal.replace(dock_tolerance=0.04))[1].docked[0]


def test_two_aux_competing_for_one_slot(cfg):
    # both within 0.04 of slot E only: the nearer (aux_0, 0.02) docks, aux_1 stays free
    st = make_state([(0, 0), (0.12, 0), (0.1, 0.03), *FAR])
    new, ev = step(st, actions(STILL, STILL, STILL, STILL, STILL), cfg)
    assert new.slot_of[0].tolist() == [E, -1, -1, -1]
    np.testing.assert_allclose(pos_of(new, 2), (0.1, 0.03), atol=1e-15)
    # at equal distance the lower aux index wins
    tie = make_state([(0, 0), (0.1, 0.02), (0.1, -0.02), *FAR])
    assert step(tie, actions(*[STILL] * 5), cfg)[0].slot_of[0].tolist() == [E, -1, -1, -1]


def test_no_docking_into_a_slot_inside_a_cylinder(cfg):
    # aux_0 is 0.03 from slot N (0, 0.1) and clear of the cylinder (0.108), but the
    # slot is 0.095 from it: a module cannot be put there while cylinders are hard
    st = make_state([(0, 0), (0.0, 0.13), *FAR, (0.5, -0.5)], obstacles=[(-0.09, 0.07)])
    hold = actions(*[STILL] * 5)
    new, ev = step(st, hold, cfg)
    assert not ev.docked[0] and new.slot_of[0, 0] == -1
    assert step(st, hold, cfg.replace(hard_obstacles=False))[0].slot_of[0, 0] == N
    # a slot exactly at contact distance would be a contact after the snap: refused too
    # (aux 0.03 east of slot N, the cylinder west of the slot)
    touching = make_state([(0, 0), (0.03, 0.1), *FAR, (0.5, -0.5)], obstacles=[(-0.1000005, 0.1)])
    new, ev = step(touching, hold, cfg)
    assert not ev.docked[0] and not ev.obstacle_contact[0]
    clear = make_state([(0, 0), (0.03, 0.1), *FAR, (0.5, -0.5)], obstacles=[(-0.1000011, 0.1)])
    new, ev = step(clear, hold, cfg)
    assert ev.docked[0] and not ev.obstacle_contact[0]


# --- the switch: staying docked and releasing -------------------------------------------
def docked_east(cfg, lead_cmd, aux_cmd):
    st = make_state([(0, 0), (0.1, 0), *FAR, (0.5, -0.5)], slot_of=[E, -1, -1, -1])
    return step(st, actions(lead_cmd, aux_cmd, STILL, STILL, STILL), cfg)


@pytest.mark.parametrize(
    ("rule", "release", "lead", "aux", "stays"),
    [
        # distance rule, hysteresis 1.3
        ("distance", 1.3, (1, 0), (0, 0.6), True),  # |d| = 1.166
        ("distance", 1.3, (1, 0), (0, -1), False),  # |d| = √2
        # distance rule, no hysteresis (0.447)
        ("distance", None, (1, 0), (0.8, 0.3), True),  # |d| = 0.361
        ("distance", None, (1, 0), (0, 0.6), False),
        # hovering leader: hover-safe under the distance rule
        ("distance", 1.3, (0.01, 0), (0.6, 0.6), True),
        ("distance", None, (0.01, 0), (0.02, -0.01), True),
        # cosine rule: cos 60° = 0.5; with hysteresis the bound is 1 - 1.3²/2 = 0.155
        ("cosine", 1.3, (1, 0), (0.5, math.sqrt(3) / 2), True),
        ("cosine", None, (1, 0), (0.5, math.sqrt(3) / 2), False),
        ("cosine", None, (1, 0), (0.95, 0.05), True),
        ("cosine", 1.3, (1, 0), (0, 1), False),  # 90°
        # hover rule: both below hover_eps are similar, one below is not
        ("cosine", None, (0.01, 0), (0, -0.02), True),
        ("cosine", 1.3, (0.01, 0), (1, 0), False),
    ],
)
def test_stay_or_release(rule, release, lead, aux, stays):
    cfg = SimConfig(switch_rule=rule, release_threshold=release)
    new, ev = docked_east(cfg, lead, aux)
    assert bool(new.slot_of[0, 0] == E) is stays
    assert bool(ev.released[0]) is not stays
    if not stays:  # a released aux flies its own command from its slot
        np.testing.assert_allclose(
            pos_of(new, 1), np.array([0.1, 0.0]) + 0.02 * np.array(aux), atol=1e-12
        )


def test_obeying_docked_aux_executes_the_leaders_command(cfg):
    new, _ = docked_east(cfg, (0, 1), (0.5, 0.5))  # |d| = 0.707 <= 1.3: stays
    np.testing.assert_allclose(pos_of(new, 1), (0.1, 0.014), atol=1e-15)


# --- switch off: vanilla MADDPG's conflict model ------------------------------------------
def test_switch_off_combination_moves_with_the_mean_command():
    cfg = SimConfig(leader_switch=False)
    st = make_state([(0, 0), (0.1, 0), *FAR, (0.5, -0.5)], slot_of=[E, -1, -1, -1])
    a = actions((1, 0), (0, 1), STILL, STILL, STILL)
    new, ev = step(st, a, cfg)  # mean (0.5, 0.5); no noise
    np.testing.assert_allclose(pos_of(new, 0), (0.007, 0.007), atol=1e-15)
    np.testing.assert_allclose(pos_of(new, 1), (0.107, 0.007), atol=1e-15)
    s = math.sqrt(0.5)  # RMS distance of (1,0) and (0,1) to their mean
    assert ev.spread[0] == pytest.approx(s)
    new, _ = step(st, a, cfg, noise=np.array([[1.0, -2.0]]))
    dist = 1.0 * s * 0.02
    np.testing.assert_allclose(pos_of(new, 0), (0.007 + dist, 0.007 - 2 * dist), atol=1e-15)


def test_switch_off_break_away_above_magnet_hold():
    cfg = SimConfig(leader_switch=False)
    full = [(0, 0), (0.1, 0), (0, 0.1), (-0.1, 0), (0, -0.1)]
    st = make_state(full, slot_of=[E, N, W, S])
    # aux_2 pushes left while the others push right: mean (0.6, 0), its deviation 1.6 > 1.0
    a = actions((1, 0), (1, 0), (1, 0), (-1, 0), (1, 0))
    new, ev = step(st, a, cfg)
    assert new.slot_of[0].tolist() == [E, N, -1, S] and ev.released[0]
    np.testing.assert_allclose(pos_of(new, 0), (0.014, 0), atol=1e-15)  # the rest agree: no spread
    np.testing.assert_allclose(pos_of(new, 3), (-0.12, 0), atol=1e-15)
    # 0.034 from slot W it is within the capture radius but disarmed: it does not
    # snap back until it has been clear of every slot
    assert not new.armed[0, 2] and not ev.docked[0]
    on, _ = step(new, actions((1, 0), (1, 0), (1, 0), (-1, 0), (1, 0)), cfg)
    assert on.armed[0, 2] and on.slot_of[0, 2] == -1  # 0.068 from W now: re-armed
    back, ev = step(on, actions((-1, 0), (-1, 0), (-1, 0), (1, 0), (-1, 0)), cfg)
    assert ev.docked[0] and back.slot_of[0, 2] == W  # arrives again: docks
    # with magnet_hold 2 nobody breaks away: mean (0.6, 0) and the disturbance is zero here
    new, _ = step(st, a, cfg.replace(magnet_hold=2.0))
    assert (new.slot_of[0] >= 0).all()
    np.testing.assert_allclose(pos_of(new, 0), (0.014 * 0.6, 0), atol=1e-15)


def test_switch_off_docks_without_an_obey_test():
    cfg = SimConfig(leader_switch=False)
    st = make_state([(0, 0), (0.13, 0), *FAR, (0.5, -0.3)])
    new, ev = step(st, actions((1, 0), (-1, 0), STILL, STILL, STILL), cfg)
    assert ev.docked[0] and new.slot_of[0, 0] == E


# --- hard obstacles and walls -----------------------------------------------------------------
def test_move_into_a_cylinder_stops_at_contact(cfg, literal):
    st = make_state([(0.5, 0.5), (0, 0), *FAR, (0.5, -0.5)], obstacles=[(0.11, 0)])
    a = actions(STILL, (1, 0), STILL, STILL, STILL)
    new, ev = step(st, a, cfg)
    np.testing.assert_allclose(pos_of(new, 1), (0.01, 0), atol=1e-12)
    assert ev.obstacle_contact[0]
    again, _ = step(new, a, cfg)  # pressing on: no move
    np.testing.assert_allclose(pos_of(again, 1), (0.01, 0), atol=1e-12)
    away, ev = step(new, actions(STILL, (-1, 0), STILL, STILL, STILL), cfg)
    np.testing.assert_allclose(pos_of(away, 1), (-0.01, 0), atol=1e-12)
    assert not ev.obstacle_contact[0]
    soft, ev = step(st, a, literal)  # the literal model's cylinders are soft
    np.testing.assert_allclose(pos_of(soft, 1), (0.02, 0), atol=1e-15)
    assert ev.obstacle_contact[0]


def test_oblique_move_stops_on_the_circle(cfg):
    st = make_state([(0.5, 0.5), (0, 0), *FAR, (0.5, -0.5)], obstacles=[(0.1, 0.05)])
    # distance sqrt(0.0125) = 0.1118; the move (0.02, 0) hits the circle of radius 0.1
    new, _ = step(st, actions(STILL, (1, 0), STILL, STILL, STILL), cfg)
    x = 0.1 - math.sqrt(0.01 - 0.05**2)
    np.testing.assert_allclose(pos_of(new, 1), (x, 0), atol=1e-12)
    assert np.linalg.norm(pos_of(new, 1) - (0.1, 0.05)) == pytest.approx(0.1, abs=1e-12)


def test_arena_edge_is_hard(cfg, literal):
    st = make_state([(0.5, 0.5), (0.94, -0.94), *FAR, (0.5, -0.5)])
    for model in (cfg, literal):
        new, ev = step(st, actions(STILL, (1, -1), STILL, STILL, STILL), model)
        # the move (0.01414, -0.01414) is shortened where x first reaches 0.95
        np.testing.assert_allclose(pos_of(new, 1), (0.95, -0.95), atol=1e-12)
        assert not ev.obstacle_contact[0]  # the edge is not an obstacle


def test_combination_stops_as_a_whole_and_stays_rigid(cfg):
    # the E member is 0.005 from contact with a cylinder ahead: the whole "+" moves 0.005
    full = [(0, 0), (0.1, 0), (0, 0.1), (-0.1, 0), (0, -0.1)]
    st = make_state(full, obstacles=[(0.205, 0)], slot_of=[E, N, W, S])
    new, ev = step(st, actions((1, 0), (1, 0), (1, 0), (1, 0), (1, 0)), cfg)
    np.testing.assert_allclose(new.pos[0] - new.pos[0, 0], np.array(full), atol=1e-15)
    np.testing.assert_allclose(pos_of(new, 0), (0.005, 0), atol=1e-12)
    assert ev.obstacle_contact[0] and (new.slot_of[0] >= 0).all()
    # the combination at the arena edge: the W member stops at x = -0.95
    edge = make_state([(p[0] - 0.845, p[1]) for p in full], slot_of=[E, N, W, S])
    new, _ = step(edge, actions(*[(-1, 0)] * 5), cfg)
    np.testing.assert_allclose(pos_of(new, 3), (-0.95, 0), atol=1e-12)
    np.testing.assert_allclose(pos_of(new, 0), (-0.85, 0), atol=1e-12)


# --- collisions -----------------------------------------------------------------------------
def test_module_collisions_count_overlaps_outside_a_combination(cfg):
    hold = actions(*[STILL] * 5)
    # docked E aux touching the leader: not a collision
    st = make_state([(0, 0), (0.1, 0), *FAR, (0.5, -0.5)], slot_of=[E, -1, -1, -1])
    assert not step(st, hold, cfg)[1].module_contact[0]
    # an undocked aux 0.09 from the leader (a tiny capture radius keeps it free)
    st = make_state([(0, 0), (0.0, -0.09), (0.5, 0.5), *FAR])
    assert step(st, hold, cfg.replace(dock_tolerance=0.001))[1].module_contact[0]
    # two free aux overlapping each other
    st = make_state([(0, 0), (0.5, 0.5), (0.55, 0.5), *FAR])
    assert step(st, hold, cfg)[1].module_contact[0]
    # a free aux overlapping a docked one
    st = make_state([(0, 0), (0.1, 0), (0.18, 0.02), *FAR], slot_of=[E, -1, -1, -1])
    assert step(st, hold, cfg.replace(dock_tolerance=0.001))[1].module_contact[0]


def test_obstacle_contact_counts_touching(cfg):
    st = make_state([(0.5, 0.5), (0, 0), *FAR, (0.5, -0.5)], obstacles=[(0.1 + 5e-7, 0)])
    assert step(st, actions(*[STILL] * 5), cfg)[1].obstacle_contact[0]
    st = make_state([(0.5, 0.5), (0, 0), *FAR, (0.5, -0.5)], obstacles=[(0.1001, 0)])
    assert not step(st, actions(*[STILL] * 5), cfg)[1].obstacle_contact[0]


def test_step_does_not_modify_its_input(cfg):
    st = make_state([(0, 0), (0.13, 0), *FAR, (0.5, -0.3)])
    before = st.copy()
    step(st, actions((1, 0), (0.8, 0), STILL, STILL, STILL), cfg)
    np.testing.assert_array_equal(st.pos, before.pos)
    np.testing.assert_array_equal(st.slot_of, before.slot_of)


# --- contact_slide ---------------------------------------------------------------------------
def test_a_slide_keeps_the_tangential_part_of_a_blocked_move():
    slide = SimConfig(contact_slide=True)
    # aux_0 touches the cylinder at (0.1, 0) from the left and commands (1, 1)/√2:
    # the inward part is removed, the tangential part (0, 0.02/√2) goes on
    st = make_state([(0.5, 0.5), (0.0, 0.0), *FAR, (0.5, -0.5)], obstacles=[(0.1, 0.0)])
    a = actions(STILL, (1, 1), STILL, STILL, STILL)
    stuck, ev = step(st, a, SimConfig())
    np.testing.assert_allclose(pos_of(stuck, 1), (0.0, 0.0), atol=1e-12)  # docs/model.md 13
    moved, ev = step(st, a, slide)
    np.testing.assert_allclose(pos_of(moved, 1), (0.0, 0.02 / math.sqrt(2)), atol=1e-12)
    assert ev.obstacle_contact[0]  # it touched the cylinder during the step
    assert np.linalg.norm(pos_of(moved, 1) - (0.1, 0.0)) >= 0.1 - 1e-12
    # straight into the cylinder there is no tangential part: it stays
    head_on, _ = step(st, actions(STILL, (1, 0), STILL, STILL, STILL), slide)
    np.testing.assert_allclose(pos_of(head_on, 1), (0.0, 0.0), atol=1e-12)


def test_a_slide_follows_the_arena_edge_and_moves_a_combination_as_a_whole():
    slide = SimConfig(contact_slide=True)
    st = make_state([(0.5, 0.5), (0.94, -0.5), *FAR, (0.5, -0.3)])
    new, ev = step(st, actions(STILL, (1, 1), STILL, STILL, STILL), slide)
    # to x = 0.95 after 0.01 of x-travel (half the move), then the rest of y along the edge
    np.testing.assert_allclose(pos_of(new, 1), (0.95, -0.5 + 0.02 / math.sqrt(2)), atol=1e-12)
    assert not ev.obstacle_contact[0]  # the edge is not an obstacle
    full = [(0, 0), (0.1, 0), (0, 0.1), (-0.1, 0), (0, -0.1)]
    plus = make_state(full, obstacles=[(0.2, 0.0)], slot_of=[E, N, W, S])  # the E member touches it
    new, ev = step(plus, actions(*[(1, 1)] * 5), slide)
    np.testing.assert_allclose(new.pos[0] - new.pos[0, 0], np.array(full), atol=1e-15)
    np.testing.assert_allclose(pos_of(new, 0), (0.0, 0.014 / math.sqrt(2)), atol=1e-12)
    assert ev.obstacle_contact[0] and (new.slot_of[0] >= 0).all()


def test_without_a_cut_a_slide_changes_nothing(cfg):
    slide = SimConfig(contact_slide=True)
    rng = np.random.default_rng(0)
    st = make_state([(0, 0), (0.5, 0.1), (-0.4, 0.3), *FAR], obstacles=[(0.8, 0.8)])
    a = rng.uniform(-1, 1, (1, 5, 2))
    np.testing.assert_array_equal(step(st, a, cfg)[0].pos, step(st, a, slide)[0].pos)
