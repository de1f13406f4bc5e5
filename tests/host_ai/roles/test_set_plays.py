"""Set plays: every spot legal for its state (ball distance, zones, our half, the penalty line),
the goalkeeper on its line at their penalty, the kicker at the ball, robots sent off by a card."""

import math

import numpy as np
import pytest

from host_ai.field import Field
from host_ai.game.rules import PENALTY_BEHIND_M, STOP_BALL_DISTANCE_M
from host_ai.game.state import GameTracker
from host_ai.geometry import norm, vec
from host_ai.roles.set_plays import _same_side
from host_ai.roles.team import TeamAI
from host_ai.ssl.referee import RefereeInput
from host_ai.world.state import BallState, RobotState, WorldState
from tests.host_ai.ssl.test_referee import referee_packet

FIELD = Field()
R = FIELD.robot_radius_m


def _world(ball=(0.5, 0.3), opponents=None):
    rng = np.random.default_rng(5)
    ours = {i: RobotState(i, vec(*rng.uniform([-5.0, -3.5], [4.0, 3.5])), 0.0) for i in range(1, 11)}
    ours[0] = RobotState(0, vec(-5.6, 0.0), 0.0)
    theirs = opponents or {i: RobotState(i, vec(2.0 + 0.3 * i, -3.0 + 0.6 * i), math.pi) for i in range(11)}
    return WorldState(1.0, BallState(vec(*ball), np.zeros(2)), ours, theirs, FIELD)


def _play(commands_in_order, world, **packet):
    referee, tracker, team = RefereeInput("yellow"), GameTracker(FIELD), TeamAI(goalie_id=0)
    for counter, command in enumerate(commands_in_order, start=1):
        referee.feed(referee_packet(command, counter, **packet))
        game = tracker.update(referee.state, world)
    return game, team.step(world, game), team


def _targets(commands):
    return {i: c.target_pos_m for i, c in commands.items() if c.target_pos_m is not None}


@pytest.mark.parametrize("command", ["STOP", "DIRECT_FREE_BLUE", "BALL_PLACEMENT_BLUE"])
def test_keep_away_states_put_every_spot_outside_the_balls_circle_and_the_zones(command):
    world = _world()
    game, commands, _ = _play([command], world, position_mm=(-2000.0, -2000.0))
    targets = _targets(commands)
    assert len(targets) == 11
    for robot_id, spot in targets.items():
        assert norm(spot - world.ball.pos_m) - R >= STOP_BALL_DISTANCE_M
        assert not game.zones.contains(spot, robot_id)
    spots = list(targets.values())
    assert min(norm(a - b) for k, a in enumerate(spots) for b in spots[k + 1:]) >= 0.3


def test_crowding_opponents_do_not_pull_our_spots_into_the_circle():
    ring = {i: RobotState(i, vec(0.5 + 0.7 * math.cos(a), 0.3 + 0.7 * math.sin(a)), 0.0)
            for i, a in enumerate(np.linspace(0.0, 2 * math.pi, 11, endpoint=False))}
    world = _world(opponents=ring)
    game, commands, _ = _play(["STOP"], world)
    for spot in _targets(commands).values():
        assert norm(spot - world.ball.pos_m) - R >= STOP_BALL_DISTANCE_M


def test_kickoff_spots_are_in_our_half_outside_the_circle_and_the_kicker_waits_at_the_ball():
    world = _world(ball=(0.0, 0.0))
    game, commands, _ = _play(["PREPARE_KICKOFF_YELLOW"], world)
    for robot_id, spot in _targets(commands).items():
        if robot_id == game.ball_robot:
            assert norm(spot) < FIELD.centre_circle_radius_m and spot[0] < 0.0
            continue
        assert spot[0] + R < 0.0 and norm(spot) - R > FIELD.centre_circle_radius_m


def test_the_kicker_waits_behind_the_ball_until_normal_start_then_plays_it():
    held = _world(ball=(0.0, 0.0))
    held.ours[5] = RobotState(5, vec(-(0.075 + 0.0215), 0.0), 0.0, has_ball=True)
    game, commands, _ = _play(["PREPARE_KICKOFF_YELLOW"], held)
    assert game.ball_robot == 5 and not game.kick_allowed
    assert commands[5].target_pos_m is not None and not commands[5].dribbler and commands[5].kick_m_s == 0.0
    game, commands, team = _play(["PREPARE_KICKOFF_YELLOW", "NORMAL_START"], held)
    assert game.kick_allowed and team.active.action.kind in ("shoot", "pass")  # never a dribble
    assert commands[5].dribbler or commands[5].kick_m_s > 0.0


def test_their_penalty_puts_our_keeper_on_its_line_and_the_rest_a_metre_behind_the_ball():
    world = _world(ball=(-2.0, 0.0))
    game, commands, _ = _play(["PREPARE_PENALTY_BLUE"], world)
    targets = _targets(commands)
    assert abs(targets[0][0] + FIELD.half_length_m) < R
    for robot_id, spot in targets.items():
        if robot_id != 0:
            assert spot[0] - R - world.ball.pos_m[0] >= PENALTY_BEHIND_M


def test_our_penalty_keeps_everyone_but_the_kicker_and_keeper_behind_the_line():
    world = _world(ball=(2.0, 0.0))
    game, commands, _ = _play(["PREPARE_PENALTY_YELLOW"], world)
    for robot_id, spot in _targets(commands).items():
        if robot_id not in (0, game.ball_robot):
            assert world.ball.pos_m[0] - (spot[0] + R) >= PENALTY_BEHIND_M


