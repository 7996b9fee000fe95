"""The reward levers of the learning work: the geodesic goal distance
(``goal_distance="geodesic"``) against paths computed by hand, the team goal term
(``aux_goal_weight``), the contact penalty (``contact_penalty``) and the gap
penalty (``gap_penalty``) and the apart penalty (``apart_penalty``) by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rruav_bench.sim import Sim, SimConfig, reward_terms, rewards, task_config
from rruav_bench.sim.geodesic import MOVES_8, MOVES_16, dijkstra, field_distances, goal_field, grid_cells
from tests.conftest import make_state

CONTACT, LIM = 0.1, 0.95  # r_o + r_u, 1 - r_u


def distance(p, goal, obstacles) -> float:
    obstacles = np.asarray(obstacles, dtype=np.float64).reshape(-1, 2)
    field = goal_field(obstacles, np.asarray(goal, float), CONTACT, LIM)
    n, h = grid_cells()
    out = np.empty(1)
    field_distances(field[None], np.asarray([p], float), np.asarray([goal], float), obstacles[None], CONTACT,
                    n, h, out)
    return float(out[0])


def test_a_clear_line_is_the_euclidean_distance():
    assert distance((-0.5, 0.2), (0.4, -0.3), []) == pytest.approx(math.hypot(0.9, 0.5), abs=1e-12)
    assert distance((-0.5, 0.0), (0.5, 0.0), [(0.0, 0.5)]) == pytest.approx(1.0, abs=1e-12)


def test_around_one_cylinder_the_path_is_two_tangents_and_an_arc():
    # centre (0, 0), contact radius 0.1; from (-0.5, 0) to (0.5, 0): tangents of
    # length sqrt(0.5² − 0.1²) each and the arc between the tangent points,
    # 0.1 · (π − 2 acos(0.1 / 0.5))
    exact = 2 * math.sqrt(0.25 - 0.01) + 0.1 * (math.pi - 2 * math.acos(0.2))
    d = distance((-0.5, 0.0), (0.5, 0.0), [(0.0, 0.0)])
    assert exact == pytest.approx(1.0201, abs=1e-4)
    assert exact - 1e-3 <= d <= exact * 1.03  # the 16-connected grid: within 3 %


def test_a_wall_with_one_gap_is_passed_through_the_gap():
    # cylinders every 0.08 along x = 0 (no module passes between them) but a gap at y = 0.5
    ys = [y for y in np.arange(-0.96, 0.97, 0.08) if abs(y - 0.5) > 0.1]
    wall = [(0.0, y) for y in ys]
    via_gap = 2 * math.hypot(0.5, 0.5)  # through the gap's centre (0, 0.5)
    d = distance((-0.5, 0.0), (0.5, 0.0), wall)
    assert via_gap * 0.99 <= d <= via_gap * 1.03
    assert math.isinf(goal_field(np.array([*wall, (0.0, 0.5)]), np.array([0.5, 0.0]), CONTACT, LIM)[
        grid_cells()[0] * 100 + 50])  # the gap closed: the left side is cut off


def test_the_eight_connected_grid_is_the_planners():
    # a free 5 x 5 grid: 8 moves reach the far corner in 4 diagonals, 16 moves the same
    cost = np.ones(25)
    d8, _ = dijkstra(cost, 5, 5, 1.0, 0, *MOVES_8)
    d16, _ = dijkstra(cost, 5, 5, 1.0, 0, *MOVES_16)
    assert d8[24] == pytest.approx(4 * math.sqrt(2))
    assert d8[2 * 5 + 4] == pytest.approx(2 + 2 * math.sqrt(2))  # (4, 2): two straight, two diagonal
    assert d16[2 * 5 + 4] == pytest.approx(2 * math.sqrt(5))  # two knight moves


def test_rewards_pay_the_geodesic_goal_distance_and_the_team_term():
    st = make_state([(-0.5, 0.0), (0.5, 0.6), (0.5, 0.7), (0.5, 0.8), (0.5, 0.9)], obstacles=[(0.0, 0.0)],
                    goal=(0.5, 0.0))
    plain = SimConfig()
    geo = SimConfig(goal_distance="geodesic", aux_goal_weight=2.0)
    d = distance((-0.5, 0.0), (0.5, 0.0), [(0.0, 0.0)])
    r0, r1 = rewards(st, plain)[0], rewards(st, geo)[0]
    assert reward_terms(st, geo).goal_dist[0] == pytest.approx(d)
    assert r1[0] == pytest.approx(r0[0] - 0.1 * (d - 1.0), abs=1e-6)  # λ1 (geodesic − Euclidean) more
    assert r1[1:] == pytest.approx(r0[1:] - 0.1 * 2.0 * d, abs=1e-6)  # each aux: λ1 · w · d
    assert SimConfig.paper_literal().goal_distance == "euclidean"
    assert SimConfig.paper_literal().aux_goal_weight == 0.0


def test_the_contact_penalty_by_hand():
    # aux_0 docked in E (0.1, 0) touches the cylinder at (0.2, 0); aux_2 free, touching (−0.5, 0.6)
    obstacles = [(0.2, 0.0), (-0.5, 0.6)]
    st = make_state([(0.0, 0.0), (0.1, 0.0), (0.5, 0.5), (-0.5, 0.5), (0.5, -0.5)], obstacles=obstacles,
                    slot_of=[0, -1, -1, -1])
    plain, pen = SimConfig(), SimConfig(contact_penalty=0.5)
    delta = rewards(st, pen)[0] - rewards(st, plain)[0]
    assert delta == pytest.approx([-0.5, -0.5, 0.0, -0.5, 0.0])  # the leader pays for its docked aux_0
    alone = SimConfig(contact_penalty=0.5, leader_pays_combination=False)
    assert (rewards(st, alone)[0] - rewards(st, SimConfig(leader_pays_combination=False))[0])[0] == 0.0
    assert SimConfig.paper_literal().contact_penalty == 0.0


def test_the_gap_penalty_by_hand():
    # two cylinders on x = 0, centres 0.25 apart: a surface gap of 0.15, narrower than
    # the "+" (0.3 across); its throat is |x| < r_u between y = -0.125 and 0.125
    gate = [(0.0, -0.125), (0.0, 0.125)]
    free = [(0.5, 0.5), (-0.5, 0.5), (0.5, -0.5)]
    pen, plain = SimConfig(gap_penalty=0.5), SimConfig()

    def delta(positions, slot_of, obstacles=gate, cfg=pen, base=plain):
        st = make_state(positions, obstacles=obstacles, slot_of=slot_of)
        return rewards(st, cfg)[0] - rewards(st, base)[0]

    # aux_0 docked in E, in the throat; the leader behind it, 0.1 from the line (outside)
    assert delta([(-0.1, 0.0), (0.0, 0.0), *free], [0, -1, -1, -1]) == pytest.approx([-0.5, -0.5, 0, 0, 0])
    # the leader in the throat with aux_0 docked beside it (0.1 from the line): the leader pays
    assert delta([(0.0, 0.0), (0.1, 0.0), *free], [0, -1, -1, -1]) == pytest.approx([-0.5, 0, 0, 0, 0])
    # the same modules apart: a free module in a throat pays nothing
    assert delta([(0.0, 0.0), (0.0, 0.1), *free], [-1, -1, -1, -1]) == pytest.approx([0, 0, 0, 0, 0])
    # past the end of the segment (y = 0.13 > 0.125), or 0.05 = r_u from the line: outside
    assert delta([(-0.1, 0.13), (0.0, 0.13), *free], [0, -1, -1, -1]) == pytest.approx([0, 0, 0, 0, 0])
    assert delta([(-0.05, 0.0), (0.05, 0.0), *free], [0, -1, -1, -1]) == pytest.approx([0, 0, 0, 0, 0])
    # without leader_pays_combination the leader does not pay for aux_0
    alone = delta([(-0.1, 0.0), (0.0, 0.0), *free], [0, -1, -1, -1],
                  cfg=SimConfig(gap_penalty=0.5, leader_pays_combination=False),
                  base=SimConfig(leader_pays_combination=False))
    assert alone == pytest.approx([0, -0.5, 0, 0, 0])
    # a surface gap of 0.26: narrower than the "+" across (0.3) on an axis, wider than
    # it along a diagonal (0.1 sqrt(2) + 0.1 = 0.241): only the first is a throat
    axis = [(0.0, -0.18), (0.0, 0.18)]
    h = 0.18 / math.sqrt(2)
    diagonal = [(-h, -h), (h, h)]
    assert delta([(-0.1, 0.0), (0.0, 0.0), *free], [0, -1, -1, -1], obstacles=axis)[1] == pytest.approx(-0.5)
    assert delta([(-0.1, 0.0), (0.0, 0.0), *free], [0, -1, -1, -1], obstacles=diagonal)[1] == pytest.approx(0)
    # as wide as the "+" (0.3): it fits, no throat
    wide = [(0.0, -0.2), (0.0, 0.2)]
    assert delta([(-0.1, 0.0), (0.0, 0.0), *free], [0, -1, -1, -1], obstacles=wide) == pytest.approx([0] * 5)
    assert SimConfig.paper_literal().gap_penalty == 0.0


def test_the_gap_penalty_of_the_whole_formation_only():
    # the gate of the test above; the "+" around the leader at (-0.1, 0), its E arm
    # (aux_0) in the throat, the other three arms outside it
    gate = [(0.0, -0.125), (0.0, 0.125)]
    plus = [(-0.1, 0.0), (0.0, 0.0), (-0.1, 0.1), (-0.2, 0.0), (-0.1, -0.1)]
    whole = SimConfig(gap_penalty=0.5, gap_penalty_scope="whole")

    def delta(slot_of, cfg=whole):
        st = make_state(plus, obstacles=gate, slot_of=slot_of)
        return rewards(st, cfg)[0] - rewards(st, SimConfig())[0]

    # whole: aux_0 pays and the leader pays for it, as under the default scope
    assert delta([0, 1, 2, 3]) == pytest.approx([-0.5, -0.5, 0, 0, 0])
    assert delta([0, 1, 2, 3], SimConfig(gap_penalty=0.5)) == pytest.approx([-0.5, -0.5, 0, 0, 0])
    # one side arm released: no longer whole, nobody pays (the default scope still charges)
    assert delta([0, 1, 2, -1]) == pytest.approx([0, 0, 0, 0, 0])
    assert delta([0, 1, 2, -1], SimConfig(gap_penalty=0.5)) == pytest.approx([-0.5, -0.5, 0, 0, 0])
    assert SimConfig().gap_penalty_scope == "docked"
    with pytest.raises(ValueError, match=r"gap_penalty_scope.*docked.*whole"):
        SimConfig(gap_penalty_scope="all")


def test_the_apart_penalty_by_hand():
    # the "+" around the leader at the origin, no cylinder near it
    plus = [(0.0, 0.0), (0.1, 0.0), (0.0, 0.1), (-0.1, 0.0), (0.0, -0.1)]
    far = [(0.9, 0.9)]
    apart = SimConfig(apart_penalty=0.25)

    def delta(slot_of, cfg=apart):
        st = make_state(plus, obstacles=far, slot_of=slot_of)
        return rewards(st, cfg)[0] - rewards(st, SimConfig())[0]

    # whole: nobody pays
    assert delta([0, 1, 2, 3]) == pytest.approx([0, 0, 0, 0, 0])
    # one aux out of its slot, or every one: each of the five agents pays once per step
    assert delta([0, 1, 2, -1]) == pytest.approx([-0.25] * 5)
    assert delta([-1, -1, -1, -1]) == pytest.approx([-0.25] * 5)
    # on top of the other levers, not instead of them
    both = SimConfig(apart_penalty=0.25, contact_penalty=0.5)
    assert delta([0, 1, 2, -1], both) == pytest.approx(delta([0, 1, 2, -1], SimConfig(contact_penalty=0.5))
                                                       - 0.25)
    assert SimConfig().apart_penalty == SimConfig.paper_literal().apart_penalty == 0.0
    with pytest.raises(ValueError, match="apart_penalty"):
        SimConfig(apart_penalty=-0.1)


@pytest.mark.parametrize("task, slots",
                         [("gate", "euclidean"), ("gate", "path_bound"), ("open", "path_bound")])
def test_the_simulator_pays_what_the_pure_rewards_say(task, slots):
    cfg = task_config(task, goal_distance="geodesic", aux_goal_weight=0.5, contact_penalty=0.2,
                      slot_distance=slots, leader_dr_weight=0.7, gap_penalty=0.3, apart_penalty=0.05)
    sim = Sim(cfg, task=task, num_envs=3, seed=4)
    sim.reset()
    rng = np.random.default_rng(0)
    for _ in range(20):
        _, r, *_ = sim.step(rng.uniform(-1, 1, (3, 5, 2)))
        assert r == pytest.approx(rewards(sim.state, cfg), abs=1e-5)


def test_a_resumed_simulator_rebuilds_its_fields():
    cfg = task_config("gate", goal_distance="geodesic")
    a, b = Sim(cfg, task="gate", num_envs=2, seed=1), Sim(cfg, task="gate", num_envs=2, seed=9)
    a.reset()
    b.reset()
    b.load_state_dict(a.state_dict())
    acts = np.random.default_rng(1).uniform(-1, 1, (2, 5, 2))
    assert a.step(acts)[1] == pytest.approx(b.step(acts)[1])


def test_the_pure_step_pays_the_levers_too():
    from rruav_bench.sim import step

    st = make_state([(-0.5, 0.0), (0.5, 0.6), (0.5, 0.7), (0.5, 0.8), (0.5, 0.9)], obstacles=[(0.0, 0.0)],
                    goal=(0.5, 0.0))
    cfg = SimConfig(goal_distance="geodesic", aux_goal_weight=2.0, contact_penalty=0.1, leader_dr_weight=1.0)
    new, ev = step(st, np.zeros((1, 5, 2)), cfg)
    assert ev.rewards == pytest.approx(rewards(new, cfg), abs=1e-6)


def test_the_path_bound_slot_distance_sees_the_wall():
    # N = 2: the leader past a wall at x = 0 (a gap at y = 0.52), its slot E at
    # (0.3, 0), the aux behind the wall at (-0.2, 0): straight 0.5 to the slot,
    # but its path runs through the gap, about 1.25 against the slot's 0.2
    wall = [(0.0, y) for y in np.arange(-0.96, 0.97, 0.08) if abs(y - 0.5) > 0.1]
    st = make_state([(0.2, 0.0), (-0.2, 0.0)], obstacles=wall, goal=(0.5, 0.0))
    cfg = SimConfig(n_modules=2, formation="line", slot_distance="path_bound")
    plain = SimConfig(n_modules=2, formation="line")
    aux_path = distance((-0.2, 0.0), (0.5, 0.0), wall)
    via_gap = math.hypot(0.2, 0.52) + math.hypot(0.5, 0.52)
    assert via_gap * 0.99 <= aux_path <= via_gap * 1.03
    dr = reward_terms(st, cfg).dr[0]
    assert reward_terms(st, plain).dr[0] == pytest.approx(0.5)
    assert dr == pytest.approx(aux_path - 0.2, abs=1e-9)  # the slot sees the goal: 0.2
    # the aux pays λ1 · dr; the leader's reward does not change
    got, base = rewards(st, cfg)[0], rewards(st, plain)[0]
    assert got[1] - base[1] == pytest.approx(-0.1 * (dr - 0.5), abs=1e-6)
    assert got[0] == base[0]
    # in the open both bounds agree with the straight distance where the aux is
    # beside its slot: the paper's dr
    open_state = make_state([(0.2, 0.0), (0.2, 0.3)], obstacles=[(-0.8, -0.8)], goal=(0.5, 0.0))
    assert reward_terms(open_state, cfg).dr == pytest.approx(reward_terms(open_state, plain).dr)
    # with leader_dr_weight the leader pays λ1 · w times the same path-bound dr
    team = cfg.replace(leader_dr_weight=2.0)
    assert rewards(st, team)[0][0] - got[0] == pytest.approx(-0.1 * 2.0 * dr, abs=1e-6)


def test_the_leader_pays_the_teams_assembly_by_hand():
    # "+" of r_u 0.05: slots at 0.1 east, north, west, south of the leader at the
    # origin. aux_0 docked in E; aux_1 0.3 above N; aux_2 0.2 left of W; aux_3 in S
    # but 0.1 lower: the assignment dr is 0 + 0.3 + 0.2 + 0.1 = 0.6
    st = make_state([(0.0, 0.0), (0.1, 0.0), (0.0, 0.4), (-0.3, 0.0), (0.0, -0.2)],
                    obstacles=[(0.8, 0.8)], goal=(0.5, -0.5), slot_of=[0, -1, -1, -1])
    plain, team = SimConfig(), SimConfig(leader_dr_weight=1.5)
    assert reward_terms(st, plain).dr[0] == pytest.approx(0.6)
    delta = rewards(st, team)[0] - rewards(st, plain)[0]
    assert delta == pytest.approx([-0.1 * 1.5 * 0.6, 0, 0, 0, 0], abs=1e-6)
    assert SimConfig.paper_literal().leader_dr_weight == 0.0
    assert SimConfig.from_dict({k: v for k, v in SimConfig().to_dict().items()
                                if k != "leader_dr_weight"}) == SimConfig()
    with pytest.raises(ValueError, match=r"SimConfig\.leader_dr_weight"):
        SimConfig(leader_dr_weight=-1.0)


@pytest.mark.parametrize("task", ["gate", "paper"])
def test_the_goal_field_is_the_grid_dijkstra_from_every_cell_that_sees_the_goal(task):
    # goal_field seeds its heap with the shadow's border alone (geodesic._shadow_fill);
    # the general multi-source Dijkstra from every visible cell gives the same numbers
    from rruav_bench.sim import geodesic
    from rruav_bench.sim.rewards import goal_fields

    cfg = task_config(task)
    sim = Sim(cfg, task=task, num_envs=3, seed=3)
    sim.reset()
    st, (n, h) = sim.state, grid_cells()
    fields = goal_fields(st.obstacles, st.goal, cfg)
    for e in range(3):
        obstacles = np.ascontiguousarray(st.obstacles[e])
        cost = geodesic.free_cost(obstacles, CONTACT, LIM, n, h)
        seen = geodesic.visible_distances(cost, obstacles, st.goal[e], CONTACT, n, h)
        assert np.isfinite(seen).sum() < np.isfinite(cost).sum()  # there is a shadow
        full = geodesic.dijkstra_from(cost, n, n, h, seen, *MOVES_16)[0].astype(np.float32)
        np.testing.assert_array_equal(fields[e], full)
        np.testing.assert_array_equal(goal_field(obstacles, st.goal[e], CONTACT, LIM), full)
