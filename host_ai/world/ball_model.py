"""The two-phase ball model (TIGERs): a kicked ball slides at 3.0 m/s^2 until its speed falls to
0.64 of the kick speed, then rolls at 0.26 m/s^2 until it stops.

Used by the tracker (its prediction step), the Get Ball skill (intercept search) and the skill
simulator. It knows nothing of walls, robots or spin; it predicts a free ball on a flat carpet.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class BallModel:
    slide_decel_m_s2: float = 3.0
    roll_decel_m_s2: float = 0.26
    switch_ratio: float = 0.64
    """The sliding phase ends when the speed falls to switch_ratio x the kick speed."""

    def switch_speed_m_s(self, kick_speed_m_s: float) -> float:
        return self.switch_ratio * kick_speed_m_s

    def decel_m_s2(self, speed_m_s: float, switch_speed_m_s: float) -> float:
        """The deceleration a ball at this speed has now (0 once it stands still)."""
        if speed_m_s <= 0.0:
            return 0.0
        if speed_m_s > switch_speed_m_s:
            return self.slide_decel_m_s2
        return self.roll_decel_m_s2

    def travel(
        self, speed_m_s: float, switch_speed_m_s: float, t_s: np.ndarray | float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Distance travelled and speed after t_s (scalar or array) for a ball now at speed_m_s.

        A ball whose speed is at or below switch_speed_m_s is already rolling.
        """
        t = np.maximum(np.asarray(t_s, dtype=float), 0.0)
        u = max(0.0, float(speed_m_s))
        w = min(u, max(0.0, float(switch_speed_m_s)))
        a_s, a_r = self.slide_decel_m_s2, self.roll_decel_m_s2
        t1 = (u - w) / a_s
        s1 = (u * u - w * w) / (2.0 * a_s)
        t2 = w / a_r
        tau = np.clip(t - t1, 0.0, t2)
        in_slide = t < t1
        slide_s = u * t - 0.5 * a_s * t * t
        roll_s = s1 + w * tau - 0.5 * a_r * tau * tau
        distance = np.where(in_slide, slide_s, roll_s)
        speed = np.where(in_slide, u - a_s * t, w - a_r * tau)
        return distance, np.maximum(speed, 0.0)

    def step(self, pos_m: np.ndarray, vel_m_s: np.ndarray, switch_speed_m_s: float, dt_s: float):
        """predict() for one scalar time step in plain floats (the simulator's inner loop)."""
        vx, vy = float(vel_m_s[0]), float(vel_m_s[1])
        speed = math.hypot(vx, vy)
        if speed <= 0.0:
            return pos_m.copy(), np.zeros(2)
        distance, new_speed = 0.0, speed
        t = dt_s
        if new_speed > switch_speed_m_s:
            t_slide = min(t, (new_speed - switch_speed_m_s) / self.slide_decel_m_s2)
            distance += new_speed * t_slide - 0.5 * self.slide_decel_m_s2 * t_slide * t_slide
            new_speed -= self.slide_decel_m_s2 * t_slide
            t -= t_slide
        if t > 0.0 and new_speed > 0.0:
            t_roll = min(t, new_speed / self.roll_decel_m_s2)
            distance += new_speed * t_roll - 0.5 * self.roll_decel_m_s2 * t_roll * t_roll
            new_speed -= self.roll_decel_m_s2 * t_roll
        ux, uy = vx / speed, vy / speed
        new_speed = max(new_speed, 0.0)
        return (
            np.array((pos_m[0] + distance * ux, pos_m[1] + distance * uy)),
            np.array((new_speed * ux, new_speed * uy)),
        )

    def stop_time_s(self, speed_m_s: float, switch_speed_m_s: float) -> float:
        u = max(0.0, float(speed_m_s))
        w = min(u, max(0.0, float(switch_speed_m_s)))
        return (u - w) / self.slide_decel_m_s2 + w / self.roll_decel_m_s2

    def kick_speed_m_s(self, distance_m: float, arrival_speed_m_s: float) -> float:
        """The kick speed (from rest, so sliding first) that arrives distance_m away at
        arrival_speed_m_s; closed form in each phase."""
        d, v = max(0.0, distance_m), max(0.0, arrival_speed_m_s)
        a_s, a_r, k = self.slide_decel_m_s2, self.roll_decel_m_s2, self.switch_ratio
        sliding = math.sqrt(v * v + 2.0 * a_s * d)
        if d <= sliding * sliding * (1.0 - k * k) / (2.0 * a_s):
            return sliding
        return math.sqrt((v * v + 2.0 * a_r * d) / (k * k + (1.0 - k * k) * a_r / a_s))

    def predict(
        self,
        pos_m: np.ndarray,
        vel_m_s: np.ndarray,
        switch_speed_m_s: float,
        t_s: np.ndarray | float,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Position(s) and velocity(ies) after t_s: shape (2,) for a scalar, (n, 2) for n times."""
        speed = float(np.hypot(vel_m_s[0], vel_m_s[1]))
        direction = vel_m_s / speed if speed > 1e-9 else np.zeros(2)
        distance, new_speed = self.travel(speed, switch_speed_m_s, t_s)
        pos = pos_m + np.multiply.outer(distance, direction)
        vel = np.multiply.outer(new_speed, direction)
        return pos, vel
