"""sim.ssl_server driven by a minimal client written only from the simulation protocol: message
classes built from the league's field lists (tests/host_ai/ssl/independent.py), raw UDP sockets,
vision read from the loopback multicast group it publishes."""

import math
import select
import socket
import time

import pytest

from host_ai.ssl.udp import open_receiver, read_all
from sim.ssl_server import ServerConfig, SslSimServer
from tests.host_ai.ssl.helpers import free_udp_port, loopback_group
from tests.host_ai.ssl.independent import message

WALL_LIMIT_S = 30.0


@pytest.fixture
def served():
    base = free_udp_port()
    while base > 65530:
        base = free_udp_port()
    vision = loopback_group("224.5.23.2")
    config = ServerConfig(base_port=base, vision=str(vision), yellow=1, blue=1, vision_noise_m=0.0, ball=(0.5, 0.5))
    server = SslSimServer(config)
    receiver = open_receiver(vision)
    client = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    client.bind(("127.0.0.1", 0))
    client.settimeout(2.0)
    server.start()
    try:
        yield server, receiver, client
    finally:
        server.close()
        receiver.close()
        client.close()


def frames(receiver, timeout_s=0.05):
    """Every detection frame waiting (decoded with the independent classes)."""
    out = []
    if select.select([receiver], [], [], timeout_s)[0]:
        for data in read_all(receiver):
            packet = message("SSL_WrapperPacket")
            packet.ParseFromString(data)
            if packet.HasField("detection"):
                out.append(packet.detection)
    return out


def robot_pose(frame, robot_id=0):
    for robot in frame.robots_yellow:
        if robot.robot_id == robot_id:
            return robot.x / 1000.0, robot.y / 1000.0, robot.orientation
    return None


def forward(server, client, speed_m_s):
    control = message("RobotControl")
    command = control.robot_commands.add(id=0)
    local = command.move_command.local_velocity
    local.forward, local.left, local.angular = speed_m_s, 0.0, 0.0
    client.sendto(control.SerializeToString(), ("127.0.0.1", server.ports["yellow"]))
    answer = message("RobotControlResponse")
    answer.ParseFromString(client.recv(65536))
    return answer


def test_a_local_velocity_forward_of_1_m_s_moves_the_robot_about_1_m_in_1_s_of_its_vision(served):
    """From the last frame that shows the robot standing to the first one a second later (so the
    time the command took to reach the server is not counted)."""
    server, receiver, client = served
    deadline = time.monotonic() + WALL_LIMIT_S
    start = end = None
    while start is None and time.monotonic() < deadline:
        start = next(((f.t_capture, robot_pose(f)) for f in frames(receiver) if robot_pose(f) is not None), None)
    rest = start[1]
    answer = forward(server, client, 1.0)
    assert list(answer.errors) == [] and [f.id for f in answer.feedback] == [0]
    while end is None and time.monotonic() < deadline:
        forward(server, client, 1.0)
        for frame in frames(receiver, 0.02):
            pose = robot_pose(frame)
            if pose is None:
                continue
            if abs(pose[0] - rest[0]) < 0.0005:
                start = (frame.t_capture, pose)
            elif frame.t_capture >= start[0] + 1.0:
                end = (frame.t_capture, pose)
                break
    assert end is not None, "no vision 1 s after the robot started"
    (t0, (x0, y0, _)), (t1, (x1, y1, _)) = start, end
    moved = math.hypot(x1 - x0, y1 - y0)
    print(f"moved {moved:.3f} m in {t1 - t0:.3f} s of vision time (x {x0:.3f} -> {x1:.3f}, y drift {y1 - y0:+.3f} m)")
    assert 0.75 <= moved <= 1.1  # the firmware's acceleration ramp takes a sixth of the metre
    assert abs(y1 - y0) < 0.1 and x1 > x0  # forward is the robot's heading, +x for yellow's robots here


