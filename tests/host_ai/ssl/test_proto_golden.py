"""Golden packets: bytes made without our transcription (classes built at run time from the
league's field lists, tests/host_ai/ssl/independent.py, and bytes assembled by hand) decode
with our generated classes field for field; and our classes match the field lists exactly."""

import struct

import pytest
from google.protobuf import descriptor_pool, json_format

from host_ai.ssl.proto.grsim.grSim_Packet_pb2 import grSim_Packet
from host_ai.ssl.proto.simulation import (
    ssl_simulation_control_pb2,
    ssl_simulation_robot_control_pb2,
    ssl_simulation_robot_feedback_pb2,
)
from host_ai.ssl.proto.state.ssl_gc_referee_message_pb2 import Referee
from host_ai.ssl.proto.tracker.ssl_vision_wrapper_tracked_pb2 import TrackerWrapperPacket
from host_ai.ssl.proto.vision.ssl_vision_wrapper_pb2 import SSL_WrapperPacket
from tests.host_ai.ssl.independent import LABELS, MESSAGES, SCALARS, F, message

OURS = {
    "SSL_WrapperPacket": SSL_WrapperPacket,
    "Referee": Referee,
    "TrackerWrapperPacket": TrackerWrapperPacket,
    "RobotControl": ssl_simulation_robot_control_pb2.RobotControl,
    "RobotControlResponse": ssl_simulation_robot_feedback_pb2.RobotControlResponse,
    "SimulatorCommand": ssl_simulation_control_pb2.SimulatorCommand,
    "grSim_Packet": grSim_Packet,
}


def as_dict(msg):
    return json_format.MessageToDict(msg, preserving_proto_field_name=True)


def decoded_by_ours(golden):
    ours = OURS[golden.DESCRIPTOR.full_name]()
    ours.ParseFromString(golden.SerializeToString())
    return ours


@pytest.mark.parametrize("name", sorted(MESSAGES))
def test_each_message_has_the_leagues_fields_numbers_types_and_labels(name):
    ours = descriptor_pool.Default().FindMessageTypeByName(name)
    expected = {}
    for item in MESSAGES[name].split("; "):
        number, rest = item.split("=", 1)
        field, rest = rest.split(":", 1)
        label, _, kind = rest.partition(" ")
        expected[int(number)] = (field, label, kind.removeprefix("enum "))
    for number, (field, label, kind) in expected.items():
        mine = ours.fields_by_number[number]
        mine_label = "repeated" if mine.is_repeated else "required" if mine.is_required else "optional"
        if mine.type == F.TYPE_MESSAGE:
            mine_kind = mine.message_type.full_name
        elif mine.type == F.TYPE_ENUM:
            mine_kind = mine.enum_type.full_name
        else:
            mine_kind = next(k for k, v in SCALARS.items() if v == mine.type)
        assert (mine.name, mine_label, mine_kind) == (field, label, kind), number
    assert set(LABELS) >= {label for _, label, _ in expected.values()}


def test_a_detection_frame_decodes_field_for_field():
    golden = message("SSL_WrapperPacket")
    frame = golden.detection
    frame.frame_number, frame.camera_id = 4242, 3
    frame.t_capture, frame.t_sent, frame.t_capture_camera = 1234.567890123, 1234.571890123, 17.000125
    ball = frame.balls.add(confidence=0.93, area=78, x=-1234.5, y=876.25, z=0.0, pixel_x=301.5, pixel_y=402.25)
    assert ball.area == 78
    frame.robots_yellow.add(confidence=0.9, robot_id=7, x=100.0, y=-200.0, orientation=-1.25, pixel_x=1.0,
                            pixel_y=2.0, height=150.0)
    frame.robots_blue.add(confidence=0.5, robot_id=15, x=-4000.0, y=2999.5, orientation=3.0, pixel_x=3.0, pixel_y=4.0)
    golden.source = 4  # SSL_SOURCE_GRSIM
    ours = decoded_by_ours(golden)
    assert as_dict(ours) == as_dict(golden)
    assert ours.detection.t_capture == 1234.567890123  # a double, not narrowed to a float
    assert ours.source == 4


