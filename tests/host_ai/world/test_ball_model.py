"""The two-phase ball model against its closed form and its physical invariants."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from host_ai.geometry import vec
from host_ai.world.ball_model import BallModel

MODEL = BallModel()


def test_slides_then_rolls_at_the_switch_speed():
    switch = MODEL.switch_speed_m_s(4.0)
    t_switch = (4.0 - switch) / 3.0
    distance, speed = MODEL.travel(4.0, switch, np.array([t_switch, t_switch + 1.0]))
    assert math.isclose(speed[0], switch, abs_tol=1e-9)
    assert math.isclose(speed[1], switch - 0.26, abs_tol=1e-9)
    assert math.isclose(distance[0], (16.0 - switch**2) / 6.0, abs_tol=1e-9)


def test_stop_distance_matches_the_closed_form():
    switch = MODEL.switch_speed_m_s(4.0)
    total = (16.0 - switch**2) / 6.0 + switch**2 / 0.52
    distance, speed = MODEL.travel(4.0, switch, MODEL.stop_time_s(4.0, switch) + 5.0)
    assert math.isclose(float(distance), total, rel_tol=1e-9)
    assert float(speed) == 0.0


def test_a_rolling_ball_moves_along_its_velocity():
    pos, vel = MODEL.predict(vec(1.0, 2.0), vec(0.0, 2.0), 2.0, 1.0)
    assert np.allclose(pos, [1.0, 2.0 + 2.0 - 0.13])
    assert np.allclose(vel, [0.0, 2.0 - 0.26])


@settings(max_examples=50, deadline=None)
@given(
    st.floats(0.0, 6.5),
    st.floats(0.0, 1.0),
    st.lists(st.floats(0.0, 30.0), min_size=2, max_size=10),
)
def test_distance_grows_and_speed_falls(speed, ratio, times):
    t = np.sort(np.array(times))
    distance, new_speed = MODEL.travel(speed, ratio * speed, t)
    assert np.all(np.diff(distance) >= -1e-9)
    assert np.all(np.diff(new_speed) <= 1e-9)
    assert np.all(new_speed >= 0.0) and np.all(new_speed <= speed + 1e-9)


@settings(max_examples=50, deadline=None)
@given(st.floats(0.1, 12.0), st.floats(0.0, 3.0))
def test_the_kick_speed_arrives_at_the_asked_speed(distance, arrival):
    kick = MODEL.kick_speed_m_s(distance, arrival)
    switch = MODEL.switch_speed_m_s(kick)
    t = np.linspace(0.0, MODEL.stop_time_s(kick, switch), 20001)
    travelled, speed = MODEL.travel(kick, switch, t)
    i = int(np.searchsorted(travelled, distance))
    assert abs(float(speed[min(i, len(speed) - 1)]) - arrival) < 0.02


@settings(max_examples=50, deadline=None)
@given(st.floats(-5.0, 5.0), st.floats(-5.0, 5.0), st.floats(0.0, 6.5), st.floats(0.0, 1.0), st.floats(0.0, 3.0))
def test_the_scalar_step_equals_predict(vx, vy, speed_scale, ratio, dt):
    vel = vec(vx, vy) * (speed_scale / max(1e-9, float(np.hypot(vx, vy))))
    switch = ratio * float(np.hypot(*vel))
    pos, new_vel = MODEL.step(vec(1.0, -1.0), vel, switch, dt)
    ref_pos, ref_vel = MODEL.predict(vec(1.0, -1.0), vel, switch, dt)
    assert np.allclose(pos, ref_pos, atol=1e-9) and np.allclose(new_vel, ref_vel, atol=1e-9)
