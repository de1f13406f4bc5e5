"""Skills: the Get Ball skill (paper 2.2.2) and what it stands on: RobotCommand, straight-line
time-optimal motion, and a small host-side simulator with a dribbler capture rule.
"""

from host_ai.skills.command import CommandError, RobotCommand
from host_ai.skills.get_ball import DriveToBall, GetBall, GetBallConfig, Intercept, is_outgoing
from host_ai.skills.motion import MotionLimits, time_to_reach
from host_ai.skills.sim import CaptureRule, RobotShape, SkillSim

__all__ = [
    "CaptureRule",
    "CommandError",
    "DriveToBall",
    "GetBall",
    "GetBallConfig",
    "Intercept",
    "MotionLimits",
    "RobotCommand",
    "RobotShape",
    "SkillSim",
    "is_outgoing",
    "time_to_reach",
]
