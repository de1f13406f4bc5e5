"""Our simulated world served with the league's simulation protocol, so any team's AI, in any
language, drives robots that go through our radio and firmware.

    UDP BASE   (10300) SimulatorCommand -> SimulatorResponse   teleports, simulation speed
    UDP BASE+1 (10301) RobotControl (blue) -> RobotControlResponse
    UDP BASE+2 (10302) RobotControl (yellow) -> RobotControlResponse
    SSL-Vision SSL_WrapperPacket (detection every frame, geometry every GEOMETRY_EVERY_FRAMES)
      to 224.5.23.2:10020 by default, like other simulators (unicast with a unicast URL)

The world is sim.world's: for each team a wireless board (the portable scheduler on its own
channel) and its robots (each one's portable firmware on its plant), all on the simulated
nRF24L01+ air with its loss model, and the field physics. A robot command goes into its team's
board's command table, so it reaches the robot the way a command from a team's PC does: radio
timing, losses, the firmware's control loop and limits. `local_velocity` is the body frame
(forward, left, angular), `global_velocity` is turned into it by the robot's true heading,
`wheel_velocity` is refused (our firmware takes body velocities). kick_speed in m/s (capped at
the rules' 6.5 m/s), kick_angle > 0 is a chip, dribbler_speed in rpm (host_ai.ssl.simulator's
DRIBBLER_RPM_AT_FULL is full torque). A robot that hears nothing for `command_hold_s` is given
a standing command (a crashed AI leaves no robot driving). Answers go to the sender's address
and port; every bad datagram gets an answer with a SimulatorError and the server goes on.

Time: the discrete-event world advances in step with the wall clock times the simulation speed
(SimulatorControl.simulation_speed changes it). When the machine cannot keep up, simulated time
falls behind and `real_time_factor` says by how much; vision's stamps are the world's time
(`t_capture` = the server's start time on the wall clock + simulated seconds).

Binds 127.0.0.1 by default. The server runs in one thread; `serve()` until `stop()` or a duration.
"""

from __future__ import annotations

import argparse
import json
import math
import select
import signal
import socket
import sys
import threading
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from google.protobuf.message import DecodeError

from basestation.cli_args import OneLineParser, UsageError
from basestation.profiles import get_profile
from basestation.stats import LinkStats
from basestation.timing import SCHEMES
from host_ai.field import Field
from host_ai.game.rules import KICK_SPEED_MAX_M_S
from host_ai.ssl.proto.simulation.ssl_simulation_control_pb2 import (
    SimulatorCommand,
    SimulatorResponse,
)
from host_ai.ssl.proto.simulation.ssl_simulation_robot_control_pb2 import RobotControl
from host_ai.ssl.proto.simulation.ssl_simulation_robot_feedback_pb2 import RobotControlResponse
from host_ai.ssl.proto.state.ssl_gc_common_pb2 import Team
from host_ai.ssl.proto.vision.ssl_vision_wrapper_pb2 import SSL_SOURCE_GRSIM, SSL_WrapperPacket
from host_ai.ssl.simulator import DRIBBLER_RPM_AT_FULL, SIMULATOR_CONTROL_PORT, TEAM_OFFSET
from host_ai.ssl.udp import DATAGRAM_MAX, UrlError, open_sender, parse_udp_url
from host_ai.ssl.vision import SIMULATED_VISION_PORT, VISION_GROUP, geometry_from_field
from host_ai.world.tracker import MM_PER_M
from protocol.messages import Command
from sim.world import COLORS, KickEvent, SimWorld, aims_at_goal
from sim_radio import Simulator
from sim_radio.loss import parse_loss_spec

GEOMETRY_EVERY_FRAMES = 60
ROBOT_HEIGHT_MM = 150.0
# Where each team's robots stand at the start (x, y, heading), yellow on the negative half; blue's
# are these mirrored. Robot 0 is the goalie.
START = [
    (-5.5, 0.0), (-3.5, 1.5), (-3.5, -1.5), (-2.0, 3.0), (-2.0, -3.0), (-1.5, 0.0),
    (-0.8, 2.0), (-0.8, -2.0), (-4.5, 3.5), (-4.5, -3.5), (-3.0, 0.0),
]


