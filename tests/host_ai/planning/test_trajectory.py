import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from host_ai.planning.trajectory import (
    bang_bang_time_s,
    profile_time_s,
    rest_to_rest_time_s,
    speed_profile,
    tangent_command,
)


def test_rest_to_rest_trapezoid_matches_the_reference_example():
    assert rest_to_rest_time_s(10.0, 3.0, 3.0) == pytest.approx(13 / 3, abs=1e-12)


def test_rest_to_rest_triangle_for_short_distances():
    assert rest_to_rest_time_s(1.0, 3.0, 3.0) == pytest.approx(2 * math.sqrt(1 / 3))


def _simulate_1d(distance, v0, v_max, a_max, dt=1e-4):
    """Brute force: each step, the speed nearest the stopping curve sqrt(2 a x) that a_max allows."""
    x, v, t = 0.0, v0, 0.0
    while abs(distance - x) > 1e-4 or abs(v) > 0.03:
        remaining = distance - x
        wanted = math.copysign(min(math.sqrt(2 * a_max * abs(remaining)), v_max), remaining)
        v_next = min(max(wanted, v - a_max * dt), v + a_max * dt)
        x += (v + v_next) / 2 * dt
        v = v_next
        t += dt
    return t


@pytest.mark.parametrize(
    "distance, v0",
    [(4.0, 0.0), (4.0, 2.0), (0.5, 2.5), (3.0, -1.5), (8.0, 3.0), (0.2, 0.0)],
)
def test_bang_bang_time_agrees_with_a_brute_force_simulation(distance, v0):
    expected = _simulate_1d(distance, v0, 3.0, 3.0)
    assert bang_bang_time_s(distance, v0, 3.0, 3.0) == pytest.approx(expected, abs=0.02)


unit = st.floats(-math.pi, math.pi).map(lambda a: np.array([math.cos(a), math.sin(a)]))
velocity = st.tuples(st.floats(0.0, 3.0), st.floats(-math.pi, math.pi)).map(
    lambda p: np.array([p[0] * math.cos(p[1]), p[0] * math.sin(p[1])])
)


@settings(max_examples=500, deadline=None)
@given(unit, st.floats(0.0, 10.0), velocity, st.floats(0.001, 0.05))
def test_commands_respect_v_max_and_the_per_step_acceleration(tangent, desired, v_last, dt):
    v_max, a_max = 3.0, 3.0
    command = tangent_command(tangent, desired, v_last, v_max, a_max, dt)
    v = command.velocity_m_s
    assert np.hypot(*v) <= v_max + 1e-9
    assert np.hypot(*(v - v_last)) <= a_max * dt + 1e-9


@settings(max_examples=300, deadline=None)
@given(unit, st.floats(0.0, 10.0), velocity, st.floats(0.001, 0.05))
def test_command_is_on_the_tangent_whenever_that_is_feasible(tangent, desired, v_last, dt):
    command = tangent_command(tangent, desired, v_last, 3.0, 3.0, dt)
    normal = abs(tangent[0] * v_last[1] - tangent[1] * v_last[0])
    v = command.velocity_m_s
    if normal <= 3.0 * dt:
        assert command.phase != "relaxed"
        assert abs(tangent[0] * v[1] - tangent[1] * v[0]) < 1e-9
        # Along the tangent the speed moves from v_last's tangential part towards the desired one.
        wanted = min(desired, 3.0)
        assert abs(tangent @ v - wanted) <= abs(tangent @ v_last - wanted) + 1e-12
    else:
        assert command.phase == "relaxed"


def test_relaxed_command_takes_the_direction_nearest_the_tangent():
    tangent = np.array([1.0, 0.0])
    v_last = np.array([0.0, 2.0])  # moving sideways, far more than a_max * dt from the tangent
    command = tangent_command(tangent, 3.0, v_last, 3.0, 3.0, 0.016)
    v = command.velocity_m_s
    reach = 3.0 * 0.016
    # The reachable disc's tangent line through the origin, on the side towards +x.
    assert np.hypot(*(v - v_last)) == pytest.approx(reach, rel=1e-9)
    assert v[0] > 0 and math.atan2(v[1], v[0]) == pytest.approx(math.pi / 2 - math.asin(reach / 2))


def test_following_straight_commands_reaches_the_target_in_about_the_bang_bang_time():
    dt, v_max, a_max, distance = 0.016, 3.0, 3.0, 6.0
    x, v, steps = 0.0, 0.0, 0
    while abs(distance - x) > 1e-3 or abs(v) > 1e-3:
        remaining = distance - x
        desired = -a_max * dt / 2 + math.sqrt((a_max * dt / 2) ** 2 + 2 * a_max * max(remaining, 0))
        v_new = tangent_command(np.array([1.0, 0.0]), desired, np.array([v, 0.0]), v_max, a_max, dt)
        v = float(v_new.velocity_m_s[0])
        x += v * dt
        steps += 1
        assert x <= distance + 1e-3 and steps < 1000
    assert steps * dt == pytest.approx(rest_to_rest_time_s(distance, v_max, a_max), abs=0.1)


def test_profile_time_of_a_straight_line_is_the_trapezoid():
    path = np.column_stack([np.linspace(0, 10, 2001), np.zeros(2001)])
    s, _, speed = speed_profile(path, 0.0, 3.0, 3.0)
    assert speed.max() == pytest.approx(3.0)
    assert profile_time_s(s, speed) == pytest.approx(13 / 3, rel=1e-3)


def test_profile_slows_for_curvature():
    angle = np.linspace(0, np.pi, 400)
    circle = np.column_stack([np.cos(angle), np.sin(angle)])  # radius 1 m: cap sqrt(3) m/s
    _, cap, speed = speed_profile(circle, 0.0, 3.0, 3.0)
    assert speed.max() <= math.sqrt(3.0) * 1.01


def test_profile_measures_a_sampled_arc_by_its_closed_form_length():
    x = np.linspace(0.0, 2.0, 41)
    arc = np.column_stack([x, 0.5 * x * x])
    exact_length = (2.0 / 2) * math.sqrt(1 + 4.0) + math.asinh(2.0) / 2  # y = x^2/2 from 0 to 2
    s, _, _ = speed_profile(arc, 0.0, 3.0, 3.0, exact_length)
    assert s[-1] == pytest.approx(exact_length)
    chords = np.hypot(*np.diff(arc, axis=0).T).sum()
    assert chords < exact_length  # the chords cut the curve
