"""The whole system in simulation, the project's main job (`make run`, `mrl-sim match`).

    host_ai (tracker -> roles -> skills) -> host_ai.hub (planner service, a subprocess over its
      socket; clamps; command frames) -> BoardClient over `sim://` (the PC <-> board serial framing,
      on simulated UART time) -> the board's pc_link and scheduler (portable) -> sim_radio (air)
        -> firmware (each robot's portable firmware on its simulated hardware and plant)
          -> field physics (ball, opponents, dribbler capture, kicks) -> simulated vision -> host_ai

Everything runs on one discrete-event clock (sim_radio's), faster than real time: the robots'
1 kHz control ticks, every radio packet, the 60 Hz camera with its noise, dropouts and latency,
the AI, whose command sets leave a fixed processing latency after the frame that caused them,
and every byte of the serial link both ways. The AI's side is production code, unchanged: the
hub, the board client, the statistics, the tracker. Opponents stand in a formation and only their
goalie moves; the ball and the capture/kick rules are sim.physics's.
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import select
import signal
import socket
import sys
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

from basestation.board.pc_link import BoardLink, UplinkListener
from basestation.cli_args import (
    Interrupted,
    OneLineParser,
    UsageError,
    output_path,
    positive_float,
    stop_on_signals,
    team_key_arg,
)
from basestation.link import BoardClient
from basestation.profiles import get_profile
from basestation.stats import LinkStats, LiveTable, percentile, render_markdown
from basestation.timing import SCHEMES
from host_ai.field import Field
from host_ai.game.state import GameTracker
from host_ai.hub import BoardEvents, Hub, HubConfig
from host_ai.planning.client import PlannerClient, RunningServer, spawn_subprocess
from host_ai.roles.active import ActiveConfig, ActiveRole
from host_ai.roles.team import TeamAI
from host_ai.skills.command import RobotCommand
from host_ai.skills.get_ball import GetBall
from host_ai.ssl.referee import RefereeInput, RefereeReceiver
from host_ai.ssl.simulator import parse_simulator_url
from host_ai.ssl.udp import UdpUrl, UrlError, open_sender, parse_udp_url
from host_ai.system import (
    DEFAULT_VISION,
    PASS_DISCOUNT,
    LiveConfig,
    LiveSystem,
    render_live_summary,
)
from host_ai.world.kalman import RobotFilterConfig
from host_ai.world.state import BallState, RobotState, WorldState
from host_ai.world.tracker import Tracker, TrackerConfig, VisionFrame
from protocol.addresses import DEFAULT_CHANNEL, DEFAULT_TEAM_KEY, check_team_key
from sim import serial_link
from sim.fouls import FoulMeter, render_fouls
from sim.opponents import Opponents
from sim.realtime import FrameDeadlines, WallPacer, render_late_frames
from sim.referee import ScriptedReferee, ScriptError, Step, load_script
from sim.robot import SimRobot
from sim.view_feed import MatchFeed, RecordPanels, serve_match
from sim.vision import SyntheticVision
from sim.world import COLORS, KickEvent, SimWorld, aims_at_goal, physics_key
from sim_radio import Simulator
from sim_radio.loss import parse_loss_spec
from view.server import DEFAULT_HOST as VIEW_HOST
from view.server import DEFAULT_PORT as VIEW_PORT
from view.server import parse_address

VISION_HZ = 60
DEFAULT_DURATION_S = 12.0
SCRIPT_DURATION_MAX_S = 600.0  # a scripted scene ends with its script, at the latest here
RADIO_FIRMWARE_DELAY_S = 0.004  # command set sent -> command acting: kick 2.3 ms, wheels 6 ms (measured)
FEEDBACK_OMEGA_SIGMA_RAD_S = 100.0
BOARD_REPORT_EVERY_US = 500_000  # the board's own link counters go up this often
AI_FRAMES_KEPT = 216_000  # an hour of frames at 60 Hz: the AI's per-frame times for the percentiles
PLAIN_TABLE_EVERY_S = 3.0  # without a terminal the live table is printed this often instead

# Our formation (x, y, heading) attacking +x; the goalie is robot 0. Opponents mirror a part of it.
OUR_START = [
    (-5.6, 0.0, 0.0), (-3.5, 1.5, 0.0), (-3.5, -1.5, 0.0), (-2.0, 3.0, 0.0), (-2.0, -3.0, 0.0),
    (-1.5, 0.0, 0.0), (-0.8, 2.0, 0.0), (-0.8, -2.0, 0.0), (-4.5, 3.5, 0.0), (-4.5, -3.5, 0.0),
    (-3.0, 0.0, 0.0),
]
THEIR_START = [
    (5.6, 0.0), (4.2, 1.2), (4.2, -1.2), (3.0, 2.8), (3.0, -2.8), (2.0, 0.8),
    (2.2, -1.8), (1.0, 3.5), (1.0, -3.5), (3.2, 0.3), (4.8, 2.6),
]
BALL_START = ((0.8, 1.6), (-1.1, -0.9))  # a moving ball in midfield, rolling toward our half


def ball_start(seed: int) -> tuple[tuple[float, float], tuple[float, float]]:
    """The ball's start (position, velocity) for a seed: seed 1 is the default scene; any other
    seed draws, deterministically, a ball in midfield rolling at 0.6..1.6 m/s into our half."""
    if seed == 1:
        return BALL_START
    rng = np.random.default_rng([seed, 0xBA11])
    x, y = rng.uniform(-0.5, 1.5), rng.uniform(-2.0, 2.0)
    speed = rng.uniform(0.6, 1.6)
    angle = math.pi + rng.uniform(-0.9, 0.9) - 0.25 * y  # mostly toward our half, inwards
    return (round(x, 3), round(y, 3)), (round(speed * math.cos(angle), 3), round(speed * math.sin(angle), 3))


@dataclass
class MatchConfig:
    robots: int = 11
    opponents: int = 11
    scheme: str = "fast"
    profile: str = "nrf24-2mbps"
    loss: str = "none"
    seed: int = 1
    duration_s: float = 12.0
    vision_noise_m: float = 0.003
    vision_dropout: float = 0.05
    vision_latency_s: float = 0.015
    ai_latency_s: float = 0.004
    record: Path | None = None
    team: str = "yellow"
    """Our colour (the opponents wear the other)."""
    team_key: int = DEFAULT_TEAM_KEY
    """Our board's and robots' address plan (protocol.addresses)."""
    referee_script: list[Step] | None = None
    """A scripted game controller's steps (sim.referee.load_script); None: no referee."""
    adversarial: bool = False
    """The opponents crowd the ball's 0.5 m circle where our robots want to stand."""
    script_tail_s: float = 0.5
    """How long a scripted scene goes on after its last step."""
    realtime: bool = False
    """Paced to the wall clock (sim.realtime), the AI's frames kept against their deadline and its
    commands leaving as long after the frame as it took (or ai_latency_s, whichever is longer)."""


