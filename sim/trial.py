"""Seeded Get Ball trials on the skill simulator: the scenario generator, the success criterion
(ball in the dribbler, centre within 0.12 m, facing the shot target within 10 degrees) and the
loop that runs one skill until it succeeds or times out.

Used by tests/host_ai/skills and benchmarks/bench_skills.py. The skill sees the simulator's ground
truth unless a tracker path (vision noise, dropouts, latency, radio feedback) is asked for.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from host_ai.geometry import Vec, angle_of, from_angle, norm, vec, wrap_angle
from host_ai.skills.command import RobotCommand
from host_ai.world.state import WorldState
from host_ai.world.tracker import Tracker, TrackerConfig
from protocol.messages import Feedback
from sim.physics import SkillSim
from sim.vision import SyntheticVision

CONTROL_DISTANCE_M = 0.12
FACING_TOLERANCE_RAD = math.radians(10.0)
ROBOT_ID = 0


class BallSkill(Protocol):
    def step(self, world: WorldState, robot_id: int, target_point_m: Vec) -> RobotCommand: ...


@dataclass(frozen=True)
class Scenario:
    ball_pos_m: Vec
    ball_vel_m_s: Vec
    robot_pos_m: Vec
    robot_heading_rad: float
    target_m: Vec


@dataclass(frozen=True)
class Outcome:
    success: bool
    time_s: float
    """Time to success, or the timeout."""


def random_scenario(rng: np.random.Generator, max_speed_m_s: float = 4.0, margin_m: float = 0.5) -> Scenario:
    """Ball anywhere in the field at 0..max_speed in any direction, robot anywhere at rest,
    target the centre of the opponent goal."""
    hx, hy = 6.0 - margin_m, 4.5 - margin_m
    ball = vec(rng.uniform(-hx, hx), rng.uniform(-hy, hy))
    speed = rng.uniform(0.0, max_speed_m_s)
    direction = rng.uniform(-math.pi, math.pi)
    while True:
        robot = vec(rng.uniform(-hx, hx), rng.uniform(-hy, hy))
        if norm(robot - ball) > 0.3:
            break
    return Scenario(ball, from_angle(direction, speed), robot, rng.uniform(-math.pi, math.pi), vec(6.0, 0.0))


def controlled(sim: SkillSim, robot_id: int, target_m: Vec) -> bool:
    robot = sim.robots[(True, robot_id)]
    facing_error = abs(wrap_angle(angle_of(target_m - robot.pos_m) - robot.heading_rad))
    return (
        sim.holds_ball(robot_id)
        and norm(sim.ball.pos_m - robot.pos_m) <= CONTROL_DISTANCE_M
        and facing_error <= FACING_TOLERANCE_RAD
    )


def _feedback(sim: SkillSim, rng: np.random.Generator, velocity_sigma_m_s: float = 0.03) -> Feedback:
    """What the robot would radio back: its body velocity (with encoder noise) and the
    ball-in-dribbler flag."""
    robot = sim.robots[(True, ROBOT_ID)]
    c, s = math.cos(robot.heading_rad), math.sin(robot.heading_rad)
    vx, vy = float(robot.vel_m_s[0]), float(robot.vel_m_s[1])
    noise = rng.normal(0.0, velocity_sigma_m_s, 2)
    return Feedback(
        robot_id=ROBOT_ID, vx_m_s=c * vx + s * vy + noise[0], vy_m_s=-s * vx + c * vy + noise[1],
        omega_rad_s=robot.omega_rad_s, ball_in_dribbler=sim.holds_ball(ROBOT_ID),
    )


def run_trial(
    scenario: Scenario,
    skill: BallSkill,
    timeout_s: float = 10.0,
    vision: SyntheticVision | None = None,
    command_latency_s: float = 0.0,
) -> Outcome:
    """Run skill on one scenario at 60 Hz. With `vision`, the skill sees a Tracker fed by noisy
    delayed frames and by radio feedback (body velocity, ball-in-dribbler) every frame, and its
    commands act command_latency_s late (a queue of frames)."""
    sim = SkillSim()
    sim.add_robot(ROBOT_ID, scenario.robot_pos_m, scenario.robot_heading_rad)
    sim.set_ball(scenario.ball_pos_m, scenario.ball_vel_m_s)
    tracker = None
    if vision is not None:
        tracker = Tracker(TrackerConfig(command_latency_s=command_latency_s))
    pending: list[tuple[float, RobotCommand]] = []
    frames: list[tuple[float, object]] = []
    while sim.t_s < timeout_s:
        if tracker is None:
            world = sim.world()
        else:
            truth = sim.world()
            robot = truth.ours[ROBOT_ID]
            frame, t_receive = vision.frame(sim.t_s, truth.ball.pos_m, yellow={ROBOT_ID: (robot.pos_m, robot.heading_rad)})
            frames.append((t_receive, frame))
            while frames and frames[0][0] <= sim.t_s + 1e-9:
                t_rx, ready = frames.pop(0)
                tracker.update(ready, t_rx)
            tracker.update_feedback(_feedback(sim, vision.rng), sim.t_s)
            world = tracker.state()
            if ROBOT_ID not in world.ours or world.ball is None:
                sim.step()
                continue
        command = skill.step(world, ROBOT_ID, scenario.target_m)
        pending.append((sim.t_s + command_latency_s, command))
        while pending and pending[0][0] <= sim.t_s + 1e-9:
            sim.command(ROBOT_ID, pending.pop(0)[1])
        sim.step()
        if controlled(sim, ROBOT_ID, scenario.target_m):
            return Outcome(True, sim.t_s)
    return Outcome(False, timeout_s)
