"""Skills: the Get Ball skill (paper 2.2.2) and what it stands on: RobotCommand, straight-line
time-optimal motion (the skill simulator is sim.physics).
"""

from host_ai.field import RobotShape
from host_ai.skills.command import CommandError, RobotCommand
from host_ai.skills.get_ball import DriveToBall, GetBall, GetBallConfig, Intercept, is_outgoing
from host_ai.skills.motion import MotionLimits, time_to_reach

__all__ = [
    "CommandError",
    "DriveToBall",
    "GetBall",
    "GetBallConfig",
    "Intercept",
    "MotionLimits",
    "RobotCommand",
    "RobotShape",
    "is_outgoing",
    "time_to_reach",
]
