"""sim.world: two teams' boards on their own channels drive their own robots; teleports; the
capture and kick callbacks."""

import math

import pytest

from basestation.profiles import get_profile
from basestation.stats import LinkStats
from host_ai.field import Field
from protocol.addresses import base_address, robot_address
from protocol.messages import Command
from sim.world import TEAM_CHANNELS, TEAM_KEYS, SimWorld, aims_at_goal
from sim_radio import Simulator


def two_team_world():
    profile = get_profile("nrf24-2mbps")
    sim = Simulator(profile, seed=3)
    world = SimWorld(sim, Field(), profile, "fast")
    stats = {c: LinkStats([0]) for c in ("yellow", "blue")}
    world.add_team("yellow", {0: (-2.0, 0.0, 0.0)}, stats["yellow"])
    world.add_team("blue", {0: (2.0, 0.0, math.pi)}, stats["blue"])
    return sim, world, stats


def test_each_team_has_its_own_address_plan_unless_given_one():
    sim, world, stats = two_team_world()
    assert TEAM_KEYS["yellow"] != TEAM_KEYS["blue"]
    for color in ("yellow", "blue"):
        team = world.teams[color]
        assert team.scheduler.robot_addresses[0] == robot_address(0, TEAM_KEYS[color])
        assert team.robots[0].robot.link.address == robot_address(0, TEAM_KEYS[color])
    profile = get_profile("nrf24-2mbps")
    keyed = SimWorld(Simulator(profile), Field(), profile, "fast")
    team = keyed.add_team("yellow", {0: (0.0, 0.0, 0.0)}, LinkStats([0]), team_key=7)
    assert team.scheduler.base_address == base_address(7)
    assert team.robots[0].robot.link.address == robot_address(0, 7)


def test_each_teams_board_drives_only_its_own_robot_on_its_own_channel():
    sim, world, stats = two_team_world()
    assert TEAM_CHANNELS["yellow"] != TEAM_CHANNELS["blue"]
    world.start()
    world.teams["yellow"].table.set(Command(robot_id=0, vx_m_s=1.0, kicker_arm=True))
    sim.run_for(1_000_000)
    yellow = world.robots_of("yellow")[0][0]
    blue = world.robots_of("blue")[0][0]
    assert yellow[0] > -1.4  # drove forward (+x) about 0.8 m
    assert abs(blue[0] - 2.0) < 0.01  # same robot id, the other board: it stood still
    for color in ("yellow", "blue"):
        snap = stats[color].snapshot()
        assert snap["received"] > 100 and snap["loss_pct"] == 0.0


def test_a_teleported_robot_stands_where_it_was_put_in_the_physics_and_its_plant():
    sim, world, _ = two_team_world()
    world.start()
    world.place_robot("blue", 0, 1.0, -1.0, 0.5)
    sim.run_for(20_000)
    pos, heading = world.robots_of("blue")[0]
    assert pos == pytest.approx([1.0, -1.0], abs=0.01) and heading == pytest.approx(0.5, abs=0.01)


def test_a_ball_rolled_onto_a_dribbler_is_captured_and_reported():
    sim, world, _ = two_team_world()
    captured = []
    world.on_capture = lambda color, robot_id: captured.append((color, robot_id))
    world.start()
    world.place_ball((-1.2, 0.0), (-1.5, 0.0))  # toward yellow 0's front at -2 m
    sim.run_for(1_500_000)
    assert captured == [("yellow", 0)]
    assert world.holds_ball("yellow", 0)


def test_a_shot_is_on_goal_when_its_line_crosses_between_the_posts():
    field = Field()
    assert aims_at_goal(field, (0.0, 0.0), (5.0, 0.5), positive_x=True)
    assert not aims_at_goal(field, (0.0, 0.0), (5.0, 5.0), positive_x=True)
    assert not aims_at_goal(field, (0.0, 0.0), (5.0, 0.0), positive_x=False)
    assert aims_at_goal(field, (0.0, 0.0), (-5.0, 0.0), positive_x=False)


def test_a_robot_switched_off_and_on_boots_afresh_and_obeys_again():
    sim, world, _ = two_team_world()
    world.start()
    team = world.teams["yellow"]
    team.table.set(Command(robot_id=0, vx_m_s=1.0, kicker_arm=True))
    sim.run_for(200_000)
    first = team.robots[0].robot
    assert first.link.accepted > 10
    team.set_powered(0, False)
    accepted = first.link.accepted
    sim.run_for(300_000)
    assert first.link.accepted == accepted  # its firmware stopped with the supply
    assert team.robots[0].robot is first
    team.set_powered(0, True)
    booted = team.robots[0].robot
    assert booted is not first and booted.failsafe  # a fresh firmware, stopped until a command
    sim.run_for(200_000)
    assert booted.link.accepted > 10 and not booted.failsafe


def test_a_board_switched_off_forgets_its_table_and_boots_an_empty_one():
    sim, world, stats = two_team_world()
    world.start()
    team = world.teams["yellow"]
    team.table.set(Command(robot_id=0, vx_m_s=1.0, kicker_arm=True))
    sim.run_for(200_000)
    old_table, old_scheduler = team.table, team.scheduler
    team.power_board(False)
    sent_before = stats["yellow"].snapshot()["sent"]
    sim.run_for(300_000)
    assert stats["yellow"].snapshot()["sent"] == sent_before  # the old scheduler died with the supply
    robot = team.robots[0].robot
    assert robot.failsafe  # no command for 300 ms
    team.power_board(True, stats["yellow"])
    assert team.table is not old_table and team.scheduler is not old_scheduler
    assert team.table.commands[0].vx_m_s == 0.0
    sim.run_for(200_000)
    assert stats["yellow"].snapshot()["sent"] > sent_before + 10
    assert not robot.failsafe and robot.link.command.vx_m_s == 0.0  # the empty table: stand still
