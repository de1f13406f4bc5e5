"""The simulated field without an AI: what the simulated match plays against and what the SSL
simulation-protocol server (sim.ssl_server) serves.

    per team: a wireless board (the portable scheduler, on its own radio channel) and its robots
      (each robot's portable firmware on its plant, SimRobot at 1 kHz), all on one sim_radio air
    field physics (sim.physics.SkillSim at 120 Hz): the ball, contacts, the dribbler capture
      rule, kicks; the firmware robots mirrored into it every frame, plus point-mass robots that
      only the physics moves (the match's opponents)

The air, the robots, the boards and the physics run on one discrete-event clock (the Simulator
the caller gives); nothing here paces to the wall clock or knows a protocol. A command for a
team's robot goes into its board's CommandTable, as the board's pc_link puts one there.

The physics keys robots by `(ours, robot_id)`; here `ours` stands for yellow (the match's team),
so a blue robot is `(False, robot_id)`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from basestation.board.scheduler import CommandTable, make_scheduler
from basestation.profiles import Profile
from basestation.timing import scheduler_config
from host_ai.field import Field
from host_ai.skills.command import RobotCommand
from protocol.addresses import DEFAULT_CHANNEL, DEFAULT_TEAM_KEY
from sim.board import radios_ready_us, robot_radio_config
from sim.physics import SkillSim
from sim.robot import SimRobot
from sim_radio import Simulator

PHYSICS_PERIOD_US = 8333  # 120 Hz: ball, opponents and contacts; the firmware robots' own physics runs at 1 kHz
COLORS = ("yellow", "blue")
TEAM_CHANNELS = {"yellow": DEFAULT_CHANNEL, "blue": DEFAULT_CHANNEL - 20}
"""Each team's board on its own channel (2500 and 2480 MHz), as two teams' radios at a venue."""
TEAM_KEYS = {"yellow": DEFAULT_TEAM_KEY, "blue": DEFAULT_TEAM_KEY + 1}
"""And each team's own address plan (protocol.addresses), as two teams that both run this stack."""


DRIBBLER_SPINNING_RAD_S = 50.0  # the plant's dribbler roller turning this fast holds a ball


def physics_key(color: str) -> bool:
    """The physics' `ours` flag for a team colour (yellow is True)."""
    if color not in COLORS:
        raise ValueError(f"team colour must be yellow or blue, not {color!r}")
    return color == "yellow"


@dataclass(frozen=True)
class KickEvent:
    color: str
    robot_id: int
    speed_m_s: float
    pos_m: tuple[float, float]
    vel_m_s: tuple[float, float]


class SimTeam:
    """One team's board and its firmware robots on the air."""

    def __init__(self, sim: Simulator, color: str, starts: dict[int, tuple[float, float, float]], scheme: str,
                 profile: Profile, listener: Any, board_name: str, node_prefix: str, channel: int,
                 team_key: int) -> None:
        self.color = color
        self.ids = list(starts)
        self.sim = sim
        self.scheme = scheme
        self.profile = profile
        self.channel = channel
        self.team_key = team_key
        self.board = sim.add_node(board_name)
        self.robots: dict[int, SimRobot] = {}
        self.nodes: dict[int, Any] = {}
        self.ticking: dict[int, Any] = {}
        for robot_id, (x, y, heading) in starts.items():
            node = self.nodes[robot_id] = sim.add_node(f"{node_prefix}robot{robot_id}")
            config = robot_radio_config(scheme, profile)
            config.channel = channel
            config.team_key = team_key
            robot = SimRobot(robot_id, node.radio, node.clock, node.timer, config)
            robot.set_pose(x, y, heading)
            robot.start()
            self.ticking[robot_id] = robot.schedule_on(sim)
            self.robots[robot_id] = robot
        self._new_board(listener)
        self.kicks_seen = {robot_id: 0 for robot_id in self.ids}

    def _new_board(self, listener: Any) -> None:
        """The board's image as it boots: an empty CommandTable and a scheduler on its radio."""
        board = self.board
        self.table = CommandTable(self.ids)
        self.scheduler = make_scheduler(self.scheme, board.radio, board.clock, board.timer, self.table, listener,
                                        scheduler_config(self.scheme, self.profile, channel=self.channel,
                                                         team_key=self.team_key))

    def set_powered(self, robot_id: int, on: bool) -> None:
        """Switch a robot off (its radio silent, its firmware stopped, its body left where it is)
        or on (the chip and the firmware boot afresh on the same hardware and plant, in failsafe
        until a command comes)."""
        node, robot = self.nodes[robot_id], self.robots[robot_id]
        if bool(on) == node.powered:
            return
        node.powered = on
        if on:
            robot.reboot(node.radio)
            self.ticking[robot_id] = robot.schedule_on(self.sim)
        else:
            self.ticking[robot_id].cancel()

    def power_board(self, on: bool, listener: Any = None) -> None:
        """Switch the board off (its chip and scheduler stop: what its table held is gone) or on:
        its image boots with an empty table and a fresh scheduler reporting to `listener`, which
        starts once the radios are ready (sim.board.radios_ready_us)."""
        if bool(on) == self.board.powered:
            return
        self.board.powered = on
        if on:
            self._new_board(listener)
            scheduler = self.scheduler
            self.sim.schedule_at(self.sim.now_us + radios_ready_us(self.profile), scheduler.start)


