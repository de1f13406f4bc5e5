"""host_ai.ssl.referee: new commands by counter, the side and its mirror, the placement target in
metres, team info; and the HALT -> STOP -> PREPARE_KICKOFF -> NORMAL_START sequence over loopback
multicast."""

import math
import select
import time

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from host_ai.ssl.proto.state.ssl_gc_referee_message_pb2 import Referee
from host_ai.ssl.referee import RefereeInput, RefereeReceiver, attack_positive_x, split_command
from host_ai.world.tracker import BallDetection, RobotDetection, Tracker, TrackerConfig, VisionFrame
from tests.host_ai.ssl.helpers import LoopbackSender, loopback_group


def referee_packet(command="HALT", counter=0, stage="NORMAL_FIRST_HALF", blue_positive=None, position_mm=None,
                   next_command=None, events=()) -> bytes:
    m = Referee(packet_timestamp=1_765_000_000_000_000 + counter, command_timestamp=1_765_000_000_000_000,
                stage=Referee.Stage.Value(stage), command=Referee.Command.Value(command), command_counter=counter)
    for team, name, keeper, bots in ((m.yellow, "MRL", 0, 11), (m.blue, "Others", 5, 10)):
        team.name, team.score, team.red_cards, team.yellow_cards = name, 1 if keeper else 2, 0, 0
        team.timeouts, team.timeout_time, team.goalkeeper = 4, 300_000_000, keeper
        team.max_allowed_bots, team.can_place_ball = bots, keeper == 0
    if blue_positive is not None:
        m.blue_team_on_positive_half = blue_positive
    if position_mm is not None:
        m.designated_position.x, m.designated_position.y = position_mm
    if next_command is not None:
        m.next_command = Referee.Command.Value(next_command)
    for event in events:
        m.game_events.add(type=event)
    return m.SerializeToString()


def test_a_new_command_is_detected_by_its_counter_not_its_value():
    referee = RefereeInput("yellow")
    news = [referee.feed(referee_packet(command, counter)).new_command
            for command, counter in (("STOP", 1), ("STOP", 1), ("STOP", 2), ("HALT", 2))]
    assert news == [True, False, True, False]


def test_commands_that_name_a_team_are_split_into_action_and_ours_or_theirs():
    assert split_command("PREPARE_KICKOFF_YELLOW", "yellow") == ("PREPARE_KICKOFF", "ours")
    assert split_command("BALL_PLACEMENT_YELLOW", "blue") == ("BALL_PLACEMENT", "theirs")
    assert split_command("NORMAL_START", "blue") == ("NORMAL_START", None)


def test_our_and_their_team_info():
    state = RefereeInput("blue").feed(referee_packet())
    assert (state.ours.name, state.ours.goalkeeper_id, state.ours.max_allowed_bots, state.ours.can_place_ball) == \
        ("Others", 5, 10, False)
    assert (state.theirs.name, state.theirs.goalkeeper_id, state.theirs.max_allowed_bots) == ("MRL", 0, 11)


@given(st.sampled_from(["yellow", "blue"]), st.booleans())
def test_we_attack_plus_x_exactly_when_our_half_is_the_negative_one(color, blue_positive):
    ours_positive = blue_positive == (color == "blue")
    assert attack_positive_x(color, blue_positive) is (not ours_positive)


def test_the_placement_target_arrives_in_metres_in_both_frames():
    state = RefereeInput("yellow").feed(referee_packet("BALL_PLACEMENT_YELLOW", 3, blue_positive=False,
                                                       position_mm=(1500.0, -2000.0)))
    assert state.designated_position_m == (1.5, -2.0)
    assert state.attack_positive_x is False  # yellow is on the positive half
    assert state.designated_position_ai_m == (-1.5, 2.0)
    assert (state.action, state.for_team) == ("BALL_PLACEMENT", "ours")


