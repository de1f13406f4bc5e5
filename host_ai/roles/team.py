"""One call per frame for the whole team: assign roles, run the Active role, and give every other
robot its positional command (goalie on its goal mouth, the rest on their role's spot), all
facing the ball.

The positional roles here only stand somewhere; the planner gets them there around obstacles.
"""

from __future__ import annotations

import math

import numpy as np

from host_ai.geometry import Vec, angle_of, norm, unit
from host_ai.roles.active import ActiveRole
from host_ai.roles.assignment import ACTIVE, GOALIE, AssignmentConfig, Role, assign_roles
from host_ai.skills.command import RobotCommand
from host_ai.world.state import WorldState


def goalie_spot(world: WorldState, depth_m: float = 0.25) -> Vec:
    """On the line from our goal centre to the ball, depth_m out, within the posts."""
    field = world.field
    goal = field.our_goal_m
    ball = world.ball.pos_m if world.ball is not None else np.zeros(2)
    spot = goal + unit(ball - goal) * depth_m
    half = field.goal_width_m / 2.0 - field.robot_radius_m
    spot[1] = max(-half, min(half, float(spot[1])))
    spot[0] = max(float(spot[0]), goal[0] + field.robot_radius_m)
    return spot


class TeamAI:
    def __init__(
        self,
        goalie_id: int | None = None,
        active: ActiveRole | None = None,
        assignment: AssignmentConfig | None = None,
    ) -> None:
        self.goalie_id = goalie_id
        self.active = active or ActiveRole()
        self.assignment = assignment or AssignmentConfig()
        self.roles: dict[int, Role] = {}

    def step(self, world: WorldState) -> dict[int, RobotCommand]:
        """Every robot of ours in the world -> its command for this frame (roles in `.roles`)."""
        self.roles = assign_roles(world, self.goalie_id, self.roles, self.assignment)
        commands = {}
        for robot_id, role in self.roles.items():
            if role.name == ACTIVE:
                commands[robot_id] = self.active.step(world, robot_id)
                continue
            spot = goalie_spot(world) if role.name == GOALIE else role.position_m
            commands[robot_id] = RobotCommand(target_pos_m=spot, target_heading_rad=self._facing_ball(world, spot))
        return commands

    @staticmethod
    def _facing_ball(world: WorldState, spot: Vec) -> float:
        if world.ball is None or norm(world.ball.pos_m - spot) < 1e-6:
            return 0.0 if world.ball is None else math.pi
        return angle_of(world.ball.pos_m - spot)
