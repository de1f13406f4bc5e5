"""The world model's snapshot, in SI units and the AI's frame: what skills and roles read.

Plain value objects; the tracker builds them, the skill simulator builds them from its ground
truth, and tests build them by hand. They hold no filters and do no prediction of their own
beyond `BallState.predict` (the free-ball model).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from host_ai.field import Field
from host_ai.geometry import Vec
from host_ai.world.ball_model import BallModel


@dataclass
class BallState:
    pos_m: Vec
    vel_m_s: Vec
    switch_speed_m_s: float = 0.0
    """Speed below which the ball rolls rather than slides (0.64 x its last kick speed)."""
    seen_age_s: float = 0.0
    """How long ago vision last saw the ball (0 for ground truth)."""

    @property
    def speed_m_s(self) -> float:
        return float(np.hypot(self.vel_m_s[0], self.vel_m_s[1]))

    def predict(self, t_s, model: BallModel | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Free-ball position(s) and velocity(ies) t_s from now (see BallModel.predict)."""
        return (model or BallModel()).predict(self.pos_m, self.vel_m_s, self.switch_speed_m_s, t_s)


@dataclass
class RobotState:
    robot_id: int
    pos_m: Vec
    heading_rad: float
    vel_m_s: Vec = field(default_factory=lambda: np.zeros(2))
    omega_rad_s: float = 0.0
    has_ball: bool = False
    """The robot holds the ball in its dribbler (radio feedback, or the simulator's truth)."""
    seen_age_s: float = 0.0


@dataclass
class WorldState:
    t_s: float
    ball: BallState | None
    ours: dict[int, RobotState]
    theirs: dict[int, RobotState]
    field: Field = field(default_factory=Field)

    def robot(self, robot_id: int) -> RobotState:
        """One of our robots; KeyError names the id when the world does not hold it."""
        try:
            return self.ours[robot_id]
        except KeyError:
            raise KeyError(f"robot {robot_id} is not in the world model") from None
