"""The foul meter: each rule it judges is found broken when it is, and kept when it is."""

import numpy as np

from host_ai.field import Field
from host_ai.geometry import vec
from host_ai.ssl.referee import RefereeInput
from host_ai.world.state import BallState, RobotState, WorldState
from sim.fouls import DISTANCE_GRACE_S, STOP_SPEED_GRACE_S, FoulMeter, render_fouls
from tests.host_ai.ssl.test_referee import referee_packet

FIELD = Field()


class Run:
    def __init__(self):
        self.meter = FoulMeter(FIELD)
        self.referee = RefereeInput("yellow")
        self.counter = 0

    def command(self, name, **kw):
        self.counter += 1
        self.referee.feed(referee_packet(name, self.counter, **kw))

    def frames(self, t0, seconds, robots, ball=(0.0, 0.0), kicked=False):
        for k in range(round(seconds * 60)):
            t = t0 + k / 60
            ours = {i: RobotState(i, vec(*p), 0.0, vec(*v)) for i, (p, v) in robots(t).items()}
            self.meter.observe(WorldState(t, BallState(vec(*ball), np.zeros(2)), ours, {}, FIELD),
                               self.referee.state, kicked)
        return self.meter.report()


def still(*positions):
    return lambda t: {i: (p, (0.0, 0.0)) for i, p in enumerate(positions)}


def test_stop_kept_is_no_violation_and_its_worst_figures_are_reported():
    run = Run()
    run.command("STOP")
    report = run.frames(0.0, 3.0, still((-1.0, 0.0), (0.0, 2.0)))
    assert report["stop"]["violations"] == {}
    assert report["stop"]["worst"]["closest_to_ball_m"] > 0.5
    assert report["violations"] == 0


def test_stop_too_close_too_fast_and_touching_are_each_found():
    run = Run()
    run.command("STOP")
    report = run.frames(0.0, 3.0, lambda t: {0: ((0.4, 0.0), (0.0, 0.0)), 1: ((-2.0, 1.0), (1.6, 0.0)),
                                             2: ((0.0, -0.1), (0.0, 0.0))})
    rules = report["stop"]["violations"]
    assert rules["closer than 0.5 m to the ball"] > 0
    assert rules["faster than 1.5 m/s"] > 0
    assert rules["touched the ball"] > 0
    assert report["stop"]["first_violation_s"]["faster than 1.5 m/s"] >= STOP_SPEED_GRACE_S - 1e-9
    assert report["stop"]["first_violation_s"]["closer than 0.5 m to the ball"] >= DISTANCE_GRACE_S - 1e-9


def test_their_defense_area_margin_is_judged_in_stop():
    run = Run()
    run.command("STOP")
    report = run.frames(0.0, 3.0, still((4.05, 0.0)), ball=(0.0, 0.0))
    assert report["stop"]["violations"]["closer than 0.2 m to their defense area"] > 0


def test_halt_reports_the_time_to_rest_and_a_kick_is_a_violation():
    run = Run()
    run.command("HALT")
    report = run.frames(0.0, 1.0, lambda t: {0: ((-1.0, 0.0), (max(0.0, 2.0 - 6.0 * t), 0.0))}, kicked=True)
    assert 0.3 <= report["halt"]["worst"]["at_rest_after_s"] <= 0.36
    assert report["halt"]["violations"]["kick in HALT"] > 0


def test_a_kickoff_with_a_robot_in_their_half_or_the_circle_is_found():
    run = Run()
    run.command("PREPARE_KICKOFF_YELLOW")
    run.frames(0.0, 1.0, still((-0.15, 0.0), (0.5, 2.0), (-0.3, 0.3)))
    run.command("NORMAL_START")
    report = run.frames(1.0, 0.2, still((-0.15, 0.0), (0.5, 2.0), (-0.3, 0.3)))
    rules = report["kickoff_ours"]["violations"]
    assert rules["in their half"] > 0 and rules["in the centre circle"] > 0
    assert "prepare_kickoff_ours" in report and report["prepare_kickoff_ours"]["violations"] == {}


def test_penalty_positions_are_judged_at_normal_start():
    run = Run()
    run.command("PREPARE_PENALTY_BLUE")
    positions = still((-5.7, 0.0), (-1.5, 1.0), (-0.5, 2.0))  # keeper off its line; robot 1 too near
    run.frames(0.0, 1.0, positions, ball=(-2.0, 0.0))
    run.command("NORMAL_START")
    report = run.frames(1.0, 0.2, positions, ball=(-2.0, 0.0))
    rules = report["penalty_theirs"]["violations"]
    assert rules["less than 1 m behind the ball"] == 1
    assert rules["keeper off its goal line"] == 1


def test_our_placement_is_done_only_with_the_ball_in_tolerance_at_rest_and_us_clear():
    run = Run()
    run.command("BALL_PLACEMENT_YELLOW", position_mm=(1000.0, 0.0))
    run.frames(0.0, 1.0, still((0.85, 0.0)), ball=(1.0, 0.0))  # touching it: not done
    assert not run.meter.placement_done((1.0, 0.0))
    run.frames(1.0, 1.0, still((0.5, 0.0)), ball=(1.05, 0.0))
    assert run.meter.placement_done((1.0, 0.0))
    run.command("STOP")
    report = run.frames(2.0, 0.1, still((0.5, 0.0)), ball=(1.05, 0.0))
    assert report["placements"] == {"count": 1, "done": 1, "times_s": [1.0], "median_time_s": 1.0}


def test_a_placement_never_done_is_a_violation():
    run = Run()
    run.command("BALL_PLACEMENT_YELLOW", position_mm=(1000.0, 0.0))
    run.frames(0.0, 1.0, still((-2.0, 0.0)), ball=(-1.0, 0.0))
    run.command("STOP")
    report = run.frames(1.0, 0.1, still((-2.0, 0.0)), ball=(-1.0, 0.0))
    assert report["placements"]["done"] == 0
    assert any(rule.startswith("not placed") for rule in report["ball_placement_ours"]["violations"])
    assert "violations in all" in render_fouls(report)


def test_a_card_is_a_violation_only_when_the_robot_is_still_on_the_field_after_ten_seconds():
    run = Run()
    run.command("STOP")  # referee_packet: yellow may field 11
    robots = {i: ((-1.0 - 0.3 * i, 2.0), (0.0, 0.0)) for i in range(12)}
    report = run.frames(0.0, 10.5, lambda t: robots)
    assert report["card"]["violations"]
    run = Run()
    run.command("STOP")
    leaving = dict(robots)
    report = run.frames(0.0, 10.5, lambda t: {**leaving, 11: ((-1.0, 4.7), (0.0, 0.0))} if t > 3 else leaving)
    assert report["card"]["violations"] == {} and 2.9 < report["card"]["worst"]["left_after_s"] < 3.1


def test_a_kick_on_its_way_when_halt_came_is_not_judged_a_later_one_is():
    run = Run()
    run.command("HALT")
    report = run.frames(0.0, 0.05, still((-1.0, 0.0)), kicked=True)
    assert "kick in HALT" not in report["halt"]["violations"]
    report = run.frames(0.2, 0.05, still((-1.0, 0.0)), kicked=True)
    assert report["halt"]["violations"]["kick in HALT"] > 0
