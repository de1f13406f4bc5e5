"""The merger and tracker: SSL-Vision detections (mm, the vision's absolute frame, from one or
more cameras, 60-75 Hz, with dropouts) and radio feedback in; a WorldState in SI units and the
AI's frame (we attack +x) out, predicted to the moment a command sent now takes effect.

Delay compensation: filters live at the cameras' capture times. The vision latency (receive time
minus capture time) is measured on every frame; `state()` predicts from the capture time over
that measured vision latency plus `command_latency_s` (processing + radio, which the caller
measures or configures), so a skill plans for where things will be when its command acts.

It does not decode SSL-Vision's protobuf packets (host_ai.ssl.vision hands in VisionFrame), does
not read the referee (host_ai.ssl.referee tells it when the side changes), and does not predict
our robots from the commands already in flight.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from host_ai.field import Field
from host_ai.geometry import vec, wrap_angle
from host_ai.world.ball_model import BallModel
from host_ai.world.kalman import BallFilter, BallFilterConfig, RobotFilter, RobotFilterConfig
from host_ai.world.state import BallState, RobotState, WorldState
from protocol.messages import Feedback
from protocol.portable import ROBOT_ID_MAX

MM_PER_M = 1000.0


class VisionInputError(ValueError):
    """A vision frame or feedback the tracker cannot accept; the tracker's state is unchanged."""


@dataclass(frozen=True)
class BallDetection:
    x_mm: float
    y_mm: float
    confidence: float = 1.0


@dataclass(frozen=True)
class RobotDetection:
    robot_id: int
    x_mm: float
    y_mm: float
    orientation_rad: float
    confidence: float = 1.0


@dataclass(frozen=True)
class VisionFrame:
    """One camera's detection frame, as SSL-Vision sends it (positions in mm)."""

    t_capture_s: float
    camera_id: int = 0
    balls: tuple[BallDetection, ...] = ()
    robots_yellow: tuple[RobotDetection, ...] = ()
    robots_blue: tuple[RobotDetection, ...] = ()


@dataclass
class TrackerConfig:
    our_color: str = "yellow"
    attack_positive_x: bool = True
    """False mirrors the vision frame so that the AI's frame still has us attacking +x."""
    command_latency_s: float = 0.03
    """Processing + radio: from `state()` until the robot acts on the command."""
    latency_smoothing: float = 0.1
    """Weight of each new vision-latency sample in the running average."""
    min_confidence: float = 0.1
    lost_after_s: float = 1.0
    """A robot unseen for this long is left out of the world."""
    feedback_fresh_s: float = 0.1
    dribbler_offset_m: float = 0.0965
    """Robot centre to the centre of a ball held in its dribbler."""
    ball: BallFilterConfig = field(default_factory=BallFilterConfig)
    robot: RobotFilterConfig = field(default_factory=RobotFilterConfig)


