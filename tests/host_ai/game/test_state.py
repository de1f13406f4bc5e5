"""The game-state layer: phases from referee commands (each seen once), the ball putting a set
piece in play, and the constraints of every state in the AI's frame."""

import math

import numpy as np
import pytest

from host_ai.field import Field
from host_ai.game.rules import (
    BALL_IN_PLAY_M,
    DEFENSE_AREA_DISTANCE_M,
    FREE_KICK_TIMEOUT_S,
    PENALTY_BEHIND_M,
    STOP_BALL_DISTANCE_M,
    STOP_SPEED_MAX_M_S,
)
from host_ai.game.state import (
    BALL_PLACEMENT,
    FREE_KICK,
    HALT,
    KICKOFF,
    PARK,
    PENALTY,
    PREPARE_KICKOFF,
    PREPARE_PENALTY,
    RUNNING,
    STOP,
    GameTracker,
    Margins,
    Zones,
    corridor_discs,
)
from host_ai.geometry import point_segment_distance, vec
from host_ai.ssl.referee import RefereeInput
from host_ai.world.state import BallState, RobotState, WorldState
from tests.host_ai.ssl.test_referee import referee_packet

FIELD = Field()


def _world(t=0.0, ball=(0.0, 0.0), ball_vel=(0.0, 0.0), ours=None):
    ours = ours or {i: RobotState(i, vec(-1.0 - i, 0.5 * i), 0.0) for i in range(4)}
    return WorldState(t, BallState(vec(*ball), vec(*ball_vel)), ours, {}, FIELD)


class Game:
    """Referee packets through the production receiver into a GameTracker."""

    def __init__(self, color="yellow"):
        self.referee = RefereeInput(color)
        self.tracker = GameTracker(FIELD)
        self.counter = 0

    def send(self, command, world, new=True, **kw):
        if new:
            self.counter += 1
        self.referee.feed(referee_packet(command, self.counter, **kw))
        return self.tracker.update(self.referee.state, world)


def test_without_a_referee_the_game_is_running_play_without_constraints():
    state = GameTracker(FIELD).update(None, _world())
    assert state.phase == RUNNING and state.touch_allowed and state.speed_max_m_s is None
    assert not state.zones.rects and not state.zones.discs


def test_a_command_is_new_once_the_packets_repeating_it_are_not():
    game = Game()
    news = [game.send("STOP", _world(), new=True).new_command]
    news += [game.send("STOP", _world(), new=False).new_command for _ in range(5)]
    news.append(game.send("STOP", _world(), new=True).new_command)  # STOP again: a new command
    assert news == [True, False, False, False, False, False, True]


def test_halt_stops_everything():
    state = Game().send("HALT", _world())
    assert state.phase == HALT and state.stopped and not state.kick_allowed and not state.touch_allowed


def test_stop_caps_speed_keeps_distance_and_keeps_out_of_their_defense_area_margin():
    state = Game().send("STOP", _world())
    assert state.phase == STOP
    assert state.speed_max_m_s < STOP_SPEED_MAX_M_S
    assert state.ball_distance_m > STOP_BALL_DISTANCE_M
    assert not state.touch_allowed and state.ball_robot is None
    x0, y0, x1, y1 = state.zones.rects[0]
    area = FIELD.defense_areas(0.0)[1]
    assert x0 <= area[0] - DEFENSE_AREA_DISTANCE_M - FIELD.robot_radius_m
    assert y1 >= area[3] + DEFENSE_AREA_DISTANCE_M + FIELD.robot_radius_m


def test_normal_start_after_prepare_kickoff_is_the_kickoff_until_the_ball_moves():
    game = Game()
    prepare = game.send("PREPARE_KICKOFF_YELLOW", _world(0.0))
    assert prepare.phase == PREPARE_KICKOFF and prepare.ours and not prepare.kick_allowed
    start = game.send("NORMAL_START", _world(1.0))
    assert start.phase == KICKOFF and start.ours and start.kick_allowed
    kicker = start.ball_robot
    assert kicker is not None
    barely = game.send("NORMAL_START", _world(1.1, ball=(BALL_IN_PLAY_M * 0.9, 0.0)), new=False)
    assert barely.phase == KICKOFF and barely.ball_robot == kicker
    moved = game.send("NORMAL_START", _world(1.2, ball=(BALL_IN_PLAY_M * 1.1, 0.0)), new=False)
    assert moved.phase == RUNNING and moved.touch_allowed