def test_a_geometry_packet_with_lines_arcs_calibration_and_ball_models_decodes_field_for_field():
    golden = message("SSL_WrapperPacket")
    size = golden.geometry.field
    size.field_length, size.field_width, size.goal_width, size.goal_depth, size.boundary_width = 12000, 9000, 1800, 180, 300
    size.penalty_area_depth, size.penalty_area_width, size.center_circle_radius = 1800, 3600, 500
    size.line_thickness, size.goal_center_to_penalty_mark, size.goal_height = 10, 8000, 155
    size.ball_radius, size.max_robot_radius, size.boundary_width_goal_line = 21.5, 90.0, 700
    size.goal_substitution_area_width = 1000
    line = size.field_lines.add(name="TopTouchLine", thickness=10.0, type=2)
    line.p1.x, line.p1.y, line.p2.x, line.p2.y = -6000.0, 4500.0, 6000.0, 4500.0
    arc = size.field_arcs.add(name="CenterCircle", radius=500.0, a1=0.0, a2=6.2831855, thickness=10.0, type=1)
    arc.center.x, arc.center.y = 0.0, 0.0
    golden.geometry.calib.add(camera_id=1, focal_length=390.5, principal_point_x=300, principal_point_y=200,
                              distortion=0.2, q0=0.7, q1=-0.7, q2=0.01, q3=0.02, tx=-10, ty=20, tz=3500,
                              derived_camera_world_tx=1, derived_camera_world_ty=2, derived_camera_world_tz=3,
                              pixel_image_width=780, pixel_image_height=580)
    models = golden.geometry.models
    models.straight_two_phase.acc_slide, models.straight_two_phase.acc_roll = -3.123456789, -0.2601
    models.straight_two_phase.k_switch = 0.6401
    models.chip_fixed_loss.damping_xy_first_hop = 0.75
    models.chip_fixed_loss.damping_xy_other_hops = 0.95
    models.chip_fixed_loss.damping_z = 0.5
    ours = decoded_by_ours(golden)
    assert as_dict(ours) == as_dict(golden)
    assert ours.geometry.models.straight_two_phase.acc_slide == -3.123456789


def referee_golden():
    golden = message("Referee")
    golden.packet_timestamp, golden.command_timestamp = 1_765_000_000_123_456, 1_765_000_000_000_001
    golden.stage, golden.command, golden.command_counter = 1, 16, 77
    golden.stage_time_left = -5_000_000
    golden.next_command, golden.blue_team_on_positive_half = 3, True
    golden.current_action_time_remaining = -1_500_000
    golden.designated_position.x, golden.designated_position.y = 1500.0, -2000.0
    golden.source_identifier, golden.match_type, golden.status_message = "gc-1", 2, "ball placement"
    for team, name, keeper in ((golden.yellow, "MRL", 0), (golden.blue, "Others", 3)):
        team.name, team.score, team.red_cards, team.yellow_cards = name, 2, 0, 1
        team.yellow_card_times.extend([119_000_000, 30_000_000])
        team.timeouts, team.timeout_time, team.goalkeeper = 4, 300_000_000, keeper
        team.foul_counter, team.ball_placement_failures, team.can_place_ball = 2, 1, True
        team.max_allowed_bots, team.bot_substitution_intent = 10, False
        team.ball_placement_failures_reached, team.bot_substitution_allowed = False, True
        team.bot_substitutions_left, team.bot_substitution_time_left, team.hull_color = 5, 9, 1
    golden.game_events.add(type=28, origin=["TIGERs AutoRef"])
    return golden


def test_a_referee_packet_decodes_field_for_field():
    golden = referee_golden()
    ours = decoded_by_ours(golden)
    assert as_dict(ours) == as_dict(golden)
    assert ours.stage_time_left == -5_000_000  # sint64: zigzag, not a plain varint


def test_a_tracked_vision_packet_decodes_field_for_field():
    golden = message("TrackerWrapperPacket")
    golden.uuid, golden.source_name = "b2c3", "TIGERs"
    frame = golden.tracked_frame
    frame.frame_number, frame.timestamp = 9, 1_765_000_000.123456
    ball = frame.balls.add(visibility=0.8)
    ball.pos.x, ball.pos.y, ball.pos.z = 1.0, -2.0, 0.0
    ball.vel.x, ball.vel.y, ball.vel.z = 0.5, 0.25, 0.0
    robot = frame.robots.add(orientation=1.5, vel_angular=-0.5, visibility=1.0)
    robot.robot_id.id, robot.robot_id.team = 4, 2
    robot.pos.x, robot.pos.y, robot.vel.x, robot.vel.y = 1.0, 2.0, 0.1, 0.2
    kicked = frame.kicked_ball
    kicked.pos.x, kicked.pos.y, kicked.start_timestamp, kicked.stop_timestamp = 1.0, 1.0, 10.5, 11.25
    kicked.vel.x, kicked.vel.y, kicked.vel.z = 5.0, 1.0, 0.0
    kicked.stop_pos.x, kicked.stop_pos.y = 4.0, 2.0
    kicked.robot_id.id, kicked.robot_id.team = 4, 2
    frame.capabilities.extend([1, 3])
    assert as_dict(decoded_by_ours(golden)) == as_dict(golden)


