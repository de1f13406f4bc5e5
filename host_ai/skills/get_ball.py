"""The Get Ball skill (MRL 2020, 2.2.2): take control of a still or moving ball with the robot
facing a given target, so that the next action (shot, pass, dribble) can follow at once.

Per frame it classifies the ball (eq. 11): Outgoing (moving away from the robot, or still) or
Incoming. Outgoing and far or not behind the ball: OutgoingOpenLoop (Algorithm 1), a go-to-point
target that leads round the ball towards its back. Outgoing, near and behind: OutgoingClosedLoop
(Algorithm 2), PID velocity commands in the frame of the ball-to-target line, with "side" and
"back" gains. Incoming: the earliest point of the ball's predicted path (two-phase model) that
the robot reaches before the ball, inside the field, or else the nearest point that cuts the
ball's line; close to the ball the robot gives way along the line to soften the reception. Once
the ball is in the dribbler the robot turns on the spot to the target.

Where the paper's pseudocode is ambiguous we say so in the code and in docs/host_ai_skills.md.
It plans no path around other robots (the planner does), and it never kicks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from host_ai.field import Field, RobotShape
from host_ai.geometry import Vec, angle_between, angle_of, norm, perp, unit, wrap_angle
from host_ai.skills.command import RobotCommand
from host_ai.skills.motion import MotionLimits, approach_speed, omega_toward, time_to_reach
from host_ai.world.ball_model import BallModel
from host_ai.world.state import BallState, RobotState, WorldState


def is_outgoing(robot_pos_m: Vec, ball_pos_m: Vec, ball_vel_m_s: Vec, still_speed_m_s: float = 0.0) -> bool:
    """Eq. 11: the ball moves away from the robot ((robot - ball) . v_ball < 0). A ball slower
    than still_speed_m_s counts as outgoing too: the paper handles a still ball with the
    Outgoing "side" case.
    """
    if norm(ball_vel_m_s) <= still_speed_m_s:
        return True
    return float(np.dot(robot_pos_m - ball_pos_m, ball_vel_m_s)) < 0.0


@dataclass(frozen=True)
class ClosedLoopGains:
    """Algorithm 2's constants for one variant (they should be tuned per carpet)."""

    kp_lateral_1_s: float = 5.0
    kd_lateral: float = 0.2
    kx_lead_s: float = 0.1
    """KxConstant: lateral lead, seconds of the ball's sideways speed."""
    kp_along_1_s: float = 20.0
    """Along-line gain; the braking curve and closing_speed_max_m_s bound it."""
    ky_lead_s: float = 0.15
    """KyVyConstant: along-line lead, seconds of the ball's forward speed, when aligned."""
    gate_width_m2: float = 0.004
    """KxVyConstant: exp(-dx^2 / this) lets the robot close in only once laterally aligned."""
    epsilon_m: float = 0.02
    heading_gate_rad: float = 0.15
    heading_epsilon_rad: float = 0.05
    heading_slack_rad_per_m: float = 2.0
    """exp(-(max(|heading error| - epsilon - slack x gap, 0) / gate)^2) lets the robot close the
    last of the gap only once its dribbler faces along the line too (0.4 rad off puts the ball
    beside a 0.035 m dribbler); further out it may close in while it still turns."""
    closing_speed_max_m_s: float = 1.2
    """Fastest approach towards the ball relative to it (the dribbler must be able to catch)."""


