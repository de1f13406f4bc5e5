"""Simulators driven over the league's protocols: the simulation protocol (robot control to
blue 10301 / yellow 10302, simulator control on 10300; ER-Force's simulator, grSim's newer
releases, and our own sim.ssl_server) and grSim's legacy packet (20011).

Both clients take the hub's protocol.Command frames (`send_commands`, the hub's CommandSink), so
the AI cannot tell a simulator from the board: body-frame velocities (x forward, y left) go out as
`local_velocity` (grSim: veltangent / velnormal), the kick speed as `kick_speed` (m/s; a chip as
`kick_angle` CHIP_ANGLE_DEG), the dribbler's torque fraction as `dribbler_speed` in rpm
(DRIBBLER_RPM_AT_FULL at full torque). The simulation protocol's answers carry each robot's
`dribbler_ball_contact`, which `poll()` hands to `on_ball_contact(robot_id, contact)` (the
tracker's `update_ball_contact`), and errors, which are counted.

URLs: `ssl-sim://HOST[:BASE]` (BASE the control port, default 10300; robot control at BASE+1 and
BASE+2) and `grsim://HOST:PORT` (default 20011).
"""

from __future__ import annotations

import math
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from urllib.parse import urlsplit

from google.protobuf.message import DecodeError

from host_ai.ssl.proto.grsim.grSim_Packet_pb2 import grSim_Packet
from host_ai.ssl.proto.simulation.ssl_simulation_control_pb2 import (
    SimulatorCommand,
    SimulatorResponse,
)
from host_ai.ssl.proto.simulation.ssl_simulation_robot_control_pb2 import RobotControl
from host_ai.ssl.proto.simulation.ssl_simulation_robot_feedback_pb2 import RobotControlResponse
from host_ai.ssl.proto.state.ssl_gc_common_pb2 import Team
from host_ai.ssl.udp import DATAGRAM_MAX, UrlError
from protocol.messages import Command

SIMULATOR_CONTROL_PORT = 10300
"""The simulation protocol's simulator control; robot control is at +1 (blue) and +2 (yellow)."""
GRSIM_COMMAND_PORT = 20011
DRIBBLER_RPM_AT_FULL = 10_000.0
"""The dribbler speed (rpm) our full dribbler torque is sent as, and read back from."""
CHIP_ANGLE_DEG = 45.0
"""The kick angle a chip kick is sent with (the simulation protocol's 0 is a flat kick)."""
TEAM_OFFSET = {"blue": 1, "yellow": 2}


@dataclass(frozen=True)
class SimulatorUrl:
    kind: str
    """'internal', 'ssl-sim' or 'grsim'."""
    host: str = ""
    port: int = 0

    def robot_port(self, team: str) -> int:
        return self.port + TEAM_OFFSET[team] if self.kind == "ssl-sim" else self.port


def parse_simulator_url(text: str) -> SimulatorUrl:
    """`internal`, `ssl-sim://HOST[:BASE]` or `grsim://HOST:PORT`."""
    if text == "internal":
        return SimulatorUrl("internal")
    parts = urlsplit(text)
    defaults = {"ssl-sim": SIMULATOR_CONTROL_PORT, "grsim": GRSIM_COMMAND_PORT}
    if parts.scheme not in defaults or not parts.hostname or parts.path not in ("", "/") or parts.query:
        raise UrlError(f"{text!r}: expected internal, ssl-sim://HOST[:BASE] or grsim://HOST:PORT")
    try:
        port = parts.port if parts.port is not None else defaults[parts.scheme]
    except ValueError:
        raise UrlError(f"{text!r}: the port must be 0..65535") from None
    if parts.scheme == "ssl-sim" and port > 65535 - 2:
        raise UrlError(f"{text!r}: robot control needs BASE+1 and BASE+2, so BASE must be at most 65533")
    return SimulatorUrl(parts.scheme, parts.hostname, port)


def _finite(command: Command) -> bool:
    return all(math.isfinite(v) for v in (command.vx_m_s, command.vy_m_s, command.omega_rad_s,
                                           command.kick_m_s, command.dribbler))


@dataclass
class SimulatorCounters:
    sets_sent: int = 0
    commands_sent: int = 0
    refused: int = 0
    """Commands with a non-finite value, not sent."""
    responses: int = 0
    bad_responses: int = 0
    send_failures: int = 0
    """Datagrams the system would not send (no route, a name that does not resolve)."""
    errors: int = 0
    last_errors: list[str] = field(default_factory=list)


