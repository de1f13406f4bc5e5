"""The tracker on synthetic vision: accuracy, delay compensation, kicks, feedback, units, bad input."""

import math

import numpy as np
import pytest

from host_ai.geometry import vec
from host_ai.world import (
    BallDetection,
    RobotDetection,
    Tracker,
    TrackerConfig,
    VisionFrame,
    VisionInputError,
)
from protocol.messages import Feedback
from sim.vision import KickedBallPath, SyntheticVision

RATE_HZ = 60.0
KICKS = [(0.5, vec(3.5, 1.5)), (3.0, vec(-1.0, 3.0)), (5.0, vec(2.0, -2.0))]


def _rms(values):
    return float(np.sqrt(np.mean(np.square(values))))


def _run_ball(seed=1, duration_s=7.0, settle_s=0.15):
    """Errors of the filtered, compensated and uncompensated estimates away from kicks."""
    path = KickedBallPath(vec(-3.0, -1.0), KICKS)
    vision = SyntheticVision(np.random.default_rng(seed), noise_sigma_m=0.003, dropout=0.1)
    tracker = Tracker(TrackerConfig(command_latency_s=0.03))
    raw, filtered, velocity, compensated, uncompensated = [], [], [], [], []
    kick_times = [k[0] for k in KICKS]
    for k in range(int(duration_s * RATE_HZ)):
        t = k / RATE_HZ
        truth, truth_vel = path.at(t)
        frame, t_receive = vision.frame(t, truth)
        tracker.update(frame, t_receive)
        ahead = tracker.state()
        if any(-0.1 <= t - kick < settle_s for kick in kick_times) or t < 0.2:
            continue
        now = tracker.state_at(t).ball
        if frame.balls:
            raw.append(math.hypot(frame.balls[0].x_mm / 1e3 - truth[0], frame.balls[0].y_mm / 1e3 - truth[1]))
        filtered.append(float(np.hypot(*(now.pos_m - truth))))
        velocity.append(float(np.hypot(*(now.vel_m_s - truth_vel))))
        truth_ahead, _ = path.at(ahead.t_s)
        compensated.append(float(np.hypot(*(ahead.ball.pos_m - truth_ahead))))
        uncompensated.append(float(np.hypot(*(now.pos_m - truth_ahead))))
    return raw, filtered, velocity, compensated, uncompensated


def test_ball_position_error_is_well_under_the_noise():
    raw, filtered, _, _, _ = _run_ball()
    assert _rms(filtered) < 0.7 * _rms(raw)


def test_ball_velocity_error_is_small_between_kicks():
    _, _, velocity, _, _ = _run_ball()
    assert _rms(velocity) < 0.05


def test_delay_compensation_beats_the_uncompensated_estimate():
    _, _, _, compensated, uncompensated = _run_ball()
    assert _rms(compensated) < 0.2 * _rms(uncompensated)


def test_a_kick_is_followed_within_a_few_frames():
    path = KickedBallPath(vec(0.0, 0.0), [(0.5, vec(4.0, 0.0))])
    vision = SyntheticVision(np.random.default_rng(3), dropout=0.0)
    tracker = Tracker()
    for k in range(int(0.75 * RATE_HZ)):
        frame, t_receive = vision.frame(k / RATE_HZ, path.at(k / RATE_HZ)[0])
        tracker.update(frame, t_receive)
    t = tracker.ball.t_s
    assert np.hypot(*(tracker.ball.vel_m_s - path.at(t)[1])) < 0.15


def test_a_lone_outlier_does_not_move_the_ball():
    tracker = Tracker()
    for k in range(30):
        tracker.update(VisionFrame(k / RATE_HZ, balls=(BallDetection(1000.0, 0.0),)), k / RATE_HZ)
    tracker.update(VisionFrame(0.5, balls=(BallDetection(3000.0, 2000.0),)), 0.5)
    assert np.allclose(tracker.state_at(0.5).ball.pos_m, [1.0, 0.0], atol=1e-3)


def test_the_detection_nearest_the_track_is_taken():
    tracker = Tracker()
    for k in range(10):
        tracker.update(VisionFrame(k / RATE_HZ, balls=(BallDetection(0.0, 0.0),)), k / RATE_HZ)
    ghost_and_real = (BallDetection(2500.0, 0.0, confidence=0.9), BallDetection(1.0, 0.0, 0.5))
    tracker.update(VisionFrame(10 / RATE_HZ, balls=ghost_and_real), 10 / RATE_HZ)
    assert abs(tracker.ball.pos_m[0]) < 0.01


