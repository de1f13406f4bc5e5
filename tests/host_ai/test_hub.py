"""The hub: team decisions -> planner requests -> clamped body-frame command frames -> the board."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from host_ai.field import ROBOT_SPEED_MAX_M_S, Field
from host_ai.game.rules import KICK_SPEED_MAX_M_S
from host_ai.game.state import GameTracker
from host_ai.hub import (
    KEEP_OUT_GUARD_M,
    BoardEvents,
    Hub,
    HubConfig,
    distance_to_go_m,
    stop_speed,
    stoppable,
)
from host_ai.planning.client import PlannerError
from host_ai.roles.assignment import ACTIVE, Role
from host_ai.skills.command import RobotCommand
from host_ai.ssl.referee import RefereeInput
from host_ai.world.state import BallState, RobotState, WorldState
from protocol.messages import Feedback
from tests.host_ai.ssl.test_referee import referee_packet

CONFIG = HubConfig()


class FakeTeam:
    """Returns the commands a test sets, with the roles it sets."""

    def __init__(self, commands, roles=None, goalie_id=None):
        self.commands = commands
        self.roles = roles or {}
        self.goalie_id = goalie_id

    def step(self, world, game=None):
        self.game = game
        return self.commands


class FakePlanner:
    """Answers every robot with a fixed velocity and a straight path to its target; records calls."""

    def __init__(self, cmd_vel=(1.0, 0.0), fail_ids=()):
        self.cmd_vel = cmd_vel
        self.fail_ids = set(fail_ids)
        self.calls = []

    def plan_batch(self, field, obstacles, robots, limits, dt, zones=None):
        self.calls.append((field, obstacles, robots, limits, dt))
        self.zones = zones
        if any(r["id"] in self.fail_ids for r in robots):
            raise PlannerError("bad_value", "a robot the test refuses")
        return [{"id": r["id"], "cmd_vel": list(self.cmd_vel), "path": [r["target"]]} for r in robots]


class FakeBoard:
    def __init__(self):
        self.sets = []

    def send_commands(self, commands):
        self.sets.append(commands)
        return len(self.sets)


def _world(heading=0.0, ours=None):
    ours = ours or {0: RobotState(0, np.array([0.0, 0.0]), heading)}
    ball = BallState(np.array([1.0, 1.0]), np.zeros(2))
    theirs = {3: RobotState(3, np.array([2.0, 0.0]), math.pi)}
    return WorldState(0.0, ball, ours, theirs, Field())


def _hub(commands, planner=None, roles=None, goalie_id=None):
    board = FakeBoard()
    hub = Hub(Field(), FakeTeam(commands, roles, goalie_id), planner or FakePlanner(), board, CONFIG)
    return hub, board


def test_a_velocity_command_becomes_a_body_frame_frame_within_the_robots_limits():
    # facing +y, a world +x velocity is body -y; 9 m/s is clamped to the robots' top speed, the
    # rule's top kick speed (RobotCommand refuses more) passes through
    hub, _ = _hub({0: RobotCommand(vel_m_s=np.array([9.0, 0.0]), omega_rad_s=50.0, kick_m_s=KICK_SPEED_MAX_M_S, dribbler=True)})
    (frame,) = hub.decide(_world(heading=math.pi / 2))
    assert frame.robot_id == 0
    assert frame.vx_m_s == pytest.approx(0.0, abs=1e-9)
    assert frame.vy_m_s == pytest.approx(-ROBOT_SPEED_MAX_M_S)
    assert frame.omega_rad_s == CONFIG.omega_max_rad_s
    assert frame.kick_m_s == KICK_SPEED_MAX_M_S
    assert frame.dribbler == CONFIG.dribbler_on and frame.kicker_arm


def test_a_target_heading_is_turned_with_the_heading_gain():
    hub, _ = _hub({0: RobotCommand(vel_m_s=np.zeros(2), target_heading_rad=0.1)})
    (frame,) = hub.decide(_world(heading=0.0))
    assert frame.omega_rad_s == pytest.approx(CONFIG.heading_gain_per_s * 0.1)


def test_target_points_go_to_the_planner_in_one_batch_with_the_whole_field():
    planner = FakePlanner(cmd_vel=(1.0, 0.0))
    ours = {0: RobotState(0, np.array([-1.0, 0.0]), 0.0), 1: RobotState(1, np.array([-2.0, 1.0]), 0.0)}
    commands = {0: RobotCommand(target_pos_m=np.array([3.0, 0.0])), 1: RobotCommand(target_pos_m=np.array([-2.0, 3.0]))}
    hub, _ = _hub(commands, planner, roles={0: Role(ACTIVE, np.zeros(2))}, goalie_id=1)
    frames = hub.decide(_world(ours=ours))
    assert len(planner.calls) == 1
    field, obstacles, robots, limits, dt = planner.calls[0]
    assert field == Field() and dt == CONFIG.frame_period_s and limits == CONFIG.planner_limits()
    assert len(obstacles) == 4  # our two, their one, the ball
    by_id = {r["id"]: r for r in robots}
    assert by_id[0]["ignore"] == [0, 3]  # its own body and, for the Active robot, the ball
    assert by_id[1]["ignore"] == [1] and by_id[1]["allow_defense_area"] and not by_id[0]["allow_defense_area"]
    assert {f.robot_id for f in frames} == {0, 1}
    assert hub.last_paths[0] == [[3.0, 0.0]]
    assert len(hub.plan_latencies_ms) == 1


def test_a_refused_batch_is_planned_robot_by_robot_and_the_refused_one_is_counted():
    planner = FakePlanner(fail_ids={1})
    ours = {0: RobotState(0, np.array([-1.0, 0.0]), 0.0), 1: RobotState(1, np.array([-2.0, 1.0]), 0.0)}
    commands = {i: RobotCommand(target_pos_m=np.array([0.0, 2.0])) for i in ours}
    hub, _ = _hub(commands, planner)
    frames = {f.robot_id: f for f in hub.decide(_world(ours=ours))}
    assert hub.planner_errors == 1
    assert frames[0].vx_m_s != 0.0 and frames[1].vx_m_s == 0.0 and frames[1].vy_m_s == 0.0


def test_send_hands_the_set_to_the_board_and_an_empty_world_sends_nothing():
    hub, board = _hub({0: RobotCommand(vel_m_s=np.array([0.5, 0.0]))})
    frames = hub.decide(_world())
    assert hub.send(frames) == 1 and board.sets == [frames]
    empty = WorldState(0.0, None, {}, {}, Field())
    assert hub.decide(empty) == [] and hub.send([]) is None and len(board.sets) == 1


def test_board_events_reach_the_statistics_and_the_tracker_on_the_callers_clock():
    seen = []

    class Stats:
        def on_sent(self, *a):
            seen.append(("sent", *a))

        def on_reply(self, robot_id, seq, latency_us, fb):
            seen.append(("reply", robot_id, seq, latency_us))

        def on_lost(self, *a):
            seen.append(("lost", *a))

        def on_cycle(self, *a):
            seen.append(("cycle", *a))

    class Tracker:
        def update_feedback(self, feedback, now_s):
            seen.append(("feedback", feedback.robot_id, now_s))

    events = BoardEvents(Stats(), Tracker(), lambda: 12.5)
    events.on_sent(2, 7, 100)
    events.on_reply(2, 7, 640, Feedback(robot_id=2))
    events.on_lost(3, 8, "timeout")
    events.on_cycle(200, 11)
    assert seen == [("sent", 2, 7, 100), ("reply", 2, 7, 640), ("feedback", 2, 12.5), ("lost", 3, 8, "timeout"),
                    ("cycle", 200, 11)]


def test_the_distance_to_go_is_the_straight_line_to_the_paths_end():
    # a frame's detour round a teammate counts no more than the straight line the next may take
    assert distance_to_go_m([[0.0, 1.0], [2.0, 1.0], [2.0, 0.0]], [0.0, 0.0]) == pytest.approx(2.0)
    assert distance_to_go_m([[3.0, 4.0]], [0.0, 0.0]) == pytest.approx(5.0)
    assert distance_to_go_m([], [1.0, 1.0]) == 0.0


def test_a_robot_on_a_long_detour_is_slowed_to_stop_within_the_straight_line():
    class DetourPlanner(FakePlanner):
        def plan_batch(self, field, obstacles, robots, limits, dt, zones=None):
            return [{"id": r["id"], "cmd_vel": [2.5, 0.0], "path": [[0.0, 1.5], [1.0, 1.5], r["target"]]}
                    for r in robots]

    hub, _ = _hub({0: RobotCommand(target_pos_m=np.array([1.0, 0.0]))}, DetourPlanner())
    (frame,) = hub.decide(_world())
    v = frame.vx_m_s
    assert v * CONFIG.loop_latency_s + v * v / (2.0 * CONFIG.brake_m_s2) == pytest.approx(1.0)


@settings(max_examples=200, deadline=None)
@given(
    speed=st.floats(0.0, 4.0),
    angle=st.floats(-math.pi, math.pi),
    to_go=st.floats(0.0, 5.0),
    latency=st.floats(0.0, 0.1),
)
def test_a_capped_command_stops_within_the_distance_to_go(speed, angle, to_go, latency):
    brake = CONFIG.brake_m_s2
    vel = np.array([math.cos(angle), math.sin(angle)]) * speed
    capped = stoppable(vel, to_go, brake, latency)
    v = float(np.hypot(*capped))
    assert v <= speed + 1e-9
    assert v * latency + v * v / (2.0 * brake) <= to_go + 1e-9
    if v < float(np.hypot(*vel)) - 1e-9:  # capped: exactly the stopping speed, same direction
        assert math.isclose(v * latency + v * v / (2.0 * brake), to_go, rel_tol=1e-6, abs_tol=1e-9)
        assert float(capped @ vel) >= 0.0


class DeadPlanner:
    """A planner whose service has died: every call fails as a broken socket does."""

    def __init__(self):
        self.closed = False

    def plan_batch(self, field, obstacles, robots, limits, dt, zones=None):
        raise ConnectionError("planner service closed the connection")

    def close(self):
        self.closed = True


def test_a_lost_planner_stops_the_planned_robots_and_the_hub_keeps_deciding():
    dead = DeadPlanner()
    commands = {0: RobotCommand(target_pos_m=np.array([3.0, 0.0]))}
    hub, _ = _hub(commands, dead)
    for _ in range(3):
        (frame,) = hub.decide(_world())
        assert (frame.vx_m_s, frame.vy_m_s) == (0.0, 0.0)
    assert dead.closed and hub.planner is None
    assert hub.planner_losses == 1 and hub.planner_errors == 3


def test_a_lost_planner_is_reconnected_through_the_factory_and_planning_resumes():
    made = []

    def reconnect():
        if len(made) < 1:
            made.append("refused")
            raise ConnectionRefusedError("not back yet")
        made.append("planner")
        return FakePlanner(cmd_vel=(1.0, 0.0))

    commands = {0: RobotCommand(target_pos_m=np.array([3.0, 0.0]))}
    hub = Hub(Field(), FakeTeam(commands), DeadPlanner(), FakeBoard(), CONFIG, reconnect=reconnect)
    speeds = [hub.decide(_world())[0].vx_m_s for _ in range(70)]
    assert made == ["refused", "planner"]  # one attempt every RECONNECT_EVERY_FRAMES frames
    assert speeds[0] == 0.0 and speeds[-1] > 0.0


def test_the_planning_times_kept_are_bounded():
    hub, _ = _hub({0: RobotCommand(target_pos_m=np.array([3.0, 0.0]))})
    assert hub.plan_latencies_ms.maxlen is not None


def _referee(command, **kw):
    referee = RefereeInput("yellow")
    referee.feed(referee_packet(command, 1, **kw))
    return referee.state


def _game(command, **kw):
    return GameTracker(Field()).update(_referee(command, **kw), _world())


def test_halt_sends_every_robot_the_emergency_stop_and_plans_nothing():
    planner = FakePlanner()
    hub = Hub(Field(), FakeTeam({0: RobotCommand(target_pos_m=np.array([2.0, 0.0]))}), planner, FakeBoard())
    frames = hub.decide(_world(), _game("HALT"))
    assert [(f.robot_id, f.estop, f.kick_m_s, f.dribbler, f.vx_m_s) for f in frames] == [(0, True, 0.0, 0.0, 0.0)]
    assert planner.calls == []


def test_stop_caps_the_planners_speed_and_every_direct_velocity():
    game = _game("STOP")
    planner = FakePlanner(cmd_vel=(3.0, 0.0))
    team = FakeTeam({0: RobotCommand(target_pos_m=np.array([2.0, 0.0]))})
    Hub(Field(), team, planner, FakeBoard()).decide(_world(), game)
    assert planner.calls[0][3]["v_max"] == pytest.approx(game.speed_max_m_s)
    fast = FakeTeam({0: RobotCommand(vel_m_s=np.array([3.0, 0.0]))})
    frame = Hub(Field(), fast, FakePlanner(), FakeBoard()).decide(_world(), game)[0]
    assert math.hypot(frame.vx_m_s, frame.vy_m_s) == pytest.approx(game.speed_max_m_s)


def test_stop_grows_the_balls_clearance_and_sends_the_zones():
    game = _game("STOP")
    planner = FakePlanner()
    Hub(Field(), FakeTeam({0: RobotCommand(target_pos_m=np.array([2.0, 0.0]))}), planner, FakeBoard()).decide(_world(), game)
    ball = planner.calls[0][1][-1]
    assert ball["r"] == pytest.approx(game.ball_distance_m + Field().robot_radius_m)
    assert len(planner.zones) == len(game.zones.rects) == 1


def test_a_kick_or_the_dribbler_where_the_game_state_forbids_them_is_not_sent():
    team = FakeTeam({0: RobotCommand(vel_m_s=np.zeros(2), kick_m_s=5.0, dribbler=True)})
    frame = Hub(Field(), team, FakePlanner(), FakeBoard()).decide(_world(), _game("STOP"))[0]
    assert frame.kick_m_s == 0.0 and frame.dribbler == 0.0
    frame = Hub(Field(), team, FakePlanner(), FakeBoard()).decide(_world())[0]
    assert frame.kick_m_s == pytest.approx(5.0) and frame.dribbler > 0.0


def test_a_kicker_waiting_for_the_start_has_the_ball_as_a_small_obstacle_the_others_do_not():
    game = _game("PREPARE_KICKOFF_YELLOW")
    kicker = game.ball_robot
    planner = FakePlanner()
    team = FakeTeam({kicker: RobotCommand(target_pos_m=np.array([-0.2, 0.0]))})
    Hub(Field(), team, planner, FakeBoard()).decide(_world(), game)
    obstacles, robots = planner.calls[0][1], planner.calls[0][2]
    near = len(obstacles) - 1
    big = next(k for k, o in enumerate(obstacles) if o["r"] == pytest.approx(game.ball_distance_m + Field().robot_radius_m))
    assert obstacles[near]["r"] == pytest.approx(Field().robot_radius_m + Field().ball_radius_m + 0.04)
    assert near not in robots[0]["ignore"] and big in robots[0]["ignore"]  # the small disc, not the big one


def _velocity_near_ball(vel, robot_at, game):
    """The frame's world-frame velocity for one robot at robot_at commanded vel, ball at (1, 1)."""
    world = _world(ours={0: RobotState(0, np.array(robot_at), 0.0)})
    team = FakeTeam({0: RobotCommand(vel_m_s=np.array(vel))})
    frame = Hub(Field(), team, FakePlanner(), FakeBoard()).decide(world, game)[0]
    return np.array([frame.vx_m_s, frame.vy_m_s])  # heading 0: body frame is world frame


