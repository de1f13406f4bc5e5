"""Motion along a planned path within v_max and a_max: the next velocity command and the eta.

- `bang_bang_time_s`: the time-optimal 1-D motion to rest over a distance, from any initial
  speed (accelerate, cruise, brake), used for straight segments and as the benchmark's bound.
- `tangent_command`: the paper's section 2.1.3 rule. A 1-D trapezoid decides the phase along the
  arc (accelerate while the speed from which the robot can still stop in time, or slow for
  curvature ahead, is above the current tangential speed; brake otherwise); the command lies on
  the path tangent with |v - v_last| / dt <= a_max (eqs. 9-10); when no tangent command meets
  that bound, the tangent is relaxed to the nearest direction that does.
- `speed_profile`: forward/backward passes over a densely sampled path (curvature caps
  v <= sqrt(a_max / kappa)) giving the eta of curved and polyline paths.

It does not follow the robot in closed loop or model wheel slip; the command assumes the robot
executed the last one.
"""

from dataclasses import dataclass

import numpy as np


def rest_to_rest_time_s(distance_m: float, v_max_m_s: float, a_max_m_s2: float) -> float:
    """Trapezoid (d >= v^2/a) or triangle time from rest to rest over `distance_m`."""
    d = abs(distance_m)
    if d >= v_max_m_s * v_max_m_s / a_max_m_s2:
        return d / v_max_m_s + v_max_m_s / a_max_m_s2
    return 2.0 * np.sqrt(d / a_max_m_s2)


def bang_bang_time_s(
    distance_m: float, v0_m_s: float, v_max_m_s: float, a_max_m_s2: float
) -> float:
    """Time-optimal time to come to rest `distance_m` ahead, starting at speed v0 along the line."""
    d, a = distance_m, a_max_m_s2
    if v0_m_s < 0:
        # Stop first (moving away), then rest to rest from the farther point.
        return -v0_m_s / a + rest_to_rest_time_s(d + v0_m_s * v0_m_s / (2 * a), v_max_m_s, a)
    stop_m = v0_m_s * v0_m_s / (2 * a)
    if stop_m > d:
        # Overshoot: brake to rest past the target, then come back.
        return v0_m_s / a + rest_to_rest_time_s(stop_m - d, v_max_m_s, a)
    peak = np.sqrt(a * d + v0_m_s * v0_m_s / 2)
    if peak <= v_max_m_s:
        return (2 * peak - v0_m_s) / a
    change_m = abs(v_max_m_s**2 - v0_m_s**2) / (2 * a)
    brake_m = v_max_m_s**2 / (2 * a)
    cruise_m = max(d - change_m - brake_m, 0.0)
    return abs(v_max_m_s - v0_m_s) / a + cruise_m / v_max_m_s + v_max_m_s / a


def stoppable_speed_m_s(distance_m: np.ndarray, cap_m_s: np.ndarray, a_dt: float, a: float):
    """Largest speed now from which braking at `a` per step still meets `cap` `distance` ahead.

    The discrete-time form of v^2 = cap^2 + 2 a d: it accounts for covering v*dt before the next
    command takes effect, so the robot does not overshoot the target at the last step.
    """
    half = a_dt / 2
    return -half + np.sqrt(half * half + cap_m_s * cap_m_s + 2 * a * np.maximum(distance_m, 0.0))


@dataclass(frozen=True)
class Command:
    velocity_m_s: np.ndarray  # (2,)
    phase: str  # "accelerate", "cruise", "decelerate" or "relaxed"


