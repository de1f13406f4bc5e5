"""The PC <-> board serial link over real pseudo-terminals (raw mode), as with hardware."""

import os
import time
import tty

import pytest

from basestation.board.pc_link import BoardLink, UplinkListener
from basestation.board.scheduler import CommandTable
from basestation.link import BoardClient, LinkError
from basestation.stats import LinkStats
from protocol.link import Framer
from protocol.messages import Command, Feedback
from protocol.portable import ROBOT_COUNT_MAX
from sim.emulator import Emulator, PtyPort


def wait_for(predicate, timeout_s=3.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.005)
    return predicate()


class Recorder:
    def __init__(self):
        self.events = []

    def on_sent(self, *args):
        self.events.append(("sent", *args))

    def on_reply(self, robot_id, seq, latency_us, feedback):
        self.events.append(("reply", robot_id, seq, latency_us, feedback))

    def on_lost(self, *args):
        self.events.append(("lost", *args))

    def on_cycle(self, *args):
        self.events.append(("cycle", *args))

    def on_reset(self):
        self.events.append(("reset",))


@pytest.fixture
def pty_pair():
    port = PtyPort()
    yield port
    port.close()


def test_command_sets_reach_the_board_and_are_all_acknowledged(pty_pair):
    table = CommandTable(range(4))
    board = BoardLink(pty_pair, table)
    with BoardClient(pty_pair.slave_name, Recorder()) as client:
        for i in range(50):
            client.send_commands([Command(robot_id=r, vx_m_s=0.01 * i) for r in range(4)])
            wait_for(lambda: board.poll() == 0, 0.01)
        assert wait_for(lambda: (board.poll(), pty_pair.flush(), client.outstanding() == 0)[-1])
        assert client.counters.sets_delivered == 50
        assert client.counters.sets_dropped == 0
    assert table.commands[3].vx_m_s == pytest.approx(0.49)


def test_events_survive_garbage_and_byte_boundaries(pty_pair):
    recorder = Recorder()
    uplink = UplinkListener(pty_pair)
    with BoardClient(pty_pair.slave_name, recorder) as client:
        wire = bytes(Framer().lost(2, 17, "crc"))
        for cut in range(1, len(wire)):
            pty_pair.write(wire[:cut])
            time.sleep(0.002)
            pty_pair.write(wire[cut:])
        pty_pair.write(b"\x55\xaa garbage \x01\x02\x00")
        uplink.on_sent(2, 18, 1234)
        uplink.on_reply(2, 18, 480, Feedback(robot_id=2, seq=18, battery_v=15.9))
        assert wait_for(lambda: len(recorder.events) == len(wire) + 1)
        assert recorder.events[: len(wire) - 1] == [("lost", 2, 17, "crc")] * (len(wire) - 1)
        assert recorder.events[-2] == ("sent", 2, 18, 1234)
        kind, robot_id, seq, latency, feedback = recorder.events[-1]
        assert (kind, robot_id, seq, latency, feedback.battery_v) == ("reply", 2, 18, 480, 15.9)
        assert client.counters.bad_frames == 1


def test_a_vanished_board_costs_counted_sets_and_the_link_comes_back(tmp_path):
    path = tmp_path / "board"
    stats = LinkStats(list(range(3)))
    with Emulator(path, "one-by-one", 3, seed=1) as emulator:
        client = BoardClient(str(path), stats).open()
        try:
            for _ in range(10):
                client.send_commands([Command(robot_id=0)])
                time.sleep(0.01)
            assert wait_for(lambda: client.counters.sets_delivered == 10)
            emulator.vanish()
            assert wait_for(lambda: not client.connected)
            for _ in range(5):
                client.send_commands([Command(robot_id=0)])
            emulator.come_back()
            assert wait_for(lambda: client.connected)
            for _ in range(10):
                client.send_commands([Command(robot_id=1, vx_m_s=0.3)])
                time.sleep(0.01)
            assert wait_for(lambda: client.outstanding() == 0)
            c = client.counters
            assert c.sets_sent == 25
            assert c.sets_sent == c.sets_delivered + c.sets_dropped
            assert c.sets_delivered >= 19  # 10 before, 9-10 after (the first may race the reconnect)
            assert c.reconnects == 1
            assert stats.snapshot()["sent"] > 0
            assert emulator.system.table.commands[1].vx_m_s == pytest.approx(0.3)
        finally:
            client.close()