@dataclass(frozen=True)
class GetBallConfig:
    limits: MotionLimits = field(default_factory=MotionLimits)
    shape: RobotShape = field(default_factory=RobotShape)
    ball_radius_m: float = Field.ball_radius_m
    ball_model: BallModel = field(default_factory=BallModel)
    still_speed_m_s: float = 0.1
    near_m: float = 0.5
    """Closed loop below this robot-ball distance (and behind)..."""
    near_exit_m: float = 0.8
    """...and back to open loop above this one (hysteresis)."""
    behind_angle_rad: float = math.radians(30.0)
    behind_exit_angle_rad: float = math.radians(55.0)
    segment_k: float = 0.8
    rear_segment_m: float = 0.35
    extend_coef_s: float = 0.3
    behind_clearance_m: float = 0.2
    """Open loop aims this far behind the ball's back edge when the robot is already behind."""
    back_variant_angle_rad: float = math.radians(60.0)
    """OutgoingBack when the ball moves more than this off the robot-to-target direction."""
    side: ClosedLoopGains = field(default_factory=ClosedLoopGains)
    back: ClosedLoopGains = field(
        default_factory=lambda: ClosedLoopGains(kx_lead_s=0.25, kp_along_1_s=10.0, closing_speed_max_m_s=0.9)
    )
    intercept_margin_s: float = 0.15
    intercept_horizon_s: float = 6.0
    intercept_step_s: float = 1.0 / 60.0
    receive_range_s: float = 0.5
    """Incoming: within this time to contact the robot aligns on the ball line and gives way."""
    receive_speed_m_s: float = 1.0
    """Incoming: the relative speed at contact the robot gives way down to."""
    receive_kp_1_s: float = 6.0
    hold_omega_max_rad_s: float = 4.5
    """Turning with the ball in the dribbler no faster than this (the dribbler must keep it)."""
    dribbler_margin_m: float = 0.015
    head_on_speed_max_m_s: float = 0.5
    """Only balls slower than this may be taken head-on and turned with."""
    head_on_gain_s: float = 0.1
    detour_s_per_rad: float = 0.35
    closing_time_s: float = 0.3
    memory_timeout_s: float = 0.25
    """A robot not stepped for this long starts afresh (no stale mode, side or PID state)."""
    push_in_m: float = 0.02
    """Closed loop aims this far into the ball so that contact happens at a finite speed."""


@dataclass
class _Pid:
    kp: float
    kd: float
    previous: float | None = None

    def __call__(self, error: float, dt_s: float) -> float:
        derivative = 0.0 if self.previous is None or dt_s <= 0.0 else (error - self.previous) / dt_s
        self.previous = error
        return self.kp * error + self.kd * derivative


@dataclass
class _RobotMemory:
    mode: str = ""
    t_s: float = -math.inf
    side_sign: float = 1.0
    head_on: bool = False
    lateral: _Pid | None = None


@dataclass(frozen=True)
class Intercept:
    """Where an incoming ball is met: the ball point, where the robot's centre stands, when."""

    ball_point_m: Vec
    robot_point_m: Vec
    t_s: float
    cuts_line_only: bool
    """True when no point is reached in time inside the field: the robot only cuts the line."""