def test_malformed_and_incomplete_packets_are_counted_and_skipped():
    referee = RefereeInput("yellow")
    good = referee_packet("STOP", 1)
    assert referee.feed(good[:-4]) is None
    assert referee.feed(Referee(command_counter=3).SerializePartialToString()) is None
    assert (referee.counters.malformed, referee.counters.missing_fields) == (1, 1)
    assert referee.feed(good).command == "STOP"


def test_game_events_are_kept_by_type_name():
    state = RefereeInput("yellow").feed(referee_packet("STOP", 1, events=[28, 6]))
    assert state.game_events == ("BOT_TOO_FAST_IN_STOP", "BALL_LEFT_FIELD_TOUCH_LINE")


def test_a_side_change_mirrors_the_tracked_world():
    tracker = Tracker(TrackerConfig(our_color="yellow", command_latency_s=0.0))
    referee = RefereeInput("yellow", tracker)
    referee.feed(referee_packet("STOP", 1, blue_positive=True))
    for k in range(5):
        tracker.update(VisionFrame(k / 60, balls=(BallDetection(1000.0 + 10 * k, 500.0),),
                                   robots_yellow=(RobotDetection(2, -3000.0, 1000.0, 0.5),)), k / 60 + 0.01)
    before = tracker.state_at(4 / 60)
    state = referee.feed(referee_packet("STOP", 1, blue_positive=False, position_mm=(1000.0, 500.0)))
    after = tracker.state_at(4 / 60)
    assert state.attack_positive_x is False and not state.new_command
    assert np.allclose(after.ball.pos_m, -before.ball.pos_m)
    assert np.allclose(after.ball.vel_m_s, -before.ball.vel_m_s)
    assert np.allclose(after.ours[2].pos_m, -before.ours[2].pos_m)
    assert math.isclose(after.ours[2].heading_rad, math.remainder(before.ours[2].heading_rad + math.pi, 2 * math.pi))
    assert state.designated_position_ai_m == (-1.0, -0.5)
    tracker.update(VisionFrame(5 / 60, balls=(BallDetection(1050.0, 500.0),)), 5 / 60 + 0.01)
    assert np.allclose(tracker.state_at(5 / 60).ball.pos_m, [-1.05, -0.5], atol=0.01)


def test_the_sequence_over_loopback_multicast_arrives_with_each_new_command_once():
    url = loopback_group("224.5.23.1")
    referee = RefereeInput("yellow")
    sequence = [("HALT", 10, "NORMAL_FIRST_HALF_PRE"), ("STOP", 11, "NORMAL_FIRST_HALF_PRE"),
                ("PREPARE_KICKOFF_YELLOW", 12, "NORMAL_FIRST_HALF_PRE"), ("NORMAL_START", 13, "NORMAL_FIRST_HALF")]
    sender = LoopbackSender(url)
    with RefereeReceiver(url, referee) as receiver:
        try:
            for command, counter, stage in sequence:
                for _ in range(3):  # the game controller repeats its state about ten times a second
                    sender.send(referee_packet(command, counter, stage, blue_positive=True,
                                               next_command="NORMAL_START" if command.startswith("PREPARE") else None))
            deadline = time.monotonic() + 2.0
            while referee.counters.packets < 12 and time.monotonic() < deadline:
                if select.select([receiver], [], [], 0.05)[0]:
                    receiver.read()
        finally:
            sender.close()
    assert referee.counters.packets == 12
    assert referee.commands == [(10, "HALT"), (11, "STOP"), (12, "PREPARE_KICKOFF_YELLOW"), (13, "NORMAL_START")]
    state = referee.state
    assert (state.stage, state.command, state.action, state.for_team) == ("NORMAL_FIRST_HALF", "NORMAL_START", "NORMAL_START", None)
    assert state.attack_positive_x is True


@given(st.binary(max_size=200))
def test_no_bytes_stop_the_referee_input(data):
    referee = RefereeInput("blue")
    referee.feed(data)
    assert referee.counters.packets == 1
    assert referee.feed(referee_packet("STOP", 9)).command_counter == 9