def test_in_stop_a_robot_at_the_balls_circle_is_not_sent_further_in():
    game = _game("STOP")
    edge = game.ball_distance_m + Field().robot_radius_m
    at = (1.0 - edge + KEEP_OUT_GUARD_M + 0.01, 1.0)  # inside the circle beyond the guard, left of the ball
    vel = _velocity_near_ball((1.0, 0.5), at, game)
    assert vel[0] == pytest.approx(0.0, abs=1e-9)  # no speed toward the ball
    # the speed it may not spend going in takes it round the ball, the way it turned, no faster
    assert vel[1] == pytest.approx(math.hypot(1.0, 0.5))


def test_a_robot_sent_straight_through_the_balls_circle_from_inside_goes_round_it():
    game = _game("STOP")
    edge = game.ball_distance_m + Field().robot_radius_m
    at = (1.0 - edge + 0.2, 1.0)
    vel = _velocity_near_ball((1.0, 0.0), at, game)  # straight at the ball: no side to prefer
    assert vel[0] == pytest.approx(0.0, abs=1e-9) and abs(vel[1]) == pytest.approx(1.0)


def test_in_stop_a_robot_leaving_the_balls_circle_keeps_its_speed():
    game = _game("STOP")
    at = (1.0 - game.ball_distance_m, 1.0)
    assert _velocity_near_ball((-1.0, 0.3), at, game) == pytest.approx(np.array([-1.0, 0.3]))


