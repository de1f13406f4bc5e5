"""The Active role's action layer and its commands, and one full play on the simulator."""

import math

import numpy as np

from host_ai.geometry import angle_of, vec
from host_ai.roles.active import Action, ActiveRole
from host_ai.skills.command import RobotCommand
from host_ai.world.state import BallState, RobotState, WorldState
from sim.physics import SkillSim


def _world(ball_pos, ours, theirs=(), has_ball=False, heading=0.0):
    our_robots = {i: RobotState(i, vec(*p), heading if i == 0 else 0.0, has_ball=has_ball and i == 0)
                  for i, p in enumerate(ours)}
    their_robots = {10 + i: RobotState(10 + i, vec(*p), 0.0) for i, p in enumerate(theirs)}
    return WorldState(0.0, BallState(vec(*ball_pos), vec(0.0, 0.0)), our_robots, their_robots)


def test_an_open_goal_close_by_is_shot_at():
    action = ActiveRole().choose_action(_world((3.0, 0.0), [(2.8, 0.0)]), 0)
    assert action.kind == "shoot"
    assert action.target_m[0] == 6.0 and abs(action.target_m[1]) < 0.9
    assert action.kick_m_s == 6.0


def test_a_walled_goal_and_a_free_attacker_make_a_pass():
    wall = [(5.0, y) for y in np.arange(-1.2, 1.3, 0.2)]
    world = _world((0.0, 0.0), [(-0.2, 0.0), (3.5, 3.0)], theirs=wall)
    action = ActiveRole().choose_action(world, 0)
    assert action.kind == "pass" and action.receiver_id == 1
    assert 2.0 < action.kick_m_s <= 6.5


def test_with_nothing_open_the_active_robot_dribbles():
    wall = [(5.0, y) for y in np.arange(-1.2, 1.3, 0.2)]
    action = ActiveRole().choose_action(_world((0.0, 0.0), [(-0.2, 0.0)], theirs=wall), 0)
    assert action.kind == "dribble"
    assert math.isclose(float(np.hypot(*action.target_m)), 1.0)


def test_the_current_action_stays_unless_clearly_beaten():
    role = ActiveRole()
    world = _world((3.0, 0.0), [(2.8, 0.0)])
    best = role.choose_action(world, 0)
    role.action = Action(best.kind, best.target_m, best.score * 0.95, best.kick_m_s)
    kept = role.choose_action(world, 0)
    assert kept.kind == best.kind
    role.action = Action("dribble", vec(4.0, 0.0), 0.1)
    assert role.choose_action(world, 0).kind == "shoot"


def test_holding_the_ball_facing_the_goal_kicks():
    world = _world((3.0965, 0.0), [(3.0, 0.0)], has_ball=True, heading=0.0)
    command = ActiveRole().step(world, 0)
    assert command.kick_m_s == 6.0


def test_holding_the_ball_facing_away_turns_first():
    world = _world((2.9035, 0.0), [(3.0, 0.0)], has_ball=True, heading=math.pi)
    command = ActiveRole().step(world, 0)
    assert command.kick_m_s == 0.0 and abs(command.omega_rad_s) > 0.0


def test_without_the_ball_it_runs_get_ball_towards_the_action():
    world = _world((3.0, 0.0), [(1.0, 1.0)])
    role = ActiveRole()
    command = role.step(world, 0)
    assert command.kick_m_s == 0.0
    assert role.get_ball.last_mode[0] in ("open", "closed_side", "closed_back")


def test_the_active_robot_collects_a_moving_ball_and_scores():
    sim = SkillSim()
    sim.add_robot(0, vec(-3.0, -2.0), 0.0)
    sim.add_robot(5, vec(4.0, 2.5), math.pi, ours=False)
    sim.command(5, RobotCommand(vel_m_s=vec(0.0, 0.0)), ours=False)
    sim.set_ball(vec(0.0, 1.0), vec(-1.0, 1.5))
    role = ActiveRole()
    scored = False
    while sim.t_s < 10.0 and not scored:
        sim.command(0, role.step(sim.world(), 0))
        sim.step()
        scored = sim.ball.pos_m[0] > 6.0 and abs(sim.ball.pos_m[1]) < 0.9
    assert scored
    assert angle_of(vec(1.0, 0.0)) == 0.0


def test_without_a_ball_the_active_robot_stands_still():
    world = WorldState(0.0, None, {0: RobotState(0, vec(0.0, 0.0), 0.0)}, {})
    command = ActiveRole().step(world, 0)
    assert np.allclose(command.vel_m_s, 0.0)


def test_a_far_shot_through_a_narrow_gap_waits_for_a_finer_aim():
    wall = [(5.0, y) for y in (-0.6, -0.4, -0.2, 0.0, 0.2, 0.4)]
    world = _world((1.0965, 0.0), [(1.0, 0.0)], theirs=wall, has_ball=True)
    role = ActiveRole()
    action = role.choose_action(world, 0)
    assert action.kind == "shoot" and action.aim_tolerance_rad < math.radians(1.0)
    robot = world.ours[0]
    robot.heading_rad = angle_of(action.target_m - robot.pos_m) + math.radians(2.0)
    world.ball.pos_m = robot.pos_m + 0.0965 * np.array([math.cos(robot.heading_rad), math.sin(robot.heading_rad)])
    assert role.step(world, 0).kick_m_s == 0.0


def test_a_teammate_in_front_of_the_goal_blocks_the_shot_like_an_opponent():
    def shot(world):
        return next(a for a in ActiveRole().candidate_actions(world, 0) if a.kind == "shoot")

    alone = shot(_world((3.0, 0.0), [(2.8, 0.0)]))
    blocker = (5.0, float(alone.target_m[1]) * 2.0 / 3.0)
    ours = shot(_world((3.0, 0.0), [(2.8, 0.0), blocker]))
    theirs = shot(_world((3.0, 0.0), [(2.8, 0.0)], theirs=[blocker]))
    assert abs(ours.target_m[1] - alone.target_m[1]) > 0.1
    assert np.allclose(ours.target_m, theirs.target_m)


def test_holding_the_ball_for_a_shot_it_keeps_the_shot_against_a_somewhat_better_pass():
    role = ActiveRole()
    world = _world((3.0965, 0.0), [(3.0, 0.0)], has_ball=True, heading=math.pi / 2)
    best = role.choose_action(world, 0)
    role.get_ball.last_mode[0] = "hold"
    role.action = Action(best.kind, best.target_m, best.score / 1.5, best.kick_m_s)
    assert role.choose_action(world, 0).kind == best.kind  # 1.5x better is not enough while aiming
    role.get_ball.last_mode[0] = "open"
    role.action = Action("dribble", vec(4.0, 0.0), best.score / 1.5)
    assert role.choose_action(world, 0).kind == "shoot"


def test_a_dribble_keeps_its_spot_until_the_ball_gets_there():
    role = ActiveRole()
    role.action = Action("dribble", vec(1.0, 0.0), 0.5)
    halfway = _world((0.5, 0.0), [(0.4035, 0.0)], has_ball=True)
    kept = role._refreshed_current(role.candidate_actions(halfway, 0), halfway.ball.pos_m)
    assert kept is not None and np.allclose(kept.target_m, (1.0, 0.0))  # not 1 m ahead of the ball again
    there = _world((0.9, 0.0), [(0.8035, 0.0)], has_ball=True)
    assert role._refreshed_current(role.candidate_actions(there, 0), there.ball.pos_m) is None
