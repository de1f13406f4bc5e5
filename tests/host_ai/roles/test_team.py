"""TeamAI: one command per robot, the goalie on its goal mouth, and an 11 v 11 play on the
simulator where the Active robot collects a moving ball and scores while the others take their
spots."""

import math

import numpy as np

from host_ai.geometry import norm, point_segment_distance, vec
from host_ai.roles.assignment import ACTIVE, GOALIE
from host_ai.roles.team import (
    TeamAI,
    active_corridor,
    clear_of_corridor,
    goalie_spot,
    shot_crossing,
)
from host_ai.skills.command import RobotCommand
from host_ai.world.state import BallState, RobotState, WorldState
from sim.physics import SkillSim


def test_the_goalie_stands_between_the_ball_and_the_goal_within_the_posts():
    world = WorldState(0.0, BallState(vec(-3.0, 4.0), vec(0, 0)), {}, {})
    spot = goalie_spot(world)
    assert spot[0] > -6.0 and 0.0 < spot[1] <= 0.9 - 0.09


def test_every_robot_gets_a_command():
    ours = {i: RobotState(i, vec(-5.0 + i, (-1.0) ** i), 0.0) for i in range(6)}
    world = WorldState(0.0, BallState(vec(1.0, 0.5), vec(0, 0)), ours, {})
    team = TeamAI(goalie_id=0)
    commands = team.step(world)
    assert set(commands) == set(ours)
    assert team.roles[0].name == GOALIE
    assert isinstance(commands[0], RobotCommand) and commands[0].target_pos_m is not None


def _eleven_a_side(seed: int) -> SkillSim:
    rng = np.random.default_rng(seed)
    sim = SkillSim()
    for i in range(11):
        sim.add_robot(i, vec(rng.uniform(-5.5, 0.0), rng.uniform(-4.0, 4.0)), 0.0)
    for i in range(11):
        x = rng.uniform(-3.0, 4.5)
        y = rng.uniform(1.5, 4.0) * (1 if i % 2 else -1)
        sim.add_robot(i, vec(x, y), math.pi, ours=False)
        sim.command(i, RobotCommand(vel_m_s=vec(0.0, 0.0)), ours=False)
    return sim


def test_eleven_a_side_the_active_robot_collects_a_moving_ball_and_scores():
    sim = _eleven_a_side(11)
    sim.set_ball(vec(0.5, 0.0), vec(-1.0, 0.8))
    team = TeamAI(goalie_id=0)
    scored = False
    while sim.t_s < 12.0 and not scored:
        for robot_id, command in team.step(sim.world()).items():
            sim.command(robot_id, command)
        sim.step()
        scored = sim.ball.pos_m[0] > 6.0 and abs(sim.ball.pos_m[1]) < 0.9
    assert scored


def test_the_other_roles_settle_on_their_spots():
    sim = _eleven_a_side(12)
    sim.set_ball(vec(1.0, -1.0))
    team = TeamAI(goalie_id=0)
    for _ in range(int(6.0 * 60)):
        for robot_id, command in team.step(sim.world()).items():
            if team.roles[robot_id].name != ACTIVE:
                sim.command(robot_id, command)
        sim.step()
    world = sim.world()
    placed = [
        norm(world.ours[i].pos_m - (goalie_spot(world) if role.name == GOALIE else role.position_m)) < 0.1
        for i, role in team.roles.items()
        if role.name != ACTIVE
    ]
    assert len(placed) == 10 and all(placed)


def test_a_spot_in_the_active_robots_way_moves_out_of_its_corridor():
    world = WorldState(0.0, BallState(vec(1.0, 0.0), vec(-1.0, 0.0)), {}, {})
    corridor = active_corridor(world, vec(-3.0, 0.1))
    in_the_way = clear_of_corridor(vec(-1.0, 0.2), corridor, 0.5, world)
    assert min(point_segment_distance(in_the_way, a, b) for a, b in corridor) >= 0.5 - 1e-9
    assert in_the_way[1] > 0.2  # pushed to the side it was on
    aside = vec(-1.0, 2.0)
    assert np.allclose(clear_of_corridor(aside, corridor, 0.5, world), aside)


def test_nobody_goes_for_a_ball_rolling_into_their_goal():
    ours = {i: RobotState(i, vec(-5.0 + 1.5 * i, 0.3 * (-1.0) ** i), 0.0) for i in range(5)}
    ours[3] = RobotState(3, vec(4.0, 0.05), math.pi)  # right on the ball's way, facing it
    world = WorldState(0.0, BallState(vec(2.0, 0.0), vec(5.0, 0.0)), ours, {})
    assert shot_crossing(world) is not None
    team = TeamAI(goalie_id=0)
    commands = team.step(world)
    active = next(i for i, role in team.roles.items() if role.name == ACTIVE)
    command = commands[active]
    assert command.target_pos_m is not None and command.kick_m_s == 0.0 and not command.dribbler
    assert abs(command.target_pos_m[1]) >= 0.5 - 1e-9  # out of the ball's path, not onto it


def test_a_ball_rolling_wide_of_their_goal_is_no_shot():
    world = WorldState(0.0, BallState(vec(2.0, 2.0), vec(5.0, 0.0)), {}, {})
    assert shot_crossing(world) is None
    world = WorldState(0.0, BallState(vec(2.0, 0.0), vec(-5.0, 0.0)), {}, {})
    assert shot_crossing(world) is None