def test_millimetres_become_metres_in_our_frame():
    frame = VisionFrame(
        0.0,
        balls=(BallDetection(1000.0, -500.0),),
        robots_yellow=(RobotDetection(3, 2000.0, 1000.0, 0.5),),
        robots_blue=(RobotDetection(4, -2000.0, 0.0, 0.0),),
    )
    tracker = Tracker(TrackerConfig(our_color="yellow"))
    tracker.update(frame, 0.0)
    world = tracker.state(0.0)
    assert np.allclose(world.ball.pos_m, [1.0, -0.5])
    assert np.allclose(world.ours[3].pos_m, [2.0, 1.0]) and world.ours[3].heading_rad == pytest.approx(0.5)
    assert set(world.theirs) == {4}


def test_attacking_minus_x_mirrors_the_frame():
    frame = VisionFrame(0.0, balls=(BallDetection(1000.0, -500.0),),
                        robots_blue=(RobotDetection(1, 2000.0, 1000.0, 0.5),))
    tracker = Tracker(TrackerConfig(our_color="blue", attack_positive_x=False))
    tracker.update(frame, 0.0)
    world = tracker.state(0.0)
    assert np.allclose(world.ball.pos_m, [-1.0, 0.5])
    assert np.allclose(world.ours[1].pos_m, [-2.0, -1.0])
    assert world.ours[1].heading_rad == pytest.approx(0.5 - math.pi)


def test_vision_latency_is_measured_and_compensated():
    tracker = Tracker(TrackerConfig(command_latency_s=0.02))
    for k in range(20):
        t = k / RATE_HZ
        tracker.update(VisionFrame(t, robots_yellow=(RobotDetection(0, 1000.0 * t, 0.0, 0.0),)), t + 0.04)
    assert tracker.vision_latency_s == pytest.approx(0.04)
    world = tracker.state()
    assert world.ours[0].pos_m[0] == pytest.approx(19 / RATE_HZ + 0.06, abs=0.005)


def _robot_velocity_errors(with_feedback: bool):
    rng = np.random.default_rng(5)
    vision = SyntheticVision(rng, dropout=0.1)
    tracker = Tracker()
    errors = []
    for k in range(int(3.0 * RATE_HZ)):
        t = k / RATE_HZ
        speed = min(3.0, 3.0 * t) * (1.0 if t < 2.0 else -1.0)
        pos = vec(0.5 * min(3.0, 3.0 * t) * t, 0.0)
        heading = 0.3
        frame, t_receive = vision.frame(t, None, yellow={0: (pos, heading)})
        tracker.update(frame, t_receive)
        body = vec(speed * math.cos(heading), -speed * math.sin(heading)) + rng.normal(0, 0.05, 2)
        if with_feedback:
            tracker.update_feedback(Feedback(robot_id=0, vx_m_s=body[0], vy_m_s=body[1]), t_receive)
        if t > 0.3 and 0 in tracker.ours:
            errors.append(abs(tracker.ours[0].x[2] - speed))
    return _rms(errors)


def test_radio_feedback_improves_the_robot_velocity():
    assert _robot_velocity_errors(True) < 0.7 * _robot_velocity_errors(False)


def test_feedback_sets_has_ball_while_fresh():
    tracker = Tracker()
    tracker.update(VisionFrame(0.0, robots_yellow=(RobotDetection(2, 0.0, 0.0, 0.0),)), 0.0)
    assert tracker.update_feedback(Feedback(robot_id=2, ball_in_dribbler=True), 0.0)
    assert tracker.state().ours[2].has_ball
    assert not tracker.state(1.0).ours[2].has_ball
    assert not tracker.update_feedback(Feedback(robot_id=7), 0.0)


def test_a_robot_unseen_for_long_leaves_the_world():
    tracker = Tracker()
    tracker.update(VisionFrame(0.0, robots_blue=(RobotDetection(1, 0.0, 0.0, 0.0),)), 0.0)
    tracker.update(VisionFrame(2.0), 2.0)
    assert tracker.state().theirs == {}


@pytest.mark.parametrize(
    "frame, t_receive",
    [
        (VisionFrame(0.0, balls=(BallDetection(math.nan, 0.0),)), 0.0),
        (VisionFrame(0.0, robots_blue=(RobotDetection(16, 0.0, 0.0, 0.0),)), 0.0),
        (VisionFrame(1.0), 0.5),
        ("not a frame", 0.0),
    ],
)
def test_bad_input_raises_and_changes_nothing(frame, t_receive):
    tracker = Tracker()
    tracker.update(VisionFrame(0.0, balls=(BallDetection(10.0, 20.0),)), 0.0)
    before = tracker.state_at(0.0).ball.pos_m.copy()
    with pytest.raises(VisionInputError):
        tracker.update(frame, t_receive)
    assert np.array_equal(tracker.state_at(0.0).ball.pos_m, before)
    assert tracker.last_receive_s == 0.0


