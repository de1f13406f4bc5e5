"""Ball placement: bring the ball to a designated position, leave it there at rest and step clear.

Four modes, kept per robot between frames:
- fetch: Get Ball, facing the target (so the carry is a straight push forward);
- carry: the ball in the dribbler, drive it to the target with the dribbler on, slowing down so
  the ball arrives at rest (at most `carry_speed_m_s`, and the robot brakes well inside what
  the dribbler can hold);
- release: at the target the dribbler stops and the robot stands still for `settle_s`;
- clear: the robot backs away from the ball, straight back and slowly (a dribbler that is off
  cannot pull the ball with it), until its hull is `clear_m` from the ball; then it stands.

A ball that leaves the dribbler during the carry sends the robot back to fetch it; a ball that
rolls away from the target after the release does too. Distances are the rules'
(host_ai.game.rules) plus the skill's margins. It does not choose the placing robot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from host_ai.field import RobotShape
from host_ai.game.rules import PLACEMENT_ROBOT_DISTANCE_M, PLACEMENT_TOLERANCE_M
from host_ai.geometry import Vec, angle_of, norm, unit
from host_ai.skills.command import RobotCommand
from host_ai.skills.get_ball import GetBall
from host_ai.world.state import WorldState

FETCH, CARRY, RELEASE, CLEAR = "fetch", "carry", "release", "clear"


@dataclass(frozen=True)
class PlaceBallConfig:
    carry_speed_m_s: float = 1.0
    carry_brake_m_s2: float = 1.0
    """The carry's speed near the target: v = sqrt(2 a d), gentle enough to hold the ball."""
    arrive_m: float = 0.03
    """The carry ends when the held ball is this close to the target."""
    settle_s: float = 0.3
    clear_m: float = PLACEMENT_ROBOT_DISTANCE_M + 0.10
    """The hull keeps this far from the placed ball (the rule's distance and a margin)."""
    back_speed_m_s: float = 0.5
    refetch_m: float = PLACEMENT_TOLERANCE_M * 0.6
    """A released ball this far from the target is fetched again."""
    shape: RobotShape = field(default_factory=RobotShape)
    ball_radius_m: float = 0.0215


@dataclass
class _Memory:
    mode: str = FETCH
    since_s: float = 0.0


class PlaceBall:
    def __init__(self, get_ball: GetBall | None = None, config: PlaceBallConfig | None = None) -> None:
        self.get_ball = get_ball or GetBall()
        self.config = config or PlaceBallConfig()
        self._memory: dict[int, _Memory] = {}

    def mode(self, robot_id: int) -> str | None:
        memory = self._memory.get(robot_id)
        return None if memory is None else memory.mode

    def reset(self, robot_id: int | None = None) -> None:
        """Forget the placement in progress (for one robot, or all)."""
        if robot_id is None:
            self._memory.clear()
        else:
            self._memory.pop(robot_id, None)

    def step(self, world: WorldState, robot_id: int, target_m: Vec) -> RobotCommand:
        c = self.config
        robot, ball = world.robot(robot_id), world.ball
        memory = self._memory.setdefault(robot_id, _Memory(FETCH, world.t_s))
        target = np.asarray(target_m, dtype=float)
        if ball is None:
            return RobotCommand(vel_m_s=np.zeros(2))
        offset = c.shape.held_ball_offset_m(c.ball_radius_m)
        heading = np.array([math.cos(robot.heading_rad), math.sin(robot.heading_rad)])
        held = robot.has_ball or self.get_ball.in_dribbler(robot, ball)
        ball_to_target = norm(target - ball.pos_m)
        if memory.mode in (RELEASE, CLEAR) and ball_to_target > c.refetch_m:
            self._enter(memory, FETCH, world.t_s)
        if memory.mode == FETCH and held:
            self._enter(memory, CARRY, world.t_s)
        elif memory.mode == FETCH and ball_to_target <= c.arrive_m and ball.speed_m_s < 0.1:
            self._enter(memory, CLEAR, world.t_s)  # it lies there already: only step clear
        if memory.mode == CARRY:
            if not held:
                self._enter(memory, FETCH, world.t_s)
            elif norm(target - (robot.pos_m + heading * offset)) <= c.arrive_m:
                self._enter(memory, RELEASE, world.t_s)
        if memory.mode == RELEASE and world.t_s - memory.since_s >= c.settle_s:
            self._enter(memory, CLEAR, world.t_s)
        if memory.mode == FETCH:
            return self.get_ball.step(world, robot_id, target)
        if memory.mode == CARRY:
            carried = robot.pos_m + heading * offset
            to_go = target - carried
            speed = min(c.carry_speed_m_s, math.sqrt(2.0 * c.carry_brake_m_s2 * norm(to_go)))
            return RobotCommand(vel_m_s=unit(to_go) * speed, target_heading_rad=angle_of(to_go)
                                if norm(to_go) > 0.05 else robot.heading_rad, dribbler=True)
        if memory.mode == RELEASE:
            return RobotCommand(vel_m_s=np.zeros(2), omega_rad_s=0.0)
        gap = norm(robot.pos_m - ball.pos_m) - c.shape.radius_m - c.ball_radius_m
        if gap >= c.clear_m:
            return RobotCommand(vel_m_s=np.zeros(2), omega_rad_s=0.0)
        away = unit(robot.pos_m - ball.pos_m)
        return RobotCommand(vel_m_s=away * c.back_speed_m_s, omega_rad_s=0.0)

    @staticmethod
    def _enter(memory: _Memory, mode: str, t_s: float) -> None:
        memory.mode, memory.since_s = mode, t_s