@dataclass
class ServerConfig:
    host: str = "127.0.0.1"
    base_port: int = SIMULATOR_CONTROL_PORT
    vision: str = f"udp://{VISION_GROUP}:{SIMULATED_VISION_PORT}"
    yellow: int = 6
    blue: int = 6
    scheme: str = "fast"
    profile: str = "nrf24-2mbps"
    loss: str = "none"
    seed: int = 1
    vision_hz: float = 60.0
    vision_noise_m: float = 0.002
    vision_processing_s: float = 0.004
    """t_sent - t_capture in every frame."""
    speed: float = 1.0
    command_hold_s: float = 0.5
    ball: tuple[float, float] = (0.0, 0.0)
    duration_s: float | None = None


@dataclass
class ServerCounters:
    control_packets: int = 0
    robot_packets: dict[str, int] = field(default_factory=lambda: {c: 0 for c in COLORS})
    bad_packets: int = 0
    errors_sent: int = 0
    vision_frames: int = 0
    teleports: int = 0
    send_failures: int = 0


class SslSimServer:
    """The protocol server over one SimWorld (`serve()` runs it; `start()` in a thread)."""

    def __init__(self, config: ServerConfig) -> None:
        if not (config.yellow or config.blue):
            raise ValueError("the field needs at least one robot")
        for color, count in (("yellow", config.yellow), ("blue", config.blue)):
            if not 0 <= count <= len(START):
                raise ValueError(f"{color} robots must be 0..{len(START)}, got {count}")
        if config.scheme not in SCHEMES or config.scheme == "broadcast":
            raise ValueError(f"scheme must be one of {', '.join(s for s in SCHEMES if s != 'broadcast')}")
        if not (math.isfinite(config.speed) and config.speed > 0):
            raise ValueError(f"speed must be > 0, got {config.speed}")
        parse_loss_spec(config.loss)
        self.config = config
        self.vision_url = parse_udp_url(config.vision)
        self.field = Field()
        self.rng = np.random.default_rng(config.seed)
        self.sim = Simulator(get_profile(config.profile), seed=config.seed, loss=config.loss)
        self.world = SimWorld(self.sim, self.field, get_profile(config.profile), config.scheme)
        self.stats: dict[str, LinkStats] = {}
        for color, count in (("yellow", config.yellow), ("blue", config.blue)):
            if count:
                sign = 1.0 if color == "yellow" else -1.0
                starts = {i: (sign * START[i][0], sign * START[i][1], 0.0 if sign > 0 else math.pi)
                          for i in range(count)}
                # on the simulated clock, as the board's own time was (the server may run at any speed)
                self.stats[color] = LinkStats(list(starts), clock=lambda: self.sim.now_us / 1e6)
                self.world.add_team(color, starts, self.stats[color])
        self.world.place_ball(config.ball)
        self.world.on_capture = self._on_capture
        self.world.on_kick = self._on_kick
        self.counters = ServerCounters()
        self.events: list[dict[str, Any]] = []
        self.last_command_s: dict[tuple[str, int], float] = {}
        self.speed = config.speed
        self.vision_epoch_s = time.time()
        self.frame_number = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.wall_started: float | None = None
        self.sockets: dict[str, socket.socket] = {}
        try:
            for name, port in (("control", config.base_port), ("blue", config.base_port + TEAM_OFFSET["blue"]),
                               ("yellow", config.base_port + TEAM_OFFSET["yellow"])):
                sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                self.sockets[name] = sock
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                sock.bind((config.host, port))
                sock.setblocking(False)
            vision_if = self.vision_url.interface or config.host
            self.vision_sock = open_sender(replace(self.vision_url, interface=vision_if), bind_host=config.host)
        except BaseException:
            self.close()
            raise
        self.ports = {name: sock.getsockname()[1] for name, sock in self.sockets.items()}

    @property
    def now_s(self) -> float:
        return self.sim.now_us / 1e6

    # ----- the world's events -----
    def _event(self, kind: str, **values: Any) -> None:
        self.events.append({"t_s": round(self.now_s, 4), "event": kind, **values})

    def _on_capture(self, color: str, robot_id: int) -> None:
        self._event("capture", team=color, robot_id=robot_id)

    def _on_kick(self, kick: KickEvent) -> None:
        attacks_positive = kick.color == "yellow"
        self._event("kick", team=kick.color, robot_id=kick.robot_id, speed_m_s=round(kick.speed_m_s, 3),
                    on_goal=aims_at_goal(self.field, kick.pos_m, kick.vel_m_s, attacks_positive))

    # ----- vision -----
    def _camera(self) -> None:
        t_capture = self.vision_epoch_s + self.now_s
        packet = SSL_WrapperPacket(source=SSL_SOURCE_GRSIM)
        frame = packet.detection
        frame.frame_number, frame.camera_id = self.frame_number, 0
        frame.t_capture, frame.t_sent = t_capture, t_capture + self.config.vision_processing_s
        ball = self.world.physics.ball.pos_m
        x, y = self._noisy_mm(ball)
        frame.balls.add(confidence=1.0, x=x, y=y, z=0.0, pixel_x=0.0, pixel_y=0.0)
        for color, out in (("yellow", frame.robots_yellow), ("blue", frame.robots_blue)):
            for robot_id, (pos, heading) in sorted(self.world.robots_of(color).items()):
                x, y = self._noisy_mm(pos)
                out.add(confidence=1.0, robot_id=robot_id, x=x, y=y, orientation=heading,
                        pixel_x=0.0, pixel_y=0.0, height=ROBOT_HEIGHT_MM)
        if self.frame_number % GEOMETRY_EVERY_FRAMES == 0:
            packet.geometry.CopyFrom(geometry_from_field(self.field, self.world.physics.ball_model))
        self.frame_number += 1
        self._send_vision(packet.SerializeToString())

    def _noisy_mm(self, pos_m: np.ndarray) -> tuple[float, float]:
        noise = self.rng.normal(0.0, self.config.vision_noise_m, 2) if self.config.vision_noise_m > 0 else (0.0, 0.0)
        return float((pos_m[0] + noise[0]) * MM_PER_M), float((pos_m[1] + noise[1]) * MM_PER_M)

    def _send_vision(self, data: bytes) -> None:
        try:
            self.vision_sock.sendto(data, (self.vision_url.host, self.vision_url.port))
            self.counters.vision_frames += 1
        except OSError:
            self.counters.send_failures += 1

    # ----- the protocol -----
    def handle_robot_control(self, color: str, data: bytes) -> RobotControlResponse:
        """One RobotControl for `color`'s robots; the answer (errors, every robot's ball contact)."""
        self.counters.robot_packets[color] += 1
        response = RobotControlResponse()
        control = RobotControl()
        try:
            control.ParseFromString(data)
        except DecodeError as exc:
            self.counters.bad_packets += 1
            response.errors.add(code="BAD_PACKET", message=f"not a RobotControl: {exc}")
            return response
        team = self.world.teams.get(color)
        for command in control.robot_commands:
            error = self._apply(color, team, command)
            if error is not None:
                response.errors.add(code=error[0], message=error[1])
        if team is not None:
            for robot_id in team.ids:
                response.feedback.add(id=robot_id, dribbler_ball_contact=self.world.holds_ball(color, robot_id))
        return response

    def _apply(self, color: str, team: Any, command: Any) -> tuple[str, str] | None:
        if team is None or command.id not in team.robots:
            return "UNKNOWN_ROBOT", f"no {color} robot {command.id} on the field"
        robot = team.robots[command.id]
        move = command.move_command
        kind = move.WhichOneof("command") if command.HasField("move_command") else None
        forward = left = angular = 0.0
        if kind == "local_velocity":
            forward, left, angular = move.local_velocity.forward, move.local_velocity.left, move.local_velocity.angular
        elif kind == "global_velocity":
            heading = robot.pose[2]
            vx, vy = move.global_velocity.x, move.global_velocity.y
            forward = math.cos(heading) * vx + math.sin(heading) * vy
            left = -math.sin(heading) * vx + math.cos(heading) * vy
            angular = move.global_velocity.angular
        elif kind == "wheel_velocity":
            return "UNSUPPORTED", "wheel velocities are not supported (our firmware takes body velocities)"
        values = (forward, left, angular, command.kick_speed, command.kick_angle, command.dribbler_speed)
        if not all(math.isfinite(v) for v in values):
            return "BAD_VALUE", f"{color} robot {command.id}: a value is not finite"
        limits = robot.config
        cmd = Command(
            robot_id=command.id,
            vx_m_s=_clamp(forward, limits.speed_max_m_s),
            vy_m_s=_clamp(left, limits.speed_max_m_s),
            omega_rad_s=_clamp(angular, limits.omega_max_rad_s),
            kick_m_s=min(max(0.0, command.kick_speed), KICK_SPEED_MAX_M_S),
            chip=command.kick_angle > 0.0,
            dribbler=min(max(0.0, command.dribbler_speed / DRIBBLER_RPM_AT_FULL), 1.0),
            kicker_arm=True,
        )
        team.table.set(cmd)
        self.last_command_s[(color, command.id)] = self.now_s
        return None

    def handle_control(self, data: bytes) -> SimulatorResponse:
        """One SimulatorCommand: teleports and the simulation speed; its answer."""
        self.counters.control_packets += 1
        response = SimulatorResponse()
        command = SimulatorCommand()
        try:
            command.ParseFromString(data)
        except DecodeError as exc:
            self.counters.bad_packets += 1
            response.errors.add(code="BAD_PACKET", message=f"not a SimulatorCommand: {exc}")
            return response
        if command.HasField("config"):
            response.errors.add(code="UNSUPPORTED", message="simulator configuration is not supported")
        control = command.control
        if control.HasField("teleport_ball"):
            error = self._teleport_ball(control.teleport_ball)
            if error:
                response.errors.add(code="BAD_VALUE", message=error)
        for teleport in control.teleport_robot:
            error = self._teleport_robot(teleport)
            if error:
                response.errors.add(code=error[0], message=error[1])
        if control.HasField("simulation_speed"):
            speed = control.simulation_speed
            if math.isfinite(speed) and speed > 0:
                self._set_speed(speed)
            else:
                response.errors.add(code="BAD_VALUE", message=f"simulation speed must be > 0, got {speed}")
        return response

    def _teleport_ball(self, ball: Any) -> str | None:
        pos = self.world.physics.ball.pos_m
        x = ball.x if ball.HasField("x") else float(pos[0])
        y = ball.y if ball.HasField("y") else float(pos[1])
        vx, vy = ball.vx, ball.vy
        if not all(math.isfinite(v) for v in (x, y, vx, vy)):
            return "teleport_ball: a value is not finite"
        self.world.place_ball((x, y), (vx, vy))
        self.counters.teleports += 1
        return None

    def _teleport_robot(self, teleport: Any) -> tuple[str, str] | None:
        if teleport.id.team not in (Team.YELLOW, Team.BLUE):
            return "BAD_VALUE", "teleport_robot: the robot's team must be YELLOW or BLUE"
        color = "yellow" if teleport.id.team == Team.YELLOW else "blue"
        team = self.world.teams.get(color)
        if team is None or teleport.id.id not in team.robots:
            return "UNKNOWN_ROBOT", f"no {color} robot {teleport.id.id} on the field"
        if teleport.HasField("present") and not teleport.present:
            return "UNSUPPORTED", "robots cannot be taken off the field"
        x, y, heading = team.robots[teleport.id.id].pose
        x = teleport.x if teleport.HasField("x") else x
        y = teleport.y if teleport.HasField("y") else y
        heading = teleport.orientation if teleport.HasField("orientation") else heading
        if not all(math.isfinite(v) for v in (x, y, heading)):
            return "BAD_VALUE", "teleport_robot: a value is not finite"
        self.world.place_robot(color, teleport.id.id, x, y, heading)
        self.counters.teleports += 1
        return None

    # ----- running -----
    def _set_speed(self, speed: float) -> None:
        if self.wall_started is not None:  # keep simulated time continuous across the change
            self._anchor = (time.monotonic(), self.sim.now_us)
        self.speed = speed

    def _hold_check(self) -> None:
        for (color, robot_id), t_s in list(self.last_command_s.items()):
            if self.now_s - t_s > self.config.command_hold_s:
                self.world.teams[color].table.set(Command(robot_id=robot_id))
                del self.last_command_s[(color, robot_id)]

    def _serve_datagrams(self) -> None:
        for name, sock in self.sockets.items():
            for _ in range(100):
                try:
                    data, sender = sock.recvfrom(DATAGRAM_MAX)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:
                    continue
                answer = self.handle_control(data) if name == "control" else self.handle_robot_control(name, data)
                self.counters.errors_sent += len(answer.errors)
                try:
                    sock.sendto(answer.SerializeToString(), sender)
                except OSError:
                    self.counters.send_failures += 1

    def serve(self, duration_s: float | None = None) -> dict[str, Any]:
        """Run until stop() or `duration_s` of wall time; the summary."""
        duration_s = self.config.duration_s if duration_s is None else duration_s
        self.world.start()
        self.sim.every(round(1e6 / self.config.vision_hz), self._camera)
        self.sim.every(100_000, self._hold_check)
        self.wall_started = time.monotonic()
        self._anchor = (self.wall_started, self.sim.now_us)
        step_us = 2_000
        while not self._stop.is_set():
            now = time.monotonic()
            if duration_s is not None and now - self.wall_started >= duration_s:
                break
            self._serve_datagrams()
            wall0, sim0 = self._anchor
            target_us = sim0 + round((now - wall0) * 1e6 * self.speed)
            if self.sim.now_us < target_us:
                self.sim.run_until(min(target_us, self.sim.now_us + step_us))
            else:
                select.select(list(self.sockets.values()), [], [], (self.sim.now_us + step_us - target_us) / 1e6 / self.speed)
        return self.summary()

    @property
    def real_time_factor(self) -> float | None:
        if self.wall_started is None:
            return None
        wall = time.monotonic() - self.wall_started
        return self.now_s / wall if wall > 0 else None

    def summary(self) -> dict[str, Any]:
        counters = vars(self.counters).copy()
        return {
            "simulated_s": round(self.now_s, 3),
            "real_time_factor": self.real_time_factor,
            "ports": self.ports,
            "vision": str(self.vision_url),
            "counters": counters,
            "events": self.events,
            "radio": {color: stats.snapshot() for color, stats in self.stats.items()},
        }

    def start(self) -> SslSimServer:
        self._thread = threading.Thread(target=self.serve, name="ssl-sim-server", daemon=True)
        self._thread.start()
        return self

    def request_stop(self) -> None:
        """Make serve() return at its next step (safe from a signal handler or another thread)."""
        self._stop.set()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
            self._thread = None

    def close(self) -> None:
        self.stop()
        for sock in self.sockets.values():
            sock.close()
        vision = getattr(self, "vision_sock", None)
        if vision is not None:
            vision.close()

    def __enter__(self) -> SslSimServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _clamp(value: float, limit: float) -> float:
    return max(-limit, min(limit, float(value)))


