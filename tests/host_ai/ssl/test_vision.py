"""host_ai.ssl.vision: the clock mapping, per-camera order, the whitelist, geometry into the
field, bad packets counted; and the loopback multicast scenario of issue 12."""

import math
import select
import time

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from host_ai.field import Field
from host_ai.ssl.proto.vision.ssl_vision_wrapper_pb2 import SSL_WrapperPacket
from host_ai.ssl.vision import VisionInput, VisionReceiver
from host_ai.world.ball_model import BallModel
from host_ai.world.tracker import Tracker, TrackerConfig
from tests.host_ai.ssl.helpers import LoopbackSender, loopback_group

VISION_OFFSET_S = 1234.5
PROCESSING_S = 0.004


def detection(camera_id=0, frame_number=1, t_capture=100.0, t_sent=None, balls=(), yellow=(), blue=(),
              t_capture_camera=None) -> bytes:
    packet = SSL_WrapperPacket()
    frame = packet.detection
    frame.frame_number, frame.camera_id, frame.t_capture = frame_number, camera_id, t_capture
    frame.t_sent = t_capture + PROCESSING_S if t_sent is None else t_sent
    if t_capture_camera is not None:
        frame.t_capture_camera = t_capture_camera
    for x, y in balls:
        frame.balls.add(confidence=0.9, x=x, y=y, pixel_x=0, pixel_y=0)
    for group, robots in ((frame.robots_yellow, yellow), (frame.robots_blue, blue)):
        for robot_id, x, y, orientation in robots:
            group.add(confidence=0.9, robot_id=robot_id, x=x, y=y, orientation=orientation, pixel_x=0, pixel_y=0)
    return packet.SerializeToString()


def geometry_packet(length_mm=12000, width_mm=9000, lines=True, calib=8, model=True) -> bytes:
    packet = SSL_WrapperPacket()
    size = packet.geometry.field
    size.field_length, size.field_width, size.goal_width, size.goal_depth = length_mm, width_mm, 1800, 180
    size.boundary_width, size.penalty_area_depth, size.penalty_area_width = 300, 1800, 3600
    size.center_circle_radius, size.line_thickness, size.ball_radius, size.max_robot_radius = 500, 10, 21.5, 90.0
    hx, hy = length_mm / 2, width_mm / 2
    if lines:
        segments = {
            "TopTouchLine": (-hx, hy, hx, hy), "BottomTouchLine": (-hx, -hy, hx, -hy),
            "LeftGoalLine": (-hx, -hy, -hx, hy), "RightGoalLine": (hx, -hy, hx, hy),
            "HalfwayLine": (0, -hy, 0, hy), "CenterLine": (-hx, 0, hx, 0),
            "LeftPenaltyStretch": (-hx + 1800, -1800, -hx + 1800, 1800),
            "RightPenaltyStretch": (hx - 1800, -1800, hx - 1800, 1800),
            "LeftFieldLeftPenaltyStretch": (-hx, -1800, -hx + 1800, -1800),
            "LeftFieldRightPenaltyStretch": (-hx, 1800, -hx + 1800, 1800),
            "RightFieldLeftPenaltyStretch": (hx, -1800, hx - 1800, -1800),
            "RightFieldRightPenaltyStretch": (hx, 1800, hx - 1800, 1800),
        }
        for kind, (name, (x1, y1, x2, y2)) in enumerate(segments.items(), start=2):
            line = size.field_lines.add(name=name, thickness=10, type=kind)
            line.p1.x, line.p1.y, line.p2.x, line.p2.y = x1, y1, x2, y2
        arc = size.field_arcs.add(name="CenterCircle", radius=500, a1=0, a2=2 * math.pi, thickness=10, type=1)
        arc.center.x = arc.center.y = 0
    for camera_id in range(calib):
        packet.geometry.calib.add(camera_id=camera_id, focal_length=390, principal_point_x=390, principal_point_y=290,
                                  distortion=0.15, q0=0.7071, q1=-0.7071, q2=0.01, q3=0.003, tx=-4500 + 1500 * camera_id,
                                  ty=0, tz=4000, derived_camera_world_tx=-4500 + 1500 * camera_id,
                                  derived_camera_world_ty=0, derived_camera_world_tz=4000,
                                  pixel_image_width=780, pixel_image_height=580)
    if model:
        two_phase = packet.geometry.models.straight_two_phase
        two_phase.acc_slide, two_phase.acc_roll, two_phase.k_switch = -3.0, -0.26, 0.64
        chip = packet.geometry.models.chip_fixed_loss
        chip.damping_xy_first_hop, chip.damping_xy_other_hops, chip.damping_z = 0.75, 0.95, 0.5
    return packet.SerializeToString()


