# portable: the PC <-> wireless-board serial link is spoken by the board's microcontroller too
"""The serial link between the PC and the wireless board: COBS framing with a CRC-16, and the
messages it carries (command sets down; scheduler events up).

A frame on the wire is COBS(type, body..., CRC-16/CCITT-FALSE little-endian) followed by one
0x00 delimiter, so a receiver resynchronises at the next zero after any garbage. The messages:

    down  COMMANDS  0x01  set_seq u16, count u8, count x 12-byte command frames (their seq is ignored)
    down  SCAN      0x02  sweeps u16, dwell_us u16 (a channel survey: basestation.board.scan)
    up    SET_ACK   0x81  set_seq u16, accepted u8 (commands the board took)
    up    SENT      0x82  robot u8, seq u8, t_us u32 (board ticks, wrapping)
    up    REPLY     0x83  robot u8, seq u8, latency_us u32, 12-byte feedback frame
    up    LOST      0x84  robot u8, seq u8, cause u8 (1 timeout, 2 crc, 3 gap)
    up    CYCLE     0x85  t_us u32, polled u8
    up    BOARD     0x86  bad_frames u32, commands u32 (the board's own link counters)
    up    SCAN_RESULT 0x87  status u8, sweeps u16, first u8, count u8, count x hits u16: channels
                      first..first+count-1, in chunks of at most SCAN_CHUNK (a status other than
                      SCAN_OK comes alone, with no channels)

The up messages SENT..CYCLE are exactly the scheduler-listener calls (basestation.board.scheduler),
so the PC feeds them to the same statistics as the simulator does. This module frames and packs; it does
not open ports or retry.
"""

from struct import pack_into, unpack_from

from protocol.compat import const
from protocol.errors import CrcError, LengthError, ProtocolError, UnknownTypeError
from protocol.portable import COMMAND_LEN, FEEDBACK_LEN, crc16
from protocol.radio import CHANNEL_MAX

MSG_COMMANDS = const(0x01)
MSG_SET_ACK = const(0x81)
MSG_SENT = const(0x82)
MSG_REPLY = const(0x83)
MSG_LOST = const(0x84)
MSG_CYCLE = const(0x85)
MSG_BOARD = const(0x86)
MSG_SCAN = const(0x02)
MSG_SCAN_RESULT = const(0x87)
MSG_CHANNEL = const(0x88)  # the board moved its team (channel agility)

SCAN_OK = const(0)
SCAN_BUSY = const(1)  # a survey is running already
SCAN_UNSUPPORTED = const(2)  # this board cannot survey
SCAN_BAD_REQUEST = const(3)  # sweeps or dwell outside what the board takes
SCAN_STATUSES = ("ok", "busy", "unsupported", "bad request")
SCAN_CHUNK = const(63)  # channels per SCAN_RESULT: 126 channels in two frames

MAX_FRAME = const(256)  # the longest decoded frame (16 commands: 4 + 16 * 12 + 2)
CAUSES = ("timeout", "crc", "gap")

_LENGTHS = {
    MSG_SET_ACK: 3,
    MSG_SENT: 6,
    MSG_REPLY: 6 + FEEDBACK_LEN,
    MSG_LOST: 3,
    MSG_CYCLE: 5,
    MSG_BOARD: 8,
    MSG_SCAN: 4,
    MSG_CHANNEL: 6,
}


def cobs_encode(data, n, out):
    """COBS-encode data[0:n] into the bytearray `out` (at least n + n // 254 + 2 long), with the
    0x00 delimiter last; returns the number of bytes written."""
    code_at = 0
    code = 1
    w = 1
    for i in range(n):
        byte = data[i]
        if byte:
            out[w] = byte
            w += 1
            code += 1
        if not byte or code == 0xFF:
            out[code_at] = code
            code_at = w
            w += 1
            code = 1
    out[code_at] = code
    out[w] = 0
    return w + 1


