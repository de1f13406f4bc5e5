"""Straight-line time-optimal motion: closed forms, monotonicity, and the controller reaching."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from host_ai.geometry import vec
from host_ai.skills.command import RobotCommand
from host_ai.skills.motion import MotionLimits, rest_to_rest_time, time_to_reach
from sim.physics import SkillSim

LIMITS = MotionLimits()
coords = st.floats(-5.0, 5.0)


def test_rest_to_rest_matches_the_reference_example():
    assert math.isclose(rest_to_rest_time(10.0, LIMITS), 4.3333333, rel_tol=1e-6)
    assert math.isclose(rest_to_rest_time(1.0, LIMITS), 2.0 * math.sqrt(1.0 / 3.0), rel_tol=1e-9)


def test_from_rest_time_to_reach_is_the_rest_to_rest_time():
    t = time_to_reach(vec(0, 0), vec(0, 0), vec(3.0, 4.0), LIMITS)
    assert math.isclose(t, rest_to_rest_time(5.0, LIMITS), rel_tol=1e-9)


def test_moving_towards_the_target_is_faster_and_away_slower():
    rest = time_to_reach(vec(0, 0), vec(0, 0), vec(4.0, 0.0), LIMITS)
    towards = time_to_reach(vec(0, 0), vec(1.5, 0), vec(4.0, 0.0), LIMITS)
    away = time_to_reach(vec(0, 0), vec(-1.5, 0), vec(4.0, 0.0), LIMITS)
    assert towards < rest < away


def test_overshooting_costs_the_way_back():
    t = time_to_reach(vec(0, 0), vec(3.0, 0), vec(0.1, 0.0), LIMITS)
    assert t > 1.0


@settings(max_examples=40, deadline=None)
@given(coords, coords, st.floats(-3, 3), st.floats(-3, 3), st.lists(st.tuples(coords, coords), min_size=1, max_size=6))
def test_vectorised_times_equal_scalar_ones(x, y, vx, vy, targets):
    pos, vel = vec(x, y), vec(vx, vy)
    batch = time_to_reach(pos, vel, np.array(targets), LIMITS)
    for target, t in zip(targets, batch, strict=True):
        assert math.isclose(time_to_reach(pos, vel, np.array(target), LIMITS), t, rel_tol=1e-9, abs_tol=1e-12)


def test_the_go_to_point_controller_arrives_near_the_time_optimal_bound():
    sim = SkillSim()
    sim.add_robot(0, vec(-3.0, -2.0))
    sim.command(0, RobotCommand(target_pos_m=vec(2.0, 1.0), target_heading_rad=1.0))
    bound = rest_to_rest_time(math.hypot(5.0, 3.0), LIMITS)
    while sim.t_s < bound * 1.3:
        sim.step()
    robot = sim.robots[(True, 0)]
    assert np.hypot(*(robot.pos_m - vec(2.0, 1.0))) < 0.01
    assert abs(robot.heading_rad - 1.0) < 0.01