def test_robot_control_and_its_response_decode_field_for_field():
    golden = message("RobotControl")
    one = golden.robot_commands.add(id=3, kick_speed=4.5, kick_angle=45.0, dribbler_speed=3000.0)
    one.move_command.local_velocity.forward, one.move_command.local_velocity.left = 1.0, -0.25
    one.move_command.local_velocity.angular = 2.0
    two = golden.robot_commands.add(id=4)
    wheels = two.move_command.wheel_velocity
    wheels.front_right, wheels.back_right, wheels.back_left, wheels.front_left = 1, 2, 3, 4
    three = golden.robot_commands.add(id=5)
    three.move_command.global_velocity.x, three.move_command.global_velocity.y = 0.5, 0.5
    three.move_command.global_velocity.angular = 0.0
    ours = decoded_by_ours(golden)
    assert as_dict(ours) == as_dict(golden)
    assert ours.robot_commands[0].move_command.WhichOneof("command") == "local_velocity"
    response = message("RobotControlResponse")
    response.errors.add(code="BAD_ID", message="no robot 99")
    response.feedback.add(id=3, dribbler_ball_contact=True)
    assert as_dict(decoded_by_ours(response)) == as_dict(response)


def test_a_simulator_command_decodes_field_for_field():
    golden = message("SimulatorCommand")
    control = golden.control
    control.teleport_ball.x, control.teleport_ball.y, control.teleport_ball.z = 1.25, -0.5, 0.0
    control.teleport_ball.vx, control.teleport_ball.vy, control.teleport_ball.vz = 0.0, 1.0, 0.0
    control.teleport_ball.teleport_safely, control.teleport_ball.roll, control.teleport_ball.by_force = True, False, False
    robot = control.teleport_robot.add(x=-1.0, y=2.0, orientation=0.5, v_x=0, v_y=0, v_angular=0, present=True, by_force=True)
    robot.id.id, robot.id.team = 2, 1
    control.simulation_speed = 2.0
    assert as_dict(decoded_by_ours(golden)) == as_dict(golden)


def test_a_grsim_packet_decodes_field_for_field():
    golden = message("grSim_Packet")
    golden.commands.timestamp, golden.commands.isteamyellow = 12.000001, True
    golden.commands.robot_commands.add(id=1, kickspeedx=3.0, kickspeedz=0.0, veltangent=1.0, velnormal=-0.5,
                                       velangular=2.0, spinner=True, wheelsspeed=False, wheel1=0.1)
    assert as_dict(decoded_by_ours(golden)) == as_dict(golden)


def _varint(value):
    out = bytearray()
    while True:
        byte, value = value & 0x7F, value >> 7
        out.append(byte | (0x80 if value else 0))
        if not value:
            return bytes(out)


def _key(number, wire_type):
    return _varint(number << 3 | wire_type)


def test_hand_assembled_detection_bytes_decode():
    ball = (_key(1, 5) + struct.pack("<f", 0.75) + _key(3, 5) + struct.pack("<f", 100.5)
            + _key(4, 5) + struct.pack("<f", -50.25) + _key(6, 5) + struct.pack("<f", 1.0)
            + _key(7, 5) + struct.pack("<f", 2.0))
    frame = (_key(1, 0) + _varint(300) + _key(2, 1) + struct.pack("<d", 10.5) + _key(3, 1)
             + struct.pack("<d", 10.504) + _key(4, 0) + _varint(1) + _key(5, 2) + _varint(len(ball)) + ball)
    packet = _key(1, 2) + _varint(len(frame)) + frame
    ours = SSL_WrapperPacket.FromString(packet)
    detection = ours.detection
    assert (detection.frame_number, detection.t_capture, detection.t_sent, detection.camera_id) == (300, 10.5, 10.504, 1)
    assert (detection.balls[0].confidence, detection.balls[0].x, detection.balls[0].y) == (0.75, 100.5, -50.25)


def test_hand_assembled_referee_counter_and_sint64_decode():
    team = _key(1, 2) + _varint(1) + b"A" + b"".join(_key(n, 0) + _varint(0) for n in (2, 3, 5, 6, 7, 8))
    body = (_key(1, 0) + _varint(5) + _key(2, 0) + _varint(1) + _key(3, 0) + _varint(2 * 7 - 1)  # zigzag(-7) = 13
            + _key(4, 0) + _varint(1) + _key(5, 0) + _varint(1234) + _key(6, 0) + _varint(6)
            + _key(7, 2) + _varint(len(team)) + team + _key(8, 2) + _varint(len(team)) + team)
    ours = Referee.FromString(body)
    assert ours.IsInitialized()
    assert (ours.command, ours.command_counter, ours.stage_time_left) == (Referee.STOP, 1234, -7)