@dataclass
class Outcome:
    collected_s: float | None = None
    collected_by: int | None = None
    shot_s: float | None = None
    shot_by: int | None = None
    shot_speed_m_s: float | None = None
    goal_s: float | None = None
    kicks: int = 0
    """Every kick, passes included; shot_* is the first kick aimed at their goal mouth."""
    events: list[str] = field(default_factory=list)


class Match:
    """One simulated game scene, built from a MatchConfig; `run()` plays it."""

    def __init__(self, config: MatchConfig, planner_port: int | None = None) -> None:
        if not 1 <= config.robots <= len(OUR_START):
            raise ValueError(f"robots must be 1..{len(OUR_START)}, got {config.robots}")
        if not 0 <= config.opponents <= len(THEIR_START):
            raise ValueError(f"opponents must be 0..{len(THEIR_START)}, got {config.opponents}")
        if config.scheme not in SCHEMES or config.scheme == "broadcast":
            raise ValueError(f"scheme must be one of {', '.join(s for s in SCHEMES if s != 'broadcast')}"
                             " (broadcast returns no feedback)")
        parse_loss_spec(config.loss)
        check_team_key(config.team_key)
        if config.team not in COLORS:
            raise ValueError(f"team must be yellow or blue, got {config.team!r}")
        self.config = config
        self.our_color = config.team
        self.their_color = next(c for c in COLORS if c != config.team)
        self.field = Field()
        self.profile = get_profile(config.profile)
        self.outcome = Outcome()
        self.rng = np.random.default_rng(config.seed)
        ids = list(range(config.robots))

        self.sim = Simulator(self.profile, seed=config.seed, loss=config.loss)
        # The field (sim.world): our robots behind the wireless board, whose scheduler's events
        # go up the serial line and whose command sets come down it; the opponents are bodies
        # the physics alone moves.
        self.world = SimWorld(self.sim, self.field, self.profile, config.scheme)
        self.serial = serial_link.EventSerialLink(self.sim, on_pc_data=self._on_pc_data)
        team = self.world.add_team(self.our_color, {i: OUR_START[i] for i in ids},
                                   UplinkListener(self.serial.board_uart), board_name="board", node_prefix="",
                                   channel=DEFAULT_CHANNEL, team_key=config.team_key)
        self.robots: dict[int, SimRobot] = team.robots
        self.table = team.table
        self.scheduler = team.scheduler
        self.board_link = BoardLink(self.serial.board_uart, self.table)
        self.serial.board_link = self.board_link
        self.physics = self.world.physics
        for robot_id in range(config.opponents):
            x, y = THEIR_START[robot_id]
            self.world.add_body(self.their_color, robot_id, x, y, math.pi)
        self.their_spots = {i: np.array(THEIR_START[i]) for i in range(config.opponents)}
        self.opponents = Opponents(self.world, self.their_color, self.their_spots, config.adversarial)
        ball_pos, ball_vel = ball_start(config.seed)
        self.world.place_ball(ball_pos, ball_vel)
        self.world.steer = lambda: self.opponents.steer(self.physics.frame_dt_s)
        self.world.on_capture = self._on_capture
        self.world.on_kick = self._on_kick
        self.world.after_frame = self._after_frame

        self.tracker = Tracker(TrackerConfig(
            our_color=self.our_color, attack_positive_x=True,
            command_latency_s=config.ai_latency_s + RADIO_FIRMWARE_DELAY_S,
            # The feedback's omega comes in 0.2 rad/s steps that the firmware floors (its
            # `// 200`), a -0.1 rad/s bias that tilted the tracked heading by -0.025 rad on
            # average (measured); vision alone gives the heading rate here.
            robot=RobotFilterConfig(feedback_omega_sigma_rad_s=FEEDBACK_OMEGA_SIGMA_RAD_S),
        ))
        self.vision = SyntheticVision(self.rng, noise_sigma_m=config.vision_noise_m,
                                      dropout=config.vision_dropout, latency_s=config.vision_latency_s)
        self.hub_config = HubConfig(frame_period_s=1.0 / VISION_HZ)
        self.team = TeamAI(goalie_id=0 if 0 in ids else None, active=ActiveRole(
            ActiveConfig(pass_discount=PASS_DISCOUNT), GetBall(self.hub_config.get_ball_config())))
        self.stats = LinkStats(ids, clock=lambda: self.now_s)
        self.game = GameTracker(self.field)
        self.referee = RefereeInput(self.our_color, self.tracker)
        self.fouls = FoulMeter(self.field)
        self.script: ScriptedReferee | None = None
        self._kicked_by_us = False
        self.ai_frames = 0
        self.ai_wall_s = 0.0
        self.ai_frame_ms: deque[float] = deque(maxlen=AI_FRAMES_KEPT)  # each frame's, for the percentiles
        self.pacer = WallPacer(self.sim) if config.realtime else None
        self.deadlines = FrameDeadlines(1.0 / VISION_HZ) if config.realtime else None
        self.view: MatchFeed | None = None  # --view: the live view's observer (sim.view_feed)
        self.record_panels = RecordPanels()  # what the record keeps of the view's panels, for the replay
        # What the scene holds outside itself comes last, each released if a later one fails:
        # the record file, the planner process, the sim:// name, the board client.
        self.record: IO[str] | None = None
        self.server: RunningServer | None = None
        self.link_name = f"match-{id(self):x}"
        self.client: BoardClient | None = None
        self.planner: PlannerClient | None = None
        self.referee_rx: RefereeReceiver | None = None
        self.referee_tx: socket.socket | None = None
        try:
            if config.referee_script is not None:
                # the scripted controller's packets reach the AI as a real one's would: UDP on
                # 127.0.0.1 into the production receiver
                self.referee_rx = RefereeReceiver(UdpUrl("127.0.0.1", 0), self.referee, lambda: self.now_s)
                port = self.referee_rx.sock.getsockname()[1]
                self.referee_tx = open_sender(UdpUrl("127.0.0.1", port), bind_host="127.0.0.1")
                self.referee_address = ("127.0.0.1", port)
                self.script = ScriptedReferee(config.referee_script, self.our_color, self._send_referee, self,
                                              robots=config.robots, opponents=config.opponents)
            if config.record is not None:
                self.record = open(config.record, "w", encoding="utf-8")  # noqa: SIM115
            if planner_port is None:
                self.server = spawn_subprocess()
                planner_port = self.server.port
            planner = self.planner = PlannerClient("127.0.0.1", planner_port)
            # The PC side, as on a field: the board client over a serial URL, its events to the
            # statistics and the tracker, the hub between the team's decisions and the board.
            serial_link.register(self.link_name, self.serial)
            events = BoardEvents(self.stats, self.tracker, lambda: self.now_s)
            client = self.client = BoardClient(f"sim://{self.link_name}", events,
                                               clock=lambda: self.now_s).open(reader=False)
        except BaseException:
            self.close()
            raise
        port = planner_port
        self.hub = Hub(self.field, self.team, planner, client, self.hub_config,
                       reconnect=lambda: PlannerClient("127.0.0.1", port))

    # ----- time -----
    @property
    def now_s(self) -> float:
        return self.sim.now_us / 1e6

    # ----- the field -----
    def _on_capture(self, color: str, robot_id: int) -> None:
        if self.outcome.collected_s is None:
            self.outcome.collected_s, self.outcome.collected_by = self.now_s, robot_id
            self._event(f"ball collected by robot {robot_id}")

    def _on_kick(self, kick: KickEvent) -> None:
        on_goal = aims_at_goal(self.field, kick.pos_m, kick.vel_m_s, positive_x=True)
        if on_goal and self.outcome.shot_s is None:
            self.outcome.shot_s, self.outcome.shot_by = self.now_s, kick.robot_id
            self.outcome.shot_speed_m_s = kick.speed_m_s
        self.outcome.kicks += 1
        self._kicked_by_us = self._kicked_by_us or kick.color == self.our_color
        self._event(f"robot {kick.robot_id} {'shot' if on_goal else 'kicked'} at {kick.speed_m_s:.2f} m/s")

    # ----- the referee (with a script) -----
    def _send_referee(self, packet: bytes) -> None:
        """One packet of the scripted controller: out over UDP, read at once by the production
        receiver (loopback delivers before sendto returns; the wait is a bound, not a pace)."""
        assert self.referee_tx is not None and self.referee_rx is not None
        self.referee_tx.sendto(packet, self.referee_address)
        before = self.referee.counters.packets
        deadline = time.monotonic() + 1.0
        while self.referee.counters.packets == before and time.monotonic() < deadline:
            select.select([self.referee_rx.sock], [], [], 0.05)
            self.referee_rx.read()
        if self.referee.counters.packets == before:
            raise RuntimeError("a referee packet sent on 127.0.0.1 did not arrive within 1 s")
        self.opponents.feed(packet, self.now_s)

    def _referee_tick(self) -> None:
        assert self.script is not None
        self.script.tick(self.now_s)

    def truth(self) -> WorldState:
        """The field's ground truth in our attacking frame (we attack +x here)."""
        key = physics_key(self.our_color)
        ours = {i: RobotState(i, b.pos_m.copy(), b.heading_rad, b.vel_m_s.copy(), b.omega_rad_s)
                for (k, i), b in self.physics.robots.items() if k == key}
        theirs = {i: RobotState(i, b.pos_m.copy(), b.heading_rad, b.vel_m_s.copy(), b.omega_rad_s)
                  for (k, i), b in self.physics.robots.items() if k != key}
        ball = BallState(self.physics.ball.pos_m.copy(), self.physics.ball.vel_m_s.copy())
        return WorldState(self.now_s, ball, ours, theirs, self.field)

    def ball_ai_m(self) -> tuple[float, float]:
        x, y = self.physics.ball.pos_m
        return float(x), float(y)

    def our_top_speed_m_s(self) -> float:
        key = physics_key(self.our_color)
        return max((float(np.hypot(*b.vel_m_s)) for (k, _), b in self.physics.robots.items() if k == key), default=0.0)

    def placement_done(self, target_ai_m: tuple[float, float], ours: bool) -> bool:
        return self.fouls.placement_done(target_ai_m, ours)

    def place_ball_ai(self, pos_ai_m: tuple[float, float]) -> None:
        self.world.place_ball(pos_ai_m)

    def _after_frame(self) -> None:
        self._check_goal()
        if self.script is not None:
            self.fouls.observe(self.truth(), self.referee.state, self._kicked_by_us)
            self._kicked_by_us = False

    def _check_goal(self) -> None:
        if self.outcome.goal_s is not None:
            return
        x, y = self.physics.ball.pos_m
        if x > self.field.half_length_m + self.field.ball_radius_m and abs(y) < self.field.goal_width_m / 2.0:
            self.outcome.goal_s = self.now_s
            self._event("GOAL")

    # ----- vision and the AI -----
    def _camera(self) -> None:
        yellow, blue = self.world.robots_of("yellow"), self.world.robots_of("blue")
        frame, t_receive = self.vision.frame(self.now_s, self.physics.ball.pos_m.copy(), yellow, blue)
        self.sim.schedule_at(round(t_receive * 1e6), lambda: self._on_frame(frame))

    def _on_frame(self, frame: VisionFrame) -> None:
        started = time.perf_counter()
        arrived_us = self.sim.now_us
        self.tracker.update(frame, self.now_s)
        world = self.tracker.state()
        frames = self.hub.decide(world, self.game.update(self.referee.state, world))
        if not frames:
            return
        self.ai_frames += 1
        done = time.perf_counter()
        self.ai_wall_s += done - started
        self.ai_frame_ms.append(1e3 * (done - started))
        due = self.sim.now_us + round(self.config.ai_latency_s * 1e6)
        if self.pacer is not None and self.deadlines is not None:
            # live: the frame was due at its simulated instant's wall time (a world behind the
            # wall clock makes it late too); the commands leave as long after the frame as the AI
            # took on the wall clock (a world behind does not delay them further)
            self.deadlines.record(self.pacer.wall_at(arrived_us), done)
            due = max(due, arrived_us + round((done - started) * 1e6))
        self.sim.schedule_at(due, lambda: self.hub.send(frames))
        if self.record is not None:
            self._record_frame(self.hub.last_commands)
        if self.view is not None:
            self.view.offer(self)

    def _on_pc_data(self) -> None:
        if self.client is not None:
            self.client.poll()

    def _record_frame(self, commands: dict[int, RobotCommand]) -> None:
        assert self.record is not None
        line = {
            "t": round(self.now_s, 4),
            "ball": [round(float(v), 4) for v in self.physics.ball.pos_m],
            "ours": {i: [round(float(pos[0]), 4), round(float(pos[1]), 4), round(heading, 3)]
                     for i, (pos, heading) in self.world.robots_of(self.our_color).items()},
            "theirs": {i: [round(float(pos[0]), 4), round(float(pos[1]), 4)]
                       for i, (pos, _) in self.world.robots_of(self.their_color).items()},
            "roles": {i: role.name for i, role in self.team.roles.items()},
            "paths": {i: path for i, path in self.hub.last_paths.items() if i in commands},
            "panels": self.record_panels.take(self),
        }
        self.record.write(json.dumps(line) + "\n")

    def _event(self, text: str) -> None:
        self.outcome.events.append(f"{self.now_s:6.2f} s  {text}")

    # ----- running -----
    def start(self) -> None:
        """The field started (chips, robots listening, then the board and the physics), the camera,
        the board's link reports, and the PC's reader loop waking at least every reconnect_s
        (bytes arriving wake it too), as BoardClient's thread does: it reopens a port that went."""
        self.world.start()
        self.sim.every(round(1e6 / VISION_HZ), self._camera)
        self.sim.every(BOARD_REPORT_EVERY_US, self._board_report)
        if self.script is not None:
            self.sim.every(round(1e6 / VISION_HZ), self._referee_tick)
        assert self.client is not None
        self.sim.every(round(self.client.reconnect_s * 1e6), self._on_pc_data)
        if self.pacer is not None:
            self.pacer.start()

    def _board_report(self) -> None:
        if self.serial.board_link is not None:  # the board is on
            self.board_link.report()

    def power_board(self, on: bool) -> None:
        """Switch the wireless board off or on (docs/sim.md, "The fault soak"). Off: its radio,
        scheduler and UART go quiet, what its table held is gone. On: the board's image boots, a
        fresh pc_link (its counters from 0, as after a reset) on an empty CommandTable and a
        scheduler whose events go up the serial line; bytes that reached the UART while it was off
        are gone."""
        team = self.world.teams[self.our_color]
        if not on:
            self.serial.board_link = None
            team.power_board(False)
            return
        self.serial.board_uart.read()
        team.power_board(True, UplinkListener(self.serial.board_uart))
        self.table, self.scheduler = team.table, team.scheduler
        self.board_link = self.serial.board_link = BoardLink(self.serial.board_uart, self.table)

    def run(self, on_progress: Any = None, progress_every_s: float = 0.5) -> dict[str, Any]:
        """Play the scene until a goal (and 0.3 s more) or the duration; returns the summary."""
        wall_started = time.perf_counter()
        end_us = round(self.config.duration_s * 1e6)
        step_us = round(progress_every_s * 1e6)
        interrupted = None
        try:
            self.start()
            while self.sim.now_us < end_us:
                self.sim.run_until(min(end_us, self.sim.now_us + step_us))
                if on_progress is not None:
                    on_progress(self)
                if self.script is not None:
                    if self.script.finished and self.now_s > self.script.played[-1].sent_s + self.config.script_tail_s:
                        break
                elif self.outcome.goal_s is not None and self.now_s > self.outcome.goal_s + 0.3:
                    break
        except Interrupted as exc:  # SIGINT or SIGTERM under main's stop_on_signals: end here
            interrupted = exc
        finally:
            wall_s = time.perf_counter() - wall_started
            self.close()
        summary = self.summary(wall_s)
        summary["interrupted"] = None if interrupted is None else str(interrupted)
        return summary

    def close(self) -> None:
        """Release what the scene holds: the board client and its sim:// name, the planner
        connection and process, the record file. Safe to call twice, and on a half-built scene."""
        if self.client is not None:
            self.client.close()
        serial_link.unregister(self.link_name)
        if self.planner is not None:
            self.planner.close()
        hub = getattr(self, "hub", None)
        if hub is not None and hub.planner is not None and hub.planner is not self.planner:
            hub.planner.close()  # a client the hub made after losing the first
        if self.server is not None:
            self.server.stop()
        if self.record is not None:
            self.record.close()
            self.record = None
        for part in (self.referee_rx, self.referee_tx):
            if part is not None:
                part.close()
        self.referee_rx = self.referee_tx = None

    def __enter__(self) -> Match:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def summary(self, wall_s: float) -> dict[str, Any]:
        snap = self.stats.snapshot()
        lat = sorted(self.hub.plan_latencies_ms)
        return {
            "simulated_s": round(self.now_s, 3),
            "wall_s": round(wall_s, 2),
            "outcome": {
                "ball_collected_s": self.outcome.collected_s,
                "collected_by": self.outcome.collected_by,
                "shot_s": self.outcome.shot_s,
                "shot_by": self.outcome.shot_by,
                "shot_speed_m_s": self.outcome.shot_speed_m_s,
                "kicks": self.outcome.kicks,
                "goal": self.outcome.goal_s is not None,
                "goal_s": self.outcome.goal_s,
                "events": self.outcome.events,
            },
            "radio": {
                "scheme": self.config.scheme,
                "profile": self.config.profile,
                "loss_spec": self.config.loss,
                "cycle_hz": snap["cycle_hz"],
                "loss_pct": snap["loss_pct"],
                "slowest_robot_hz": min(r["rate_hz"] for r in snap["robots"]),
            },
            "planner": {
                "frames": len(lat),
                "batch_ms_p50": percentile(lat, 0.5),
                "batch_ms_p99": percentile(lat, 0.99),
                "errors": self.hub.planner_errors,
            },
            "serial": {
                **vars(self.hub.board.counters),
                "board_sets": self.board_link.command_sets,
                "board_bad_frames": self.board_link.bad_frames,
            },
            "ai_ms_per_frame": 1e3 * self.ai_wall_s / max(1, self.ai_frames),
            "ai_ms_p50": percentile(sorted(self.ai_frame_ms), 0.5),
            "ai_ms_p99": percentile(sorted(self.ai_frame_ms), 0.99),
            **({} if self.pacer is None or self.deadlines is None else {
                "realtime": {**self.deadlines.report(), **self.pacer.report()},
            }),
            "link": snap,
            **({} if self.script is None else {
                "fouls": self.fouls.report(),
                "referee": {
                    "steps": [vars(played) for played in self.script.played],
                    "finished": self.script.finished,
                    "packets": vars(self.referee.counters),
                    "adversarial": self.config.adversarial,
                },
            }),
        }