class GetBall:
    def __init__(self, config: GetBallConfig | None = None) -> None:
        self.config = config or GetBallConfig()
        self._memory: dict[int, _RobotMemory] = {}
        self.last_mode: dict[int, str] = {}

    @property
    def _offset_m(self) -> float:
        return self.config.shape.held_ball_offset_m(self.config.ball_radius_m)

    def step(self, world: WorldState, robot_id: int, target_point_m: Vec) -> RobotCommand:
        """The command for robot_id this frame, to get the ball facing target_point_m."""
        robot = world.robot(robot_id)
        ball = world.ball
        memory = self._memory.get(robot_id)
        if memory is None or not 0.0 <= world.t_s - memory.t_s <= self.config.memory_timeout_s:
            memory = self._memory[robot_id] = _RobotMemory()
        target = np.asarray(target_point_m, dtype=float)
        if ball is None:
            return self._set_mode(memory, robot_id, "no_ball", world.t_s, RobotCommand(vel_m_s=np.zeros(2)))
        if robot.has_ball or self.in_dribbler(robot, ball):
            return self._set_mode(memory, robot_id, "hold", world.t_s, self.hold_command(robot, target, ball))
        target = self.approach_target(world, robot, ball, target, memory)
        if not is_outgoing(robot.pos_m, ball.pos_m, ball.vel_m_s, self.config.still_speed_m_s):
            mode, command = self.incoming_command(world, robot, ball, memory.mode == "receive")
            return self._set_mode(memory, robot_id, mode, world.t_s, command)
        if self._near_and_behind(memory, robot, ball, target):
            variant = self.closed_loop_variant(robot, ball, target)
            mode = "closed_" + variant
            dt = world.t_s - memory.t_s
            if memory.mode != mode or memory.lateral is None:
                gains = self.config.side if variant == "side" else self.config.back
                memory.lateral = _Pid(gains.kp_lateral_1_s, gains.kd_lateral)
                dt = 0.0
            command = self.closed_loop_command(robot, ball, target, variant, memory.lateral, dt)
            return self._set_mode(memory, robot_id, mode, world.t_s, command)
        point = self.open_loop_point(robot, ball, target, memory)
        command = RobotCommand(target_pos_m=world.field.clamp(point, -world.field.boundary_m + 0.1),
                               target_heading_rad=angle_of(target - ball.pos_m))
        return self._set_mode(memory, robot_id, "open", world.t_s, command)

    def _set_mode(self, memory: _RobotMemory, robot_id: int, mode: str, t_s: float, command: RobotCommand):
        memory.mode = mode
        memory.t_s = t_s
        self.last_mode[robot_id] = mode
        return command

    def approach_target(
        self, world: WorldState, robot: RobotState, ball: BallState, target_m: Vec, memory: _RobotMemory | None = None
    ) -> Vec:
        """The target that sets the approach line. Usually target_m itself; the robot takes the
        ball head-on from where it is (and turns to target_m once it holds it) when the ball's
        back is beyond the wall, or when the ball is slow and grabbing and turning is estimated
        faster than going round it (an addition to the paper, which always goes behind)."""
        c = self.config
        back = ball.pos_m - unit(target_m - ball.pos_m) * (self._offset_m + c.shape.radius_m)
        head_on = ball.pos_m + unit(ball.pos_m - robot.pos_m)
        if not world.field.contains(back, -(world.field.boundary_m - c.shape.radius_m)):
            return head_on
        if ball.speed_m_s > c.head_on_speed_max_m_s:
            if memory is not None:
                memory.head_on = False
            return target_m
        if memory is not None and memory.head_on:
            return head_on
        if self.head_on_time_s(robot, ball, target_m) < self.behind_time_s(robot, ball, target_m) - c.head_on_gain_s:
            if memory is not None:
                memory.head_on = True
            return head_on
        return target_m

    def head_on_time_s(self, robot: RobotState, ball: BallState, target_m: Vec) -> float:
        """Estimate: drive straight to the ball's near side, then turn with it to the target."""
        c = self.config
        u = unit(ball.pos_m - robot.pos_m)
        reach = float(time_to_reach(robot.pos_m, robot.vel_m_s, ball.pos_m - u * self._offset_m, c.limits))
        turn = abs(wrap_angle(angle_of(target_m - ball.pos_m) - angle_of(u)))
        return reach + turn / c.hold_omega_max_rad_s + c.hold_omega_max_rad_s / (c.limits.alpha_max_rad_s2 / 3.0)

    def behind_time_s(self, robot: RobotState, ball: BallState, target_m: Vec) -> float:
        """Estimate: drive to the ball's back (round it if need be), then close in."""
        c = self.config
        shot = unit(target_m - ball.pos_m)
        back = ball.pos_m - shot * (self._offset_m + c.behind_clearance_m)
        reach = float(time_to_reach(robot.pos_m, robot.vel_m_s, back, c.limits))
        off = angle_between(ball.pos_m - robot.pos_m, shot)
        return reach + off * c.detour_s_per_rad + c.closing_time_s

    def in_dribbler(self, robot: RobotState, ball: BallState) -> bool:
        """Geometric test: the ball touches the robot's front within the dribbler's width."""
        shape, c = self.config.shape, self.config
        heading = np.array([math.cos(robot.heading_rad), math.sin(robot.heading_rad)])
        rel = ball.pos_m - robot.pos_m
        forward = float(rel @ heading)
        sideways = abs(float(rel @ perp(heading)))
        return (
            abs(forward - self._offset_m) <= c.dribbler_margin_m
            and sideways <= shape.dribbler_half_width_m
            and norm(ball.vel_m_s - robot.vel_m_s) < 0.5
        )

    def hold_command(self, robot: RobotState, target_m: Vec, ball: BallState) -> RobotCommand:
        """Ball at the dribbler: turn on the spot to face the target, gently. Until the robot
        reports the ball held it closes the last gap to the ball, facing the ball: the ball only
        sits at the front by geometry then, and turning to the target at the hold rate swept it
        off the dribbler (the default scene lost it so three times)."""
        limits = self.config.limits
        velocity = np.zeros(2)
        facing = angle_of(target_m - robot.pos_m)
        if not robot.has_ball:
            heading = np.array([math.cos(robot.heading_rad), math.sin(robot.heading_rad)])
            gap = ball.pos_m - (robot.pos_m + heading * (self._offset_m - self.config.push_in_m))
            velocity = ball.vel_m_s + unit(gap) * approach_speed(norm(gap), 0.5, limits.a_max_m_s2, 10.0)
            facing = angle_of(ball.pos_m - robot.pos_m)
        hold_limits = MotionLimits(
            limits.v_max_m_s, limits.a_max_m_s2, self.config.hold_omega_max_rad_s, limits.alpha_max_rad_s2 / 3.0
        )
        omega = omega_toward(robot.heading_rad, facing, hold_limits)
        return RobotCommand(vel_m_s=velocity, omega_rad_s=omega, dribbler=True)

    def is_behind(self, robot_pos_m: Vec, ball_pos_m: Vec, target_m: Vec, angle_rad: float) -> bool:
        """The robot lies within angle_rad of the line from the target through the ball, beyond it."""
        return angle_between(ball_pos_m - robot_pos_m, target_m - ball_pos_m) <= angle_rad

    def _near_and_behind(self, memory: _RobotMemory, robot: RobotState, ball: BallState, target: Vec) -> bool:
        c = self.config
        was_closed = memory.mode.startswith("closed")
        near = norm(ball.pos_m - robot.pos_m) <= (c.near_exit_m if was_closed else c.near_m)
        angle = c.behind_exit_angle_rad if was_closed else c.behind_angle_rad
        return near and self.is_behind(robot.pos_m, ball.pos_m, target, angle)

    def closed_loop_variant(self, robot: RobotState, ball: BallState, target_m: Vec) -> str:
        """'side' for a still ball or one moving roughly along robot-to-target, else 'back'."""
        if ball.speed_m_s <= self.config.still_speed_m_s:
            return "side"
        off = angle_between(target_m - robot.pos_m, ball.vel_m_s)
        return "side" if off <= self.config.back_variant_angle_rad else "back"

    def predicted_ball(self, robot: RobotState, ball: BallState) -> tuple[Vec, float]:
        """Where the ball will be when the robot could get there (two fixed-point rounds)."""
        t = 0.0
        point = ball.pos_m
        for _ in range(2):
            t = min(float(time_to_reach(robot.pos_m, robot.vel_m_s, point, self.config.limits)), 3.0)
            point, _ = ball.predict(t, self.config.ball_model)
        return point, t

    def open_loop_point(self, robot: RobotState, ball: BallState, target_m: Vec, memory: _RobotMemory | None = None) -> Vec:
        """Algorithm 1 (OutgoingOpenLoop) on the ball predicted to the robot's arrival.

        The pseudocode's base point `robot + k * (robot - ball)` would lead away from the ball,
        and its two candidates are always equally far from the ball; we read the base as
        robot + k * (ball - robot) (a point k of the way to the ball) and pick the candidate
        nearer the ball's back, which is what the detour is for. A robot already behind the
        ball needs no detour and goes straight for the back of it.
        """
        c = self.config
        ball_future, _ = self.predicted_ball(robot, ball)
        shot = unit(target_m - ball_future)
        back_point = ball_future - shot * (self._offset_m + c.behind_clearance_m)
        if self.is_behind(robot.pos_m, ball_future, target_m, c.behind_angle_rad):
            return back_point
        robot_to_ball = ball_future - robot.pos_m
        segment = c.segment_k * robot_to_ball
        rear = unit(segment) * c.rear_segment_m
        base = robot.pos_m + segment
        p1 = base + perp(rear)
        p2 = base - perp(rear)
        d1, d2 = norm(p1 - back_point), norm(p2 - back_point)
        if memory is not None and abs(d1 - d2) < 0.05:
            midpoint = p1 if memory.side_sign > 0 else p2
        else:
            midpoint = p1 if d1 <= d2 else p2
        if memory is not None:
            memory.side_sign = 1.0 if midpoint is p1 else -1.0
        step = unit(midpoint - robot.pos_m) * (norm(robot_to_ball) + c.extend_coef_s * ball.speed_m_s)
        return robot.pos_m + step

    def closed_loop_command(
        self, robot: RobotState, ball: BallState, target_m: Vec, variant: str, lateral_pid: _Pid, dt_s: float
    ) -> RobotCommand:
        """Algorithm 2 (OutgoingClosedLoop) in the frame of the ball-to-target line.

        Signs follow the intent (drive the robot to the ball's back, facing the target) rather than
        the pseudocode's PID(current, reference 0) convention; the robot stops at the dribbler
        offset instead of at the ball's centre; the ball's own velocity is fed forward. The gate
        also waits for the heading: taking a ball head-on the line runs through the robot, so the
        lateral error is nil by construction, and a robot still turning closed in and struck
        the ball with the side of its front (the default scene, 0.7-0.9 rad off).
        """
        g = self.config.side if variant == "side" else self.config.back
        along_axis = unit(target_m - ball.pos_m)
        lateral_axis = perp(along_axis)
        robot_to_ball = ball.pos_m - robot.pos_m
        lateral = float(robot_to_ball @ lateral_axis)
        along = float(robot_to_ball @ along_axis)
        ball_lateral = float(ball.vel_m_s @ lateral_axis)
        ball_along = float(ball.vel_m_s @ along_axis)
        e_x = g.kx_lead_s * ball_lateral
        dx = max(abs(lateral), g.epsilon_m) - g.epsilon_m
        gate = math.exp(-dx * dx / g.gate_width_m2)
        e_y = g.ky_lead_s * gate * ball_along
        v_lateral = lateral_pid(lateral + e_x, dt_s) + ball_lateral
        along_error = along - self._offset_m + self.config.push_in_m + e_y
        slack = g.heading_epsilon_rad + g.heading_slack_rad_per_m * max(along_error, 0.0)
        heading_excess = max(abs(wrap_angle(angle_of(along_axis) - robot.heading_rad)) - slack, 0.0)
        gate *= math.exp(-((heading_excess / g.heading_gate_rad) ** 2))
        closing = math.copysign(
            approach_speed(abs(along_error), g.closing_speed_max_m_s, self.config.limits.a_max_m_s2, g.kp_along_1_s),
            along_error,
        ) * gate
        v_along = ball_along + closing
        velocity = v_lateral * lateral_axis + v_along * along_axis
        return RobotCommand(vel_m_s=velocity, target_heading_rad=angle_of(along_axis), dribbler=True)

    def intercept(self, world: WorldState, robot: RobotState, ball: BallState) -> Intercept:
        """Incoming: the earliest path point the robot reaches (facing the ball) before the ball,
        inside the field; else the point of the path nearest the robot, inside the field."""
        c = self.config
        times = np.arange(0.0, min(c.intercept_horizon_s, c.ball_model.stop_time_s(ball.speed_m_s, ball.switch_speed_m_s)) + c.intercept_step_s, c.intercept_step_s)
        points, _ = ball.predict(times, c.ball_model)
        direction = unit(ball.vel_m_s)
        stands = points + direction * self._offset_m
        reach = time_to_reach(robot.pos_m, robot.vel_m_s, stands, c.limits)
        turn = abs(wrap_angle(angle_of(-direction) - robot.heading_rad)) / c.limits.omega_max_rad_s
        needed = np.maximum(reach, turn) + c.intercept_margin_s
        inside = (np.abs(points[:, 0]) <= world.field.half_length_m) & (np.abs(points[:, 1]) <= world.field.half_width_m)
        ok = np.nonzero((needed <= times) & inside)[0]
        if len(ok):
            i = int(ok[0])
            return Intercept(points[i], stands[i], float(times[i]), False)
        candidates = np.nonzero(inside)[0]
        if len(candidates) == 0:
            candidates = np.arange(len(times))
        i = int(candidates[np.argmin(np.hypot(*(stands[candidates] - robot.pos_m).T))])
        return Intercept(points[i], stands[i], float(times[i]), True)

    def incoming_command(
        self, world: WorldState, robot: RobotState, ball: BallState, receiving: bool = False
    ) -> tuple[str, RobotCommand]:
        """('incoming', go to the intercept point) or, once on the ball line shortly before
        contact, ('receive', velocity that holds the line and gives way along it). While
        already receiving the robot keeps at it until the ball is clearly off its front."""
        c = self.config
        direction = unit(ball.vel_m_s)
        facing = angle_of(-direction)
        to_robot = robot.pos_m - ball.pos_m
        along = float(to_robot @ direction)
        lateral = float(to_robot @ perp(direction))
        time_to_contact = (along - self._offset_m) / max(ball.speed_m_s, 1e-6)
        if receiving:
            on_line = abs(lateral) < c.shape.radius_m + c.ball_radius_m
            in_time = -0.1 <= time_to_contact <= 1.5 * c.receive_range_s
        else:
            on_line = abs(lateral) < c.shape.dribbler_half_width_m * 2.0
            in_time = 0.0 <= time_to_contact <= c.receive_range_s
        if on_line and in_time:
            give_way = max(0.0, ball.speed_m_s - c.receive_speed_m_s)
            velocity = direction * give_way - perp(direction) * (c.receive_kp_1_s * lateral)
            # the dribbler on the ball itself: what the robot has not removed of its lateral
            # error by contact, the turn does
            return "receive", RobotCommand(vel_m_s=velocity, target_heading_rad=angle_of(-to_robot), dribbler=True)
        meet = self.intercept(world, robot, ball)
        return "incoming", RobotCommand(target_pos_m=meet.robot_point_m, target_heading_rad=facing, dribbler=True)


class DriveToBall:
    """The naive baseline: drive at the ball where it is now, facing it, then turn to the target."""

    def __init__(self, config: GetBallConfig | None = None) -> None:
        self._get_ball = GetBall(config)

    def step(self, world: WorldState, robot_id: int, target_point_m: Vec) -> RobotCommand:
        robot = world.robot(robot_id)
        target = np.asarray(target_point_m, dtype=float)
        if world.ball is None:
            return RobotCommand(vel_m_s=np.zeros(2))
        if robot.has_ball or self._get_ball.in_dribbler(robot, world.ball):
            return self._get_ball.hold_command(robot, target, world.ball)
        return RobotCommand(
            target_pos_m=world.ball.pos_m, target_heading_rad=angle_of(world.ball.pos_m - robot.pos_m), dribbler=True
        )
