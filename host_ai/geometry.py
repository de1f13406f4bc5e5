"""Shared 2-D helpers for the world model, skills and roles: vectors as numpy arrays of shape (2,),
angles, segment distances, and the SSL Division A field in metres.

The frame is the AI's own: our goal at -x, the opponent's at +x (the tracker mirrors SSL-Vision's
absolute frame into it). This module does not know about robots, balls or time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

Vec = np.ndarray
"""A 2-D vector: numpy float array of shape (2,)."""


def vec(x: float, y: float) -> Vec:
    return np.array((float(x), float(y)))


def norm(v: Vec) -> float:
    return math.hypot(float(v[0]), float(v[1]))


def unit(v: Vec) -> Vec:
    """v scaled to length 1; the zero vector stays zero (callers test for it when it matters)."""
    length = norm(v)
    if length < 1e-12:
        return np.zeros(2)
    return v / length


def from_angle(angle_rad: float, length: float = 1.0) -> Vec:
    return vec(length * math.cos(angle_rad), length * math.sin(angle_rad))


def angle_of(v: Vec) -> float:
    return math.atan2(float(v[1]), float(v[0]))


def rotate(v: Vec, angle_rad: float) -> Vec:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return vec(c * v[0] - s * v[1], s * v[0] + c * v[1])


def perp(v: Vec) -> Vec:
    """v turned by +90 degrees."""
    return vec(-v[1], v[0])


def wrap_angle(angle_rad: float) -> float:
    """The same angle in [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def angle_between(a: Vec, b: Vec) -> float:
    """Unsigned angle between two vectors, in [0, pi]; 0 if either is zero."""
    na, nb = norm(a), norm(b)
    if na < 1e-12 or nb < 1e-12:
        return 0.0
    return math.acos(max(-1.0, min(1.0, float(np.dot(a, b)) / (na * nb))))


def closest_point_on_segment(p: Vec, a: Vec, b: Vec) -> Vec:
    ab = b - a
    length_sq = float(np.dot(ab, ab))
    if length_sq < 1e-18:
        return a.copy()
    s = max(0.0, min(1.0, float(np.dot(p - a, ab)) / length_sq))
    return a + s * ab


def point_segment_distance(p: Vec, a: Vec, b: Vec) -> float:
    return norm(p - closest_point_on_segment(p, a, b))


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
    robot_radius_m: float = 0.09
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