class SimWorld:
    """The field, its teams of firmware robots and its physics on one simulator. `on_capture(color,
    robot_id)` is called when a firmware robot takes the ball into its dribbler, `on_kick(event)`
    when a kick leaves the dribbler with the ball."""

    def __init__(self, sim: Simulator, field: Field, profile: Profile, scheme: str) -> None:
        self.sim = sim
        self.field = field
        self.profile = profile
        self.scheme = scheme
        self.teams: dict[str, SimTeam] = {}
        # the field's physics reads the simulator's clock and steps exactly one physics period
        self.physics = SkillSim(field, frame_dt_s=PHYSICS_PERIOD_US / 1e6, substeps=2, clock=sim)
        self.on_capture: Callable[[str, int], None] | None = None
        self.on_kick: Callable[[KickEvent], None] | None = None
        self.started = False

    def add_team(self, color: str, starts: dict[int, tuple[float, float, float]], listener: Any,
                 board_name: str | None = None, node_prefix: str | None = None,
                 channel: int | None = None, team_key: int | None = None) -> SimTeam:
        """A board and firmware robots for `color`, placed at `starts` (id -> x, y, heading);
        the board's scheduler reports to `listener` (a LinkStats, the serial uplink, ...). The
        air's nodes are `board-COLOR` and `COLOR-robotN` unless named otherwise; the channel and
        team key are the colour's (TEAM_CHANNELS, TEAM_KEYS) unless given."""
        if color in self.teams:
            raise ValueError(f"the {color} team is already on the field")
        key = physics_key(color)
        team = SimTeam(self.sim, color, starts, self.scheme, self.profile, listener,
                       board_name or f"board-{color}", f"{color}-" if node_prefix is None else node_prefix,
                       TEAM_CHANNELS[color] if channel is None else channel,
                       TEAM_KEYS[color] if team_key is None else team_key)
        self.teams[color] = team
        for robot_id, robot in team.robots.items():
            x, y, heading = robot.pose
            self.physics.add_robot(robot_id, np.array([x, y]), heading, ours=key)
        return team

    def add_body(self, color: str, robot_id: int, x_m: float, y_m: float, heading_rad: float) -> None:
        """A robot that only the physics moves (by `physics.command`), no firmware, no radio."""
        self.physics.add_robot(robot_id, np.array([x_m, y_m]), heading_rad, ours=physics_key(color))

    def start(self) -> None:
        """Robots booted and listening, then the boards' schedulers and the physics frame."""
        if self.started:
            return
        self.started = True
        self.sim.run_for(radios_ready_us(self.profile))
        for team in self.teams.values():
            team.scheduler.start()
        self.sim.every(PHYSICS_PERIOD_US, self.frame)

    # ----- one physics frame -----
    steer: Callable[[], None] | None = None
    """Called in each frame just before the physics steps (the match moves its opponents there)."""
    after_frame: Callable[[], None] | None = None
    """Called at the end of each frame (the match judges goals there)."""

    def frame(self) -> None:
        physics = self.physics
        for team in self.teams.values():
            key = physics_key(team.color)
            for robot_id, robot in team.robots.items():
                mirror = physics.robots[(key, robot_id)]
                x, y, heading = robot.pose
                vx, vy, omega = robot.velocity
                mirror.pos_m = np.array([x, y])
                mirror.heading_rad = heading
                mirror.vel_m_s = np.array([vx, vy])
                mirror.omega_rad_s = omega
                mirror.command = RobotCommand(vel_m_s=mirror.vel_m_s, omega_rad_s=omega,
                                              dribbler=abs(robot.plant.dribbler.speed_rad_s) > DRIBBLER_SPINNING_RAD_S)
                self._launch_kicks(team, robot_id, robot)
        if self.steer is not None:
            self.steer()
        physics.step()
        for team in self.teams.values():
            key = physics_key(team.color)
            for robot_id, robot in team.robots.items():
                holds = physics.holds_ball(robot_id, ours=key)
                if holds and not robot.has_ball:
                    robot.put_ball()
                    if self.on_capture is not None:
                        self.on_capture(team.color, robot_id)
                elif robot.has_ball and not holds:
                    robot.take_ball()
        if self.after_frame is not None:
            self.after_frame()

    def _launch_kicks(self, team: SimTeam, robot_id: int, robot: SimRobot) -> None:
        kicks = robot.plant.kicks
        key = physics_key(team.color)
        while team.kicks_seen[robot_id] < len(kicks):
            kick = kicks[team.kicks_seen[robot_id]]
            team.kicks_seen[robot_id] += 1
            ball = self.physics.ball
            if kick.ball_speed_m_s <= 0.0 or ball.held_by != (key, robot_id):
                continue
            mirror = self.physics.robots[(key, robot_id)]
            direction = np.array([math.cos(mirror.heading_rad), math.sin(mirror.heading_rad)])
            ball.vel_m_s = mirror.vel_m_s + kick.ball_speed_m_s * direction
            ball.switch_speed_m_s = self.physics.ball_model.switch_speed_m_s(float(np.hypot(*ball.vel_m_s)))
            ball.held_by = None
            ball.no_capture_until_s = self.physics.t_s + self.physics.capture.kick_cooldown_s
            robot.take_ball()
            if self.on_kick is not None:
                self.on_kick(KickEvent(team.color, robot_id, kick.ball_speed_m_s,
                                       (float(ball.pos_m[0]), float(ball.pos_m[1])),
                                       (float(ball.vel_m_s[0]), float(ball.vel_m_s[1]))))

    # ----- what a camera or a protocol reads, and teleports -----
    def robots_of(self, color: str) -> dict[int, tuple[np.ndarray, float]]:
        """Every robot of a team on the field (firmware or body): id -> (position, heading)."""
        key = physics_key(color)
        return {i: (r.pos_m.copy(), r.heading_rad) for (ours, i), r in self.physics.robots.items() if ours == key}

    def holds_ball(self, color: str, robot_id: int) -> bool:
        return self.physics.holds_ball(robot_id, ours=physics_key(color))

    def place_ball(self, pos_m: tuple[float, float], vel_m_s: tuple[float, float] = (0.0, 0.0)) -> None:
        """The ball put down at pos_m with vel_m_s (a moving ball slides first, like a kicked one)."""
        for team in self.teams.values():
            for robot in team.robots.values():
                robot.take_ball()
        self.physics.set_ball(np.array(pos_m, dtype=float), np.array(vel_m_s, dtype=float))

    def place_robot(self, color: str, robot_id: int, x_m: float, y_m: float, heading_rad: float) -> None:
        """A robot of the field put at (x, y, heading), standing still."""
        key = physics_key(color)
        body = self.physics.robots[(key, robot_id)]
        team = self.teams.get(color)
        if team is not None and robot_id in team.robots:
            team.robots[robot_id].plant.set_pose(x_m, y_m, heading_rad)
        body.pos_m = np.array([x_m, y_m])
        body.heading_rad = heading_rad
        body.vel_m_s = np.zeros(2)
        body.omega_rad_s = 0.0
        if self.physics.ball.held_by == (key, robot_id):
            self.physics.ball.held_by = None


def aims_at_goal(field: Field, pos_m: tuple[float, float], vel_m_s: tuple[float, float], positive_x: bool) -> bool:
    """The ball's straight line reaches the goal line at +x (or -x) between the posts."""
    sign = 1.0 if positive_x else -1.0
    vx = sign * vel_m_s[0]
    if vx <= 0.0:
        return False
    y = pos_m[1] + vel_m_s[1] * (field.half_length_m - sign * pos_m[0]) / vx
    return abs(float(y)) < field.goal_width_m / 2.0