def make_input(**kwargs) -> tuple[VisionInput, Tracker]:
    tracker = Tracker(TrackerConfig(command_latency_s=0.0))
    return VisionInput(tracker, **kwargs), tracker


def test_the_capture_time_is_mapped_to_our_clock_by_the_processing_and_transmission_delays():
    vision, tracker = make_input(transmission_delay_s=0.0005)
    frame = vision.feed(detection(t_capture=5000.0, t_sent=5000.003, balls=[(0, 0)]), t_receive_s=10.0)
    assert frame is not None
    assert math.isclose(frame.t_capture_s, 10.0 - 0.003 - 0.0005)
    assert math.isclose(vision.camera[0].latency_s, 0.0035)


def test_the_camera_stamp_refines_the_mapping_by_the_median_offset():
    vision, _ = make_input()
    captured = []
    jitter = [0.0, 0.0, 0.006, 0.0, 0.0]  # one datagram 6 ms late
    for k, late in enumerate(jitter):
        t_camera = 50.0 + k / 60
        frame = vision.feed(detection(frame_number=k, t_capture=900.0 + k / 60, t_capture_camera=t_camera),
                            t_receive_s=10.0 + k / 60 + PROCESSING_S + late)
        captured.append(frame.t_capture_s)
    assert math.isclose(captured[2], 10.0 + 2 / 60, abs_tol=1e-9)  # the late one is not moved by its lateness


def test_a_frame_that_goes_back_in_time_for_its_camera_is_dropped():
    vision, _ = make_input()
    assert vision.feed(detection(frame_number=2, t_capture=100.02), 1.0) is not None
    assert vision.feed(detection(frame_number=1, t_capture=100.01), 1.01) is None
    assert vision.feed(detection(camera_id=1, frame_number=1, t_capture=100.01), 1.011) is not None
    assert vision.camera[0].dropped_out_of_order == 1
    assert vision.camera[1].dropped_out_of_order == 0


def test_a_restarted_vision_is_followed_from_its_new_numbering():
    vision, _ = make_input(restart_frames=100)
    assert vision.feed(detection(frame_number=5000, t_capture=900.0), 1.0) is not None
    assert vision.feed(detection(frame_number=3, t_capture=2.0), 1.1) is not None


def test_cameras_outside_the_whitelist_are_ignored():
    vision, tracker = make_input(cameras=[1])
    assert vision.feed(detection(camera_id=0, balls=[(0, 0)]), 1.0) is None
    assert vision.counters.ignored_cameras == 1
    assert tracker.ball is None


def test_a_duplicate_detection_in_one_frame_keeps_the_most_confident():
    vision, tracker = make_input()
    packet = SSL_WrapperPacket.FromString(detection(yellow=[(3, 0, 0, 0)]))
    packet.detection.robots_yellow.add(confidence=0.95, robot_id=3, x=500, y=0, orientation=0, pixel_x=0, pixel_y=0)
    frame = vision.feed(packet.SerializeToString(), 1.0)
    assert [(d.robot_id, d.x_mm) for d in frame.robots_yellow] == [(3, 500)]