def tangent_command(
    tangent: np.ndarray,
    desired_speed_m_s: float,
    v_last_m_s: np.ndarray,
    v_max_m_s: float,
    a_max_m_s2: float,
    dt_s: float,
) -> Command:
    """The next command on the unit `tangent`, as close to `desired_speed_m_s` as the limits allow.

    The set of speeds s with |s*tangent - v_last| <= a_max*dt is [v_t - w, v_t + w] with v_t the
    tangential and v_n the normal part of v_last and w = sqrt((a_max dt)^2 - v_n^2); it is also
    capped to |s| <= v_max. If it is empty the command leaves the tangent: the direction nearest
    the tangent that still reaches the disc |v - v_last| <= a_max*dt, at its one point there.
    If |v_last| > v_max + a_max*dt no command meets both limits; then the acceleration bound
    wins (brake straight back by a_max*dt).
    """
    reach = a_max_m_s2 * dt_s
    v_last = np.asarray(v_last_m_s, dtype=float)
    v_t = float(tangent @ v_last)
    v_n = float(tangent[0] * v_last[1] - tangent[1] * v_last[0])
    if abs(v_n) <= reach:
        w = np.sqrt(reach * reach - v_n * v_n)
        lo, hi = max(v_t - w, -v_max_m_s), min(v_t + w, v_max_m_s)
        if lo <= hi:
            target = min(max(desired_speed_m_s, 0.0), v_max_m_s)
            s = min(max(target, lo), hi)
            if s > v_t + 1e-12:
                phase = "accelerate"
            elif s < v_t - 1e-12:
                phase = "decelerate"
            else:
                phase = "cruise"
            return Command(s * tangent, phase)
    speed = float(np.hypot(*v_last))
    if speed > v_max_m_s + reach:
        return Command(v_last * (1 - reach / speed), "relaxed")
    # Tangent lines from the origin to the disc around v_last; take the one nearer `tangent`.
    heading = np.arctan2(v_last[1], v_last[0])
    off = np.arcsin(min(reach / speed, 1.0))
    along = np.sqrt(max(speed * speed - reach * reach, 0.0))
    tangent_heading = np.arctan2(tangent[1], tangent[0])
    best = None
    for candidate in (heading + off, heading - off):
        gap = abs((candidate - tangent_heading + np.pi) % (2 * np.pi) - np.pi)
        if best is None or gap < best[0]:
            best = (gap, candidate)
    if along > v_max_m_s:
        # The tangent point is too fast: scale v_last down to v_max (within reach by the guard).
        return Command(v_last * (v_max_m_s / speed), "relaxed")
    return Command(along * np.array([np.cos(best[1]), np.sin(best[1])]), "relaxed")


def path_curvature(path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Arc length at each point (P,) and a discrete curvature (P,) (turn angle / mean chord)."""
    seg = np.diff(path, axis=0)
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    s = np.concatenate([[0.0], np.cumsum(seg_len)])
    kappa = np.zeros(len(path))
    if len(seg) >= 2:
        heading = np.arctan2(seg[:, 1], seg[:, 0])
        turn = np.abs((np.diff(heading) + np.pi) % (2 * np.pi) - np.pi)
        kappa[1:-1] = turn / np.maximum((seg_len[:-1] + seg_len[1:]) / 2, 1e-9)
    return s, kappa


def speed_profile(
    path: np.ndarray,
    v0_m_s: float,
    v_max_m_s: float,
    a_max_m_s2: float,
    length_m: float | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(arc length, speed cap, speed) at each path point for the fastest motion to rest at the end.

    Caps: v_max and sqrt(a_max / kappa); the start is pinned to v0 and the end to 0. The passes
    v_{i+1}^2 <= v_i^2 + 2 a ds are a running minimum of v^2 - 2 a s (and its mirror), so both
    are one numpy accumulate. `length_m` (the closed-form length of a sampled arc) rescales the
    chord sums so distances are measured along the curve itself.
    """
    s, kappa = path_curvature(path)
    if length_m is not None and s[-1] > 0:
        s = s * (length_m / s[-1])
    with np.errstate(divide="ignore"):
        cap = np.minimum(v_max_m_s, np.sqrt(a_max_m_s2 / kappa))
    cap[0] = max(v0_m_s, 0.0)
    cap[-1] = 0.0
    cap2 = cap * cap
    two_a = 2 * a_max_m_s2
    forward = np.minimum.accumulate(cap2 - two_a * s) + two_a * s
    backward = (np.minimum.accumulate((cap2 + two_a * s)[::-1]) - two_a * s[::-1])[::-1]
    speed = np.sqrt(np.maximum(np.minimum(forward, backward), 0.0))
    return s, cap, speed


def profile_time_s(s: np.ndarray, speed: np.ndarray) -> float:
    """Time along the profile, each piece at constant acceleration between its end speeds."""
    ds = np.diff(s)
    mean = (speed[:-1] + speed[1:]) / 2
    return float(np.sum(ds / np.maximum(mean, 1e-9)))
