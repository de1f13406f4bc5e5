"""A small host-side simulator for skills: a two-phase ball, robots as point masses with speed,
acceleration, turn-rate and angular-acceleration limits, driven every frame (60 Hz) by
RobotCommands, with a dribbler capture rule, kicks, bounces off robot bodies and the walls.

Capture rule: the ball is controlled when it touches the flat front of a robot within the
dribbler's width at a relative approach speed of at most `max_capture_speed_m_s`; it then moves
with the robot until the robot turns faster than `hold_omega_max_rad_s`, accelerates backwards
harder than `hold_back_accel_max_m_s2`, or kicks it. Robots do not collide with each other and
there is no spin, chip or air time: it is a test bed for skills, not a physics engine.

Time: the simulator keeps no clock of its own; `t_s` is its clock's `now_us` (sim.clock). Given
none, it makes a sim.hal.ManualClock and `step()` advances it one frame (to the nearest whole
microsecond of `frames x frame_dt_s`, so it never drifts); given one (the discrete-event
Simulator in the simulated match), `step()` integrates the frame starting at the clock's time
and whoever owns the clock moves it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from host_ai.field import Field, RobotShape
from host_ai.geometry import Vec, from_angle, rotate, unit
from host_ai.skills.command import RobotCommand
from host_ai.skills.motion import MotionLimits, accelerate, omega_toward, velocity_toward
from host_ai.world.ball_model import BallModel
from host_ai.world.state import BallState, RobotState, WorldState
from sim.clock import SimClock
from sim.hal import ManualClock


@dataclass(frozen=True)
class CaptureRule:
    max_capture_speed_m_s: float = 2.0
    hold_omega_max_rad_s: float = 6.0
    hold_back_accel_max_m_s2: float = 3.5
    robot_restitution: float = 0.3
    wall_restitution: float = 0.5
    kick_cooldown_s: float = 0.15
    unheld_back_m_s: float = 0.05
    """A robot whose dribbler is off and that moves backwards this fast lets the ball go."""


@dataclass
class RobotBody:
    """One robot as the field physics moves it: a point mass with motion limits and a command."""

    robot_id: int
    ours: bool
    pos_m: Vec
    heading_rad: float
    limits: MotionLimits
    vel_m_s: Vec = field(default_factory=lambda: np.zeros(2))
    omega_rad_s: float = 0.0
    command: RobotCommand = field(default_factory=RobotCommand)
    accel_m_s2: Vec = field(default_factory=lambda: np.zeros(2))


@dataclass
class SimBall:
    pos_m: Vec
    vel_m_s: Vec
    switch_speed_m_s: float = 0.0
    held_by: tuple[bool, int] | None = None
    no_capture_until_s: float = -math.inf


class SkillSim:
    def __init__(
        self,
        field_geometry: Field | None = None,
        ball_model: BallModel | None = None,
        capture: CaptureRule | None = None,
        shape: RobotShape | None = None,
        frame_dt_s: float = 1.0 / 60.0,
        substeps: int = 4,
        clock: SimClock | None = None,
    ) -> None:
        self.field = field_geometry or Field()
        self.ball_model = ball_model or BallModel()
        self.capture = capture or CaptureRule()
        self.shape = shape or RobotShape()
        self.frame_dt_s = frame_dt_s
        self.substeps = substeps
        self._own_clock = ManualClock() if clock is None else None
        self.clock: SimClock = self._own_clock if clock is None else clock
        self._first_us = self.clock.now_us
        self._frames = 0
        self._now_s = self._first_us / 1e6  # the time of the substep being integrated
        self.robots: dict[tuple[bool, int], RobotBody] = {}
        self.ball = SimBall(np.zeros(2), np.zeros(2))

    def add_robot(
        self,
        robot_id: int,
        pos_m: Vec,
        heading_rad: float = 0.0,
        ours: bool = True,
        limits: MotionLimits | None = None,
        vel_m_s: Vec | None = None,
    ) -> RobotBody:
        robot = RobotBody(
            robot_id, ours, np.asarray(pos_m, dtype=float).copy(), heading_rad,
            limits or MotionLimits(),
        )
        if vel_m_s is not None:
            robot.vel_m_s = np.asarray(vel_m_s, dtype=float).copy()
        self.robots[(ours, robot_id)] = robot
        return robot

    def set_ball(self, pos_m: Vec, vel_m_s: Vec | None = None) -> None:
        vel = np.zeros(2) if vel_m_s is None else np.asarray(vel_m_s, dtype=float).copy()
        speed = float(np.hypot(*vel))
        self.ball = SimBall(np.asarray(pos_m, dtype=float).copy(), vel, self.ball_model.switch_speed_m_s(speed))

    def command(self, robot_id: int, command: RobotCommand, ours: bool = True) -> None:
        """The command robot_id follows from the next step on (until the next one)."""
        self.robots[(ours, robot_id)].command = command

    def holds_ball(self, robot_id: int, ours: bool = True) -> bool:
        return self.ball.held_by == (ours, robot_id)

    @property
    def owns_clock(self) -> bool:
        return self._own_clock is not None

    @property
    def t_s(self) -> float:
        """The clock's time in seconds."""
        return self.clock.now_us / 1e6

    def step(self) -> None:
        """One frame from the clock's time: the robots follow their commands, the ball moves,
        contacts are resolved; an own clock then moves on by the frame."""
        dt = self.frame_dt_s / self.substeps
        start_s = self.t_s
        self._now_s = start_s
        for robot in self.robots.values():
            self._kick_if_asked(robot)
        for k in range(self.substeps):
            self._now_s = start_s + k * dt
            for robot in self.robots.values():
                self._move_robot(robot, dt)
            self._move_ball(dt)
        own = self._own_clock
        if own is not None:
            self._frames += 1
            own.advance(self._first_us + round(self._frames * self.frame_dt_s * 1e6) - own.now_us)

    def world(self) -> WorldState:
        """Ground truth as the AI would see it from a perfect tracker."""
        ball = BallState(self.ball.pos_m.copy(), self.ball.vel_m_s.copy(), self.ball.switch_speed_m_s)
        ours, theirs = {}, {}
        for (is_ours, robot_id), r in self.robots.items():
            state = RobotState(
                robot_id, r.pos_m.copy(), r.heading_rad, r.vel_m_s.copy(), r.omega_rad_s,
                self.ball.held_by == (is_ours, robot_id),
            )
            (ours if is_ours else theirs)[robot_id] = state
        return WorldState(self.t_s, ball, ours, theirs, self.field)

    def _move_robot(self, robot: RobotBody, dt: float) -> None:
        cmd, limits = robot.command, robot.limits
        if cmd.vel_m_s is not None:
            desired = cmd.vel_m_s
        elif cmd.target_pos_m is not None:
            desired = velocity_toward(robot.pos_m, cmd.target_pos_m, limits)
        else:
            desired = np.zeros(2)
        speed = float(np.hypot(*desired))
        if speed > limits.v_max_m_s:
            desired = desired * (limits.v_max_m_s / speed)
        new_vel = accelerate(robot.vel_m_s, desired, limits.a_max_m_s2, dt)
        robot.accel_m_s2 = (new_vel - robot.vel_m_s) / dt
        robot.pos_m = robot.pos_m + 0.5 * (robot.vel_m_s + new_vel) * dt
        robot.vel_m_s = new_vel
        if cmd.omega_rad_s is not None:
            w_desired = cmd.omega_rad_s
        elif cmd.target_heading_rad is not None:
            w_desired = omega_toward(robot.heading_rad, cmd.target_heading_rad, limits)
        else:
            w_desired = 0.0
        w_desired = max(-limits.omega_max_rad_s, min(limits.omega_max_rad_s, w_desired))
        step = limits.alpha_max_rad_s2 * dt
        new_omega = robot.omega_rad_s + max(-step, min(step, w_desired - robot.omega_rad_s))
        robot.heading_rad = math.remainder(
            robot.heading_rad + 0.5 * (robot.omega_rad_s + new_omega) * dt, 2.0 * math.pi
        )
        robot.omega_rad_s = new_omega
        wall = self.field.boundary_m - self.shape.radius_m
        clamped = self.field.clamp(robot.pos_m, -wall)
        for axis in (0, 1):
            if clamped[axis] != robot.pos_m[axis] and robot.vel_m_s[axis] * robot.pos_m[axis] > 0.0:
                robot.vel_m_s[axis] = 0.0
        robot.pos_m = clamped

    def _kick_if_asked(self, robot: RobotBody) -> None:
        if robot.command.kick_m_s <= 0.0 or self.ball.held_by != (robot.ours, robot.robot_id):
            return
        direction = from_angle(robot.heading_rad)
        self.ball.vel_m_s = robot.vel_m_s + robot.command.kick_m_s * direction
        self.ball.switch_speed_m_s = self.ball_model.switch_speed_m_s(float(np.hypot(*self.ball.vel_m_s)))
        self.ball.held_by = None
        self.ball.no_capture_until_s = self._now_s + self.capture.kick_cooldown_s

    def _move_ball(self, dt: float) -> None:
        ball = self.ball
        if ball.held_by is not None:
            self._carry_ball(self.robots[ball.held_by])
            return
        ball.pos_m, ball.vel_m_s = self.ball_model.step(ball.pos_m, ball.vel_m_s, ball.switch_speed_m_s, dt)
        for robot in self.robots.values():
            self._contact(robot)
        self._walls()

    def _carry_ball(self, robot: RobotBody) -> None:
        heading = from_angle(robot.heading_rad)
        back_accel = -float(robot.accel_m_s2 @ heading)
        if (
            abs(robot.omega_rad_s) > self.capture.hold_omega_max_rad_s
            or back_accel > self.capture.hold_back_accel_max_m_s2
            # a dribbler that does not spin pulls nothing: a robot backing away leaves the ball
            or (not robot.command.dribbler and float(robot.vel_m_s @ heading) < -self.capture.unheld_back_m_s)
        ):
            self.ball.held_by = None
            self.ball.switch_speed_m_s = self.ball_model.switch_speed_m_s(float(np.hypot(*self.ball.vel_m_s)))
            self.ball.no_capture_until_s = self._now_s + self.capture.kick_cooldown_s
            return
        offset = self.shape.held_ball_offset_m(self.field.ball_radius_m)
        self.ball.pos_m = robot.pos_m + offset * heading
        self.ball.vel_m_s = robot.vel_m_s + robot.omega_rad_s * offset * np.array([-heading[1], heading[0]])

    def _contact(self, robot: RobotBody) -> None:
        ball, shape = self.ball, self.shape
        ball_r = self.field.ball_radius_m
        local = rotate(ball.pos_m - robot.pos_m, -robot.heading_rad)
        if float(local @ local) > (shape.radius_m + ball_r) ** 2:
            return
        chord = shape.chord_half_m
        on_front = np.array([shape.front_m, max(-chord, min(chord, float(local[1])))])
        on_arc = unit(local) * shape.radius_m if float(local @ local) > 1e-12 else np.array([-shape.radius_m, 0.0])
        if on_arc[0] > shape.front_m:
            on_arc = on_front
        closest = on_front if np.hypot(*(local - on_front)) <= np.hypot(*(local - on_arc)) else on_arc
        inside = float(np.hypot(*local)) <= shape.radius_m and local[0] <= shape.front_m
        gap = float(np.hypot(*(local - closest)))
        if not inside and gap >= ball_r:
            return
        if gap < 1e-12:
            normal_local = unit(local) if not np.allclose(local, 0.0) else np.array([1.0, 0.0])
        else:
            normal_local = (local - closest) / gap * (-1.0 if inside else 1.0)
        front_hit = closest is on_front and abs(float(local[1])) <= shape.dribbler_half_width_m
        normal = rotate(normal_local, robot.heading_rad)
        contact_vel = robot.vel_m_s + robot.omega_rad_s * np.array([-(ball.pos_m - robot.pos_m)[1], (ball.pos_m - robot.pos_m)[0]])
        relative = ball.vel_m_s - contact_vel
        approach = -float(relative @ normal)
        if front_hit and approach <= self.capture.max_capture_speed_m_s and self._now_s >= ball.no_capture_until_s:
            ball.held_by = (robot.ours, robot.robot_id)
            self._carry_ball(robot)
            return
        depth = ball_r + gap if inside else ball_r - gap
        ball.pos_m = ball.pos_m + normal * depth
        if approach > 0.0:
            relative = relative + (1.0 + self.capture.robot_restitution) * approach * normal
            ball.vel_m_s = contact_vel + relative
            ball.switch_speed_m_s = self.ball_model.switch_speed_m_s(float(np.hypot(*ball.vel_m_s)))

    def _walls(self) -> None:
        ball = self.ball
        limit = np.array([
            self.field.half_length_m + self.field.boundary_m - self.field.ball_radius_m,
            self.field.half_width_m + self.field.boundary_m - self.field.ball_radius_m,
        ])
        for axis in (0, 1):
            if abs(ball.pos_m[axis]) > limit[axis]:
                ball.pos_m[axis] = math.copysign(limit[axis], ball.pos_m[axis])
                if ball.vel_m_s[axis] * ball.pos_m[axis] > 0.0:
                    ball.vel_m_s[axis] = -self.capture.wall_restitution * ball.vel_m_s[axis]
                    ball.switch_speed_m_s = self.ball_model.switch_speed_m_s(float(np.hypot(*ball.vel_m_s)))
