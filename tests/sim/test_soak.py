"""The fault soak's short version (the full one is `make soak`): one cycle of every fault on a
small scene, every property held; and each check fails when its property is broken."""

import os
import subprocess
import sys

import pytest

from protocol.messages import Command
from sim.soak import CYCLE_S, Soak, SoakConfig, child_pids, rss_bounded


@pytest.fixture(scope="module")
def short_soak():
    return Soak(SoakConfig(seconds=CYCLE_S, robots=4, opponents=3, seed=3)).run()


def test_every_fault_was_injected_and_the_pc_saw_the_board_ones(short_soak):
    faults = short_soak["faults"]
    for name in ("robot_power_cycles", "radio_blackouts", "garbage_bursts", "port_vanished", "board_resets",
                 "planner_kills", "planner_restarts"):
        assert faults[name] >= 1, name
    assert faults["pc_reconnects"] >= 1 and faults["pc_board_resets_seen"] >= 1
    assert short_soak["planner_errors"] > 0  # the frames while the planner was down


def test_accounting_stays_exact_at_the_board_and_at_the_pc(short_soak):
    a = short_soak["accounting"]
    assert short_soak["properties"]["accounting exact"], a["examples"]
    assert a["samples"] >= 2 * CYCLE_S
    board, pc = a["board"], a["pc"]
    assert board["sent"] == board["replies"] + board["lost"] + board["abandoned"] + board["in_flight"]
    assert pc["sent"] == pc["received"] + pc["lost"] + pc["pending"]
    assert board["lost"] > 0 and board["abandoned"] >= 0 and pc["sent"] > 1000


def test_no_robot_executes_a_command_that_is_not_the_boards_newest(short_soak):
    c = short_soak["commands"]
    assert short_soak["properties"]["no stale command"], c["examples"]
    assert c["executed"] > 1000 and c["stale"] == 0


def test_the_failsafe_fires_within_its_timeout_of_every_outage(short_soak):
    fs = short_soak["failsafe"]
    assert short_soak["properties"]["failsafe within the timeout of every outage"], fs["examples"]
    # the board reset leaves every robot without commands, the blackout one more
    assert fs["outages"] >= short_soak["config"]["robots"] + 1
    assert fs["tripped_in_time"] == fs["outages"] and fs["missed"] == 0 and fs["tripped_early"] == 0
    first, last = fs["trip_after_last_command_ms"]
    assert fs["timeout_ms"] <= first <= last < fs["timeout_ms"] + 1.0  # the first tick at the timeout


def test_memory_stays_bounded_in_every_process(short_soak):
    mem = short_soak["memory"]
    assert short_soak["properties"]["memory bounded"], mem
    assert len(mem["processes"]) >= 3  # the soak's process and each planner process it ran
    assert all(p["samples"] > 0 and p["peak_mib"] > 0 for p in mem["processes"].values())


def test_nothing_is_left_running(short_soak):
    left = short_soak["left_running"]
    assert short_soak["properties"]["nothing left running"], left
    assert short_soak["ok"]


@pytest.fixture(scope="module")
def broken_soak():
    """A one-robot scene with three defects planted: a command the board never sent, a firmware
    whose failsafe waits 150 ms, and an outcome the scheduler never had in flight."""
    soak = Soak(SoakConfig(seconds=CYCLE_S, robots=1, opponents=0))
    soak.start(faults=False)
    soak.advance(0.3)
    link = soak.match.robots[0].robot.link
    link.on_command(Command(robot_id=0, seq=(link.command.seq + 128) % 256, vx_m_s=0.3))
    soak.match.robots[0].robot._failsafe_us = 150_000
    soak._blackout(0, True)
    soak.advance(0.4)
    soak._blackout(0, False)
    soak.board.on_lost(0, 0, "timeout")
    soak.advance(0.1)
    return soak.finish()


def test_a_command_the_board_did_not_send_last_is_found_stale(broken_soak):
    assert broken_soak["commands"]["stale"] == 1
    assert not broken_soak["properties"]["no stale command"]


def test_a_failsafe_slower_than_its_timeout_is_found(broken_soak):
    fs = broken_soak["failsafe"]
    assert fs["missed"] == 1 and fs["outages"] == 1
    assert not broken_soak["properties"]["failsafe within the timeout of every outage"]


def test_an_outcome_with_nothing_in_flight_breaks_the_accounting(broken_soak):
    assert broken_soak["accounting"]["board"]["orphan_outcomes"] == 1
    assert not broken_soak["properties"]["accounting exact"]
    assert not broken_soak["ok"]


def test_a_growing_process_is_not_bounded():
    steady = [(t * 0.5, 100 << 20) for t in range(20)]
    assert rss_bounded(steady)[0]
    growing = [(t * 0.5, (100 << 20) + t * (1 << 20)) for t in range(20)]
    assert not rss_bounded(growing)[0]


def test_a_child_still_running_is_found():
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        assert child.pid in child_pids(os.getpid())
    finally:
        child.kill()
        child.wait()
    assert child.pid not in child_pids(os.getpid())
