# portable: the CHANNEL link message, under CPython and MicroPython alike
"""CHANNEL (board -> PC): the team's move, through the Framer, the Deframer and check_message."""

from protocol.errors import ProtocolError
from protocol.link import MSG_CHANNEL, Deframer, Framer, check_message


class _Frames:
    def __init__(self):
        self.frames = []

    def __call__(self, buf, n):
        self.frames.append(bytes(buf[:n]))


def _through_the_wire(wire):
    got = _Frames()
    Deframer(got).feed(bytes(wire))
    return got.frames


def test_a_move_arrives_with_its_time_channel_and_epoch():
    frames = _through_the_wire(Framer().channel(123456, 21, 7))
    assert len(frames) == 1
    frame = frames[0]
    assert check_message(frame, len(frame)) == MSG_CHANNEL
    assert int.from_bytes(frame[1:5], "little") == 123456 and frame[5] == 21 and frame[6] == 7


def test_a_channel_past_125_is_refused():
    frame = bytearray(_through_the_wire(Framer().channel(1, 21, 0))[0])
    frame[5] = 126
    try:
        check_message(frame, len(frame))
    except ProtocolError:
        return
    raise AssertionError("CHANNEL to 126 accepted")