def build_parser() -> OneLineParser:
    parser = OneLineParser(prog="mrl-sim serve", description=__doc__.splitlines()[0])
    parser.add_argument("--host", default="127.0.0.1", help="the address the ports are bound to")
    parser.add_argument("--base-port", type=int, default=SIMULATOR_CONTROL_PORT,
                        help="simulator control; robot control at +1 (blue) and +2 (yellow)")
    parser.add_argument("--vision", default=ServerConfig.vision,
                        help="where SSL-Vision goes: udp://GROUP:PORT[?interface=ADDR] or udp://HOST:PORT")
    parser.add_argument("--yellow", type=int, default=ServerConfig.yellow, help="yellow robots")
    parser.add_argument("--blue", type=int, default=ServerConfig.blue, help="blue robots")
    parser.add_argument("--scheme", default="fast", choices=[s for s in SCHEMES if s != "broadcast"])
    parser.add_argument("--profile", default="nrf24-2mbps")
    parser.add_argument("--loss", default="none", help="none, bern:P, ge:P or ge:pgb,pbg,lg,lb")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--ball", type=_point, default=(0.0, 0.0), help="X,Y in metres")
    parser.add_argument("--speed", type=float, default=1.0, help="simulated seconds per wall second")
    parser.add_argument("--duration", type=float, help="wall seconds (default: until Ctrl-C)")
    parser.add_argument("--json", type=Path, help="write the summary (events, counters, radio) here at the end")
    return parser


