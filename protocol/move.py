# portable: the move notice is encoded by the wireless board and decoded by every robot
"""The move notice (docs/protocol.md, "Move notice"): the board tells its robots, on the
broadcast address, that the team moves to another channel of its plan, and afterwards that it is
on that channel (a beacon for the robots that missed the move and search the plan).

A 12-byte frame like a command: byte 0 is 0x50 (type 5, low nibble reserved, zero), byte 1 the
channel epoch the move starts (8 bits, wrapping: every move starts a new one), byte 2 the target
channel (0..125), bytes 3..4 `switch_in_us` (u16 little-endian: microseconds from this frame's
transmission to the switch; 0 means the team is on `channel` now), byte 5 `count` (the board's
notice counter, wrapping: no two successive notices are alike, so a receiving chip never takes a
beacon for the retransmission of the one before, which it would if PID (2 bits) and CRC matched),
bytes 6..10 reserved (zero), byte 11 the CRC-8 of bytes 0..10. Struct-only, into caller-owned buffers and objects; the PC's
construct definition is protocol.frames.MOVE_RAW. The robot decodes with
protocol.portable.decode_move_into (into a list of three, so its image has no Move and no
encoder: this module is in the board's image only). It does not decide when to move.
"""

from struct import pack_into

from protocol import portable as pp
from protocol.portable import TYPE_MOVE, check_int, crc8_short
from protocol.radio import CHANNEL_MAX

SWITCH_IN_MAX_US = 0xFFFF
_MOVE_FMT = "<BBBHB"  # header, epoch, channel, switch_in_us, count


class Move:
    """A move notice: the team moves to `channel` `switch_in_us` from now (0: it is there),
    starting channel epoch `epoch`; `count` is the board's notice counter."""

    def __init__(self, epoch=0, channel=0, switch_in_us=0, count=0):
        self.epoch = epoch
        self.channel = channel
        self.switch_in_us = switch_in_us
        self.count = count

    def __eq__(self, other):
        return (
            type(other) is Move and self.epoch == other.epoch and self.channel == other.channel
            and self.switch_in_us == other.switch_in_us and self.count == other.count
        )

    def __repr__(self):
        return "Move(epoch=" + repr(self.epoch) + ", channel=" + repr(self.channel) + ", switch_in_us=" + repr(self.switch_in_us) + ", count=" + repr(self.count) + ")"


def encode_move_into(buf, move):
    """Pack `move` into the 12-byte `buf` (CRC last). Raises FieldRangeError for a value that
    does not fit."""
    epoch = check_int(move.epoch, 0, 255, "epoch")
    channel = check_int(move.channel, 0, CHANNEL_MAX, "channel")
    switch_in = check_int(move.switch_in_us, 0, SWITCH_IN_MAX_US, "switch_in_us")
    count = check_int(move.count, 0, 255, "count")
    pack_into(_MOVE_FMT, buf, 0, TYPE_MOVE << 4, epoch, channel, switch_in, count)
    for i in range(6, 11):
        buf[i] = 0
    buf[11] = crc8_short(buf)
    return buf


def decode_move_into(move, buf):
    """Check and decode a 12-byte move notice into `move` (a Move) in place, through the robot's
    decoder (protocol.portable.decode_move_into); on any error `move` is left as it was."""
    fields = pp.decode_move_into([0, 0, 0], buf)
    move.epoch = fields[pp.MOVE_EPOCH]
    move.channel = fields[pp.MOVE_CHANNEL]
    move.switch_in_us = fields[pp.MOVE_SWITCH_IN_US]
    move.count = buf[5]
    return move