def test_geometry_sets_the_field_in_metres_and_the_ball_model():
    vision, tracker = make_input()
    vision.feed(geometry_packet(length_mm=9000, width_mm=6000), 1.0)
    assert tracker.field == Field(length_m=9.0, width_m=6.0, goal_width_m=1.8, goal_depth_m=0.18, defense_width_m=3.6,
                                  defense_depth_m=1.8, boundary_m=0.3, robot_radius_m=0.09, ball_radius_m=0.0215)
    assert (tracker.ball_model.slide_decel_m_s2, tracker.ball_model.roll_decel_m_s2) == (3.0, 0.26)


def test_a_truncated_packet_is_counted_and_skipped():
    vision, _ = make_input()
    data = detection(balls=[(1, 2)])
    assert vision.feed(data[:-3], 1.0) is None
    assert vision.counters.malformed == 1
    assert vision.feed(detection(frame_number=2, t_capture=100.1), 1.1) is not None


def test_a_packet_missing_a_required_field_is_counted_and_skipped():
    vision, _ = make_input()
    packet = SSL_WrapperPacket()
    packet.detection.frame_number, packet.detection.camera_id, packet.detection.t_capture = 1, 0, 5.0
    assert vision.feed(packet.SerializePartialToString(), 1.0) is None  # no t_sent
    assert vision.counters.missing_fields == 1


def test_a_frame_with_a_non_finite_position_is_rejected_and_the_tracker_unchanged():
    vision, tracker = make_input()
    assert vision.feed(detection(balls=[(math.nan, 0)]), 1.0) is None
    assert vision.counters.rejected == 1
    assert tracker.ball is None


@given(st.binary(max_size=300))
def test_no_bytes_stop_the_input(data):
    vision, _ = make_input()
    vision.feed(data, 1.0)
    counted = vision.counters
    assert counted.packets == 1
    assert vision.feed(detection(frame_number=10**6, t_capture=10**5, balls=[(0, 0)]), 2.0) is not None


