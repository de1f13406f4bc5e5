"""Get Ball geometry: eq. 11, the intercept point, the open- and closed-loop targets, holding,
and a few closed-loop runs on the simulator."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from host_ai.field import Field
from host_ai.geometry import angle_of, norm, perp, unit, vec, wrap_angle
from host_ai.skills.get_ball import GetBall, _Pid, is_outgoing
from host_ai.skills.motion import time_to_reach
from host_ai.world.state import BallState, RobotState, WorldState
from sim.trial import Scenario, run_trial

TARGET = vec(6.0, 0.0)
coords = st.floats(-4.0, 4.0)
speeds = st.floats(0.3, 4.0)
angles = st.floats(-math.pi, math.pi)


def _world(robot: RobotState, ball: BallState) -> WorldState:
    return WorldState(0.0, ball, {robot.robot_id: robot}, {}, Field())


def test_a_ball_moving_away_is_outgoing_and_towards_is_incoming():
    assert is_outgoing(vec(0, 0), vec(1, 0), vec(1, 0))
    assert not is_outgoing(vec(0, 0), vec(1, 0), vec(-1, 0))


def test_a_still_ball_counts_as_outgoing():
    assert is_outgoing(vec(0, 0), vec(1, 0), vec(-0.05, 0), still_speed_m_s=0.1)


@settings(max_examples=60, deadline=None)
@given(coords, coords, coords, coords, speeds, angles)
def test_reversing_the_ball_flips_the_classification(rx, ry, bx, by, speed, direction):
    robot, ball = vec(rx, ry), vec(bx, by)
    velocity = vec(speed * math.cos(direction), speed * math.sin(direction))
    if abs(float(np.dot(robot - ball, velocity))) < 1e-6:
        return
    assert is_outgoing(robot, ball, velocity) != is_outgoing(robot, ball, -velocity)


def test_the_intercept_is_on_the_ball_path_and_reached_in_time():
    skill = GetBall()
    robot = RobotState(0, vec(0.0, 1.0), 0.0)
    ball = BallState(vec(-4.0, 0.0), vec(3.0, 0.0), 0.64 * 3.0)
    meet = skill.intercept(_world(robot, ball), robot, ball)
    assert not meet.cuts_line_only
    assert abs(meet.ball_point_m[1]) < 1e-9
    c = skill.config
    needed = time_to_reach(robot.pos_m, robot.vel_m_s, meet.robot_point_m, c.limits) + c.intercept_margin_s
    assert needed <= meet.t_s + 1e-9
    assert np.allclose(meet.robot_point_m - meet.ball_point_m, vec(skill._offset_m, 0.0))


@settings(max_examples=30, deadline=None)
@given(coords, coords, coords, coords, speeds, angles)
def test_no_earlier_path_point_is_reachable(rx, ry, bx, by, speed, direction):
    skill = GetBall()
    robot = RobotState(0, vec(rx, ry), 0.0)
    velocity = vec(speed * math.cos(direction), speed * math.sin(direction))
    ball = BallState(vec(bx, by), velocity, 0.64 * speed)
    meet = skill.intercept(_world(robot, ball), robot, ball)
    if meet.cuts_line_only:
        return
    c = skill.config
    step = c.intercept_step_s
    for t in np.arange(0.0, meet.t_s - step / 2, step):
        point, _ = ball.predict(t)
        stand = point + unit(velocity) * skill._offset_m
        reach = time_to_reach(robot.pos_m, robot.vel_m_s, stand, c.limits)
        turn = abs(wrap_angle(angle_of(-velocity) - robot.heading_rad)) / c.limits.omega_max_rad_s
        inside = Field().contains(point)
        assert not (inside and max(reach, turn) + c.intercept_margin_s <= t)


def test_an_unreachable_ball_gives_the_nearest_cut_of_its_line_inside_the_field():
    skill = GetBall()
    robot = RobotState(0, vec(5.5, 3.5), 0.0)
    ball = BallState(vec(4.0, 0.0), vec(4.0, 0.0), 0.64 * 4.0)
    meet = skill.intercept(_world(robot, ball), robot, ball)
    assert meet.cuts_line_only
    assert Field().contains(meet.ball_point_m)
    assert abs(meet.robot_point_m[0] - 5.5) < 0.05


def test_open_loop_from_in_front_detours_round_the_ball():
    skill = GetBall()
    robot = RobotState(0, vec(2.0, 0.0), 0.0)
    ball = BallState(vec(0.0, 0.0), vec(0.0, 0.0))
    point = skill.open_loop_point(robot, ball, TARGET)
    to_point = point - robot.pos_m
    lateral = abs(float(np.dot(point, vec(0.0, 1.0))))
    assert lateral > 0.2
    assert float(np.dot(to_point, vec(-1.0, 0.0))) > 0.0


def test_open_loop_from_behind_goes_to_the_back_of_the_ball():
    skill = GetBall()
    robot = RobotState(0, vec(-2.0, 0.1), 0.0)
    ball = BallState(vec(0.0, 0.0), vec(0.0, 0.0))
    point = skill.open_loop_point(robot, ball, TARGET)
    assert point[0] < -skill._offset_m and abs(point[1]) < 1e-9


def test_open_loop_leads_a_moving_ball():
    skill = GetBall()
    robot = RobotState(0, vec(-2.0, 0.0), 0.0)
    ball = BallState(vec(0.0, 0.0), vec(1.0, 0.0), 0.64)
    still = skill.open_loop_point(robot, BallState(vec(0.0, 0.0), vec(0.0, 0.0)), TARGET)
    assert skill.open_loop_point(robot, ball, TARGET)[0] > still[0] + 0.5


def test_closed_loop_aligned_behind_drives_into_the_ball_facing_the_target():
    skill = GetBall()
    robot = RobotState(0, vec(-0.4, 0.0), 0.0)
    ball = BallState(vec(0.0, 0.0), vec(0.0, 0.0))
    command = skill.closed_loop_command(robot, ball, TARGET, "side", _Pid(5.0, 0.0), 0.0)
    assert command.vel_m_s[0] > 0.5 and abs(command.vel_m_s[1]) < 1e-9
    assert command.target_heading_rad == 0.0 and command.dribbler


def test_closed_loop_aligns_sideways_before_closing_in():
    skill = GetBall()
    robot = RobotState(0, vec(-0.4, 0.2), 0.0)
    ball = BallState(vec(0.0, 0.0), vec(0.0, 0.0))
    command = skill.closed_loop_command(robot, ball, TARGET, "side", _Pid(5.0, 0.0), 0.0)
    assert command.vel_m_s[1] < -0.5
    assert abs(command.vel_m_s[0]) < 0.05


def test_closed_loop_waits_for_the_dribbler_to_face_the_ball_before_closing_the_last_gap():
    # on the line 3 cm short of contact but turned 0.6 rad away: it turns, it does not push in
    skill = GetBall()
    ball = BallState(vec(0.0, 0.0), vec(0.0, 0.0))
    turned = RobotState(0, vec(-0.13, 0.0), 0.6)
    aligned = RobotState(0, vec(-0.13, 0.0), 0.0)
    waiting = skill.closed_loop_command(turned, ball, TARGET, "side", _Pid(5.0, 0.0), 0.0)
    closing = skill.closed_loop_command(aligned, ball, TARGET, "side", _Pid(5.0, 0.0), 0.0)
    assert abs(waiting.vel_m_s[0]) < 0.02 and closing.vel_m_s[0] > 0.3
    assert waiting.target_heading_rad == 0.0


def test_closed_loop_further_out_closes_in_while_it_still_turns():
    skill = GetBall()
    ball = BallState(vec(0.0, 0.0), vec(0.0, 0.0))
    command = skill.closed_loop_command(RobotState(0, vec(-0.4, 0.0), 0.3), ball, TARGET, "side", _Pid(5.0, 0.0), 0.0)
    assert command.vel_m_s[0] > 0.5


def test_closed_loop_feeds_the_ball_velocity_forward():
    skill = GetBall()
    robot = RobotState(0, vec(-0.4, 0.0), 0.0)
    still = skill.closed_loop_command(robot, BallState(vec(0, 0), vec(0, 0)), TARGET, "side", _Pid(5.0, 0.0), 0.0)
    rolling = skill.closed_loop_command(robot, BallState(vec(0, 0), vec(1.0, 0)), TARGET, "side", _Pid(5.0, 0.0), 0.0)
    assert rolling.vel_m_s[0] > still.vel_m_s[0] + 0.9


def test_side_and_back_variants_follow_the_ball_direction():
    skill = GetBall()
    robot = RobotState(0, vec(-0.4, 0.0), 0.0)
    assert skill.closed_loop_variant(robot, BallState(vec(0, 0), vec(0, 0)), TARGET) == "side"
    assert skill.closed_loop_variant(robot, BallState(vec(0, 0), vec(1.0, 0.1)), TARGET) == "side"
    assert skill.closed_loop_variant(robot, BallState(vec(0, 0), vec(0.0, 1.0)), TARGET) == "back"


def test_holding_the_ball_stops_and_turns_gently_to_the_target():
    skill = GetBall()
    robot = RobotState(0, vec(0.0, 0.0), math.pi, has_ball=True)
    ball = BallState(vec(-0.0965, 0.0), vec(0.0, 0.0))
    command = skill.step(_world(robot, ball), 0, TARGET)
    assert skill.last_mode[0] == "hold"
    assert np.allclose(command.vel_m_s, 0.0)
    assert 0.0 < abs(command.omega_rad_s) <= skill.config.hold_omega_max_rad_s


def test_a_ball_at_the_front_not_yet_held_is_faced_not_turned_away_from():
    # facing +y, the ball at the dribbler by geometry 0.2 rad to the left; the target to the right
    skill = GetBall()
    offset = skill.config.shape.held_ball_offset_m(skill.config.ball_radius_m)
    robot = RobotState(0, vec(0.0, 0.0), math.pi / 2)
    ball = BallState(offset * vec(math.cos(math.pi / 2 + 0.2), math.sin(math.pi / 2 + 0.2)), vec(0.0, 0.0))
    command = skill.step(_world(robot, ball), 0, TARGET)
    assert skill.last_mode[0] == "hold"
    assert command.omega_rad_s > 0.0  # towards the ball, not away to the target
    assert float(command.vel_m_s @ unit(ball.pos_m)) > 0.0  # and closes the gap


def test_an_incoming_ball_is_received_with_the_dribbler_on_the_ball():
    skill = GetBall()
    robot = RobotState(0, vec(0.0, 0.03), math.pi)
    ball = BallState(vec(-0.3, 0.0), vec(1.0, 0.0), 0.64)
    command = skill.step(_world(robot, ball), 0, TARGET)
    assert skill.last_mode[0] == "receive"
    assert command.target_heading_rad == angle_of(ball.pos_m - robot.pos_m)


def test_a_ball_against_the_wall_is_taken_head_on():
    skill = GetBall()
    field = Field()
    robot = RobotState(0, vec(0.0, 3.0), 0.0)
    ball = BallState(vec(0.0, field.half_width_m + field.boundary_m - 0.03), vec(0.0, 0.0))
    target = skill.approach_target(_world(robot, ball), robot, ball, TARGET)
    assert np.allclose(unit(target - ball.pos_m), unit(ball.pos_m - robot.pos_m))


def test_the_modes_follow_the_situation():
    skill = GetBall()
    cases = [
        (RobotState(0, vec(3.0, 0.0), 0.0), BallState(vec(0, 0), vec(0, 0)), "open"),
        (RobotState(0, vec(-0.3, 0.0), 0.0), BallState(vec(0, 0), vec(0, 0)), "closed_side"),
        (RobotState(0, vec(3.0, 0.0), 0.0), BallState(vec(0, 0), vec(2.0, 0)), "incoming"),
    ]
    for robot, ball, mode in cases:
        skill.step(_world(robot, ball), 0, TARGET)
        assert skill.last_mode[0] == mode


def _scenario(ball, ball_vel, robot, heading=0.0):
    return Scenario(vec(*ball), vec(*ball_vel), vec(*robot), heading, TARGET)


def test_a_still_ball_is_collected_facing_the_target():
    outcome = run_trial(_scenario((0.0, 0.0), (0.0, 0.0), (2.0, 1.0)), GetBall(), timeout_s=5.0)
    assert outcome.success and outcome.time_s < 4.0


def test_an_incoming_ball_is_received():
    outcome = run_trial(_scenario((-3.0, 0.5), (3.0, 0.0), (1.0, -0.5)), GetBall(), timeout_s=6.0)
    assert outcome.success


def test_an_outgoing_ball_is_caught_up_with():
    outcome = run_trial(_scenario((0.0, 0.0), (1.5, 1.0), (-1.0, -0.5)), GetBall(), timeout_s=6.0)
    assert outcome.success


def test_the_lateral_axis_is_perpendicular():
    assert abs(float(np.dot(perp(vec(1.0, 2.0)), vec(1.0, 2.0)))) < 1e-12
    assert norm(perp(vec(3.0, 4.0))) == 5.0


def test_a_still_ball_just_ahead_but_facing_away_from_the_target_is_grabbed_head_on():
    skill = GetBall()
    robot = RobotState(0, vec(0.5, 0.0), math.pi)
    ball = BallState(vec(0.0, 0.0), vec(0.0, 0.0))
    target = skill.approach_target(_world(robot, ball), robot, ball, TARGET)
    assert np.allclose(unit(target - ball.pos_m), vec(-1.0, 0.0))


def test_a_still_ball_with_the_robot_already_behind_keeps_the_shot_line():
    skill = GetBall()
    robot = RobotState(0, vec(-1.0, 0.0), 0.0)
    ball = BallState(vec(0.0, 0.0), vec(0.0, 0.0))
    assert np.allclose(skill.approach_target(_world(robot, ball), robot, ball, TARGET), TARGET)


def test_a_moving_ball_is_never_taken_head_on_away_from_walls():
    skill = GetBall()
    robot = RobotState(0, vec(0.5, 0.0), math.pi)
    ball = BallState(vec(0.0, 0.0), vec(0.0, 1.5))
    assert np.allclose(skill.approach_target(_world(robot, ball), robot, ball, TARGET), TARGET)


def test_a_moving_ball_is_collected_through_the_tracker_with_latency():
    from sim.vision import SyntheticVision

    vision = SyntheticVision(np.random.default_rng(7), noise_sigma_m=0.003, dropout=0.1, latency_s=0.02)
    scenario = _scenario((1.0, 1.0), (-1.5, -1.0), (-2.0, 0.5), 1.0)
    outcome = run_trial(scenario, GetBall(), timeout_s=8.0, vision=vision, command_latency_s=0.03)
    assert outcome.success


def test_a_robot_not_stepped_for_a_while_starts_afresh():
    skill = GetBall()
    robot = RobotState(0, vec(-0.3, 0.0), 0.0)
    ball = BallState(vec(0, 0), vec(0, 0))
    skill.step(_world(robot, ball), 0, TARGET)
    assert skill.last_mode[0] == "closed_side"
    far_but_within_exit = RobotState(0, vec(-0.7, 0.0), 0.0)
    later = WorldState(5.0, ball, {0: far_but_within_exit}, {}, Field())
    skill.step(later, 0, TARGET)
    assert skill.last_mode[0] == "open"
