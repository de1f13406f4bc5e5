"""The skill simulator's capture rule, bounces, carrying, kicking and walls."""

import math

import numpy as np

from host_ai.geometry import vec
from host_ai.skills.command import RobotCommand
from sim.physics import SkillSim


def _sim_with_robot(heading_rad=0.0):
    sim = SkillSim()
    sim.add_robot(0, vec(0.0, 0.0), heading_rad)
    sim.command(0, RobotCommand(vel_m_s=vec(0.0, 0.0)))
    return sim


def _run(sim, seconds):
    for _ in range(int(seconds * 60)):
        sim.step()


def test_a_slow_ball_into_the_dribbler_is_captured():
    sim = _sim_with_robot()
    sim.set_ball(vec(0.6, 0.0), vec(-1.5, 0.0))
    _run(sim, 0.6)
    assert sim.holds_ball(0)
    assert np.hypot(*sim.ball.pos_m) < 0.12


def test_a_fast_ball_bounces_off_the_front():
    sim = _sim_with_robot()
    sim.set_ball(vec(0.4, 0.0), vec(-3.5, 0.0))
    _run(sim, 0.3)
    assert not sim.holds_ball(0)
    assert sim.ball.vel_m_s[0] > 0.0


def test_a_ball_hitting_the_back_bounces_and_is_not_captured():
    sim = _sim_with_robot()
    sim.set_ball(vec(-0.5, 0.0), vec(1.5, 0.0))
    _run(sim, 0.8)
    assert not sim.holds_ball(0)
    assert sim.ball.vel_m_s[0] < 0.0


def test_a_ball_beside_the_dribbler_is_not_captured():
    sim = _sim_with_robot()
    sim.set_ball(vec(0.5, 0.06), vec(-1.0, 0.0))
    _run(sim, 0.6)
    assert not sim.holds_ball(0)


def test_a_held_ball_moves_with_the_robot_and_is_kicked_along_the_heading():
    sim = _sim_with_robot()
    sim.set_ball(vec(0.3, 0.0), vec(-0.8, 0.0))
    _run(sim, 0.5)
    sim.command(0, RobotCommand(vel_m_s=vec(0.0, 1.0), omega_rad_s=1.0))
    _run(sim, 0.5)
    robot = sim.robots[(True, 0)]
    assert sim.holds_ball(0)
    offset = sim.ball.pos_m - robot.pos_m
    assert abs(math.atan2(offset[1], offset[0]) - robot.heading_rad) < 1e-6
    sim.command(0, RobotCommand(vel_m_s=vec(0.0, 0.0), omega_rad_s=0.0, kick_m_s=5.0))
    sim.step()
    assert not sim.holds_ball(0)
    assert np.hypot(*sim.ball.vel_m_s) > 4.5


def test_turning_too_fast_drops_the_ball():
    sim = _sim_with_robot()
    sim.set_ball(vec(0.3, 0.0), vec(-0.8, 0.0))
    _run(sim, 0.5)
    sim.command(0, RobotCommand(vel_m_s=vec(0.0, 0.0), omega_rad_s=8.0))
    _run(sim, 0.5)
    assert not sim.holds_ball(0)


def test_the_wall_bounces_the_ball_back():
    sim = SkillSim()
    sim.set_ball(vec(6.4, 0.0), vec(2.0, 0.0))
    _run(sim, 0.3)
    assert sim.ball.vel_m_s[0] < 0.0
    assert sim.ball.pos_m[0] < 6.7


def test_world_reports_the_holder():
    sim = _sim_with_robot()
    sim.set_ball(vec(0.3, 0.0), vec(-0.8, 0.0))
    _run(sim, 0.5)
    world = sim.world()
    assert world.ours[0].has_ball and world.ball is not None
