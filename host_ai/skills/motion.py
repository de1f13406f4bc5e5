"""Straight-line time-optimal motion under speed and acceleration limits: how long a robot needs
to reach a point and stop there (vectorised over many points, for intercept searches and role
costs), and the go-to-point and turn-to-angle controllers the skill simulator drives with.

Straight lines only: no obstacles, no curved trajectories (that is the planner's job).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from host_ai.geometry import Vec, wrap_angle


@dataclass(frozen=True)
class MotionLimits:
    v_max_m_s: float = 3.0
    a_max_m_s2: float = 3.0
    omega_max_rad_s: float = 8.0
    alpha_max_rad_s2: float = 30.0


def _stop_time_1d(distance_m, speed_m_s, v_max: float, a_max: float):
    """Time to cover distance (>= 0) from a signed initial speed along it, ending at rest."""
    d = np.asarray(distance_m, dtype=float)
    u = np.asarray(speed_m_s, dtype=float)
    brake_back = np.where(u < 0.0, -u / a_max, 0.0)
    d = d + np.where(u < 0.0, u * u / (2.0 * a_max), 0.0)
    u = np.maximum(u, 0.0)
    stopping = u * u / (2.0 * a_max)
    overshoot = stopping > d
    # Overshooting: brake to rest, then come back over the excess from rest.
    excess = np.maximum(stopping - d, 0.0)
    back = _rest_to_rest(excess, v_max, a_max)
    over_t = u / a_max + back
    # Otherwise: accelerate from u towards a peak, maybe cruise, brake to rest.
    peak = np.minimum(v_max, np.sqrt(np.maximum((2.0 * a_max * d + u * u) / 2.0, 0.0)))
    peak = np.maximum(peak, u)
    ramp_d = (peak * peak - u * u) / (2.0 * a_max) + peak * peak / (2.0 * a_max)
    cruise = np.maximum(d - ramp_d, 0.0) / v_max
    normal_t = (peak - u) / a_max + peak / a_max + cruise
    return brake_back + np.where(overshoot, over_t, normal_t)


def _rest_to_rest(distance_m, v_max: float, a_max: float):
    d = np.asarray(distance_m, dtype=float)
    triangle = 2.0 * np.sqrt(d / a_max)
    trapezoid = d / v_max + v_max / a_max
    return np.where(d >= v_max * v_max / a_max, trapezoid, triangle)


def time_to_reach(pos_m: Vec, vel_m_s: Vec, targets_m, limits: MotionLimits) -> np.ndarray | float:
    """Time for a robot at pos_m moving at vel_m_s to stop at each target (shape (2,) or (n, 2)).

    Along the line the 1-D time-optimal profile with the initial speed; across it the time to
    cancel the sideways speed; the larger of the two (both axes share one acceleration budget,
    so this is a slight underestimate when both are large).
    """
    targets = np.asarray(targets_m, dtype=float)
    delta = targets - pos_m
    distance = np.hypot(delta[..., 0], delta[..., 1])
    safe = np.where(distance > 1e-9, distance, 1.0)
    direction = delta / safe[..., None]
    along = np.where(distance > 1e-9, direction @ vel_m_s, 0.0)
    speed_sq = float(vel_m_s @ vel_m_s)
    across = np.sqrt(np.maximum(speed_sq - along * along, 0.0))
    t_along = _stop_time_1d(distance, along, limits.v_max_m_s, limits.a_max_m_s2)
    t = np.maximum(t_along, across / limits.a_max_m_s2)
    t = np.where(distance > 1e-9, t, math.sqrt(speed_sq) / limits.a_max_m_s2)
    return float(t) if t.ndim == 0 else t


def rest_to_rest_time(distance_m: float, limits: MotionLimits) -> float:
    return float(_rest_to_rest(distance_m, limits.v_max_m_s, limits.a_max_m_s2))


def rest_to_rest_times(distances_m: np.ndarray, limits: MotionLimits) -> np.ndarray:
    """`rest_to_rest_time` of every element, as an array of the same shape."""
    return np.asarray(_rest_to_rest(distances_m, limits.v_max_m_s, limits.a_max_m_s2), dtype=float)


def approach_speed(distance: float, v_max: float, a_max: float, gain: float) -> float:
    """Speed to have at this distance from a goal: the braking curve, softened near the goal."""
    return min(v_max, math.sqrt(2.0 * a_max * distance), gain * distance)


def velocity_toward(pos_m: Vec, target_m: Vec, limits: MotionLimits, gain: float = 6.0) -> Vec:
    """Desired velocity for going to target_m and stopping there (bang-bang along the line)."""
    delta = target_m - pos_m
    distance = math.hypot(float(delta[0]), float(delta[1]))
    if distance < 1e-6:
        return np.zeros(2)
    speed = approach_speed(distance, limits.v_max_m_s, 0.9 * limits.a_max_m_s2, gain)
    return delta * (speed / distance)


def omega_toward(heading_rad: float, target_rad: float, limits: MotionLimits, gain: float = 8.0) -> float:
    error = wrap_angle(target_rad - heading_rad)
    speed = approach_speed(abs(error), limits.omega_max_rad_s, 0.9 * limits.alpha_max_rad_s2, gain)
    return math.copysign(speed, error)


def accelerate(vel_m_s: Vec, desired_m_s: Vec, a_max: float, dt_s: float) -> Vec:
    """vel_m_s moved towards desired_m_s by at most a_max * dt_s."""
    change = desired_m_s - vel_m_s
    size = math.hypot(float(change[0]), float(change[1]))
    step = a_max * dt_s
    if size <= step:
        return np.asarray(desired_m_s, dtype=float).copy()
    return vel_m_s + change * (step / size)
