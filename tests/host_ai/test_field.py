"""The field module's limits agree with the robots and the radio frame that carry them out."""

import pytest

from firmware.config import RobotConfig
from host_ai.field import ROBOT_SPEED_MAX_M_S
from host_ai.game.rules import KICK_SPEED_MAX_M_S
from host_ai.skills.command import CommandError, RobotCommand
from protocol import portable as pp
from protocol.messages import Command


def test_the_firmware_speed_limit_is_the_speed_the_ai_plans_for():
    assert RobotConfig().speed_max_m_s == ROBOT_SPEED_MAX_M_S


def test_the_command_frame_carries_the_rules_kick_speed():
    assert pp.KICK_RAW_MAX / pp.KICK_PER_M_S >= KICK_SPEED_MAX_M_S
    frame = pp.encode_command_into(bytearray(pp.COMMAND_LEN), Command(kick_m_s=KICK_SPEED_MAX_M_S))
    assert pp.decode_command_into(Command(), frame).kick_m_s == KICK_SPEED_MAX_M_S


def test_a_robot_command_accepts_the_rules_kick_speed_and_nothing_faster():
    assert RobotCommand(kick_m_s=KICK_SPEED_MAX_M_S).kick_m_s == KICK_SPEED_MAX_M_S
    with pytest.raises(CommandError):
        RobotCommand(kick_m_s=KICK_SPEED_MAX_M_S + 0.01)
