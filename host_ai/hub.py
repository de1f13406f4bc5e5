"""The production path from the team's decisions to the air: the same code on a real field and in
the simulated match.

    world (tracker) -> TeamAI (roles, skills) -> RobotCommands (world frame)
      -> planner requests (one batch per frame, over the planner service's socket)
      -> velocities capped so each robot can still stop in time -> heading control
      -> body-frame commands clamped to the robots' limits -> protocol.Command frames
      -> a BoardClient over `serial_for_url` (a device, `socket://`, or the simulator's `sim://`)

`Hub.decide(world, game)` runs everything up to the frames; the game state (host_ai.game.state)
is where its constraints come from: in HALT every robot gets the firmware's emergency stop
(wheels braked at its failsafe deceleration, dribbler and kicker off) and nothing is planned;
otherwise the planner gets the state's zones as obstacles and its ball distance as the ball's
clearance for every robot but the one allowed at the ball, the top speed caps the planner and
every direct velocity, and the dribbler and kicker stay off where the state forbids them.
`Hub.send(frames)` hands them to the board (the simulated match sends them a processing latency
later, on simulated time; a live loop sends at once). `BoardEvents` is the board client's listener: every event goes to the link statistics
and each reply's feedback to the tracker, stamped by the one clock the caller gives.

It does not read vision, own a clock, or open ports: those come in through the constructor.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from host_ai.field import ROBOT_OMEGA_MAX_RAD_S, ROBOT_SPEED_MAX_M_S, Field
from host_ai.game.state import GameState, Zones
from host_ai.geometry import wrap_angle
from host_ai.planning.client import PlannerClient, PlannerError
from host_ai.roles.assignment import ACTIVE
from host_ai.roles.team import TeamAI
from host_ai.skills.command import RobotCommand
from host_ai.skills.get_ball import GetBallConfig
from host_ai.skills.motion import MotionLimits
from host_ai.world.state import WorldState
from protocol.messages import Command, Feedback


@dataclass(frozen=True)
class HubConfig:
    """How decisions become commands. Units are in the names."""

    v_max_m_s: float = 2.5  # the planner's top speed
    a_max_m_s2: float = 3.0  # the planner's acceleration
    brake_m_s2: float = 2.4  # the firmware's limiter brakes at 3 m/s^2; the AI counts on less, for margin
    # A command acts about 10 ms after its frame arrives (the wheels start 6 ms after the board
    # gets it, measured, docs/host_ai.md) and holds until the next frame's, 16.7 ms on (33 ms when
    # vision drops a frame): braking asked for later starts this much later than tracked.
    loop_latency_s: float = 0.045
    frame_period_s: float = 1.0 / 60.0  # the planner's dt: one vision frame
    heading_gain_per_s: float = 5.0  # rad/s per rad of heading error, for target-heading commands
    omega_max_rad_s: float = ROBOT_OMEGA_MAX_RAD_S
    speed_max_m_s: float = ROBOT_SPEED_MAX_M_S  # per body axis, what the robots are built for
    dribbler_on: float = 0.6  # dribbler torque when a skill asks for the dribbler
    obstacle_clearance_m: float = 0.20  # two robot radii and a margin, centre to centre
    ball_clearance_m: float = 0.30  # a robot radius, the ball's and a margin for a moving ball
    field_margin_m: float = 0.02  # starts and targets are pulled this far inside the field lines

    def planner_limits(self) -> dict[str, float]:
        return {"v_max": self.v_max_m_s, "a_max": self.a_max_m_s2}

    def get_ball_config(self) -> GetBallConfig:
        """Get Ball's estimates made with what this loop delivers: the planner's top speed, the
        braking the AI counts on, and the loop latency added to the intercept margin (its
        defaults, 3 m/s and 3 m/s^2 with no latency, suit the skill simulator and sent robots to
        meeting points they could not reach in time)."""
        default = GetBallConfig()
        limits = MotionLimits(self.v_max_m_s, self.brake_m_s2, default.limits.omega_max_rad_s,
                              default.limits.alpha_max_rad_s2)
        return GetBallConfig(limits=limits, intercept_margin_s=default.intercept_margin_s + self.loop_latency_s)


# How far into a forbidden region a robot may still brake (`Hub._keep_out`): the regions carry
# the game state's margins (0.25 m round the ball, 0.15 m round the zones), so this leaves
# most of them between the robot and the rule's line.
KEEP_OUT_GUARD_M = 0.05
WAITING_GAP_M = 0.04  # a waiting kicker's hull keeps this from the ball on its way (it waits 0.08 m off)
PLAN_LATENCIES_KEPT = 216_000  # one hour of frames at 60 Hz
RECONNECT_EVERY_FRAMES = 30  # about half a second at 60 Hz between attempts on a lost planner


class CommandSink(Protocol):
    def send_commands(self, commands: list[Command]) -> int | None: ...


class Hub:
    """Turns each world state into one set of command frames for the board."""

    def __init__(self, field: Field, team: TeamAI, planner: PlannerClient | None, board: CommandSink,
                 config: HubConfig | None = None,
                 reconnect: Callable[[], PlannerClient] | None = None) -> None:
        """`reconnect` makes a new planner client after the connection is lost (the client does
        not reconnect itself); without it, a lost planner stays lost. While there is no planner
        the robots with target points are sent zero velocity (they stop), never a stale plan."""
        self.field = field
        self.team = team
        self.planner = planner
        self.board = board
        self.config = config or HubConfig()
        self.reconnect = reconnect
        # the newest frames' planning times (bounded: a long run keeps the last hour at 60 Hz)
        self.plan_latencies_ms: deque[float] = deque(maxlen=PLAN_LATENCIES_KEPT)
        self.planner_errors = 0
        self.planner_losses = 0  # times the connection to the planner was lost
        self._frames_without_planner = 0
        self.last_paths: dict[int, list[list[float]]] = {}
        self.last_cmd_vel: dict[int, np.ndarray] = {}
        self.last_commands: dict[int, RobotCommand] = {}

    def decide(self, world: WorldState, game: GameState | None = None) -> list[Command]:
        """The team's decisions for this world state in this game state (None: running play
        without a referee), as command frames (empty without robots)."""
        if not world.ours:
            return []
        game = game or GameState()
        if game.stopped:
            self.last_commands = {}
            self.last_cmd_vel = {i: np.zeros(2) for i in world.ours}
            return [Command(robot_id=i, estop=True) for i in sorted(world.ours)]
        commands = self.team.step(world, game)
        self.last_commands = commands
        planned = self._plan(world, commands, game)
        return [self._frame(world, robot_id, command, planned.get(robot_id), game)
                for robot_id, command in commands.items()]

    def send(self, frames: list[Command]) -> int | None:
        """Hand one command set to the board; its set number, or None when the port is gone."""
        return self.board.send_commands(frames) if frames else None

    def _frame(self, world: WorldState, robot_id: int, command: RobotCommand, planned: np.ndarray | None,
               game: GameState) -> Command:
        c = self.config
        heading = world.ours[robot_id].heading_rad
        vel = command.vel_m_s if command.vel_m_s is not None else (planned if planned is not None else np.zeros(2))
        speed = float(np.hypot(*vel))
        if game.speed_max_m_s is not None and speed > game.speed_max_m_s:
            vel = vel * (game.speed_max_m_s / speed)
        touch = game.may_touch(robot_id)
        vel = self._keep_out(world, robot_id, np.asarray(vel, dtype=float), game, touch)
        self.last_cmd_vel[robot_id] = np.asarray(vel, dtype=float)
        if command.omega_rad_s is not None:
            omega = command.omega_rad_s
        elif command.target_heading_rad is not None:
            omega = c.heading_gain_per_s * wrap_angle(command.target_heading_rad - heading)
        else:
            omega = 0.0
        cos, sin = math.cos(heading), math.sin(heading)
        return Command(
            robot_id=robot_id,
            vx_m_s=_clamp(cos * vel[0] + sin * vel[1], c.speed_max_m_s),
            vy_m_s=_clamp(-sin * vel[0] + cos * vel[1], c.speed_max_m_s),
            omega_rad_s=_clamp(omega, c.omega_max_rad_s),
            # RobotCommand holds the kick within the rules' limit; the game state may forbid it
            kick_m_s=command.kick_m_s if touch and game.kick_allowed else 0.0,
            dribbler=c.dribbler_on if command.dribbler and touch else 0.0,
            kicker_arm=True,
        )

    def _keep_out(self, world: WorldState, robot_id: int, vel: np.ndarray, game: GameState, touch: bool) -> np.ndarray:
        """vel with its speed into each forbidden region (the state's zones and, for a robot
        that may not touch the ball, the ball's circle) cut to the speed from which the robot
        still stops KEEP_OUT_GUARD_M inside the region's edge, counting the loop latency; its
        speed along the edge and out of it is left alone.

        The planner keeps every path out of these regions; this holds where a path does not:
        a robot cutting the corner of a curve round the ball, a target that flips behind a
        robot at speed, a state that changes under a moving robot (STOP comes while it chases
        the ball into their defense area)."""
        c = self.config
        pos = world.ours[robot_id].pos_m
        # a rectangle's nearest side is no way out of it from deep inside (the far goal line of
        # their half): there the planner leads the robot out and only its edge is guarded
        edges = game.zones.edges(pos, robot_id, rects=False)
        if game.ball_distance_m is not None and world.ball is not None and not touch:
            ball = world.ball.pos_m
            edges += Zones().add_disc((ball[0], ball[1], game.ball_distance_m + self.field.robot_radius_m)).edges(pos)
        rounds = len(edges)  # the discs, capsules and the ball's circle come first
        edges += [(distance, normal) for distance, normal in game.zones.edges(pos, robot_id, rounds=False)
                  if distance > -KEEP_OUT_GUARD_M]
        for k, (distance, normal) in enumerate(edges):
            inward = -float(vel @ normal)
            if inward <= 0.0:
                continue
            cap = stop_speed(distance + KEEP_OUT_GUARD_M, c.brake_m_s2, c.loop_latency_s)
            if inward <= cap:
                continue
            speed = float(np.hypot(*vel))
            vel = vel + (inward - cap) * normal
            if distance < 0.0 and k < rounds:
                # inside a disc or capsule a path straight through it (the planner's escape from
                # a start inside) would hold the robot still: the speed it may not spend going
                # in takes it round instead, the way it already turns, never faster than asked
                side = np.array([-normal[1], normal[0]])
                along = float(vel @ side)
                side = side if along >= 0.0 else -side
                room = math.sqrt(max(0.0, speed * speed - cap * cap)) - abs(along)
                vel = vel + max(0.0, room) * side
        return vel

    def _plan(self, world: WorldState, commands: dict[int, RobotCommand], game: GameState) -> dict[int, np.ndarray]:
        """World-frame velocities from the planner service for every target-point command."""
        c = self.config
        wanted = {i: cmd for i, cmd in commands.items() if cmd.target_pos_m is not None}
        if not wanted:
            return {}
        bodies = [(("o", i), s.pos_m) for i, s in world.ours.items()]
        bodies += [(("t", i), s.pos_m) for i, s in world.theirs.items()]
        index = {key: k for k, (key, _) in enumerate(bodies)}
        obstacles = [{"x": float(p[0]), "y": float(p[1]), "r": c.obstacle_clearance_m} for _, p in bodies]
        if world.ball is not None:  # only the Active robot may touch it (teammates ran through it)
            index[("ball",)] = len(obstacles)
            clearance = c.ball_clearance_m
            if game.ball_distance_m is not None:  # the rule's distance from the hull, and the radius
                clearance = max(clearance, game.ball_distance_m + self.field.robot_radius_m)
            obstacles.append({"x": float(world.ball.pos_m[0]), "y": float(world.ball.pos_m[1]), "r": clearance})
        zones = game.zones
        discs = zones.planner_discs()
        for k, ((x, y, r), _) in enumerate(discs):
            index[("disc", k)] = len(obstacles)
            obstacles.append({"x": x, "y": y, "r": r})
        if game.touch_allowed:
            at_ball = {i for i, role in self.team.roles.items() if role.name == ACTIVE}
        else:
            at_ball = {game.ball_robot} if game.ball_robot is not None else set()
        waiting = (world.ball is not None and game.ball_robot is not None and not game.kick_allowed
                   and game.placement_target_m is None)
        if waiting:  # a kicker waiting for the start goes round the ball to its back, not through it
            index[("ball_near",)] = len(obstacles)
            obstacles.append({"x": float(world.ball.pos_m[0]), "y": float(world.ball.pos_m[1]),
                              "r": self.field.robot_radius_m + self.field.ball_radius_m + WAITING_GAP_M})
        half = np.array([self.field.half_length_m - c.field_margin_m, self.field.half_width_m - c.field_margin_m])
        request = []
        for robot_id, command in wanted.items():
            state = world.ours[robot_id]
            ball_ignored = robot_id in at_ball and ("ball",) in index
            exempt_discs = [index[("disc", k)] for k, (_, ex) in enumerate(discs) if robot_id in ex]
            if waiting and robot_id != game.ball_robot:
                exempt_discs.append(index[("ball_near",)])
            request.append({
                "id": robot_id,
                "pos": [float(v) for v in np.clip(state.pos_m, -half, half)],
                # the paper's v_last is the previous command, not the (lagging) measured velocity
                "vel": [float(v) for v in self.last_cmd_vel.get(robot_id, state.vel_m_s)],
                "target": [float(v) for v in np.clip(command.target_pos_m, -half, half)],
                "ignore": [index[("o", robot_id)]] + ([index[("ball",)]] if ball_ignored else []) + exempt_discs,
                "allow_defense_area": robot_id == self.team.goalie_id,
                "ignore_zones": [k for k, ex in enumerate(zones.rect_exempt) if robot_id in ex],
            })
        rects = [dict(zip(("xmin", "ymin", "xmax", "ymax"), rect, strict=True)) for rect in zones.rects]
        started = time.perf_counter()
        limits = c.planner_limits()
        if game.speed_max_m_s is not None:
            limits["v_max"] = max(0.1, min(limits["v_max"], game.speed_max_m_s))
        if self.planner is None and not self._reconnect():
            self.planner_errors += len(request)
            return {}
        try:
            replies = self.planner.plan_batch(self.field, obstacles, request, limits, c.frame_period_s, rects)
        except PlannerError:
            replies = []  # one robot's bad request fails the batch: plan the others one by one
            for robot in request:
                try:
                    replies += self.planner.plan_batch(self.field, obstacles, [robot], limits, c.frame_period_s, rects)
                except PlannerError:
                    self.planner_errors += 1
        except OSError:  # ConnectionError included: the service died or the socket broke
            self._lose_planner()
            self.planner_errors += len(request)
            return {}
        plans: dict[int, np.ndarray] = {}
        positions = {robot["id"]: robot["pos"] for robot in request}
        for plan in replies:
            robot_id = plan["id"]
            cmd = np.array(plan["cmd_vel"], dtype=float)
            to_go = distance_to_go_m(plan["path"], positions[robot_id])
            plans[robot_id] = stoppable(cmd, to_go, c.brake_m_s2, c.loop_latency_s)
            self.last_paths[robot_id] = plan["path"]
        self.plan_latencies_ms.append((time.perf_counter() - started) * 1e3)
        return plans

    def _lose_planner(self) -> None:
        self.planner_losses += 1
        planner, self.planner = self.planner, None
        self._frames_without_planner = 0
        close = getattr(planner, "close", None)
        if close is not None:
            try:
                close()
            except OSError:
                pass

    def _reconnect(self) -> bool:
        """Try a new planner client every RECONNECT_EVERY_FRAMES frames; True once there is one."""
        if self.reconnect is None:
            return False
        self._frames_without_planner += 1
        if self._frames_without_planner % RECONNECT_EVERY_FRAMES != 1:
            return False
        try:
            self.planner = self.reconnect()
        except OSError:
            return False
        return True


class BoardEvents:
    """The board client's listener: events to the link statistics, feedback to the tracker,
    stamped with `now_s()` (the simulator's clock in simulation, the PC's on a field)."""

    def __init__(self, stats: Any, tracker: Any, now_s: Callable[[], float]) -> None:
        self.stats = stats
        self.tracker = tracker
        self.now_s = now_s

    def on_sent(self, robot_id: int, seq: int, t: int) -> None:
        self.stats.on_sent(robot_id, seq, t)

    def on_reply(self, robot_id: int, seq: int, latency_us: int, feedback: Feedback) -> None:
        self.stats.on_reply(robot_id, seq, latency_us, feedback)
        self.tracker.update_feedback(feedback, self.now_s())

    def on_lost(self, robot_id: int, seq: int, cause: str) -> None:
        self.stats.on_lost(robot_id, seq, cause)

    def on_cycle(self, t: int, polled: int) -> None:
        self.stats.on_cycle(t, polled)

    def on_reset(self) -> None:
        self.stats.on_reset()


def distance_to_go_m(path: list[list[float]], start_m: list[float]) -> float:
    """What a robot at start_m must be able to stop within: the straight line to the end of the
    planner's path, not the path's length (0 for an empty path).

    The path is planned afresh every frame, and teammates crossing it make it jump (seed 1: a
    3.2 m detour one frame, 1.8 m the next, the 1.1 m straight line soon after); a speed that
    only stops within this frame's detour overran Get Ball's meeting point by 0.2 m into the
    rolling ball. Within the straight line it stops whichever way the path goes next; a robot
    that really goes round something is a little slower near its end.
    """
    if not path:
        return 0.0
    return float(np.hypot(*(np.asarray(path[-1], dtype=float) - np.asarray(start_m, dtype=float))))


def stoppable(vel_m_s: np.ndarray, to_go_m: float, brake_m_s2: float, latency_s: float) -> np.ndarray:
    """vel_m_s capped to the speed from which the robot still stops within to_go_m, counting the
    distance it covers during the loop latency before braking starts (v t + v^2 / 2a = d).

    The planner's own phase decision assumes each command acts at once; through vision, radio
    and the firmware's ramp it acts tens of ms later, and robots arrived at their targets at
    full speed (Get Ball ran through its meeting point, positional robots circled their spots).
    """
    cap = stop_speed(to_go_m, brake_m_s2, latency_s)
    speed = float(np.hypot(*vel_m_s))
    return vel_m_s * (cap / speed) if speed > cap else vel_m_s


def stop_speed(to_go_m: float, brake_m_s2: float, latency_s: float) -> float:
    """The speed from which a robot braking at brake_m_s2 after latency_s stops within to_go_m
    (v t + v^2 / 2a = d; 0 for no room)."""
    a, t = brake_m_s2, latency_s
    # max(0, .): at to_go = 0 rounding can leave the root a hair below a t
    return max(0.0, -a * t + math.sqrt((a * t) ** 2 + 2.0 * a * max(0.0, to_go_m)))


def _clamp(value: float, limit: float) -> float:
    return max(-limit, min(limit, float(value)))