def test_a_teleport_puts_the_ball_where_asked(served):
    server, receiver, client = served
    command = message("SimulatorCommand")
    ball = command.control.teleport_ball
    ball.x, ball.y, ball.vx, ball.vy = 1.25, -0.5, 0.0, 0.0
    client.sendto(command.SerializeToString(), ("127.0.0.1", server.ports["control"]))
    response = message("SimulatorResponse")
    response.ParseFromString(client.recv(65536))
    assert list(response.errors) == []
    deadline = time.monotonic() + WALL_LIMIT_S
    seen = None
    while seen is None and time.monotonic() < deadline:
        for frame in frames(receiver):
            if frame.balls and abs(frame.balls[0].x - 1250.0) < 1.0:
                seen = frame.balls[0]
    assert seen is not None and abs(seen.y + 500.0) < 1.0


def test_a_robot_teleport_moves_it_in_the_vision(served):
    server, receiver, client = served
    command = message("SimulatorCommand")
    robot = command.control.teleport_robot.add(x=2.0, y=-1.0, orientation=1.0)
    robot.id.id, robot.id.team = 0, 2  # blue
    client.sendto(command.SerializeToString(), ("127.0.0.1", server.ports["control"]))
    response = message("SimulatorResponse")
    response.ParseFromString(client.recv(65536))
    assert list(response.errors) == []
    deadline = time.monotonic() + WALL_LIMIT_S
    while time.monotonic() < deadline:
        for frame in frames(receiver):
            blue = {r.robot_id: r for r in frame.robots_blue}
            if 0 in blue and abs(blue[0].x - 2000.0) < 1.0:
                assert abs(blue[0].y + 1000.0) < 1.0
                return
    pytest.fail("the teleported robot never showed in the vision")


def test_bad_datagrams_are_answered_with_errors_and_the_server_goes_on(served):
    server, receiver, client = served
    client.sendto(b"\xff\xff\xff", ("127.0.0.1", server.ports["yellow"]))
    answer = message("RobotControlResponse")
    answer.ParseFromString(client.recv(65536))
    assert [e.code for e in answer.errors] == ["BAD_PACKET"]
    control = message("RobotControl")
    control.robot_commands.add(id=9)
    wheels = control.robot_commands.add(id=0).move_command.wheel_velocity
    wheels.front_right = wheels.back_right = wheels.back_left = wheels.front_left = 1.0
    client.sendto(control.SerializeToString(), ("127.0.0.1", server.ports["yellow"]))
    answer.ParseFromString(client.recv(65536))
    assert [e.code for e in answer.errors] == ["UNKNOWN_ROBOT", "UNSUPPORTED"]
    speed = message("SimulatorCommand")
    speed.control.simulation_speed = -1.0
    client.sendto(speed.SerializeToString(), ("127.0.0.1", server.ports["control"]))
    response = message("SimulatorResponse")
    response.ParseFromString(client.recv(65536))
    assert [e.code for e in response.errors] == ["BAD_VALUE"]
    assert forward(server, client, 0.0).errors == []


@pytest.mark.parametrize("argv, words", [
    (["--yellow", "12"], "yellow robots must be 0..11"),
    (["--vision", "tcp://127.0.0.1:1"], "expected udp://HOST:PORT"),
    (["--ball", "1"], "expected X,Y"),
    (["--duration", "-1"], "--duration must be > 0"),
    (["--scheme", "broadcast"], "invalid choice"),
])
def test_bad_server_settings_are_one_line_and_exit_2(capsys, argv, words):
    from sim.cli import main

    assert main(["serve", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err


def test_our_production_client_teleports_and_sets_the_speed_on_our_server(served):
    from host_ai.ssl.simulator import SimulatorUrl, SslSimClient

    server, receiver, _ = served
    client = SslSimClient(SimulatorUrl("ssl-sim", "127.0.0.1", server.ports["control"]), "yellow",
                          bind_host="127.0.0.1")
    try:
        assert list(client.teleport_ball(-2.0, 1.0).errors) == []
        assert list(client.teleport_robot("yellow", 0, 0.0, 0.0, 1.0).errors) == []
        assert list(client.set_speed(0.5).errors) == []
        assert [e.code for e in client.set_speed(0.0).errors] == ["BAD_VALUE"]
        assert [e.code for e in client.teleport_robot("blue", 7, 0.0, 0.0, 0.0).errors] == ["UNKNOWN_ROBOT"]
    finally:
        client.close()
    assert server.speed == 0.5 and server.counters.teleports == 2
