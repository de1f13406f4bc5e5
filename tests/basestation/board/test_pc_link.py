# portable: the board's serial side is tested under MicroPython too
"""The wireless board's end of the PC link: command sets in, acknowledgements and events out."""

from basestation.board.pc_link import BoardLink, UplinkListener
from basestation.board.scheduler import CommandTable
from protocol.link import MSG_REPLY, MSG_SET_ACK, Deframer, Framer
from protocol.messages import Command, Feedback
from protocol.portable import encode_command_into


class FakeUart:
    def __init__(self):
        self.incoming = []
        self.written = bytearray()

    def read(self):
        return self.incoming.pop(0) if self.incoming else None

    def write(self, data):
        self.written += data


def _frames_written(uart):
    got = []
    deframer = Deframer(lambda buf, n: got.append(bytes(buf[:n])))
    deframer.feed(uart.written)
    return got


def _command(robot_id, vx):
    buf = bytearray(12)
    encode_command_into(buf, Command(robot_id=robot_id, vx_m_s=vx))
    return bytes(buf)


def test_a_command_set_updates_the_table_and_is_acknowledged():
    uart = FakeUart()
    table = CommandTable([0, 1])
    link = BoardLink(uart, table)
    uart.incoming.append(bytes(Framer().commands(513, [_command(0, 0.5), _command(1, -1.0), _command(9, 1.0)])))
    link.poll()
    assert table.commands[1].vx_m_s == -1.0
    acks = _frames_written(uart)
    assert acks == [bytes([MSG_SET_ACK, 513 & 0xFF, 513 >> 8, 2])]
    assert link.commands == 2


def test_a_corrupted_set_is_counted_and_not_acknowledged():
    uart = FakeUart()
    link = BoardLink(uart, CommandTable([0]))
    wire = bytearray(Framer().commands(1, [_command(0, 0.5)]))
    wire[6] ^= 0x01
    if wire[6] == 0:
        wire[6] = 0x02
    uart.incoming.append(bytes(wire))
    link.poll()
    assert link.bad_frames == 1
    assert len(uart.written) == 0


def test_the_uplink_forwards_a_reply_with_its_feedback_frame():
    uart = FakeUart()
    UplinkListener(uart).on_reply(3, 44, 512, Feedback(robot_id=3, seq=44, battery_v=14.8))
    frames = _frames_written(uart)
    assert len(frames) == 1 and frames[0][0] == MSG_REPLY
    assert frames[0][1] == 3 and frames[0][2] == 44
