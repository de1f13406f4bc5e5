"""Two teams' boards and robots on one channel: with their own keys no robot executes a command
of the other team's base and no board counts a reply to the other team; with one key they do."""

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from basestation.timing import SCHEMES
from protocol.addresses import TEAM_KEY_MAX
from sim.board import SimSystem
from sim.two_teams import main, share_channel, summarise
from sim_radio import Simulator

ROBOTS = 4
SECONDS = 0.25


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    scheme=st.sampled_from(SCHEMES),
    keys=st.lists(st.integers(0, TEAM_KEY_MAX), min_size=2, max_size=2, unique=True),
    seed=st.integers(0, 2**16),
)
def test_with_their_own_keys_no_robot_executes_the_other_teams_commands(scheme, keys, seed):
    result = share_channel(scheme, ROBOTS, keys, SECONDS, seed=seed)
    for run in result["teams"]:
        assert run.foreign == 0, run.foreign_by_robot
        assert run.foreign_replies == 0
        assert run.unmarked == 0
    assert sum(run.own for run in result["teams"]) > 0  # the air carried commands


@pytest.mark.parametrize("scheme", ["broadcast", "slotted"])
def test_with_one_key_but_other_robot_ids_a_heard_broadcast_is_refused_by_its_ids(scheme):
    result = share_channel(scheme, ROBOTS, [0x32, 0x32], SECONDS, seed=1, disjoint_ids=True)
    assert all(run.foreign == 0 for run in result["teams"])
    refused = sum(robot.link.stats.not_in_broadcast for system in result["systems"]
                  for robot in system.robots.values())
    assert refused > 0  # the other base's frames reached our robots and named none of them


@pytest.mark.parametrize("scheme", SCHEMES)
def test_with_one_key_the_robots_execute_the_other_teams_commands(scheme):
    result = share_channel(scheme, ROBOTS, [0x32, 0x32], SECONDS, seed=1)
    assert sum(run.foreign for run in result["teams"]) > 0


@pytest.mark.parametrize("scheme", [s for s in SCHEMES if s != "broadcast"])  # broadcast has no replies
def test_each_boards_accounting_stays_exact_on_a_shared_channel(scheme):
    result = share_channel(scheme, ROBOTS, [0x10, 0x20], SECONDS, seed=2)
    for run in result["teams"]:
        for row in run.snapshot["robots"]:
            assert row["sent"] == row["received"] + row["lost"] + row["pending"]


def test_a_team_alone_on_the_channel_meets_no_collision():
    result = share_channel("one-by-one", ROBOTS, [0x32], SECONDS)
    (run,) = result["teams"]
    assert result["collisions"] == 0 and run.lost == 0 and run.own_measured > 0


def test_the_summary_counts_every_run():
    results = [share_channel("fast", ROBOTS, [1, 2], SECONDS, seed=seed) for seed in range(2)]
    rows = summarise(results)
    assert [row["team_key"] for row in rows] == [1, 2]
    for i, row in enumerate(rows):
        assert row["runs"] == 2
        assert row["own"] == sum(result["teams"][i].own for result in results)
        assert row["cycle_hz"] == sum(result["teams"][i].cycles for result in results) / (2 * SECONDS)


def test_a_second_system_joins_an_existing_air_and_refuses_its_own_air_settings():
    sim = Simulator()
    SimSystem("fast", 2, sim=sim, name="a-", team_key=1)
    SimSystem("fast", 2, sim=sim, name="b-", team_key=2)
    assert {node.name for node in sim.nodes} >= {"a-base", "b-base", "a-robot1", "b-robot1"}
    with pytest.raises(ValueError, match="shared simulator"):
        SimSystem("fast", 2, sim=sim, name="c-", loss="bern:0.1")


@pytest.mark.parametrize("key", [-1, TEAM_KEY_MAX + 1, "7"])
def test_a_bad_team_key_is_refused_by_the_simulated_system(key):
    with pytest.raises(ValueError, match="team key"):
        SimSystem("fast", 2, team_key=key)


@pytest.mark.parametrize("argv", [["--keys", "7"], ["--keys", "7,300"], ["--runs", "0"], ["--robots", "17"]])
def test_the_command_refuses_bad_arguments_in_one_line(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("two_teams: ") and err.count("\n") == 1


def test_disjoint_ids_that_do_not_fit_one_board_are_refused():
    with pytest.raises(ValueError, match="do not fit"):
        share_channel("fast", 9, [1, 2], SECONDS, disjoint_ids=True)
