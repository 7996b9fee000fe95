"""`SimConfig`: defaults, the literal preset, and clear errors on bad input."""

from __future__ import annotations

import math

import pytest

from rruav_bench.sim import SimConfig


def test_defaults_are_design_table():
    c = SimConfig()
    assert (c.n_modules, c.formation, c.module_radius, c.obstacle_radius, c.sigma) == (
        5, "plus", 0.05, 0.05, 0.05)
    assert (c.lambda1, c.lambda2, c.lambda3, c.max_steps) == (0.1, 0.4, 0.7, 250)
    assert (c.aux_step, c.leader_speed_ratio, c.k, c.dock_tolerance) == (0.02, 0.7, 0.9, 0.04)
    assert (c.release_threshold, c.goal_tolerance, c.hover_eps) == (1.3, 0.05, 0.05)
    assert (c.switch_rule, c.dr_mode, c.pr_cancel) == ("distance", "assignment", "combination")
    assert c.leader_switch and c.hard_obstacles and c.leader_pays_combination
    assert (c.conflict_gain, c.magnet_hold, c.terminate_on_collision) == (1.0, 1.0, False)
    assert c.dock_distance == pytest.approx(math.sqrt(0.2))
    assert c.leader_step == pytest.approx(0.014)


def test_paper_literal_reverts_the_eight_corrections():
    lit = SimConfig.paper_literal()
    assert lit.dr_mode == "min" and lit.switch_rule == "cosine"
    assert lit.release_threshold is None and lit.release_cosine == lit.k
    assert lit.leader_speed_ratio == 1.0 and not lit.leader_pays_combination
    assert not lit.hard_obstacles and lit.pr_cancel == "near_leader"
    assert lit.dock_tolerance == 0.02
    # everything else as the default
    diff = {k for k, v in lit.to_dict().items() if SimConfig().to_dict()[k] != v}
    assert diff == {"dr_mode", "switch_rule", "release_threshold", "leader_speed_ratio",
                    "leader_pays_combination", "hard_obstacles", "pr_cancel", "dock_tolerance"}
    assert SimConfig.paper_literal(k=0.5).k == 0.5


def test_round_trip_and_replace():
    c = SimConfig(k=0.8, leader_switch=False)
    assert SimConfig.from_dict(c.to_dict()) == c
    assert c.replace(k=0.5).k == 0.5 and c.replace(k=0.5).leader_switch is False
    with pytest.raises(Exception):
        c.k = 0.3  # frozen


def test_release_threshold_never_stricter_than_docking():
    c = SimConfig(k=0.0, release_threshold=1.3)  # docking threshold √2 > 1.3
    assert c.release_distance == pytest.approx(math.sqrt(2))
    assert SimConfig(release_threshold=1.3, switch_rule="cosine").release_cosine == pytest.approx(
        1 - 1.3**2 / 2)


BAD = [
    ({"k": 1.5}, r"SimConfig\.k: 1\.5 is out of range; allowed: \[-1, 1\]"),
    ({"k": -1.01}, r"SimConfig\.k"),
    ({"n_modules": 1}, r"SimConfig\.n_modules: 1 is out of range; allowed: \[2, inf\]"),
    ({"n_modules": 4},
     r"SimConfig\.formation: 'plus' has 4 slots but n_modules-1 = 3; use formation='square'"),
    ({"n_modules": 3}, r"SimConfig\.formation: .* n_modules must be one of"),
    ({"n_modules": 5.0}, r"SimConfig\.n_modules: expected an integer"),
    ({"n_modules": True}, r"SimConfig\.n_modules: expected an integer"),
    ({"formation": "hexagon"},
     r"SimConfig\.formation: 'hexagon' is not allowed; allowed: plus, square, line"),
    ({"formation": "line"}, r"SimConfig\.formation: 'line' has 1 slots"),
    ({"module_radius": -0.05}, r"SimConfig\.module_radius: -0\.05 is out of range; allowed: \(0, 0\.5\]"),
    ({"module_radius": 0.0}, r"SimConfig\.module_radius"),
    ({"obstacle_radius": -1}, r"SimConfig\.obstacle_radius"),
    ({"sigma": -0.01}, r"SimConfig\.sigma"),
    ({"sigma": float("nan")}, r"SimConfig\.sigma: expected a finite number, got nan"),
    ({"lambda1": float("inf")}, r"SimConfig\.lambda1: expected a finite number"),
    ({"lambda2": -0.4}, r"SimConfig\.lambda2"),
    ({"lambda3": "0.7"}, r"SimConfig\.lambda3: expected a number, got '0\.7'"),
    ({"max_steps": 0}, r"SimConfig\.max_steps"),
    ({"max_steps": 2.5}, r"SimConfig\.max_steps: expected an integer"),
    ({"aux_step": 0.0}, r"SimConfig\.aux_step"),
    ({"leader_speed_ratio": 1.5}, r"SimConfig\.leader_speed_ratio"),
    ({"release_threshold": 2.5}, r"SimConfig\.release_threshold: 2\.5 is out of range"),
    ({"dock_tolerance": 0}, r"SimConfig\.dock_tolerance"),
    ({"switch_rule": "angle"}, r"SimConfig\.switch_rule: 'angle' is not allowed; allowed: distance, cosine"),
    ({"dr_mode": "hungarian"}, r"SimConfig\.dr_mode: 'hungarian' is not allowed; allowed: assignment, min"),
    ({"pr_cancel": "never"}, r"SimConfig\.pr_cancel"),
    ({"leader_switch": "yes"}, r"SimConfig\.leader_switch: expected true/false"),
    ({"hard_obstacles": 1}, r"SimConfig\.hard_obstacles: expected true/false"),
    ({"magnet_hold": 0.0}, r"SimConfig\.magnet_hold"),
    ({"conflict_gain": -1.0}, r"SimConfig\.conflict_gain"),
    ({"w_dr": -1.0}, r"SimConfig\.w_dr"),
    ({"goal_tolerance": 0.0}, r"SimConfig\.goal_tolerance"),
    ({"hover_eps": None}, r"SimConfig\.hover_eps: None is not allowed"),
    ({"tail_window": 0}, r"SimConfig\.tail_window"),
    ({"tail_window": 65}, r"SimConfig\.tail_window: 65 is out of range; allowed: \[1, 64\]"),
    ({"n_modulez": 5}, r"SimConfig: unknown key\(s\) 'n_modulez'; allowed: "),
]


@pytest.mark.parametrize(("kwargs", "match"), BAD, ids=[repr(b[0]) for b in BAD])
def test_bad_values_name_the_field(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SimConfig.from_dict(kwargs)


def test_from_dict_rejects_non_mappings():
    with pytest.raises(ValueError, match="expected a mapping"):
        SimConfig.from_dict([("k", 0.5)])
