"""What a skill or a role asks of one robot for the next frame, in the world frame and SI units.

Either a target point (the planner or the simulator's go-to-point controller gets it there) or a
direct velocity (closed-loop skills); for the heading, either a target angle or an angular rate.
It is not a radio Command: turning it into body-frame wheel velocities is the caller's business
(`body_velocity` helps for the velocity form).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from host_ai.game.rules import KICK_SPEED_MAX_M_S
from host_ai.geometry import Vec


class CommandError(ValueError):
    """A RobotCommand that is contradictory or holds a non-finite value."""


@dataclass(frozen=True)
class RobotCommand:
    target_pos_m: Vec | None = None
    target_heading_rad: float | None = None
    vel_m_s: Vec | None = None
    omega_rad_s: float | None = None
    dribbler: bool = False
    kick_m_s: float = 0.0
    """Kick speed when the ball is in the dribbler; 0 means no kick."""

    def __post_init__(self) -> None:
        if self.target_pos_m is not None and self.vel_m_s is not None:
            raise CommandError("a command has a target point or a velocity, not both")
        if self.target_heading_rad is not None and self.omega_rad_s is not None:
            raise CommandError("a command has a target heading or an angular rate, not both")
        for name in ("target_pos_m", "vel_m_s"):
            value = getattr(self, name)
            if value is not None:
                array = np.asarray(value, dtype=float)
                if array.shape != (2,) or not np.all(np.isfinite(array)):
                    raise CommandError(f"{name} must be two finite numbers, not {value!r}")
                object.__setattr__(self, name, array)
        for name in ("target_heading_rad", "omega_rad_s"):
            value = getattr(self, name)
            if value is not None and not math.isfinite(value):
                raise CommandError(f"{name} must be finite, not {value!r}")
        if not (0.0 <= self.kick_m_s <= KICK_SPEED_MAX_M_S):
            raise CommandError(f"kick speed {self.kick_m_s!r} outside 0..{KICK_SPEED_MAX_M_S} m/s")

    def body_velocity(self, heading_rad: float) -> tuple[float, float]:
        """The velocity form in the robot's frame (x forward, y left) for a robot at heading_rad."""
        if self.vel_m_s is None:
            raise CommandError("only a velocity command has a body velocity")
        c, s = math.cos(heading_rad), math.sin(heading_rad)
        vx, vy = float(self.vel_m_s[0]), float(self.vel_m_s[1])
        return c * vx + s * vy, -s * vx + c * vy