def render_summary(summary: dict[str, Any]) -> str:
    o, r, p, k = summary["outcome"], summary["radio"], summary["planner"], summary["serial"]

    def at(value: float | None) -> str:
        return "no" if value is None else f"at {value:.2f} s"

    lines = [
        f"simulated {summary['simulated_s']:.2f} s in {summary['wall_s']:.1f} s of wall time",
        f"ball collected: {at(o['ball_collected_s'])}"
        + (f" by robot {o['collected_by']}" if o["collected_by"] is not None else ""),
        f"shot at the goal: {at(o['shot_s'])}"
        + (f" by robot {o['shot_by']} at {o['shot_speed_m_s']:.2f} m/s" if o["shot_s"] else "")
        + f" ({o['kicks']} kick{'' if o['kicks'] == 1 else 's'} in all)",
        f"goal: {'yes, ' + at(o['goal_s']) if o['goal'] else 'no'}",
        f"radio ({r['scheme']}, {r['profile']}, loss {r['loss_spec']}): cycle {r['cycle_hz']:.1f} Hz, "
        f"slowest robot {r['slowest_robot_hz']:.1f} Hz, loss "
        + ("n/a" if r["loss_pct"] is None else f"{r['loss_pct']:.2f} %"),
        f"planner: {p['frames']} frames, per-frame planning p50 {p['batch_ms_p50'] or 0:.2f} ms, "
        f"p99 {p['batch_ms_p99'] or 0:.2f} ms, {p['errors']} errors; AI {summary['ai_ms_per_frame']:.2f} ms per frame "
        f"(p50 {summary['ai_ms_p50'] or 0:.2f}, p99 {summary['ai_ms_p99'] or 0:.2f})",
        f"serial link (PC <-> board): command sets sent {k['sets_sent']}, acknowledged {k['sets_delivered']}, "
        f"dropped {k['sets_dropped']}; {k['bytes_out']} bytes down; {k['frames_in']} frames up "
        f"({k['bytes_in']} bytes), bad {k['bad_frames']} at the PC, {k['board_bad_frames']} at the board",
    ]
    if "realtime" in summary:
        rt = summary["realtime"]
        lines.append(f"realtime: {render_late_frames(rt)}; frame to commands p50 {rt['response_ms_p50']:.1f} / "
                     f"p99 {rt['response_ms_p99']:.1f} ms; the world fell behind the wall clock "
                     f"{rt['behind_events']} times, at most {rt['behind_ms_max']:.1f} ms")
    if "fouls" in summary:
        ref = summary["referee"]
        lines.append(f"referee script: {len(ref['steps'])} steps played, "
                     f"{'finished' if ref['finished'] else 'not finished'}; {ref['packets']['packets']} packets, "
                     f"{ref['packets']['new_commands']} commands"
                     + (" (opponents adversarial)" if ref["adversarial"] else ""))
        lines.append(render_fouls(summary["fouls"]))
    return "\n".join(lines + ["events:"] + ["  " + e for e in o["events"]])


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="mrl-sim match", description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=11)
    parser.add_argument("--opponents", type=int, default=11)
    parser.add_argument("--scheme", default="fast", choices=[s for s in SCHEMES if s != "broadcast"])
    parser.add_argument("--profile", default="nrf24-2mbps")
    parser.add_argument("--loss", default="none", help="none, bern:P, ge:P or ge:pgb,pbg,lg,lb")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--duration", type=positive_float, default=None,
                        help=f"simulated seconds (default {DEFAULT_DURATION_S:g}; with a referee script, "
                             f"the script's length, at most {SCRIPT_DURATION_MAX_S:g})")
    parser.add_argument("--referee-script", metavar="default|FILE",
                        help="play a scripted game controller (sim/referee.py; 'default' visits every game state)")
    parser.add_argument("--adversarial", action="store_true",
                        help="with a referee script: opponents crowd the ball's circle where our robots want to stand")
    parser.add_argument("--record", type=output_path, help="write a JSONL log for `host-ai replay`")
    parser.add_argument("--json", type=output_path, help="write the summary as JSON")
    parser.add_argument("--plain", action="store_true", help="no live table")
    parser.add_argument("--realtime", action="store_true",
                        help="pace the simulation to the wall clock and count the AI's late frames")
    parser.add_argument("--view", nargs="?", const=f"{VIEW_HOST}:{VIEW_PORT}", type=_view_address, metavar="HOST:PORT",
                        help=f"serve the live view in the browser (default {VIEW_HOST}:{VIEW_PORT}; port 0: any free one)")
    parser.add_argument("--team", choices=COLORS, default="yellow", help="our colour")
    parser.add_argument("--team-key", type=team_key_arg, default=DEFAULT_TEAM_KEY,
                        help="our address plan's key, 0..255 (protocol.addresses)")
    parser.add_argument("--simulator", default="internal", type=_simulator_url,
                        help="internal (the embedded simulation), ssl-sim://HOST[:BASE] or grsim://HOST:PORT")
    parser.add_argument("--vision", type=_udp_url,
                        help=f"with an external simulator: its SSL-Vision (default {DEFAULT_VISION})")
    parser.add_argument("--referee", type=_udp_url, help="with an external simulator: udp://224.5.23.1:10003")
    return parser