def test_an_unreachable_port_is_a_link_error_naming_it(tmp_path):
    with pytest.raises(LinkError, match="nothing-here"):
        BoardClient(str(tmp_path / "nothing-here"), Recorder()).open()


def test_raw_mode_is_set_on_both_ends(pty_pair):
    for fd in (pty_pair.master, pty_pair.slave):
        attrs = tty.tcgetattr(fd)
        assert not attrs[3] & tty.ECHO
        assert not attrs[3] & tty.ICANON
    assert os.isatty(pty_pair.slave)


@pytest.mark.parametrize("frames, resets", [
    ([("cycle", 5_000_000, 3), ("cycle", 5_001_000, 3), ("cycle", 1_000, 3)], 1),  # its clock went back
    ([("board", 4, 900), ("board", 4, 950), ("board", 0, 12)], 1),  # its counters went back
    ([("cycle", 1_000, 3), ("cycle", 2_000, 3), ("board", 0, 10), ("board", 0, 20)], 0),
    # one reset seen twice (the clock first, then the counters of the same new board): counted once
    ([("board", 4, 900), ("cycle", 9_000_000, 3), ("cycle", 500, 3), ("board", 0, 3)], 1),
    ([("cycle", 9_000_000, 3), ("board", 4, 900), ("board", 0, 3), ("cycle", 500, 3)], 1),
])
def test_a_board_whose_clock_or_counters_go_back_has_reset(pty_pair, frames, resets):
    recorder = Recorder()
    framer = Framer()
    with BoardClient(pty_pair.slave_name, recorder) as client:
        client.send_commands([Command(robot_id=0)])  # outstanding: the reset board forgot it
        for kind, a, b in frames:
            pty_pair.write(bytes(getattr(framer, kind)(a, b)))
        assert wait_for(lambda: client.counters.frames_in == len(frames))
        assert client.counters.board_resets == resets
        assert recorder.events.count(("reset",)) == resets
        assert client.outstanding() == 1 - resets
        assert client.counters.sets_dropped == resets


def test_a_reset_board_behind_the_same_path_settles_pending_and_keeps_time(tmp_path):
    path = tmp_path / "board"
    stats = LinkStats(list(range(3)))
    first = Emulator(path, "one-by-one", 3, seed=1).start()
    second = None
    client = BoardClient(str(path), stats).open()
    try:
        for _ in range(30):
            client.send_commands([Command(robot_id=r) for r in range(3)])
            time.sleep(0.01)
        first.stop()  # the board goes away and starts again: a fresh clock and counters
        second = Emulator(path, "one-by-one", 3, seed=2).start()
        assert wait_for(lambda: client.counters.board_resets == 1, 5.0)
        for _ in range(30):
            client.send_commands([Command(robot_id=r) for r in range(3)])
            time.sleep(0.01)
        with client.events_lock:
            snap = stats.snapshot()
    finally:
        client.close()
        if second is not None:
            second.stop()
    assert snap["board"]["resets_at_s"] and snap["elapsed_s"] > 0.5
    for row in snap["robots"]:
        assert row["pending"] in (0, 1)
        assert row["sent"] == row["received"] + row["lost"] + row["pending"]


def test_bad_frames_are_counted_across_reconnects(tmp_path):
    path = tmp_path / "board"
    port = PtyPort()
    path.symlink_to(port.slave_name)
    client = BoardClient(str(path), Recorder()).open()
    try:
        port.write(b"\x00garbage\x00")
        assert wait_for(lambda: client.counters.bad_frames == 1)
        path.unlink()  # unplugged ...
        port.close()
        assert wait_for(lambda: not client.connected)
        port = PtyPort()  # ... and back
        path.symlink_to(port.slave_name)
        assert wait_for(lambda: client.connected and client.counters.reconnects == 1)
        port.write(b"\x00more garbage\x00")
        assert wait_for(lambda: client.counters.bad_frames == 2)
    finally:
        client.close()
        port.close()


@pytest.mark.parametrize("count", [ROBOT_COUNT_MAX + 1, 21, 40])
def test_a_command_set_it_cannot_frame_is_refused_before_it_is_counted(pty_pair, count):
    with BoardClient(pty_pair.slave_name, Recorder()) as client:
        with pytest.raises(ValueError, match=str(ROBOT_COUNT_MAX)):
            client.send_commands([Command(robot_id=k % 16) for k in range(count)])
        assert client.counters.sets_sent == 0 and client.counters.bytes_out == 0
        assert client.send_commands([Command(robot_id=k) for k in range(ROBOT_COUNT_MAX)]) == 1