def test_our_placement_gives_the_placer_the_place_ball_skill_and_the_rest_keep_away():
    world = _world(ball=(1.0, 1.0))
    game, commands, team = _play(["BALL_PLACEMENT_YELLOW"], world, position_mm=(-1000.0, 2000.0))
    placer = game.ball_robot
    assert team.set_plays.place_ball.mode(placer) == "fetch"
    for robot_id, spot in _targets(commands).items():
        if robot_id != placer:
            assert norm(spot - world.ball.pos_m) - R >= STOP_BALL_DISTANCE_M


def test_a_timeout_parks_the_team_by_our_touch_line():
    game, commands, _ = _play(["TIMEOUT_YELLOW"], _world())
    for spot in _targets(commands).values():
        assert spot[1] < -FIELD.half_width_m + 0.5 and spot[0] < 0.0


def test_a_card_sends_off_the_robot_nearest_a_touch_line_never_the_keeper():
    world = _world()
    game, commands, team = _play(["STOP"], world)  # referee_packet: yellow may field 11
    assert team.set_plays.leaving == set()
    world.ours[11] = RobotState(11, vec(-3.0, 4.3), 0.0)  # a twelfth robot, next to the touch line
    game, commands, team = _play(["STOP"], world)
    assert team.set_plays.leaving == {11} and 11 not in team.roles
    assert commands[11].target_pos_m is None or commands[11].target_pos_m[1] > 4.3
    out = WorldState(1.0, world.ball, {**world.ours, 11: RobotState(11, vec(-3.0, 4.6), 0.0)}, world.theirs, FIELD)
    assert _play(["STOP"], out)[1][11].vel_m_s[1] > 0.0  # past the line: straight out


def test_in_stop_before_our_free_kick_the_nearest_robot_waits_behind_the_ball():
    world = _world(ball=(1.0, 0.5))
    game, commands, _ = _play(["STOP"], world, next_command="DIRECT_FREE_YELLOW")
    targets = _targets(commands)
    nearest = min((i for i in targets if i != 0), key=lambda i: norm(world.ours[i].pos_m - world.ball.pos_m))
    spot = targets[nearest]
    assert norm(spot - world.ball.pos_m) - R >= STOP_BALL_DISTANCE_M
    assert spot[0] < world.ball.pos_m[0]  # on our side of it, facing their goal
    _, plain, _ = _play(["STOP"], world)
    assert norm(_targets(plain)[nearest] - spot) > 0.1  # without the announcement it stands elsewhere


def test_at_their_placement_a_spot_across_the_balls_path_is_mirrored_to_the_robots_side():
    a, b = vec(3.0, 2.0), vec(-3.0, -2.0)
    here, across = vec(1.0, -1.0), vec(-1.0, 1.0)  # either side of the line, beside the segment
    mirrored = _same_side(across, here, a, b)
    assert mirrored == pytest.approx(vec(7.0 / 13.0, -17.0 / 13.0))  # across y = 2x/3
    assert _same_side(vec(1.5, -1.0), here, a, b) == pytest.approx(vec(1.5, -1.0))  # same side: kept
    assert _same_side(vec(-6.0, -3.0), here, a, b) == pytest.approx(vec(-6.0, -3.0))  # beyond the end: kept


def test_a_robot_ahead_of_a_rolling_ball_in_stop_steps_aside_not_along_its_path():
    world = _world(ball=(0.0, 0.0))
    world = WorldState(1.0, BallState(vec(0.0, 0.0), vec(3.5, 0.0)), {**world.ours, 5: RobotState(5, vec(0.45, 0.05), 0.0)},
                       world.theirs, FIELD)
    game, commands, _ = _play(["STOP"], world)
    spot = commands[5].target_pos_m
    assert abs(spot[1]) > 0.5  # out of the ball's path sideways
    assert not game.zones.contains(spot, 5)


def test_a_robot_in_the_circle_behind_a_ring_of_opponents_gets_a_spot_in_a_gap_either_side():
    ball = vec(0.5, 0.3)
    ring = {i: RobotState(i, ball + 0.67 * vec(math.cos(a), math.sin(a)), 0.0)
            for i, a in enumerate(np.radians([-160.0, -125.0, -90.0, -55.0, -20.0]))}  # below the ball
    world = _world(ball=tuple(ball), opponents=ring)
    world.ours[5] = RobotState(5, ball + vec(0.0, -0.3), 0.0)  # inside the circle, the ring behind it
    game, commands, _ = _play(["STOP"], world)
    spot = commands[5].target_pos_m
    assert min(norm(spot - o.pos_m) for o in ring.values()) >= 0.3
    assert norm(spot - ball) - R >= STOP_BALL_DISTANCE_M


def test_a_spot_inside_their_defense_area_leaves_it_by_the_side_the_robot_is_on():
    world = _world(ball=(5.7, -1.6))
    world.ours[3] = RobotState(3, vec(3.5, -0.6), 0.0)  # in front of their area
    game, _, team = _play(["STOP"], world)
    spot = team.set_plays.legal_spot(world, game, 3, vec(4.75, -1.45), [])
    assert not game.zones.contains(spot, 3)
    assert spot[0] < game.zones.rects[0][0] and spot[1] == pytest.approx(-1.45)  # the front, not the side


def test_a_robot_sent_off_steps_along_the_touch_line_away_from_a_ball_that_rolled_to_it():
    world = _world(ball=(3.0, 4.55))
    world.ours[5] = RobotState(5, vec(2.77, FIELD.half_width_m + 0.45), 0.0)  # waiting outside
    game, _, team = _play(["STOP"], world)
    command = team.set_plays.leave_command(world, 5, game)
    assert command.vel_m_s[0] < 0.0 and command.vel_m_s[1] == 0.0  # along the line, away from the ball
    far = _world(ball=(0.0, 0.0))
    far.ours[5] = world.ours[5]
    assert not np.any(team.set_plays.leave_command(far, 5, game).vel_m_s)  # it just waits
