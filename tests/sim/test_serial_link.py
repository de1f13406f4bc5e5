"""sim:// ports: the board's PC link on simulated UART time, and a paced board for `basestation run`."""

import time

import pytest
import serial

from basestation.board.pc_link import BoardLink, UplinkListener
from basestation.board.scheduler import CommandTable
from basestation.link import BoardClient, LinkError, register_url_handlers
from basestation.stats import LinkStats
from protocol.addresses import base_address, robot_address
from protocol.messages import Command
from sim import serial_link
from sim_radio import Simulator


@pytest.fixture
def event_link():
    sim = Simulator("nrf24-2mbps")
    arrivals = []
    link = serial_link.EventSerialLink(sim, baudrate=1_000_000, on_pc_data=lambda: arrivals.append(sim.now_us))
    table = CommandTable([0, 1, 2])
    link.board_link = BoardLink(link.board_uart, table)
    serial_link.register("test-board", link)
    yield sim, link, table, arrivals
    serial_link.unregister("test-board")


def test_bytes_take_their_uart_time_each_way(event_link):
    sim, link, table, arrivals = event_link
    stats = LinkStats([0, 1, 2])
    client = BoardClient("sim://test-board", stats, clock=lambda: sim.now_us / 1e6).open(reader=False)
    try:
        client.send_commands([Command(robot_id=i, vx_m_s=0.5) for i in range(3)])
        sent = client.counters.bytes_out
        assert sent > 36
        sim.run_for(10 * sent - 1)  # 10 us a byte at 1 Mbaud: not there yet
        assert table.commands[0].vx_m_s == 0.0
        sim.run_for(1)
        assert table.commands[0].vx_m_s == 0.5
        assert link.board_link.command_sets == 1
        # the acknowledgement travels back on the same clock and settles the set
        sim.run_for(1_000)
        assert arrivals and arrivals[0] > 10 * sent  # the SET_ACK reached the PC after the set
        assert client.poll() > 0 and client.counters.sets_delivered == 1 and client.poll() == 0
    finally:
        client.close()


def test_the_pc_side_settles_sets_and_reads_events_through_the_real_framing(event_link):
    sim, link, table, _ = event_link
    stats = LinkStats([0, 1, 2])
    client = BoardClient("sim://test-board", stats, clock=lambda: sim.now_us / 1e6).open(reader=False)
    link.on_pc_data = client.poll
    try:
        for _ in range(5):
            client.send_commands([Command(robot_id=i) for i in range(3)])
            sim.run_for(2_000)
        uplink = UplinkListener(link.board_uart)
        uplink.on_sent(1, 9, 1234)
        uplink.on_lost(1, 9, "timeout")
        sim.run_for(1_000)
        assert client.counters.sets_delivered == 5 and client.counters.sets_dropped == 0
        assert client.outstanding() == 0
        snap = stats.snapshot()
        assert snap["sent"] == 1 and snap["lost"] == 1
        assert client.counters.frames_in == 7 and client.counters.bad_frames == 0
    finally:
        client.close()


def test_an_unacknowledged_set_expires_on_the_injected_clock(event_link):
    sim, link, _, _ = event_link
    link.board_link = None  # a board that never answers
    client = BoardClient("sim://test-board", LinkStats([0]), clock=lambda: sim.now_us / 1e6).open(reader=False)
    try:
        client.send_commands([Command(robot_id=0)])
        sim.run_for(400_000)
        client.poll()
        assert client.counters.sets_dropped == 0
        sim.run_for(200_000)
        client.poll()
        assert client.counters.sets_dropped == 1 and client.outstanding() == 0
    finally:
        client.close()


def test_a_name_is_registered_once_and_an_unknown_name_does_not_open(event_link):
    sim, link, _, _ = event_link
    with pytest.raises(ValueError, match="already"):
        serial_link.register("test-board", link)
    with pytest.raises(LinkError, match="sim://nobody"):
        BoardClient("sim://nobody", LinkStats([0])).open()


def test_a_query_port_runs_its_own_paced_board_and_stops_it_on_close():
    register_url_handlers()
    port = serial.serial_for_url("sim://?robots=2&scheme=fast&seed=4", timeout=0.05)
    board = port._paced
    assert board.system.scheme == "fast" and sorted(board.system.robots) == [0, 1]
    stats = LinkStats([0, 1])
    port.close()
    assert board._thread is None
    with BoardClient("sim://?robots=2&scheme=fast", stats) as client:
        deadline = time.monotonic() + 3.0
        while client.counters.sets_delivered < 5 and time.monotonic() < deadline:
            client.send_commands([Command(robot_id=0), Command(robot_id=1)])
            time.sleep(0.02)
        with client.events_lock:
            assert stats.snapshot()["received"] > 0
    assert client.counters.sets_delivered >= 5


def test_a_query_port_builds_its_board_and_robots_on_the_team_key_it_names():
    register_url_handlers()
    port = serial.serial_for_url("sim://?robots=2&scheme=fast&team=0x41", timeout=0.05)
    try:
        system = port._paced.system
        assert system.team_key == 0x41 and system.scheduler.base_address == base_address(0x41)
        assert all(robot.link.address == robot_address(i, 0x41) for i, robot in system.robots.items())
    finally:
        port.close()


@pytest.mark.parametrize("url", ["sim://?robots=0", "sim://?scheme=smoke", "sim://?profile=wifi", "sim://?speed=2",
                                 "sim://?team=256", "sim://?team=x"])
def test_bad_query_settings_are_a_serial_error_naming_them(url):
    register_url_handlers()
    with pytest.raises(serial.SerialException):
        serial.serial_for_url(url)


def test_an_unplugged_line_fails_the_open_port_refuses_to_open_and_drops_bytes_until_plugged(event_link):
    sim, link, table, _ = event_link
    stats = LinkStats([0, 1, 2])
    client = BoardClient("sim://test-board", stats, clock=lambda: sim.now_us / 1e6).open(reader=False)
    try:
        link.unplug()
        assert client.send_commands([Command(robot_id=0, vx_m_s=0.5)]) is not None  # the write fails ...
        assert not client.connected  # ... and the client has lost the port
        sim.run_for(10_000)
        assert table.commands[0].vx_m_s == 0.0 and link.bytes_dropped == 0  # nothing reached the board
        client.poll()  # the port cannot be opened while unplugged
        assert not client.connected and client.counters.reconnects == 0
        link.board_wrote(b"\x01\x02\x00")
        sim.run_for(1_000)
        assert link.bytes_dropped == 3
        link.plug()
        client.poll()
        assert client.connected and client.counters.reconnects == 1
        client.send_commands([Command(robot_id=0, vx_m_s=0.5)])
        sim.run_for(10_000)
        assert table.commands[0].vx_m_s == 0.5
        client.poll()
        assert client.counters.sets_delivered == 1 and client.counters.sets_dropped == 1
    finally:
        client.close()


def test_bytes_on_the_line_when_it_is_unplugged_are_dropped(event_link):
    sim, link, table, _ = event_link
    link.pc_wrote(b"\x00" * 100)  # 1 ms on the line at 1 Mbaud
    link.unplug()
    sim.run_for(2_000)
    assert link.bytes_dropped == 100 and link.board_uart.read() is None