INTERNAL_ONLY = ("robots", "opponents", "scheme", "profile", "loss", "seed", "record", "plain", "team_key",
                 "referee_script", "adversarial", "realtime", "view")
"""Settings of the embedded simulation, refused with an external one."""


def _simulator_url(text: str) -> str:
    try:
        parse_simulator_url(text)
    except UrlError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def _view_address(text: str) -> tuple[str, int]:
    try:
        return parse_address(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _udp_url(text: str) -> str:
    try:
        parse_udp_url(text, 0)  # the port may be left to the stream's default
    except UrlError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def _check_simulator_settings(parser: argparse.ArgumentParser, args: argparse.Namespace) -> bool:
    """Whether the run is against an external simulator; settings of the other kind are usage errors."""
    external = parse_simulator_url(args.simulator).kind != "internal"
    if external:
        for name in INTERNAL_ONLY:
            if getattr(args, name) != parser.get_default(name):
                parser.error(f"--{name.replace('_', '-')} is a setting of the internal simulator, not of {args.simulator}")
    elif args.vision or args.referee:
        parser.error("--vision and --referee read an external simulator's streams: "
                     "give --simulator ssl-sim://HOST[:BASE] or grsim://HOST:PORT")
    return external


def _play_live(args: argparse.Namespace) -> int:
    """The main job against an external simulator: host_ai.system's live loop."""
    config = LiveConfig(vision=args.vision or DEFAULT_VISION, referee=args.referee, simulator=args.simulator,
                        team=args.team, duration_s=args.duration or DEFAULT_DURATION_S)
    try:
        system = LiveSystem(config)
    except (ValueError, UrlError) as exc:
        print(f"mrl-sim match: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"mrl-sim match: cannot open the streams: {exc}", file=sys.stderr)
        return 1
    print(f"{args.team} on {args.simulator}, vision {config.vision}"
          + (f", referee {config.referee}" if config.referee else ""), flush=True)
    status = 0
    try:
        summary = system.run()
    except Interrupted as exc:
        summary, status = system.summary(), exc.exit_status
    print(render_live_summary(summary))
    if args.json:
        args.json.write_text(json.dumps(summary, indent=2, default=str) + "\n")
    return status


def main(argv: list[str] | None = None) -> int:
    """`mrl-sim match`: usage errors (an output path that cannot be written among them) are one
    line and exit 2 before anything starts; SIGINT or SIGTERM ends the scene early with its
    summary printed, the record and --json written and the planner stopped, exit 128 + signal."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        external = _check_simulator_settings(parser, args)
    except UsageError as exc:
        print(f"mrl-sim match: {exc}", file=sys.stderr)
        return 2
    try:
        with stop_on_signals():
            return _play_live(args) if external else _play(args)
    except Interrupted as exc:  # before the scene was built or after it ended
        print(f"mrl-sim match: stopped by {exc}", file=sys.stderr)
        return exc.exit_status


def _play(args: argparse.Namespace) -> int:
    script = None
    if args.adversarial and not args.referee_script:
        print("mrl-sim match: --adversarial needs --referee-script", file=sys.stderr)
        return 2
    try:
        if args.referee_script:
            script = load_script(args.referee_script, args.seed)
    except ScriptError as exc:
        print(f"mrl-sim match: {exc}", file=sys.stderr)
        return 2
    duration = args.duration or (SCRIPT_DURATION_MAX_S if script else DEFAULT_DURATION_S)
    config = MatchConfig(robots=args.robots, opponents=args.opponents, scheme=args.scheme,
                         profile=args.profile, loss=args.loss, seed=args.seed,
                         duration_s=duration, record=args.record, team=args.team,
                         team_key=args.team_key, referee_script=script, adversarial=args.adversarial,
                         realtime=args.realtime)
    try:
        match = Match(config)
    except ValueError as exc:
        print(f"mrl-sim match: {exc}", file=sys.stderr)
        return 2
    # Everything built so far lives as long as the scene: keep the collector's full passes off
    # it, or one of them lands in a planner round trip now and then (docs/host_ai.md). This is
    # the process's own choice, made here in its main, not inside the library.
    gc.collect()
    gc.freeze()
    view_server = None
    if args.view is not None:
        try:
            view_server = serve_match(match, *args.view)
        except OSError as exc:
            match.close()
            print(f"mrl-sim match: cannot serve the view on {args.view[0]}:{args.view[1]}: {exc}", file=sys.stderr)
            return 1
        print(f"view: {view_server.url}", flush=True)
    view = LiveTable(args.plain, PLAIN_TABLE_EVERY_S)

    def progress(scene: Match) -> None:
        title = f"{scene.config.scheme} on {scene.config.profile}, t = {scene.now_s:.1f} s simulated"
        if scene.deadlines is not None:
            title += f"; {render_late_frames(scene.deadlines.report())}"
        view.show(scene.stats.snapshot(), title, scene.now_s)

    try:
        summary = match.run(on_progress=progress)
    finally:
        view.close()
        if view_server is not None:
            view_server.close()
    print()
    print(render_markdown(summary["link"]))
    print()
    print(render_summary(summary))
    if args.json:
        args.json.write_text(json.dumps(summary, indent=2, default=str) + "\n")
    if summary["interrupted"]:
        print(f"mrl-sim match: stopped by {summary['interrupted']}", file=sys.stderr)
        return 128 + signal.Signals[summary["interrupted"]].value
    return 0


if __name__ == "__main__":
    sys.exit(main())
