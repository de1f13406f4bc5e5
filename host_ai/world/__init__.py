"""World model: the two-phase ball model, Kalman filters, and the tracker that merges SSL-Vision
frames and radio feedback into a delay-compensated WorldState (SI units, we attack +x).
"""

from host_ai.world.ball_model import BallModel
from host_ai.world.state import BallState, RobotState, WorldState
from host_ai.world.tracker import (
    BallDetection,
    RobotDetection,
    Tracker,
    TrackerConfig,
    VisionFrame,
    VisionInputError,
)

__all__ = [
    "BallDetection",
    "BallModel",
    "BallState",
    "RobotDetection",
    "RobotState",
    "Tracker",
    "TrackerConfig",
    "VisionFrame",
    "VisionInputError",
    "WorldState",
]
