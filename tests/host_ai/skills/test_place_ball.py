"""Ball placement on the skill simulator: the ball brought to the target, left at rest within
the rules' tolerance, the robot then clear of it; and the skill's modes."""

import math

import numpy as np
import pytest

from host_ai.game.rules import PLACEMENT_ROBOT_DISTANCE_M, PLACEMENT_TOLERANCE_M
from host_ai.geometry import norm, vec
from host_ai.skills.place_ball import CARRY, CLEAR, FETCH, PlaceBall
from sim.physics import SkillSim


def _place(robot_pos, ball_pos, target, seconds=20.0):
    sim = SkillSim()
    sim.add_robot(0, vec(*robot_pos), heading_rad=0.3)
    sim.set_ball(vec(*ball_pos))
    skill = PlaceBall()
    modes = []
    for _ in range(round(seconds / sim.frame_dt_s)):
        sim.command(0, skill.step(sim.world(), 0, vec(*target)))
        sim.step()
        modes.append(skill.mode(0))
    world = sim.world()
    gap = norm(world.ours[0].pos_m - world.ball.pos_m) - sim.shape.radius_m - sim.field.ball_radius_m
    return world, gap, modes


@pytest.mark.parametrize("robot, ball, target", [
    ((-2.0, -1.0), (0.0, 0.0), (-1.5, 2.0)),   # target behind the robot's side of the ball
    ((1.0, 1.0), (0.0, 0.0), (2.5, -1.5)),
    ((0.0, -3.0), (3.0, 1.0), (-2.0, 1.0)),    # a long carry
])
def test_the_ball_ends_at_rest_within_tolerance_and_the_robot_clear(robot, ball, target):
    world, gap, modes = _place(robot, ball, target)
    assert norm(world.ball.pos_m - vec(*target)) <= PLACEMENT_TOLERANCE_M
    assert world.ball.speed_m_s < 0.05
    assert gap >= PLACEMENT_ROBOT_DISTANCE_M
    assert modes[-1] == CLEAR and CARRY in modes and modes[0] == FETCH


def test_a_ball_already_at_the_target_is_only_stepped_clear_of():
    world, gap, modes = _place((0.6, 0.0), (0.0, 0.0), (0.01, 0.0), seconds=3.0)
    assert CARRY not in modes and modes[-1] == CLEAR
    assert norm(world.ball.pos_m) < 0.03 and gap >= PLACEMENT_ROBOT_DISTANCE_M


def test_the_carry_asks_for_the_dribbler_and_the_clearing_does_not():
    sim = SkillSim()
    sim.add_robot(0, vec(-0.0965, 0.0), heading_rad=0.0)
    sim.set_ball(vec(0.0, 0.0))
    sim.ball.held_by = (True, 0)
    skill = PlaceBall()
    carry = skill.step(sim.world(), 0, vec(2.0, 0.0))
    assert skill.mode(0) == CARRY and carry.dribbler and carry.vel_m_s[0] > 0.0
    skill.reset(0)
    assert skill.mode(0) is None
    assert math.isclose(float(np.hypot(*carry.vel_m_s)), skill.config.carry_speed_m_s)
