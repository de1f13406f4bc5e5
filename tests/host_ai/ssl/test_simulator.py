"""host_ai.ssl.simulator: URLs, and the hub's command frames as the simulators receive them
(decoded with the independent classes), answers' ball contact to the callback."""

import select
import socket

import pytest

from host_ai.ssl.proto.simulation.ssl_simulation_robot_feedback_pb2 import RobotControlResponse
from host_ai.ssl.simulator import (
    CHIP_ANGLE_DEG,
    DRIBBLER_RPM_AT_FULL,
    GrSimClient,
    SimulatorUrl,
    SslSimClient,
    parse_simulator_url,
)
from host_ai.ssl.udp import UrlError
from protocol.messages import Command
from tests.host_ai.ssl.independent import message


@pytest.mark.parametrize("text, expected", [
    ("internal", SimulatorUrl("internal")),
    ("ssl-sim://127.0.0.1", SimulatorUrl("ssl-sim", "127.0.0.1", 10300)),
    ("ssl-sim://10.0.0.2:20300", SimulatorUrl("ssl-sim", "10.0.0.2", 20300)),
    ("grsim://127.0.0.1", SimulatorUrl("grsim", "127.0.0.1", 20011)),
    ("grsim://127.0.0.1:20012", SimulatorUrl("grsim", "127.0.0.1", 20012)),
])
def test_simulator_urls(text, expected):
    assert parse_simulator_url(text) == expected


@pytest.mark.parametrize("text", ["ssl-sim://", "udp://127.0.0.1:1", "grsim://h:99999", "ssl-sim://h:65534", "intern"])
def test_bad_simulator_urls_are_one_clear_error(text):
    with pytest.raises(UrlError):
        parse_simulator_url(text)


def test_robot_control_goes_to_the_teams_port_as_local_velocity_kick_and_dribbler():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as fake:
        fake.bind(("127.0.0.1", 0))
        base = fake.getsockname()[1] - 2  # yellow listens at BASE+2
        client = SslSimClient(SimulatorUrl("ssl-sim", "127.0.0.1", base), "yellow", bind_host="127.0.0.1")
        try:
            client.send_commands([Command(robot_id=3, vx_m_s=1.5, vy_m_s=-0.5, omega_rad_s=2.0, kick_m_s=4.0,
                                          dribbler=0.6),
                                  Command(robot_id=4, kick_m_s=2.0, chip=True)])
            fake.settimeout(2.0)
            data, _ = fake.recvfrom(65536)
        finally:
            client.close()
    control = message("RobotControl")
    control.ParseFromString(data)
    one, two = control.robot_commands
    local = one.move_command.local_velocity
    assert (one.id, local.forward, local.left, local.angular) == (3, 1.5, -0.5, 2.0)
    assert (one.kick_speed, one.kick_angle) == (4.0, 0.0)
    assert one.dribbler_speed == pytest.approx(0.6 * DRIBBLER_RPM_AT_FULL)
    assert (two.id, two.kick_speed, two.kick_angle) == (4, 2.0, CHIP_ANGLE_DEG)


def test_a_command_with_a_non_finite_value_is_not_sent():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as fake:
        fake.bind(("127.0.0.1", 0))
        client = SslSimClient(SimulatorUrl("ssl-sim", "127.0.0.1", fake.getsockname()[1] - 1), "blue",
                              bind_host="127.0.0.1")
        try:
            client.send_commands([Command(robot_id=1, vx_m_s=float("nan")), Command(robot_id=2)])
            fake.settimeout(2.0)
            data, _ = fake.recvfrom(65536)
        finally:
            client.close()
    control = message("RobotControl")
    control.ParseFromString(data)
    assert [c.id for c in control.robot_commands] == [2]
    assert client.counters.refused == 1


def test_the_answers_ball_contact_reaches_the_callback_and_errors_are_counted():
    contacts = []
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as fake:
        fake.bind(("127.0.0.1", 0))
        client = SslSimClient(SimulatorUrl("ssl-sim", "127.0.0.1", fake.getsockname()[1] - 2), "yellow",
                              on_ball_contact=lambda i, c: contacts.append((i, c)), bind_host="127.0.0.1")
        try:
            client.send_commands([Command(robot_id=1)])
            fake.settimeout(2.0)
            _, sender = fake.recvfrom(65536)
            answer = RobotControlResponse()
            answer.feedback.add(id=1, dribbler_ball_contact=True)
            answer.feedback.add(id=2)
            answer.errors.add(code="UNKNOWN_ROBOT", message="no robot 7")
            fake.sendto(answer.SerializeToString(), sender)
            fake.sendto(b"\xff\xff", sender)
            for _ in range(40):
                select.select([client], [], [], 0.05)
                client.poll()
                if client.counters.responses and client.counters.bad_responses:
                    break
        finally:
            client.close()
    assert contacts == [(1, True)]
    assert (client.counters.errors, client.counters.bad_responses) == (1, 1)


def test_grsim_gets_the_legacy_packet_for_its_team():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as fake:
        fake.bind(("127.0.0.1", 0))
        client = GrSimClient(SimulatorUrl("grsim", "127.0.0.1", fake.getsockname()[1]), "blue", clock=lambda: 12.5)
        try:
            client.send_commands([Command(robot_id=2, vx_m_s=1.0, vy_m_s=0.25, omega_rad_s=-1.0, kick_m_s=3.0,
                                          dribbler=0.5)])
            fake.settimeout(2.0)
            data, _ = fake.recvfrom(65536)
        finally:
            client.close()
    packet = message("grSim_Packet")
    packet.ParseFromString(data)
    commands = packet.commands
    assert (commands.timestamp, commands.isteamyellow) == (12.5, False)
    robot = commands.robot_commands[0]
    assert (robot.id, robot.veltangent, robot.velnormal, robot.velangular) == (2, 1.0, 0.25, -1.0)
    assert (robot.kickspeedx, robot.kickspeedz, robot.spinner, robot.wheelsspeed) == (3.0, 0.0, True, False)
