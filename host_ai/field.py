"""The one definition of the playing field, the robots' shape and the rules' numbers, in SI units.

Every part of the AI (world model, skills, roles, the planner and its wire format, the hub) and
the simulation take these from here. Dimensions are the SSL Division A field of the league's
rules since 2020 (https://robocup-ssl.github.io/ssl-rules/sslrules.html, "Field Setup"): 12 x 9 m,
goals 1.8 m wide and 0.18 m deep, defense areas 3.6 x 1.8 m, a centre circle of 0.5 m radius, a
0.3 m run-off at least (0.7 m here as on a competition carpet). The robot's size is the rules'
("Robot Specifications": a robot fits a 0.18 m diameter cylinder), its limits our robots' (what
the firmware's motion limiter and the command frame allow); the rules' numbers for play (ball
speed, distances in STOP, ...) are host_ai.game.rules's. It holds no behaviour beyond geometry
on these numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from host_ai.geometry import Vec, vec

ROBOT_RADIUS_M = 0.09
"""The rules' robot size: a 0.18 m diameter."""
ROBOT_SPEED_MAX_M_S = 4.0
"""The top speed our robots are built for (firmware's speed limiter and the hub's clamp)."""
ROBOT_OMEGA_MAX_RAD_S = 8.0
"""The turn rate the hub asks for at most (the firmware allows 15 rad/s)."""


@dataclass(frozen=True)
class RobotShape:
    """Our robot's outline: a disc cut flat at the front, where the dribbler is."""

    radius_m: float = ROBOT_RADIUS_M
    front_m: float = 0.075
    """Centre to the flat front."""
    dribbler_half_width_m: float = 0.035

    @property
    def chord_half_m(self) -> float:
        return math.sqrt(self.radius_m**2 - self.front_m**2)

    def held_ball_offset_m(self, ball_radius_m: float) -> float:
        return self.front_m + ball_radius_m


@dataclass(frozen=True)
class Field:
    """SSL Division A playing area and its markings (rules since 2020), in metres.

    `boundary_m` is the run-off strip between the field lines and the carpet edge, where robots
    may drive and the ball may roll before it meets the wall.
    """

    length_m: float = 12.0
    width_m: float = 9.0
    goal_width_m: float = 1.8
    goal_depth_m: float = 0.18
    defense_width_m: float = 3.6
    defense_depth_m: float = 1.8
    boundary_m: float = 0.7
    centre_circle_radius_m: float = 0.5
    robot_radius_m: float = ROBOT_RADIUS_M
    ball_radius_m: float = 0.0215

    @property
    def half_length_m(self) -> float:
        return self.length_m / 2.0

    @property
    def half_width_m(self) -> float:
        return self.width_m / 2.0

    @property
    def their_goal_m(self) -> Vec:
        return vec(self.half_length_m, 0.0)

    @property
    def our_goal_m(self) -> Vec:
        return vec(-self.half_length_m, 0.0)

    def goal_posts_m(self, ours: bool) -> tuple[Vec, Vec]:
        """The two posts of a goal, the one at -y first."""
        x = -self.half_length_m if ours else self.half_length_m
        half = self.goal_width_m / 2.0
        return vec(x, -half), vec(x, half)

    def contains(self, p: Vec, margin_m: float = 0.0) -> bool:
        """Whether p is inside the playing area shrunk by margin_m (a negative margin grows it)."""
        return (
            abs(float(p[0])) <= self.half_length_m - margin_m
            and abs(float(p[1])) <= self.half_width_m - margin_m
        )

    def clamp(self, p: Vec, margin_m: float = 0.0) -> Vec:
        hx = self.half_length_m - margin_m
        hy = self.half_width_m - margin_m
        return vec(min(hx, max(-hx, float(p[0]))), min(hy, max(-hy, float(p[1]))))

    def in_defense_area(self, p: Vec, ours: bool, margin_m: float = 0.0) -> bool:
        """Whether p is inside a defense area grown by margin_m."""
        x = float(p[0]) if not ours else -float(p[0])
        return (
            x >= self.half_length_m - self.defense_depth_m - margin_m
            and abs(float(p[1])) <= self.defense_width_m / 2.0 + margin_m
        )

    @property
    def bounds(self) -> np.ndarray:
        """[xmin, ymin, xmax, ymax] of the field lines, the area the planner lets a robot's centre use."""
        return np.array([-self.half_length_m, -self.half_width_m, self.half_length_m, self.half_width_m])

    def defense_areas(self, margin_m: float) -> np.ndarray:
        """Both defense areas as rows [xmin, ymin, xmax, ymax], grown by `margin_m` on every side.

        Row 0 is the area at the negative goal line, row 1 the one at the positive goal line.
        """
        half_x = self.half_length_m
        half_w = self.defense_width_m / 2
        inner = half_x - self.defense_depth_m
        return np.array(
            [
                [-half_x - margin_m, -half_w - margin_m, -inner + margin_m, half_w + margin_m],
                [inner - margin_m, -half_w - margin_m, half_x + margin_m, half_w + margin_m],
            ]
        )

    def push_out_of_defense_area(self, p: Vec, ours: bool, margin_m: float) -> Vec:
        """p itself if it is outside the (grown) defense area, else the nearest point on its edge."""
        if not self.in_defense_area(p, ours, margin_m):
            return p.copy()
        sign = -1.0 if ours else 1.0
        front_x = sign * (self.half_length_m - self.defense_depth_m - margin_m)
        side_y = math.copysign(self.defense_width_m / 2.0 + margin_m, float(p[1]) or 1.0)
        to_front = abs(float(p[0]) - front_x)
        to_side = abs(float(p[1]) - side_y)
        if to_front <= to_side:
            return vec(front_x, float(p[1]))
        return vec(float(p[0]), side_y)