class Tracker:
    def __init__(
        self,
        config: TrackerConfig | None = None,
        field_geometry: Field | None = None,
        ball_model: BallModel | None = None,
    ) -> None:
        self.config = config or TrackerConfig()
        if self.config.our_color not in ("yellow", "blue"):
            raise ValueError(f"our_color must be 'yellow' or 'blue', not {self.config.our_color!r}")
        self.field = field_geometry or Field()
        self.ball_model = ball_model or BallModel()
        self.ball: BallFilter | None = None
        self.ours: dict[int, RobotFilter] = {}
        self.theirs: dict[int, RobotFilter] = {}
        self.vision_latency_s = 0.0
        self.last_receive_s: float | None = None
        self._feedback_t_s: dict[int, float] = {}

    @property
    def command_latency_s(self) -> float:
        return self.config.command_latency_s

    @command_latency_s.setter
    def command_latency_s(self, value_s: float) -> None:
        if not math.isfinite(value_s) or value_s < 0.0:
            raise ValueError(f"command latency must be a finite time >= 0, not {value_s!r}")
        self.config.command_latency_s = value_s

    def update(self, frame: VisionFrame, t_s: float) -> None:
        """One camera frame received at host time t_s (same clock as frame.t_capture_s)."""
        self._check_frame(frame, t_s)
        latency = t_s - frame.t_capture_s
        if self.last_receive_s is None:
            self.vision_latency_s = latency
        else:
            w = self.config.latency_smoothing
            self.vision_latency_s += w * (latency - self.vision_latency_s)
        self.last_receive_s = t_s if self.last_receive_s is None else max(self.last_receive_s, t_s)
        t = frame.t_capture_s
        if self.ball is not None:
            self.ball.carried = self._holder(t) is not None
        self._update_ball(frame.balls, t)
        yellow_is_ours = self.config.our_color == "yellow"
        self._update_robots(self.ours, frame.robots_yellow if yellow_is_ours else frame.robots_blue, t)
        self._update_robots(self.theirs, frame.robots_blue if yellow_is_ours else frame.robots_yellow, t)

    def update_feedback(self, feedback: Feedback, t_s: float) -> bool:
        """Radio feedback from one of our robots; False if vision has not seen that robot yet."""
        values = (feedback.vx_m_s, feedback.vy_m_s, feedback.omega_rad_s, t_s)
        if not all(math.isfinite(float(v)) for v in values):
            raise VisionInputError(f"feedback with a non-finite value: {feedback!r}")
        robot = self.ours.get(feedback.robot_id)
        if robot is None:
            return False
        robot.update_body_velocity(feedback.vx_m_s, feedback.vy_m_s, feedback.omega_rad_s)
        robot.has_ball = bool(feedback.ball_in_dribbler)
        self._feedback_t_s[feedback.robot_id] = t_s
        return True

    def update_ball_contact(self, robot_id: int, contact: bool, t_s: float) -> bool:
        """A simulator's word that one of our robots has (or has not) the ball at its dribbler
        (the simulation protocol's `dribbler_ball_contact`), at host time t_s: what radio
        feedback's ball flag is, without a velocity. False if vision has not seen that robot yet."""
        if not math.isfinite(t_s):
            raise VisionInputError(f"ball contact at a non-finite time {t_s!r}")
        robot = self.ours.get(robot_id)
        if robot is None:
            return False
        robot.has_ball = bool(contact)
        self._feedback_t_s[robot_id] = t_s
        return True

    def set_attack_positive_x(self, attack_positive_x: bool) -> None:
        """The side changed (the referee's `blue_team_on_positive_half`): from now on the vision's
        frame is mirrored (or no longer mirrored) into the AI's, and every filter is mirrored
        with it (positions and velocities negated, headings turned by pi; the covariances of a
        half-turn stay the same), so the world keeps its tracks across the change."""
        if bool(attack_positive_x) == self.config.attack_positive_x:
            return
        self.config.attack_positive_x = bool(attack_positive_x)
        if self.ball is not None:
            self.ball.mirror()
        for f in (*self.ours.values(), *self.theirs.values()):
            f.mirror()

    def state(self, ahead_s: float | None = None) -> WorldState:
        """The world when a command sent now acts: the last receive time plus ahead_s
        (default command_latency_s). Before any frame: an empty world (no ball, no robots) at 0 s."""
        if self.last_receive_s is None:
            return WorldState(0.0, None, {}, {}, self.field)
        ahead = self.config.command_latency_s if ahead_s is None else ahead_s
        return self.state_at(self.last_receive_s + ahead)

    def state_at(self, t_s: float) -> WorldState:
        """The world predicted (or, for a time before the filters', held) at host time t_s."""
        ours = self._robots_at(self.ours, t_s, True)
        ball = None
        holder = self._holder(t_s)
        if holder is not None and holder in ours:
            robot = ours[holder]
            heading = np.array([math.cos(robot.heading_rad), math.sin(robot.heading_rad)])
            offset = self.config.dribbler_offset_m
            vel = robot.vel_m_s + robot.omega_rad_s * offset * np.array([-heading[1], heading[0]])
            age = t_s - self.ball.t_seen_s if self.ball is not None else 0.0
            ball = BallState(robot.pos_m + offset * heading, vel, 0.0, age)
        elif self.ball is not None:
            dt = max(0.0, t_s - self.ball.t_s)
            model = self.ball_model
            if self.ball.carried:
                pos, vel = self.ball.pos_m + dt * self.ball.vel_m_s, self.ball.vel_m_s
            else:
                pos, vel = model.predict(self.ball.pos_m, self.ball.vel_m_s, self.ball.switch_speed_m_s, dt)
            ball = BallState(pos, vel, self.ball.switch_speed_m_s, t_s - self.ball.t_seen_s)
        return WorldState(t_s, ball, ours, self._robots_at(self.theirs, t_s, False), self.field)

    def _holder(self, t_s: float) -> int | None:
        """Our robot whose fresh feedback says it holds the ball (at time t_s), if any."""
        for robot_id, f in self.ours.items():
            if f.has_ball and self._fresh_feedback(robot_id, t_s):
                return robot_id
        return None

    def _fresh_feedback(self, robot_id: int, t_s: float) -> bool:
        age = t_s - self._feedback_t_s.get(robot_id, -math.inf)
        return age <= self.config.feedback_fresh_s + self.config.command_latency_s

    def _robots_at(self, filters: dict[int, RobotFilter], t_s: float, ours: bool):
        robots = {}
        for robot_id, f in filters.items():
            age = t_s - f.t_seen_s
            if age > self.config.lost_after_s + self.vision_latency_s + self.config.command_latency_s:
                continue
            dt = max(0.0, t_s - f.t_s)
            has_ball = False
            if ours:
                has_ball = f.has_ball and self._fresh_feedback(robot_id, t_s)
            robots[robot_id] = RobotState(
                robot_id,
                f.x[:2] + dt * f.x[2:],
                wrap_angle(f.heading[0] + dt * f.heading[1]),
                f.x[2:].copy(),
                float(f.heading[1]),
                has_ball,
                age,
            )
        return robots

    def _to_ai_frame(self, x_mm: float, y_mm: float) -> np.ndarray:
        sign = 1.0 if self.config.attack_positive_x else -1.0
        return vec(sign * x_mm / MM_PER_M, sign * y_mm / MM_PER_M)

    def _to_ai_heading(self, orientation_rad: float) -> float:
        return wrap_angle(orientation_rad + (0.0 if self.config.attack_positive_x else math.pi))

    def _update_ball(self, detections: tuple[BallDetection, ...], t_s: float) -> None:
        candidates = [d for d in detections if d.confidence >= self.config.min_confidence]
        if not candidates:
            return
        points = [self._to_ai_frame(d.x_mm, d.y_mm) for d in candidates]
        if self.ball is None or t_s - self.ball.t_seen_s > self.config.lost_after_s:
            best = max(range(len(candidates)), key=lambda i: candidates[i].confidence)
            self.ball = BallFilter(points[best], t_s, self.config.ball, self.ball_model)
            return
        nearest = min(points, key=lambda z: self.ball.mahalanobis_sq(z, t_s))
        self.ball.update(nearest, t_s)

    def _update_robots(
        self, filters: dict[int, RobotFilter], detections: tuple[RobotDetection, ...], t_s: float
    ) -> None:
        for d in detections:
            if d.confidence < self.config.min_confidence:
                continue
            pos = self._to_ai_frame(d.x_mm, d.y_mm)
            heading = self._to_ai_heading(d.orientation_rad)
            f = filters.get(d.robot_id)
            if f is None or t_s - f.t_seen_s > self.config.lost_after_s:
                filters[d.robot_id] = RobotFilter(pos, heading, t_s, self.config.robot)
            else:
                f.update_vision(pos, heading, t_s)

    @staticmethod
    def _check_frame(frame: VisionFrame, t_s: float) -> None:
        if not isinstance(frame, VisionFrame):
            raise VisionInputError(f"expected a VisionFrame, got {type(frame).__name__}")
        if not (math.isfinite(frame.t_capture_s) and math.isfinite(t_s)):
            raise VisionInputError("capture and receive times must be finite")
        if frame.t_capture_s > t_s:
            raise VisionInputError(
                f"frame captured at {frame.t_capture_s} s after it was received at {t_s} s"
            )
        for d in frame.balls:
            if not (math.isfinite(d.x_mm) and math.isfinite(d.y_mm)):
                raise VisionInputError(f"ball detection with a non-finite position: {d!r}")
        for d in (*frame.robots_yellow, *frame.robots_blue):
            values = (d.x_mm, d.y_mm, d.orientation_rad)
            if not all(math.isfinite(v) for v in values):
                raise VisionInputError(f"robot detection with a non-finite value: {d!r}")
            if not 0 <= d.robot_id <= ROBOT_ID_MAX:
                raise VisionInputError(f"robot id {d.robot_id} outside 0..{ROBOT_ID_MAX}")