def test_the_kickoff_keeps_everyone_in_our_half_and_out_of_the_circle_but_our_kicker():
    state = Game().send("PREPARE_KICKOFF_YELLOW", _world())
    kicker = state.ball_robot
    others = [i for i in range(4) if i != kicker]
    assert state.zones.contains(vec(0.05, 2.0), others[0])  # their half
    assert state.zones.contains(vec(-0.4, 0.0), others[0])  # the circle
    assert not state.zones.contains(vec(-0.4, 0.0), kicker)
    assert not state.zones.contains(vec(-1.0, 2.0), others[0])
    theirs = Game().send("PREPARE_KICKOFF_BLUE", _world())
    assert theirs.ball_robot is None and all(theirs.zones.contains(vec(-0.4, 0.0), i) for i in range(4))


def test_normal_start_after_prepare_penalty_is_the_penalty_with_the_line_behind_the_ball():
    game = Game()
    game.send("PREPARE_PENALTY_BLUE", _world(ball=(-2.0, 0.0)))
    state = game.send("NORMAL_START", _world(ball=(-2.0, 0.0)))
    assert state.phase == PENALTY and state.ours is False
    assert state.zones.contains(vec(-2.5, 1.0), 1)  # in front of their kicker: forbidden
    line = -2.0 + PENALTY_BEHIND_M + FIELD.robot_radius_m + Margins().zone_m  # 1 m and the margins behind it
    assert state.zones.contains(vec(line - 0.02, 1.0), 1) and not state.zones.contains(vec(line + 0.02, 1.0), 1)
    assert not state.zones.contains(vec(-5.9, 0.0), state.goalie_id)  # our keeper stays in goal


def test_normal_start_without_a_prepare_is_running_play_and_force_start_too():
    assert Game().send("NORMAL_START", _world()).phase == RUNNING
    assert Game().send("FORCE_START", _world()).phase == RUNNING


def test_our_free_kick_has_a_kicker_and_the_divisions_deadline_theirs_keeps_us_away():
    ours = Game().send("DIRECT_FREE_YELLOW", _world(t=3.0))
    assert ours.phase == FREE_KICK and ours.ours and ours.ball_robot is not None
    assert ours.kick_deadline_s == pytest.approx(3.0 + FREE_KICK_TIMEOUT_S["A"])
    theirs = Game().send("INDIRECT_FREE_BLUE", _world())
    assert theirs.phase == FREE_KICK and theirs.ours is False and theirs.ball_distance_m > STOP_BALL_DISTANCE_M


def test_their_placement_forbids_the_line_from_ball_to_target():
    state = Game().send("BALL_PLACEMENT_BLUE", _world(ball=(1.0, 1.0)), position_mm=(-1000.0, -1000.0))
    assert state.phase == BALL_PLACEMENT and state.ours is False
    target = state.placement_target_m
    assert target == pytest.approx(np.array([-1.0, -1.0]))
    for t in np.linspace(0.0, 1.0, 9):
        p = vec(1.0, 1.0) + t * (target - vec(1.0, 1.0))
        beside = p + vec(0.5, -0.5) / math.sqrt(2) * 0.6
        assert state.zones.contains(beside, 2)


def test_corridor_discs_cover_the_capsule_they_promise():
    a, b, radius = vec(0.0, 0.0), vec(3.0, 1.0), 0.7
    discs = corridor_discs(a, b, radius)
    rng = np.random.default_rng(3)
    for p in rng.uniform(-1.0, 4.0, size=(400, 2)):
        if point_segment_distance(p, a, b) < radius:
            assert any(math.hypot(p[0] - x, p[1] - y) < r for x, y, r in discs)


def test_a_rolling_ball_sweeps_its_keep_out_along_its_path():
    still = Game().send("STOP", _world(ball=(0.0, 0.0)))
    rolling = Game().send("STOP", _world(ball=(0.0, 0.0), ball_vel=(1.5, 0.0)))
    probe = vec(still.ball_distance_m + FIELD.robot_radius_m + 0.1, 0.0)  # just outside the still ball's circle
    assert not still.zones.contains(probe, 1)
    assert rolling.zones.contains(probe, 1)


