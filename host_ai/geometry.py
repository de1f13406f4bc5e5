"""Shared 2-D helpers for the world model, skills and roles: vectors as numpy arrays of shape (2,),
angles, segment distances.

The field itself, the robots' shape and the rules' numbers are host_ai.field's.

The frame is the AI's own: our goal at -x, the opponent's at +x (the tracker mirrors SSL-Vision's
absolute frame into it). This module does not know about robots, balls or time.
"""

from __future__ import annotations

import math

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
