"""The skill simulator's capture rule, bounces, carrying, kicking and walls, and its clock."""

import math

import numpy as np

from host_ai.geometry import vec
from host_ai.skills.command import RobotCommand
from sim.hal import ManualClock
from sim.physics import SkillSim
from sim_radio.engine import Simulator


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


def test_standalone_its_own_clock_moves_one_frame_per_step_without_drift():
    sim = SkillSim()
    assert sim.owns_clock and sim.t_s == 0.0
    seen_us = []
    for _ in range(60 * 100):
        sim.step()
        seen_us.append(sim.clock.now_us)
    assert seen_us[0] == 16_667 and seen_us[1] == 33_333 and seen_us[2] == 50_000
    assert seen_us[59] == 1_000_000 and seen_us[-1] == 100_000_000
    assert sim.t_s == 100.0 and sim.world().t_s == 100.0


def test_on_a_clock_it_does_not_own_it_reads_the_time_and_leaves_moving_it_to_the_owner():
    clock = ManualClock(now_us=5_000_000)
    sim = SkillSim(clock=clock)
    sim.step()
    sim.step()
    assert not sim.owns_clock and clock.now_us == 5_000_000 and sim.t_s == 5.0
    simulator = Simulator()
    on_simulator = SkillSim(clock=simulator, frame_dt_s=0.01, substeps=2)
    simulator.every(10_000, on_simulator.step)
    simulator.run_until(2_000_000)
    assert on_simulator.t_s == 2.0 and on_simulator.world().t_s == 2.0


def test_the_kick_cooldown_counts_on_the_clock_it_is_given():
    # The no-capture time after a kick is the clock's time plus the cooldown, on a clock that
    # does not start at zero as on one that does.
    for start_us in (0, 7_000_000):
        clock = ManualClock(now_us=start_us)
        sim = SkillSim(clock=clock)
        sim.add_robot(0, vec(0.0, 0.0))
        sim.set_ball(vec(0.3, 0.0), vec(-0.8, 0.0))
        for _ in range(30):
            sim.step()
            clock.advance(16_667)
        assert sim.holds_ball(0)
        sim.command(0, RobotCommand(vel_m_s=vec(0.0, 0.0), kick_m_s=1.0))
        sim.step()
        kicked_at_s = sim.t_s
        assert sim.ball.no_capture_until_s == kicked_at_s + sim.capture.kick_cooldown_s