def test_the_loopback_multicast_scenario():
    """60 frames from two interleaved cameras over 224.5.23.2 on 127.0.0.1: vision clock +1234.5 s,
    4 ms processing, a ball rolling at 1 m/s, one frame out of order, one robot seen by both
    cameras, a geometry packet over 1.4 KiB. The frames carry the cameras' own capture stamps
    (on a third clock), as SSL-Vision's do, so this machine's scheduling jitter between the
    sender's clock and the receive stamp does not reach the capture times."""
    url = loopback_group("224.5.23.2")
    tracker = Tracker(TrackerConfig(command_latency_s=0.0))
    vision = VisionInput(tracker)
    sender = LoopbackSender(url)
    geometry = geometry_packet()
    assert len(geometry) >= 1434
    truth = []
    rng = np.random.default_rng(12)
    with VisionReceiver(url, vision, clock=time.monotonic) as receiver:
        try:
            sender.send(geometry)
            period = 1 / 120  # two 60 Hz cameras, interleaved
            start = time.monotonic() + 0.02
            held_back = None
            for k in range(60):
                t_local = start + k * period
                while time.monotonic() < t_local + PROCESSING_S:
                    time.sleep(0.0005)
                camera = k % 2
                # rolling along +x from -1 m at 1 m/s (already past its sliding phase, so it slows
                # at the two-phase model's rolling 0.26 m/s^2)
                travelled, speed = BallModel().travel(1.0, 1.0, t_local - start)
                ball_x_mm = 1000.0 * (-1.0 + float(travelled))
                yellow = [(3, -200.0, 0.0, 0.0)] + ([(1, -2500.0, 1000.0, 0.5)] if camera == 0 else [(2, 2500.0, -1000.0, -0.5)])
                blue = [(0, 3000.0, 500.0, 3.14)] if camera == 1 else []
                noise_x, noise_y = rng.normal(0.0, 2.0, 2)  # SSL-Vision's few millimetres of noise
                data = detection(camera_id=camera, frame_number=k // 2, t_capture=t_local + VISION_OFFSET_S,
                                 t_sent=t_local + VISION_OFFSET_S + PROCESSING_S, t_capture_camera=t_local - 50.0,
                                 balls=[(ball_x_mm + noise_x, 250.0 + noise_y)],
                                 yellow=yellow, blue=blue)
                truth.append((t_local, ball_x_mm / 1000.0, float(speed)))
                if k == 21:
                    held_back = data  # camera 1's frame 10 arrives after its frame 11
                    continue
                sender.send(data)
                if k == 23:
                    sender.send(held_back)
                deadline = time.monotonic() + 0.05
                while time.monotonic() < deadline and select.select([receiver], [], [], 0.005)[0]:
                    receiver.read()
            deadline = time.monotonic() + 0.2
            while vision.counters.packets < 61 and time.monotonic() < deadline:
                if select.select([receiver], [], [], 0.01)[0]:
                    receiver.read()
        finally:
            sender.close()
    assert vision.counters.packets == 61
    assert vision.camera[1].dropped_out_of_order == 1
    assert vision.camera[0].frames + vision.camera[1].frames == 59
    t_last, x_last, speed_last = truth[-1]
    world = tracker.state_at(t_last)
    error_m = float(np.hypot(world.ball.pos_m[0] - x_last, world.ball.pos_m[1] - 0.25))
    speed_error = float(np.hypot(world.ball.vel_m_s[0] - speed_last, world.ball.vel_m_s[1]))
    print(f"tracked ball error {100 * error_m:.2f} cm, velocity error {speed_error:.3f} m/s, "
          f"latency cam0 {1e3 * vision.camera[0].latency_s:.2f} ms cam1 {1e3 * vision.camera[1].latency_s:.2f} ms")
    assert error_m < 0.02
    assert speed_error < 0.1
    for camera in (0, 1):
        assert abs(vision.camera[camera].latency_s - PROCESSING_S) < 0.001
    assert (tracker.field.length_m, tracker.field.width_m) == (12.0, 9.0)
    assert (sorted(world.ours), sorted(world.theirs)) == ([1, 2, 3], [0])
    assert vision.robots_seen() == {"yellow": {1, 2, 3}, "blue": {0}}


@given(st.floats(6.0, 20.0), st.floats(4.0, 15.0), st.floats(0.5, 2.0), st.floats(0.1, 0.5))
def test_the_field_survives_a_trip_through_a_geometry_packet(length_m, width_m, goal_m, boundary_m):
    from host_ai.ssl.vision import field_from_geometry, geometry_from_field

    field = Field(length_m=round(length_m, 3), width_m=round(width_m, 3), goal_width_m=round(goal_m, 3),
                  boundary_m=round(boundary_m, 3))
    back = field_from_geometry(geometry_from_field(field, BallModel()))
    for name in ("length_m", "width_m", "goal_width_m", "goal_depth_m", "boundary_m", "defense_width_m",
                 "defense_depth_m"):
        assert math.isclose(getattr(back, name), getattr(field, name), abs_tol=5e-4)


@given(st.floats(-1e6, 1e6), st.floats(0.0, 0.1), st.floats(0.0, 0.01), st.floats(0.0, 1e4))
def test_the_mapped_capture_time_is_the_receive_time_less_processing_and_transmission(offset_s, processing_s,
                                                                                       delay_s, receive_s):
    vision, _ = make_input(transmission_delay_s=delay_s)
    frame = vision.feed(detection(t_capture=receive_s + offset_s, t_sent=receive_s + offset_s + processing_s),
                        t_receive_s=receive_s + 1.0)
    assert frame is not None
    assert math.isclose(frame.t_capture_s, receive_s + 1.0 - processing_s - delay_s, abs_tol=1e-6)
