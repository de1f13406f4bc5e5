# portable: the serial-link framing also runs on the wireless board
"""COBS framing with CRC-16 on the PC <-> board link: whole, split, byte by byte, after garbage."""

from protocol.errors import LengthError
from protocol.link import (
    MSG_COMMANDS,
    MSG_LOST,
    Deframer,
    Framer,
    check_message,
    cobs_decode,
    cobs_encode,
)
from protocol.messages import Command
from protocol.portable import encode_command_into


class Collector:
    def __init__(self):
        self.frames = []

    def __call__(self, buf, n):
        self.frames.append(bytes(buf[:n]))


def _command_frames(count):
    frames = []
    for i in range(count):
        buf = bytearray(12)
        encode_command_into(buf, Command(robot_id=i, vx_m_s=0.5 * i))
        frames.append(bytes(buf))
    return frames


def _wire(framer, set_seq, count):
    return bytes(framer.commands(set_seq, _command_frames(count)))


def test_cobs_round_trips_zero_runs_and_long_blocks():
    out = bytearray(600)
    back = bytearray(600)
    samples = [b"", b"\x00", b"\x00\x00\x00", b"\x11\x00\x22", bytes(range(1, 256)), bytes(254) + b"\x01" * 300]
    for data in samples:
        data = data[:255]
        n = cobs_encode(data, len(data), out)
        assert out[n - 1] == 0
        for i in range(n - 1):
            assert out[i] != 0
        assert bytes(back[: cobs_decode(out, n - 1, back)]) == data


def test_cobs_decode_rejects_a_code_past_the_end():
    try:
        cobs_decode(b"\x05\x01\x02", 3, bytearray(16))
    except LengthError:
        return
    raise AssertionError("expected LengthError")


def test_whole_frames_are_delivered_with_their_type():
    framer = Framer()
    got = Collector()
    deframer = Deframer(got)
    deframer.feed(_wire(framer, 7, 3) + _wire(framer, 8, 0))
    assert len(got.frames) == 2
    assert got.frames[0][0] == MSG_COMMANDS
    assert check_message(got.frames[0], len(got.frames[0])) == MSG_COMMANDS
    assert got.frames[0][1] == 7


def test_frames_split_at_every_byte_boundary_arrive_intact():
    framer = Framer()
    wire = _wire(framer, 300, 4) + bytes(framer.lost(3, 9, "crc"))
    for cut in range(1, len(wire)):
        got = Collector()
        deframer = Deframer(got)
        deframer.feed(wire[:cut])
        deframer.feed(wire[cut:])
        assert len(got.frames) == 2, cut
        assert got.frames[1][0] == MSG_LOST
        assert deframer.bad_frames == 0


def test_byte_by_byte_feeding_delivers_every_frame():
    framer = Framer()
    wire = b"".join(_wire(framer, s, 2) for s in range(5))
    got = Collector()
    deframer = Deframer(got)
    for i in range(len(wire)):
        deframer.feed(wire[i : i + 1])
    assert [f[1] for f in got.frames] == [0, 1, 2, 3, 4]


def test_garbage_costs_only_the_frame_it_lands_in():
    framer = Framer()
    good = _wire(framer, 1, 2)
    got = Collector()
    deframer = Deframer(got)
    # garbage glued to the first frame spoils it; a stray run with its own delimiter is one bad
    # frame; the frames after each zero arrive
    deframer.feed(b"\x13\x37garbage" + good + good + b"\xff\xfe\x00" + good)
    assert len(got.frames) == 2
    assert deframer.bad_frames == 2


def test_a_corrupted_byte_fails_the_crc_and_the_next_frame_still_arrives():
    framer = Framer()
    bad = bytearray(_wire(framer, 1, 2))
    bad[5] ^= 0x40
    if bad[5] == 0:
        bad[5] = 0x01
    got = Collector()
    deframer = Deframer(got)
    deframer.feed(bytes(bad) + _wire(framer, 2, 2))
    assert [f[1] for f in got.frames] == [2]
    assert deframer.bad_frames == 1


def test_an_over_long_run_is_dropped_without_overflowing():
    got = Collector()
    deframer = Deframer(got)
    deframer.feed(b"\x01" * 2000 + b"\x00")
    assert got.frames == []
    assert deframer.bad_frames == 1