def _point(text: str) -> tuple[float, float]:
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X,Y in metres, got {text!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise argparse.ArgumentTypeError(f"expected finite X,Y, got {text!r}")
    return x, y


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        if args.duration is not None and not args.duration > 0:
            raise UsageError(f"--duration must be > 0, got {args.duration}")
        config = ServerConfig(host=args.host, base_port=args.base_port, vision=args.vision, yellow=args.yellow,
                              blue=args.blue, scheme=args.scheme, profile=args.profile, loss=args.loss,
                              seed=args.seed, speed=args.speed, ball=args.ball, duration_s=args.duration)
        server = SslSimServer(config)
    except (UsageError, UrlError, ValueError) as exc:
        print(f"mrl-sim serve: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"mrl-sim serve: cannot open the ports: {exc}", file=sys.stderr)
        return 1
    ports = server.ports
    print(f"serving the simulation protocol on {config.host}: control {ports['control']}, blue {ports['blue']}, "
          f"yellow {ports['yellow']}; vision to {server.vision_url}", flush=True)
    signal.signal(signal.SIGTERM, lambda *_: server.request_stop())  # stop as Ctrl-C does, and report
    try:
        with server:
            summary = server.serve()
    except KeyboardInterrupt:
        summary = server.summary()
    print(f"simulated {summary['simulated_s']:.2f} s, real-time factor {summary['real_time_factor'] or 0:.2f}, "
          f"{summary['counters']['vision_frames']} vision frames, {len(summary['events'])} events", flush=True)
    if args.json:
        try:
            args.json.write_text(json.dumps(summary, indent=2, default=str) + "\n")
        except OSError as exc:
            print(f"mrl-sim serve: {exc}", file=sys.stderr)
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
