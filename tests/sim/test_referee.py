"""The scripted game controller: the script's grammar with errors that name the line, the
default script visiting every state, and packets played with counters, triggers and timeouts."""

import pytest

from host_ai.field import Field
from host_ai.game.rules import PLACEMENT_TARGET_DEFENSE_DISTANCE_M
from host_ai.ssl.proto.state.ssl_gc_referee_message_pb2 import Referee
from host_ai.ssl.referee import RefereeInput
from sim.referee import (
    DEFAULT_SCRIPT,
    ScriptedReferee,
    ScriptError,
    default_script,
    load_script,
    parse_script,
)


class FakeTruth:
    def __init__(self):
        self.ball = (0.0, 0.0)
        self.speed = 1.0
        self.placed = False
        self.placed_at = []
        self.asked = []

    def ball_ai_m(self):
        return self.ball

    def our_top_speed_m_s(self):
        return self.speed

    def placement_done(self, target, ours):
        self.asked.append((target, ours))
        return self.placed

    def place_ball_ai(self, pos):
        self.placed_at.append(pos)
        self.ball = pos


def _referee(text, color="yellow"):
    packets = []
    truth = FakeTruth()
    referee = ScriptedReferee(parse_script(text), color, packets.append, truth)
    return referee, packets, truth


def _decoded(packets, color="yellow"):
    receiver = RefereeInput(color)
    return [receiver.feed(p) for p in packets]


def test_the_default_script_parses_and_visits_every_command_kind():
    steps = load_script("default")
    commands = {step.command for step in steps}
    for needed in ("HALT", "STOP", "PREPARE_KICKOFF_OURS", "PREPARE_KICKOFF_THEIRS", "NORMAL_START",
                   "DIRECT_FREE_OURS", "DIRECT_FREE_THEIRS", "PREPARE_PENALTY_OURS", "PREPARE_PENALTY_THEIRS",
                   "BALL_PLACEMENT_OURS", "BALL_PLACEMENT_THEIRS", "FORCE_START", "TIMEOUT_OURS"):
        assert needed in commands
    assert any(step.our_bots is not None for step in steps)
    assert any(step.stage == "NORMAL_HALF_TIME" for step in steps)
    assert DEFAULT_SCRIPT.count("\n") >= len(steps)


def test_the_default_scripts_positions_follow_the_rules_for_every_seed():
    field = Field()
    areas = field.defense_areas(PLACEMENT_TARGET_DEFENSE_DISTANCE_M)
    assert default_script(1) == default_script(1) != default_script(2)
    for seed in range(1, 30):
        steps = parse_script(default_script(seed))
        for step in steps:
            if step.designated_m is not None:
                x, y = step.designated_m
                assert not any(a[0] < x < a[2] and a[1] < y < a[3] for a in areas)
                assert abs(x) <= field.half_length_m - 1.0 and abs(y) <= field.half_width_m - 1.0


@pytest.mark.parametrize("text, words", [
    ("+1 STOP\nsoon HALT", "line 2: unknown wait"),
    ("+1 STOP_YELLOW", "write STOP_OURS"),
    ("+1 PLAY", "unknown command 'PLAY'"),
    ("+x STOP", "'x' is not a number"),
    ("+-1 STOP", "cannot be negative"),
    ("moved STOP colour=red", "unknown setting"),
    ("+1 STOP pos=1", "expected X,Y"),
    ("+1 STOP our_bots=1.5", "integer"),
    ("+1 STOP stage=LUNCH", "unknown stage"),
    ("# only a comment\n", "no steps"),
    ("STOP", "expected WAIT COMMAND"),
    ("+1 STOP ball=nan,0", "finite"),
])
def test_bad_scripts_are_refused_naming_the_line(text, words):
    with pytest.raises(ScriptError, match=words):
        parse_script(text)


def test_an_unreadable_script_file_is_a_script_error(tmp_path):
    with pytest.raises(ScriptError, match="cannot read"):
        load_script(str(tmp_path / "missing.txt"))


def test_each_step_is_one_new_command_and_repeats_keep_the_counter():
    referee, packets, _ = _referee("+0 HALT\n+0.5 STOP\n+0.5 PREPARE_KICKOFF_OURS")
    for k in range(13):
        referee.tick(k * 0.1)
    states = _decoded(packets)
    assert [s.command for s in states if s.new_command] == ["HALT", "STOP", "PREPARE_KICKOFF_YELLOW"]
    assert [s.command_counter for s in states if s.new_command] == [0, 1, 2]
    assert len(packets) > 3  # the 10 Hz repeats


def test_ours_and_theirs_resolve_to_the_colours():
    for color, expected in (("yellow", "DIRECT_FREE_BLUE"), ("blue", "DIRECT_FREE_YELLOW")):
        referee, packets, _ = _referee("+0 DIRECT_FREE_THEIRS", color)
        referee.tick(0.0)
        assert Referee.FromString(packets[-1]).command == Referee.Command.Value(expected)


def test_a_moved_trigger_waits_for_the_ball_and_then_the_delay():
    referee, packets, truth = _referee("+0 NORMAL_START\nmoved+0.5 STOP")
    referee.tick(0.0)
    referee.tick(1.0)
    assert referee.command == "NORMAL_START"
    truth.ball = (0.06, 0.0)
    referee.tick(1.1)
    referee.tick(1.5)
    assert referee.command == "NORMAL_START"
    referee.tick(1.61)
    assert referee.command == "STOP" and referee.played[-1].waited == "moved"


def test_a_trigger_that_never_comes_times_out():
    referee, _, truth = _referee("+0 PREPARE_KICKOFF_OURS\nrest+0.5 NORMAL_START timeout=2")
    for k in range(25):
        referee.tick(k * 0.1)
    assert referee.command == "NORMAL_START" and referee.played[-1].waited == "timeout"


def test_a_placement_carries_its_target_and_asks_whose_placement_it_is():
    referee, packets, truth = _referee("+0 BALL_PLACEMENT_THEIRS pos=1.5,-2 ball=0,1\nplaced+0 STOP")
    referee.tick(0.0)
    assert truth.placed_at == [(0.0, 1.0)]
    state = _decoded(packets)[-1]
    assert state.designated_position_ai_m == pytest.approx((1.5, -2.0))
    referee.tick(0.1)
    assert truth.asked[-1] == ((1.5, -2.0), False)
    truth.placed = True
    referee.tick(0.2)
    assert referee.command == "STOP" and _decoded(packets)[-1].designated_position_m is None


def test_a_card_lowers_max_allowed_bots_and_counts_a_yellow_card():
    referee, packets, _ = _referee("+0 STOP our_bots=10")
    referee.tick(0.0)
    state = _decoded(packets)[-1]
    assert state.ours.max_allowed_bots == 10 and state.ours.yellow_cards == 1
    assert state.theirs.max_allowed_bots == 11


def test_when_we_defend_the_positive_half_the_packets_say_so_and_positions_are_mirrored():
    referee, packets, _ = _referee("+0 BALL_PLACEMENT_OURS pos=1,2")
    referee.attack_positive_x = False
    referee.tick(0.0)
    state = _decoded(packets)[-1]
    assert state.attack_positive_x is False
    assert state.designated_position_m == pytest.approx((-1.0, -2.0))
    assert state.designated_position_ai_m == pytest.approx((1.0, 2.0))