@given(st.floats(0.0, 2.0), st.floats(-math.pi, math.pi), st.floats(0.0, 1.25))
@settings(max_examples=60, deadline=None)
def test_the_speed_toward_the_ball_always_stops_the_robot_before_the_guard(gap, angle, speed):
    game = _game("STOP")
    edge = game.ball_distance_m + Field().robot_radius_m
    at = np.array([1.0, 1.0]) - np.array([edge + gap, 0.0])
    vel = _velocity_near_ball((speed * math.cos(angle), speed * math.sin(angle)), at, game)
    inward = float(vel[0])  # the ball lies along +x from the robot
    a, t = CONFIG.brake_m_s2, CONFIG.loop_latency_s
    assert inward * t + max(0.0, inward) ** 2 / (2 * a) <= gap + KEEP_OUT_GUARD_M + 1e-9


def test_the_robot_that_may_touch_the_ball_is_not_held_off_it():
    world = _world(ours={1: RobotState(1, np.array([0.5, 1.0]), 0.0), 2: RobotState(2, np.array([3.0, 3.0]), 0.0)})
    game = GameTracker(Field()).update(_referee("BALL_PLACEMENT_YELLOW", position_mm=(-2000.0, -2000.0)), world)
    assert game.ball_robot == 1  # the placer, at the ball's circle's edge, driving at the ball
    team = FakeTeam({1: RobotCommand(vel_m_s=np.array([1.0, 0.0]))})
    frame = Hub(Field(), team, FakePlanner(), FakeBoard()).decide(world, game)[0]
    assert frame.vx_m_s == pytest.approx(1.0)


def test_a_robot_at_their_defense_areas_margin_in_stop_is_slowed_to_stop_by_the_guard():
    game = _game("STOP")
    x0 = game.zones.rects[0][0]
    vel = _velocity_near_ball((1.0, 0.0), (x0, 0.0), game)
    assert vel[0] == pytest.approx(stop_speed(KEEP_OUT_GUARD_M, CONFIG.brake_m_s2, CONFIG.loop_latency_s))


def test_a_robot_deep_in_their_half_at_a_kickoff_is_free_to_go_home_by_any_way():
    game = _game("PREPARE_KICKOFF_BLUE")
    # the nearest side of the forbidden half is their goal line, 2.8 m on: no way home
    assert _velocity_near_ball((-1.0, 0.0), (3.5, -1.0), game) == pytest.approx(np.array([-1.0, 0.0]))