def cobs_decode(data, n, out):
    """Decode one COBS frame data[0:n] (without its delimiter) into `out`; returns its length.
    Raises LengthError on a malformed frame (a zero inside, a code past the end, too long)."""
    limit = len(out)
    r = 0
    w = 0
    while r < n:
        code = data[r]
        end = r + code
        if code == 0 or end > n:
            raise LengthError("malformed COBS frame")
        r += 1
        while r < end:
            byte = data[r]
            if byte == 0 or w >= limit:
                raise LengthError("malformed or over-long COBS frame")
            out[w] = byte
            w += 1
            r += 1
        if code != 0xFF and r < n:
            if w >= limit:
                raise LengthError("over-long COBS frame")
            out[w] = 0
            w += 1
    return w


class Deframer:
    """Splits a byte stream at 0x00, COBS-decodes and CRC-checks each frame.

    `feed(chunk)` returns nothing; complete good frames go to `on_frame(buf, n)` (buf is reused),
    bad ones are counted in `bad_frames` and dropped. Garbage before the first zero, an
    over-long run and a CRC failure each cost exactly the frame they are in.
    """

    def __init__(self, on_frame):
        self.on_frame = on_frame
        self.raw = bytearray(MAX_FRAME + MAX_FRAME // 254 + 2)
        self.decoded = bytearray(MAX_FRAME)
        self.n = 0
        self.overflow = False
        self.good_frames = 0
        self.bad_frames = 0

    def feed(self, chunk):
        for byte in chunk:
            if byte:
                if self.n < len(self.raw):
                    self.raw[self.n] = byte
                    self.n += 1
                else:
                    self.overflow = True
                continue
            n = self.n
            overflow = self.overflow
            self.n = 0
            self.overflow = False
            if n == 0:
                continue
            if overflow:
                self.bad_frames += 1
                continue
            try:
                length = cobs_decode(self.raw, n, self.decoded)
                if length < 3:
                    raise LengthError("frame too short")
                if crc16(self.decoded, length - 2) != unpack_from("<H", self.decoded, length - 2)[0]:
                    raise CrcError("link CRC-16 mismatch")
            except ProtocolError:
                self.bad_frames += 1
                continue
            self.good_frames += 1
            self.on_frame(self.decoded, length - 2)


class Framer:
    """Builds link frames into preallocated buffers; `frame(n)` returns the wire bytes of the
    message packed into `self.msg[0:n]`."""

    def __init__(self):
        self.msg = bytearray(MAX_FRAME)
        self.wire = bytearray(MAX_FRAME + MAX_FRAME // 254 + 2)

    def frame(self, n):
        pack_into("<H", self.msg, n, crc16(self.msg, n))
        size = cobs_encode(self.msg, n + 2, self.wire)
        return memoryview(self.wire)[:size]

    def commands(self, set_seq, frames):
        """COMMANDS: `frames` is a list of 12-byte command frames."""
        msg = self.msg
        msg[0] = MSG_COMMANDS
        pack_into("<HB", msg, 1, set_seq & 0xFFFF, len(frames))
        w = 4
        for frame in frames:
            if len(frame) != COMMAND_LEN:
                raise LengthError("command frames are 12 bytes")
            msg[w : w + COMMAND_LEN] = frame
            w += COMMAND_LEN
        return self.frame(w)

    def set_ack(self, set_seq, accepted):
        self.msg[0] = MSG_SET_ACK
        pack_into("<HB", self.msg, 1, set_seq & 0xFFFF, accepted)
        return self.frame(4)

    def sent(self, robot_id, seq, t_us):
        self.msg[0] = MSG_SENT
        pack_into("<BBI", self.msg, 1, robot_id, seq, t_us & 0xFFFFFFFF)
        return self.frame(7)

    def reply(self, robot_id, seq, latency_us, feedback_frame):
        msg = self.msg
        msg[0] = MSG_REPLY
        pack_into("<BBI", msg, 1, robot_id, seq, latency_us & 0xFFFFFFFF)
        msg[7 : 7 + FEEDBACK_LEN] = feedback_frame
        return self.frame(7 + FEEDBACK_LEN)

    def lost(self, robot_id, seq, cause):
        self.msg[0] = MSG_LOST
        pack_into("<BBB", self.msg, 1, robot_id, seq, CAUSES.index(cause) + 1)
        return self.frame(4)

    def cycle(self, t_us, polled):
        self.msg[0] = MSG_CYCLE
        pack_into("<IB", self.msg, 1, t_us & 0xFFFFFFFF, polled)
        return self.frame(6)

    def channel(self, t_us, channel, epoch):
        """CHANNEL: the team moved to `channel` at board ticks `t_us`, starting channel epoch `epoch`."""
        self.msg[0] = MSG_CHANNEL
        pack_into("<IBB", self.msg, 1, t_us & 0xFFFFFFFF, channel, epoch & 0xFF)
        return self.frame(7)

    def board(self, bad_frames, commands):
        self.msg[0] = MSG_BOARD
        pack_into("<II", self.msg, 1, bad_frames & 0xFFFFFFFF, commands & 0xFFFFFFFF)
        return self.frame(9)

    def scan(self, sweeps, dwell_us):
        """SCAN: survey every channel `sweeps` times, listening `dwell_us` after settling."""
        if not 0 < sweeps <= 0xFFFF or not 0 < dwell_us <= 0xFFFF:
            raise ValueError("scan: sweeps and dwell_us are 1..65535")
        self.msg[0] = MSG_SCAN
        pack_into("<HH", self.msg, 1, sweeps, dwell_us)
        return self.frame(5)

    def scan_result(self, status, sweeps, first, hits, count):
        """SCAN_RESULT: `hits` holds every channel's count (index = channel); this frame carries
        channels first..first+count-1 (count 0 with a status other than SCAN_OK)."""
        if count > SCAN_CHUNK or first + count > CHANNEL_MAX + 1:
            raise LengthError("scan result of channels " + str(first) + "+" + str(count))
        msg = self.msg
        msg[0] = MSG_SCAN_RESULT
        pack_into("<BHBB", msg, 1, status, sweeps & 0xFFFF, first, count)
        for i in range(count):
            pack_into("<H", msg, 6 + 2 * i, hits[first + i] & 0xFFFF)
        return self.frame(6 + 2 * count)


def read_scan(buf, n):
    """(sweeps, dwell_us) of a checked SCAN message in buf[0:n]."""
    return unpack_from("<HH", buf, 1)


def read_scan_result(buf, n):
    """(status, sweeps, first, hits) of a checked SCAN_RESULT message in buf[0:n]; `hits` is a
    list of the counts of channels first, first + 1, ..."""
    status, sweeps, first, count = unpack_from("<BHBB", buf, 1)
    return status, sweeps, first, [unpack_from("<H", buf, 6 + 2 * i)[0] for i in range(count)]


def check_message(buf, n):
    """The type of the message in buf[0:n]; raises unless its length fits the type (and, for
    CHANNEL, its channel is one)."""
    kind = buf[0]
    if kind == MSG_CHANNEL and n == _LENGTHS[MSG_CHANNEL] + 1 and buf[5] > CHANNEL_MAX:
        raise ProtocolError("CHANNEL to channel " + str(buf[5]))
    if kind == MSG_COMMANDS:
        if n < 4 or n != 4 + buf[3] * COMMAND_LEN:
            raise LengthError("COMMANDS of " + str(n) + " bytes")
        return kind
    if kind == MSG_SCAN_RESULT:
        if n < 6 or n != 6 + 2 * buf[5] or buf[5] > SCAN_CHUNK or buf[4] + buf[5] > CHANNEL_MAX + 1:
            raise LengthError("SCAN_RESULT of " + str(n) + " bytes")
        if buf[1] >= len(SCAN_STATUSES) or (buf[1] != SCAN_OK and buf[5]):
            raise ProtocolError("SCAN_RESULT status " + str(buf[1]))
        return kind
    expected = _LENGTHS.get(kind)
    if expected is None:
        raise UnknownTypeError("link message type " + str(kind))
    if n != expected + 1:
        raise LengthError("link message " + str(kind) + " of " + str(n) + " bytes")
    return kind