def _carried_ball_errors(report_ball: bool):
    from host_ai.skills.command import RobotCommand
    from sim.physics import SkillSim

    sim = SkillSim()
    sim.add_robot(0, vec(0.0, 0.0), 0.0)
    sim.set_ball(vec(0.3, 0.0), vec(-0.8, 0.0))
    sim.command(0, RobotCommand(vel_m_s=vec(0.0, 0.0)))
    for _ in range(30):
        sim.step()
    vision = SyntheticVision(np.random.default_rng(0))
    tracker = Tracker()
    errors = []
    for k in range(300):
        phase = 1.5 * k / RATE_HZ
        sim.command(0, RobotCommand(vel_m_s=1.5 * vec(math.cos(phase), math.sin(phase)), target_heading_rad=phase))
        truth = sim.world()
        robot = truth.ours[0]
        frame, t_receive = vision.frame(sim.t_s, truth.ball.pos_m, yellow={0: (robot.pos_m, robot.heading_rad)})
        tracker.update(frame, t_receive)
        c, s = math.cos(robot.heading_rad), math.sin(robot.heading_rad)
        vx, vy = robot.vel_m_s
        tracker.update_feedback(
            Feedback(robot_id=0, vx_m_s=c * vx + s * vy, vy_m_s=-s * vx + c * vy,
                     omega_rad_s=robot.omega_rad_s, ball_in_dribbler=report_ball and robot.has_ball),
            t_receive,
        )
        if k > 30:
            errors.append(float(np.hypot(*(tracker.state_at(truth.t_s).ball.pos_m - truth.ball.pos_m))))
        sim.step()
    assert sim.holds_ball(0)
    return errors


def test_a_ball_reported_in_the_dribbler_follows_the_robot():
    with_report = _carried_ball_errors(True)
    without = _carried_ball_errors(False)
    assert _rms(with_report) < 0.6 * _rms(without)
    assert max(with_report) < 0.01


def test_two_cameras_seeing_the_ball_at_once_both_count():
    tracker = Tracker()
    for k in range(30):
        t = k / RATE_HZ
        tracker.update(VisionFrame(t, camera_id=0, balls=(BallDetection(1000.0 + 2.0, 0.0),)), t + 0.01)
        tracker.update(VisionFrame(t, camera_id=1, balls=(BallDetection(1000.0 - 2.0, 0.0),)), t + 0.012)
    assert abs(tracker.state_at(29 / RATE_HZ).ball.pos_m[0] - 1.0) < 0.0005


def test_an_older_frame_is_refused_not_applied_late():
    tracker = Tracker()
    tracker.update(VisionFrame(1.0, balls=(BallDetection(0.0, 0.0),)), 1.01)
    tracker.update(VisionFrame(1.1, balls=(BallDetection(1.0, 0.0),)), 1.11)
    before = tracker.ball.x.copy()
    tracker.update(VisionFrame(1.05, balls=(BallDetection(500.0, 0.0),)), 1.12)
    assert np.array_equal(tracker.ball.x, before)


def test_non_finite_feedback_raises_and_changes_nothing():
    tracker = Tracker()
    tracker.update(VisionFrame(0.0, robots_yellow=(RobotDetection(2, 0.0, 0.0, 0.0),)), 0.0)
    before = tracker.ours[2].x.copy()
    with pytest.raises(VisionInputError):
        tracker.update_feedback(Feedback(robot_id=2, vx_m_s=math.nan), 0.0)
    assert np.array_equal(tracker.ours[2].x, before)


def test_a_negative_command_latency_is_refused():
    tracker = Tracker()
    with pytest.raises(ValueError):
        tracker.command_latency_s = -0.01


def _ball_track(speed_m_s, switch_m_s, frames=60, dt=1 / 120, noise_mm=2.0, seed=12):
    """A tracker fed a ball moving from (-1, 0.25) m with the two-phase model (switch speed
    given: speed itself for a ball already rolling); the last truth and the tracker."""
    from host_ai.world.ball_model import BallModel

    model, rng = BallModel(), np.random.default_rng(seed)
    tracker = Tracker(TrackerConfig(command_latency_s=0.0))
    for k in range(frames):
        t = k * dt
        travelled, speed = model.travel(speed_m_s, switch_m_s, t)
        n = rng.normal(0.0, noise_mm, 2)
        tracker.update(VisionFrame(t, balls=(BallDetection(1000.0 * (-1.0 + float(travelled)) + n[0], 250.0 + n[1]),)),
                       t + 0.004)
    return float(speed), tracker.state_at(t), tracker


def test_a_ball_first_seen_rolling_is_found_rolling():
    speed, world, tracker = _ball_track(1.0, 1.0)
    assert tracker.ball.rolling
    assert abs(float(world.ball.vel_m_s[0]) - speed) < 0.02


def test_a_ball_first_seen_just_kicked_is_kept_sliding():
    speed, world, tracker = _ball_track(1.5, 0.96)
    assert not tracker.ball.rolling
    assert abs(float(world.ball.vel_m_s[0]) - speed) < 0.02
