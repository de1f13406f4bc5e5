"""The issue's closed-loop figures, measured on the plant (sim.closed_loop runs them)."""

import pytest

from firmware.config import RobotConfig
from sim import closed_loop


@pytest.mark.parametrize("heading_deg", [0.0, 90.0, 45.0])
def test_velocity_step_is_within_5_percent_50_ms_after_the_ramp(heading_deg):
    step = closed_loop.velocity_step(2.0, heading_deg)
    assert step.error_50ms_fraction <= 0.05


@pytest.mark.parametrize("heading_deg", [0.0, 90.0])
def test_velocity_step_overshoots_at_most_5_percent(heading_deg):
    assert closed_loop.velocity_step(2.0, heading_deg).overshoot_fraction <= 0.05


def test_velocity_follows_the_acceleration_limited_reference_while_ramping():
    step = closed_loop.velocity_step(2.0)
    assert abs(step.ramp_end_s - 2.0 / 3.0) < 0.005  # 3 m/s^2
    assert step.ramp_max_lag_m_s < 0.1  # wheel slip under acceleration, a few cm/s


def test_wheel_current_step_settles_within_5_ms():
    step = closed_loop.current_step(2.0)
    assert step.settle_ms <= 5.0
    assert all(abs(a - 2.0) <= 0.1 for a in step.samples_a[5:])


def test_dribbler_holds_its_torque_under_a_load_change():
    result = closed_loop.dribbler_load_change(0.5, 1.0, 1.6)
    assert result.ball_seen
    assert result.max_deviation_fraction <= 0.10
    assert abs(result.mean_after_a - result.setpoint_a) <= 0.05 * result.setpoint_a


def test_failsafe_commands_the_stop_within_the_timeout_and_the_robot_comes_to_rest():
    result = closed_loop.failsafe_stop(2.0)
    assert result.trip_ms <= result.timeout_ms
    # At rest within the timeout plus braking at the failsafe deceleration, plus the tail of
    # the speed loop and the tyre slip (measured: about 40 ms).
    assert result.rest_ms <= result.timeout_ms + result.braking_bound_ms + 60
    assert result.brakes_engaged


@pytest.mark.parametrize("chip", [False, True])
def test_kick_speed_matches_the_request(chip):
    result = closed_loop.kick(4.0, chip)
    assert result.width_us > 0
    assert abs(result.ball_m_s - 4.0) <= 0.2


def test_gyro_trim_holds_the_heading_rate_on_worn_wheels():
    trimmed = closed_loop.heading_rate(2.0, true_wheel_radius_m=0.027, trim=True)
    untrimmed = closed_loop.heading_rate(2.0, true_wheel_radius_m=0.027, trim=False)
    assert untrimmed.error_fraction > 0.02  # the encoders alone cannot see the 3.6 % wear
    assert trimmed.error_fraction < 0.01


def test_velocity_step_also_meets_its_targets_on_hall_sensors_alone():
    # 8 pole pairs x 6 hall edges = 48 counts per motor turn: about 2 counts per 1 ms tick at 2 m/s.
    step = closed_loop.velocity_step(2.0, 0.0, RobotConfig(counts_per_motor_rev=48))
    assert step.error_50ms_fraction <= 0.05 and step.overshoot_fraction <= 0.05
