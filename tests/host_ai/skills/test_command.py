"""RobotCommand validation and its body-frame velocity."""

import math

import numpy as np
import pytest

from host_ai.geometry import vec
from host_ai.skills.command import CommandError, RobotCommand


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(target_pos_m=vec(0, 0), vel_m_s=vec(1, 0)),
        dict(target_heading_rad=0.0, omega_rad_s=1.0),
        dict(vel_m_s=vec(math.nan, 0.0)),
        dict(target_pos_m=(1.0, 2.0, 3.0)),
        dict(target_heading_rad=math.inf),
        dict(kick_m_s=7.0),
        dict(kick_m_s=-1.0),
    ],
)
def test_contradictory_or_non_finite_commands_are_refused(kwargs):
    with pytest.raises(CommandError):
        RobotCommand(**kwargs)


def test_body_velocity_is_the_world_velocity_seen_from_the_robot():
    command = RobotCommand(vel_m_s=vec(0.0, 1.0))
    vx, vy = command.body_velocity(math.pi / 2)
    assert np.allclose((vx, vy), (1.0, 0.0))


def test_a_point_command_has_no_body_velocity():
    with pytest.raises(CommandError):
        RobotCommand(target_pos_m=vec(0, 0)).body_velocity(0.0)