class SslSimClient:
    """Robot control for one team and simulator control, over the simulation protocol."""

    def __init__(self, url: SimulatorUrl, team: str,
                 on_ball_contact: Callable[[int, bool], None] | None = None,
                 bind_host: str = "0.0.0.0") -> None:
        if url.kind != "ssl-sim":
            raise UrlError(f"not a simulation-protocol URL: {url}")
        if team not in TEAM_OFFSET:
            raise ValueError(f"team must be blue or yellow, not {team!r}")
        self.url = url
        self.team = team
        self.on_ball_contact = on_ball_contact
        self.counters = SimulatorCounters()
        self.robot_address = (url.host, url.robot_port(team))
        self.control_address = (url.host, url.port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.control_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for sock in (self.sock, self.control_sock):
            sock.bind((bind_host, 0))
        self.sock.setblocking(False)

    def fileno(self) -> int:
        return self.sock.fileno()

    def send_commands(self, commands: list[Command]) -> int | None:
        """One RobotControl with every command (the hub's CommandSink); the set's number."""
        message = RobotControl()
        for command in commands:
            if not _finite(command):
                self.counters.refused += 1
                continue
            out = message.robot_commands.add(id=command.robot_id)
            local = out.move_command.local_velocity
            local.forward, local.left, local.angular = command.vx_m_s, command.vy_m_s, command.omega_rad_s
            out.kick_speed = command.kick_m_s
            out.kick_angle = CHIP_ANGLE_DEG if command.chip and command.kick_m_s > 0 else 0.0
            out.dribbler_speed = command.dribbler * DRIBBLER_RPM_AT_FULL
        try:
            self.sock.sendto(message.SerializeToString(), self.robot_address)
        except OSError:
            self.counters.send_failures += 1
            return None
        self.counters.sets_sent += 1
        self.counters.commands_sent += len(message.robot_commands)
        return self.counters.sets_sent

    def poll(self) -> int:
        """Read the answers that have arrived; how many."""
        count = 0
        while True:
            try:
                data = self.sock.recv(DATAGRAM_MAX)
            except (BlockingIOError, InterruptedError):
                return count
            except ConnectionRefusedError:  # the simulator is not (yet) listening
                continue
            count += 1
            response = RobotControlResponse()
            try:
                response.ParseFromString(data)
            except DecodeError:
                self.counters.bad_responses += 1
                continue
            self.counters.responses += 1
            self._errors(response.errors)
            if self.on_ball_contact is not None:
                for feedback in response.feedback:
                    if feedback.HasField("dribbler_ball_contact"):
                        self.on_ball_contact(feedback.id, feedback.dribbler_ball_contact)

    def _errors(self, errors) -> None:
        for error in errors:
            self.counters.errors += 1
            self.counters.last_errors = (self.counters.last_errors + [f"{error.code}: {error.message}"])[-5:]

    def control(self, command: SimulatorCommand, timeout_s: float = 1.0) -> SimulatorResponse:
        """Send a SimulatorCommand to the control port and wait for its answer (TimeoutError)."""
        self.control_sock.settimeout(timeout_s)
        self.control_sock.sendto(command.SerializeToString(), self.control_address)
        deadline = time.monotonic() + timeout_s
        while True:
            self.control_sock.settimeout(max(1e-3, deadline - time.monotonic()))
            try:
                data = self.control_sock.recv(DATAGRAM_MAX)
            except TimeoutError:
                raise TimeoutError(f"no answer from the simulator at {self.control_address} in {timeout_s} s") from None
            except ConnectionRefusedError:
                raise TimeoutError(f"nothing listens at {self.control_address}") from None
            response = SimulatorResponse()
            try:
                response.ParseFromString(data)
            except DecodeError:
                self.counters.bad_responses += 1
                continue
            self._errors(response.errors)
            return response

    def teleport_ball(self, x_m: float, y_m: float, vx_m_s: float = 0.0, vy_m_s: float = 0.0) -> SimulatorResponse:
        command = SimulatorCommand()
        ball = command.control.teleport_ball
        ball.x, ball.y, ball.z, ball.vx, ball.vy, ball.vz = x_m, y_m, 0.0, vx_m_s, vy_m_s, 0.0
        return self.control(command)

    def teleport_robot(self, team: str, robot_id: int, x_m: float, y_m: float, orientation_rad: float) -> SimulatorResponse:
        command = SimulatorCommand()
        robot = command.control.teleport_robot.add(x=x_m, y=y_m, orientation=orientation_rad)
        robot.id.id, robot.id.team = robot_id, Team.Value(team.upper())
        return self.control(command)

    def set_speed(self, speed: float) -> SimulatorResponse:
        """Simulated seconds per wall second (the simulator refuses a speed <= 0)."""
        command = SimulatorCommand()
        command.control.simulation_speed = speed
        return self.control(command)

    def close(self) -> None:
        self.sock.close()
        self.control_sock.close()


class GrSimClient:
    """Robot commands for one team over grSim's legacy packet (no answers, no ball contact)."""

    def __init__(self, url: SimulatorUrl, team: str, clock: Callable[[], float] = time.monotonic) -> None:
        if url.kind != "grsim":
            raise UrlError(f"not a grSim URL: {url}")
        if team not in TEAM_OFFSET:
            raise ValueError(f"team must be blue or yellow, not {team!r}")
        self.address = (url.host, url.port)
        self.team = team
        self.clock = clock
        self.counters = SimulatorCounters()
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    def send_commands(self, commands: list[Command]) -> int | None:
        packet = grSim_Packet()
        packet.commands.timestamp, packet.commands.isteamyellow = self.clock(), self.team == "yellow"
        for command in commands:
            if not _finite(command):
                self.counters.refused += 1
                continue
            kick_z = command.kick_m_s if command.chip else 0.0
            packet.commands.robot_commands.add(
                id=command.robot_id, kickspeedx=0.0 if command.chip else command.kick_m_s, kickspeedz=kick_z,
                veltangent=command.vx_m_s, velnormal=command.vy_m_s, velangular=command.omega_rad_s,
                spinner=command.dribbler > 0.0, wheelsspeed=False,
            )
        try:
            self.sock.sendto(packet.SerializeToString(), self.address)
        except OSError:
            self.counters.send_failures += 1
            return None
        self.counters.sets_sent += 1
        self.counters.commands_sent += len(packet.commands.robot_commands)
        return self.counters.sets_sent

    def poll(self) -> int:
        return 0

    def close(self) -> None:
        self.sock.close()