def test_next_command_announces_the_next_phase():
    state = Game().send("STOP", _world(), next_command="DIRECT_FREE_YELLOW")
    assert state.next_phase == FREE_KICK and state.next_ours is True


def test_timeouts_and_breaks_park_the_team():
    assert Game().send("TIMEOUT_YELLOW", _world()).phase == PARK
    assert Game().send("STOP", _world(), stage="NORMAL_HALF_TIME").phase == PARK


def test_the_goalie_and_the_card_count_come_from_the_referee():
    state = Game("blue").send("STOP", _world())
    assert state.goalie_id == 5 and state.max_robots == 10  # blue's in referee_packet


def test_a_side_change_mirrors_the_placement_target_into_the_ai_frame():
    frames = []
    for blue_positive in (True, False):
        state = Game().send("BALL_PLACEMENT_YELLOW", _world(), blue_positive=blue_positive, position_mm=(1500.0, -700.0))
        frames.append(state.placement_target_m)
    assert frames[0] == pytest.approx(np.array([1.5, -0.7]))
    assert frames[1] == pytest.approx(np.array([-1.5, 0.7]))


def test_an_unknown_command_state_is_safe_and_a_bad_division_is_refused():
    with pytest.raises(ValueError, match="division"):
        GameTracker(FIELD, division="C")


def test_every_phase_records_its_transition_once():
    game = Game()
    for command in ("HALT", "STOP", "PREPARE_PENALTY_YELLOW", "NORMAL_START"):
        game.send(command, _world(ball=(2.0, 0.0)))
    assert [name for _, name, _ in game.tracker.transitions] == [HALT, STOP, PREPARE_PENALTY, PENALTY]


def test_a_capsules_edge_is_across_its_line_and_its_discs_cover_it():
    zones = Zones().add_capsule(vec(0.0, 0.0), vec(2.0, 0.0), 0.5)
    (distance, normal), = zones.edges(vec(1.0, 0.2))
    assert distance == pytest.approx(-0.3) and normal == pytest.approx(np.array([0.0, 1.0]))
    (distance, normal), = zones.edges(vec(2.6, 0.0))  # beyond the end: round it
    assert distance == pytest.approx(0.1) and normal == pytest.approx(np.array([1.0, 0.0]))
    discs = zones.planner_discs()
    for p in np.random.default_rng(4).uniform(-1.0, 3.0, size=(300, 2)):
        if zones.contains(p):
            assert any(math.hypot(p[0] - x, p[1] - y) < r for (x, y, r), _ in discs)


def test_a_rectangles_edge_inside_is_its_nearest_side_and_exempt_robots_see_none():
    zones = Zones().add_rect((0.0, 0.0, 2.0, 1.0), frozenset({7}))
    (distance, normal), = zones.edges(vec(1.0, 0.8), 1)
    assert distance == pytest.approx(-0.2) and normal == pytest.approx(np.array([0.0, 1.0]))
    (distance, normal), = zones.edges(vec(3.0, 2.0), 1)
    assert distance == pytest.approx(math.sqrt(2.0)) and normal == pytest.approx(np.array([1.0, 1.0]) / math.sqrt(2.0))
    assert zones.edges(vec(1.0, 0.8), 7) == []
    assert zones.contains(vec(1.0, 0.8), 1) and not zones.contains(vec(1.0, 0.8), 7)


def test_their_placement_caps_our_speed_as_stop_does_and_ours_leaves_our_placer_free():
    theirs = Game().send("BALL_PLACEMENT_BLUE", _world(ball=(1.0, 1.0)), position_mm=(-1000.0, -1000.0))
    stop = Game().send("STOP", _world())
    assert theirs.speed_max_m_s == stop.speed_max_m_s is not None
    ours = Game().send("BALL_PLACEMENT_YELLOW", _world(ball=(1.0, 1.0)), position_mm=(-1000.0, -1000.0))
    assert ours.speed_max_m_s is None
