"""Offense geometry: the open goal angle, pass lanes, attackers reaching open regions."""

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from host_ai.field import Field
from host_ai.geometry import point_segment_distance, vec
from host_ai.roles.evaluation import (
    OffenseView,
    available_attackers,
    lane_is_free,
    lanes_free,
    offense_intensity,
    open_shot,
    open_shots,
)
from host_ai.world.state import BallState, RobotState, WorldState

FIELD = Field()


def test_an_empty_goal_is_open_over_its_whole_width():
    shot = open_shot(vec(0.0, 0.0), [], FIELD)
    assert math.isclose(shot.open_angle_rad, 2.0 * math.atan(0.9 / 6.0), rel_tol=1e-9)
    assert abs(shot.target_m[1]) < 1e-9 and shot.target_m[0] == 6.0


def test_a_blocker_in_the_middle_moves_the_target_to_a_side():
    shot = open_shot(vec(3.0, 0.0), [vec(5.0, 0.0)], FIELD)
    assert abs(shot.target_m[1]) > 0.3
    assert shot.open_angle_rad < math.atan(0.9 / 3.0)


def test_a_robot_right_in_front_closes_the_goal():
    assert open_shot(vec(3.0, 0.0), [vec(3.15, 0.0)], FIELD).open_angle_rad == 0.0


def test_our_own_goal_can_be_measured_too():
    shot = open_shot(vec(0.0, 0.0), [], FIELD, ours=True)
    assert shot.target_m[0] == -6.0 and shot.open_angle_rad > 0.2


def test_a_robot_on_the_lane_blocks_a_pass():
    assert not lane_is_free(vec(0, 0), vec(3, 0), [vec(1.5, 0.1)], FIELD)
    assert lane_is_free(vec(0, 0), vec(3, 0), [vec(1.5, 0.6)], FIELD)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.lists(st.integers(0, 3), max_size=4, unique=True), min_size=1, max_size=4))
def test_available_attackers_is_a_maximum_matching(reach):
    view = OffenseView([vec(0, 0)] * 4, dict(enumerate(reach)))
    best = 0
    ids = list(range(len(reach)))
    for k in range(len(ids), 0, -1):
        for subset in itertools.combinations(ids, k):
            for regions in itertools.permutations(range(4), k):
                if all(regions[i] in reach[r] for i, r in enumerate(subset)):
                    best = max(best, k)
    assert available_attackers(view, ids) == best


def test_an_opponent_in_the_shot_lowers_the_intensity():
    ours = {1: RobotState(1, vec(3.0, 2.0), 0.0)}
    empty = WorldState(0.0, BallState(vec(2.0, 0.0), vec(0, 0)), ours, {})
    blocked = WorldState(0.0, empty.ball, ours, {7: RobotState(7, vec(3.0, 0.0), 0.0)})
    assert offense_intensity(blocked, vec(2.0, 0.0), [1]) < offense_intensity(empty, vec(2.0, 0.0), [1])


def _brute_force_widest(point, blockers, field):
    """The widest run of free directions into their goal mouth, sampled finely (an independent
    reference for open_shots: which directions pass every blocker's shadow)."""
    low, high = field.goal_posts_m(False)
    a0, a1 = sorted((math.atan2(low[1] - point[1], low[0] - point[0]), math.atan2(high[1] - point[1], high[0] - point[0])))
    goal_distance = float(np.hypot(*(0.5 * (low + high) - point)))
    angles = np.linspace(a0, a1, 4001)
    free = np.ones(len(angles), dtype=bool)
    for b in blockers:
        d = float(np.hypot(*(b - point)))
        if d < 1e-6 or d > goal_distance + field.robot_radius_m:
            continue
        half = math.asin(min(1.0, (field.robot_radius_m + field.ball_radius_m) / d))
        mid = math.atan2(b[1] - point[1], b[0] - point[0])
        free &= np.abs((angles - mid + math.pi) % (2 * math.pi) - math.pi) >= half
    best = run = 0
    for f in free:
        run = run + 1 if f else 0
        best = max(best, run)
    return max(0, best - 1) * (a1 - a0) / 4000, (a1 - a0) / 4000


@given(st.lists(st.tuples(st.floats(-1.0, 6.0), st.floats(-3.0, 3.0)), max_size=12),
       st.tuples(st.floats(-3.0, 5.0), st.floats(-3.0, 3.0)))
@settings(max_examples=80, deadline=None)
def test_open_shots_find_the_widest_free_run_of_directions(blockers, point):
    field = Field()
    point = np.array(point)
    blockers = np.array(blockers, dtype=float).reshape(-1, 2)
    targets, angles = open_shots(np.array([point, point + 0.3]), blockers, field)
    expected, step = _brute_force_widest(point, blockers, field)
    assert angles[0] == pytest.approx(expected, abs=2.5 * step)
    alone = open_shot(point + 0.3, list(blockers), field)  # a batch row is the single call
    assert angles[1] == pytest.approx(alone.open_angle_rad) and targets[1] == pytest.approx(alone.target_m)


@given(st.lists(st.tuples(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0)), min_size=1, max_size=8),
       st.lists(st.tuples(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0)), max_size=20), st.integers(0, 2**16))
@settings(max_examples=80, deadline=None)
def test_lanes_free_agrees_with_each_blocker_measured_against_each_lane(ends, blockers, seed):
    start = np.array([0.2, -0.1])
    ends, blockers = np.array(ends), np.array(blockers, dtype=float).reshape(-1, 2)
    ignored = np.random.default_rng(seed).random((len(ends), len(blockers))) < 0.3
    clearance = FIELD.robot_radius_m + FIELD.ball_radius_m + 0.1
    expected = [all(point_segment_distance(blockers[j], start, ends[i]) > clearance
                    for j in range(len(blockers)) if not ignored[i, j]) for i in range(len(ends))]
    assert list(lanes_free(start, ends, blockers, FIELD, ignored=ignored)) == expected
