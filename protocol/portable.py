# portable: the codec the robot's firmware and the wireless board run (struct only)
"""The struct-only codec of every frame, for MicroPython (firmware, wireless board) and CPython.

It packs into and unpacks from caller-owned buffers and fills caller-owned message objects, so a
control loop allocates nothing per frame. It is byte-identical with the construct definitions in
protocol.frames (tested against the golden vectors in docs/protocol.md); it is not the public
PC-side API (use protocol.encode / protocol.decode there). Out-of-range values raise, never clamp.
"""

from struct import pack_into, unpack_from

from protocol.compat import const
from protocol.errors import BadIdError, CrcError, FieldRangeError, LengthError, UnknownTypeError

COMMAND_LEN = const(12)
FEEDBACK_LEN = const(12)
BROADCAST_LEN = const(128)
BROADCAST_CHUNK_LEN = const(32)  # the nRF24L01+ payload limit: a broadcast goes out as 4 chunks
BROADCAST_CHUNKS = const(4)
BROADCAST_RECORD_LEN = const(10)
BROADCAST_SLOTS = const(12)
BROADCAST_HEADER_LEN = const(6)

ROBOT_ID_MAX = const(15)  # a robot id is the low nibble of a frame's byte 0 (a record's byte 0)
ROBOT_COUNT_MAX = const(ROBOT_ID_MAX + 1)  # robots one board can serve: ids 0..ROBOT_ID_MAX

TYPE_COMMAND = const(1)
TYPE_FEEDBACK = const(2)
TYPE_BROADCAST = const(3)
TYPE_BURST = const(4)
TYPE_MOVE = const(5)  # the board's move notice (protocol.move)
BROADCAST_REPLY_SLOTS = const(0x01)  # low nibble of a broadcast's byte 0: robots answer in slots

# The slotted scheme's burst (docs/protocol.md): header 0x40, seq, robot mask u16, a 9-byte
# record per robot in id order, CRC-16; on the air as chunks of 32 bytes whose byte 0 is
# 0x40 | chunk index and whose other 31 bytes are the frame's bytes after its header, in turn.
BURST_HEADER_LEN = const(4)
BURST_RECORD_LEN = const(9)
BURST_CHUNK_BODY = const(BROADCAST_CHUNK_LEN - 1)
BURST_LEN_MAX = const(BURST_HEADER_LEN + ROBOT_COUNT_MAX * BURST_RECORD_LEN + 2)  # 150
BURST_CHUNKS_MAX = const((BURST_LEN_MAX - 1 + BURST_CHUNK_BODY - 1) // BURST_CHUNK_BODY)  # 5
BURST_BUFFER_LEN = const(1 + BURST_CHUNKS_MAX * BURST_CHUNK_BODY)  # a frame and its chunks' padding

# Raw units per SI unit (scale factors) and the raw ranges: the byte tables in docs/protocol.md.
VEL_PER_M_S = const(1000)  # 1 mm/s
OMEGA_CMD_PER_RAD_S = const(1000)  # 1 mrad/s
KICK_PER_M_S = const(20)  # 0.05 m/s
KICK_RAW_MAX = const(130)  # 6.5 m/s, the SSL kick speed limit
DRIBBLER_PER_UNIT = const(200)  # 0.005 of full torque
DRIBBLER_RAW_MAX = const(200)
BATTERY_PER_V = const(10)  # 0.1 V
CAP_PER_V = const(1)  # 1 V
OMEGA_FB_PER_RAD_S = const(5)  # 0.2 rad/s

# The firmware's fixed point is thousandths of the SI unit (mm/s, mrad/s, mV, per mille of full
# torque); every step of the frame is a whole number of thousandths, so the two functions at the
# end of this module convert between them exactly.
MILLI_PER_UNIT = const(1000)
_VEL_STEP = const(MILLI_PER_UNIT // VEL_PER_M_S)
_OMEGA_CMD_STEP = const(MILLI_PER_UNIT // OMEGA_CMD_PER_RAD_S)
_DRIBBLER_STEP = const(MILLI_PER_UNIT // DRIBBLER_PER_UNIT)
_BATTERY_STEP = const(MILLI_PER_UNIT // BATTERY_PER_V)
_CAP_STEP = const(MILLI_PER_UNIT // CAP_PER_V)
_OMEGA_FB_STEP = const(MILLI_PER_UNIT // OMEGA_FB_PER_RAD_S)

CMD_ESTOP = const(0x01)
CMD_KICKER_ARM = const(0x02)
CMD_CHIP = const(0x04)
CMD_FLAGS_MASK = const(0x07)

FB_BALL = const(0x01)
FB_WHEEL_FAULT = const(0x02)
FB_DRIBBLER_FAULT = const(0x04)
FB_LOW_BATTERY = const(0x08)
FB_KICKER_FAULT = const(0x10)
FB_TELEMETRY_SHIFT = const(5)

_COMMAND_FMT = "<BBhhhBBBB"
_FEEDBACK_FMT = "<BBBBhhbBBB"
_BROADCAST_HEADER_FMT = "<BBBBH"


def _crc8_table():
    # CRC-8/SMBUS: polynomial x^8 + x^2 + x + 1 (0x07), init 0x00, not reflected, no final xor.
    table = bytearray(256)
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x07) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table[byte] = crc
    return table


def _crc16_table():
    # CRC-16/CCITT-FALSE: polynomial 0x1021, init 0xFFFF, not reflected, no final xor.
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
        table.append(crc)
    return table


_CRC8 = _crc8_table()
_CRC16 = _crc16_table()


def crc8(buf, n):
    """CRC-8/SMBUS of buf[0:n]."""
    table = _CRC8
    crc = 0
    for i in range(n):
        crc = table[crc ^ buf[i]]
    return crc


def crc8_short(b):
    """CRC-8/SMBUS of the first 11 bytes (a 12-byte frame's body), unrolled: the hot path."""
    t = _CRC8
    return t[t[t[t[t[t[t[t[t[t[t[b[0]] ^ b[1]] ^ b[2]] ^ b[3]] ^ b[4]] ^ b[5]] ^ b[6]] ^ b[7]] ^ b[8]] ^ b[9]] ^ b[10]]


def crc16(buf, n):
    """CRC-16/CCITT-FALSE of buf[0:n]."""
    table = _CRC16
    crc = 0xFFFF
    for i in range(n):
        crc = ((crc << 8) & 0xFFFF) ^ table[(crc >> 8) ^ buf[i]]
    return crc


def to_raw(value, per_unit, lo, hi, name):
    """SI value -> raw integer: round to nearest (ties to even), raise when outside [lo, hi]."""
    if value != value:
        raise FieldRangeError(name + " is NaN")
    try:
        raw = round(value * per_unit)
    except (TypeError, ValueError, OverflowError):
        raise FieldRangeError(name + " must be a finite number, got " + repr(value)) from None
    if raw < lo or raw > hi:
        raise FieldRangeError(
            name + "=" + repr(value) + " is outside " + repr(lo / per_unit) + ".." + repr(hi / per_unit)
        )
    return raw


def check_int(value, lo, hi, name):
    """An integer field (seq, counters): raise unless it is an int in [lo, hi]."""
    if type(value) is not int and type(value) is not bool:
        raise FieldRangeError(name + " must be an integer, got " + repr(value))
    if value < lo or value > hi:
        raise FieldRangeError(name + "=" + repr(value) + " is outside " + repr(lo) + ".." + repr(hi))
    return value


def check_id(robot_id):
    if type(robot_id) is not int or robot_id < 0 or robot_id > ROBOT_ID_MAX:
        raise BadIdError("robot id must be 0.." + str(ROBOT_ID_MAX) + ", got " + repr(robot_id))
    return robot_id


def frame_type(buf):
    """The frame-type field (high nibble of byte 0)."""
    if len(buf) < 1:
        raise LengthError("empty frame")
    return buf[0] >> 4


_MOTION_FMT = "<hhhBBB"  # vx, vy, omega, kick, dribbler, flags: bytes 2..10 of a command, 1..9 of a record


def _motion_raw(cmd):
    """The raw motion fields, each checked by to_raw (raises FieldRangeError naming the field)."""
    return (
        to_raw(cmd.vx_m_s, VEL_PER_M_S, -32768, 32767, "vx_m_s"),
        to_raw(cmd.vy_m_s, VEL_PER_M_S, -32768, 32767, "vy_m_s"),
        to_raw(cmd.omega_rad_s, OMEGA_CMD_PER_RAD_S, -32768, 32767, "omega_rad_s"),
        to_raw(cmd.kick_m_s, KICK_PER_M_S, 0, KICK_RAW_MAX, "kick_m_s"),
        to_raw(cmd.dribbler, DRIBBLER_PER_UNIT, 0, DRIBBLER_RAW_MAX, "dribbler"),
    )


def _pack_motion_into(buf, offset, cmd):
    # The hot path rounds and range-checks inline; anything it does not accept goes through
    # _motion_raw, which applies to_raw's rules field by field and raises the precise error.
    # (MicroPython's struct does not range-check, so the checks here are not optional.)
    try:
        vx = round(cmd.vx_m_s * VEL_PER_M_S)
        vy = round(cmd.vy_m_s * VEL_PER_M_S)
        omega = round(cmd.omega_rad_s * OMEGA_CMD_PER_RAD_S)
        kick = round(cmd.kick_m_s * KICK_PER_M_S)
        dribbler = round(cmd.dribbler * DRIBBLER_PER_UNIT)
        ok = (
            -32768 <= vx <= 32767 and -32768 <= vy <= 32767 and -32768 <= omega <= 32767
            and 0 <= kick <= KICK_RAW_MAX and 0 <= dribbler <= DRIBBLER_RAW_MAX
        )
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok:
        vx, vy, omega, kick, dribbler = _motion_raw(cmd)
    flags = 0
    if cmd.estop:
        flags |= CMD_ESTOP
    if cmd.kicker_arm:
        flags |= CMD_KICKER_ARM
    if cmd.chip:
        flags |= CMD_CHIP
    pack_into(_MOTION_FMT, buf, offset, vx, vy, omega, kick, dribbler, flags)


def _check_motion(buf, offset):
    # kick, dribbler and flags are bytes 6, 7 and 8 of the motion block
    if buf[offset + 6] > KICK_RAW_MAX or buf[offset + 7] > DRIBBLER_RAW_MAX or buf[offset + 8] & ~CMD_FLAGS_MASK:
        raise FieldRangeError("kick, dribbler or flag bits out of range")


def _check_short_frame(buf, kind):
    # Length, then the CRC over the raw bytes, and only then any field.
    if len(buf) != COMMAND_LEN:
        raise LengthError("frame of " + str(len(buf)) + " bytes, expected 12")
    if crc8_short(buf) != buf[11]:
        raise CrcError("CRC-8 mismatch")
    if buf[0] >> 4 != kind:
        raise UnknownTypeError("frame type " + str(buf[0] >> 4) + ", expected " + str(kind))


def _unpack_motion_into(cmd, buf, offset):
    # Callers have run _check_motion (or the same checks) first: this never fails half-way.
    vx, vy, omega, kick, dribbler, flags = unpack_from(_MOTION_FMT, buf, offset)
    cmd.vx_m_s = vx / VEL_PER_M_S
    cmd.vy_m_s = vy / VEL_PER_M_S
    cmd.omega_rad_s = omega / OMEGA_CMD_PER_RAD_S
    cmd.kick_m_s = kick / KICK_PER_M_S
    cmd.dribbler = dribbler / DRIBBLER_PER_UNIT
    cmd.estop = flags & CMD_ESTOP != 0
    cmd.kicker_arm = flags & CMD_KICKER_ARM != 0
    cmd.chip = flags & CMD_CHIP != 0


def encode_command_into(buf, cmd):
    """Pack `cmd` into the 12-byte `buf` (CRC last). Raises FieldRangeError/BadIdError."""
    robot_id = cmd.robot_id
    seq = cmd.seq
    if type(robot_id) is not int or robot_id < 0 or robot_id > ROBOT_ID_MAX:
        check_id(robot_id)  # raises, naming the problem
    if type(seq) is not int or seq < 0 or seq > 255:
        seq = check_int(seq, 0, 255, "seq")
    buf[0] = (TYPE_COMMAND << 4) | robot_id
    buf[1] = seq
    _pack_motion_into(buf, 2, cmd)
    buf[11] = crc8_short(buf)
    return buf


def decode_command_into(cmd, buf):
    """Check length, CRC-8 and type of a 12-byte command frame, then fill `cmd` in place.

    On any error it raises a ProtocolError and `cmd` is left as it was.
    """
    _check_short_frame(buf, TYPE_COMMAND)
    _check_motion(buf, 2)
    _unpack_motion_into(cmd, buf, 2)
    cmd.robot_id = buf[0] & 0x0F
    cmd.seq = buf[1]
    return cmd


def _feedback_raw(fb):
    """The raw feedback fields, each checked by to_raw / check_int (raises naming the field)."""
    return (
        check_int(fb.seq, 0, 255, "seq"),
        to_raw(fb.battery_v, BATTERY_PER_V, 0, 255, "battery_v"),
        to_raw(fb.cap_v, CAP_PER_V, 0, 255, "cap_v"),
        to_raw(fb.vx_m_s, VEL_PER_M_S, -32768, 32767, "vx_m_s"),
        to_raw(fb.vy_m_s, VEL_PER_M_S, -32768, 32767, "vy_m_s"),
        to_raw(fb.omega_rad_s, OMEGA_FB_PER_RAD_S, -128, 127, "omega_rad_s"),
        check_int(fb.telemetry_index, 0, 7, "telemetry_index"),
        check_int(fb.telemetry_byte, 0, 255, "telemetry_byte"),
    )


def encode_feedback_into(buf, fb):
    """Pack `fb` into the 12-byte `buf` (CRC last). Raises FieldRangeError/BadIdError."""
    robot_id = fb.robot_id
    if type(robot_id) is not int or robot_id < 0 or robot_id > ROBOT_ID_MAX:
        check_id(robot_id)  # raises, naming the problem
    # Hot path inline, anything else through _feedback_raw's field-by-field rules (as for commands).
    try:
        seq = fb.seq
        battery = round(fb.battery_v * BATTERY_PER_V)
        cap = round(fb.cap_v * CAP_PER_V)
        vx = round(fb.vx_m_s * VEL_PER_M_S)
        vy = round(fb.vy_m_s * VEL_PER_M_S)
        omega = round(fb.omega_rad_s * OMEGA_FB_PER_RAD_S)
        index = fb.telemetry_index
        telemetry = fb.telemetry_byte
        ok = (
            type(seq) is int and 0 <= seq <= 255 and 0 <= battery <= 255 and 0 <= cap <= 255
            and -32768 <= vx <= 32767 and -32768 <= vy <= 32767 and -128 <= omega <= 127
            and type(index) is int and 0 <= index <= 7 and type(telemetry) is int and 0 <= telemetry <= 255
        )
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok:
        seq, battery, cap, vx, vy, omega, index, telemetry = _feedback_raw(fb)
    status = index << FB_TELEMETRY_SHIFT
    if fb.ball_in_dribbler:
        status |= FB_BALL
    if fb.wheel_fault:
        status |= FB_WHEEL_FAULT
    if fb.dribbler_fault:
        status |= FB_DRIBBLER_FAULT
    if fb.low_battery:
        status |= FB_LOW_BATTERY
    if fb.kicker_fault:
        status |= FB_KICKER_FAULT
    pack_into(
        _FEEDBACK_FMT, buf, 0, (TYPE_FEEDBACK << 4) | robot_id, seq, battery, cap, vx, vy, omega,
        status, telemetry, 0,
    )
    buf[11] = crc8_short(buf)
    return buf


def decode_feedback_into(fb, buf):
    """Check length, type and CRC-8 of a 12-byte feedback frame, then fill `fb` in place."""
    _check_short_frame(buf, TYPE_FEEDBACK)
    header, seq, battery, cap, vx, vy, omega, status, telemetry, _ = unpack_from(
        _FEEDBACK_FMT, buf, 0
    )
    fb.robot_id = header & 0x0F
    fb.seq = seq
    fb.battery_v = battery / BATTERY_PER_V
    fb.cap_v = cap / CAP_PER_V
    fb.vx_m_s = vx / VEL_PER_M_S
    fb.vy_m_s = vy / VEL_PER_M_S
    fb.omega_rad_s = omega / OMEGA_FB_PER_RAD_S
    fb.ball_in_dribbler = status & FB_BALL != 0
    fb.wheel_fault = status & FB_WHEEL_FAULT != 0
    fb.dribbler_fault = status & FB_DRIBBLER_FAULT != 0
    fb.low_battery = status & FB_LOW_BATTERY != 0
    fb.kicker_fault = status & FB_KICKER_FAULT != 0
    fb.telemetry_index = status >> FB_TELEMETRY_SHIFT
    fb.telemetry_byte = telemetry
    return fb


def encode_broadcast_into(buf, frame):
    """Pack a Broadcast into the 128-byte `buf` (CRC-16 little-endian in the last two bytes).

    Empty slots are all zero bytes; the slot mask says which slots hold a command.
    """
    seq = check_int(frame.seq, 0, 255, "seq")
    count = check_int(frame.frame_count, 1, 255, "frame_count")
    index = check_int(frame.frame_index, 0, count - 1, "frame_index")
    records = frame.records
    if len(records) != BROADCAST_SLOTS:
        raise FieldRangeError("broadcast needs exactly 12 slots")
    mask = 0
    offset = BROADCAST_HEADER_LEN
    for slot in range(BROADCAST_SLOTS):
        record = records[slot]
        if record is None:
            for i in range(offset, offset + BROADCAST_RECORD_LEN):
                buf[i] = 0
        else:
            mask |= 1 << slot
            buf[offset] = check_id(record.robot_id)
            _pack_motion_into(buf, offset + 1, record)
        offset += BROADCAST_RECORD_LEN
    header = TYPE_BROADCAST << 4 | (BROADCAST_REPLY_SLOTS if frame.reply_slots else 0)
    pack_into(_BROADCAST_HEADER_FMT, buf, 0, header, seq, index, count, mask)
    pack_into("<H", buf, BROADCAST_LEN - 2, crc16(buf, BROADCAST_LEN - 2))
    return buf


def decode_broadcast_into(frame, buf, make_command):
    """Check and parse a 128-byte broadcast frame into `frame` (a Broadcast).

    `make_command()` supplies a Command for each filled slot (the firmware passes a function
    that hands out preallocated ones). On any error `frame` is left as it was.
    """
    if len(buf) != BROADCAST_LEN:
        raise LengthError("frame of " + str(len(buf)) + " bytes, expected 128")
    if crc16(buf, BROADCAST_LEN - 2) != unpack_from("<H", buf, BROADCAST_LEN - 2)[0]:
        raise CrcError("CRC-16 mismatch")
    header, seq, index, count, mask = unpack_from(_BROADCAST_HEADER_FMT, buf, 0)
    if header >> 4 != TYPE_BROADCAST:
        raise UnknownTypeError("frame type " + str(header >> 4) + ", expected 3")
    if header & 0x0F & ~BROADCAST_REPLY_SLOTS:
        raise FieldRangeError("reserved header bits set")
    if count < 1 or index >= count or mask >> BROADCAST_SLOTS:
        raise FieldRangeError("bad frame index/count or slot mask")
    offset = BROADCAST_HEADER_LEN
    for slot in range(BROADCAST_SLOTS):
        if mask & (1 << slot):
            if buf[offset] > ROBOT_ID_MAX:
                raise BadIdError("record robot id " + str(buf[offset]))
            _check_motion(buf, offset + 1)
        else:
            for i in range(offset, offset + BROADCAST_RECORD_LEN):
                if buf[i]:
                    raise FieldRangeError("empty slot " + str(slot) + " holds data")
        offset += BROADCAST_RECORD_LEN
    offset = BROADCAST_HEADER_LEN
    for slot in range(BROADCAST_SLOTS):
        if mask & (1 << slot):
            cmd = make_command()
            cmd.robot_id = buf[offset]
            cmd.seq = seq
            _unpack_motion_into(cmd, buf, offset + 1)
            frame.records[slot] = cmd
        else:
            frame.records[slot] = None
        offset += BROADCAST_RECORD_LEN
    frame.seq = seq
    frame.frame_index = index
    frame.frame_count = count
    frame.reply_slots = header & BROADCAST_REPLY_SLOTS != 0
    return frame


MOVE_EPOCH = const(0)  # decode_move_into's fields, by index of its `out`
MOVE_CHANNEL = const(1)
MOVE_SWITCH_IN_US = const(2)
_CHANNEL_MAX = const(125)  # protocol.radio.CHANNEL_MAX (not imported: the robot's codec stays one module)


def decode_move_into(out, buf):
    """Check length, CRC-8, type and fields of a 12-byte move notice (protocol.move), then fill
    `out` (a list of 3 the caller owns) with its epoch, channel and switch_in_us; on any error a
    ProtocolError is raised and `out` is left as it was."""
    _check_short_frame(buf, TYPE_MOVE)
    if buf[0] & 0x0F or buf[2] > _CHANNEL_MAX:
        raise FieldRangeError("move notice: reserved header bits or channel out of range")
    for i in range(6, 11):  # byte 5 is the board's notice counter, any value
        if buf[i]:
            raise FieldRangeError("move notice: reserved byte " + str(i) + " set")
    out[MOVE_EPOCH] = buf[1]
    out[MOVE_CHANNEL] = buf[2]
    out[MOVE_SWITCH_IN_US] = buf[3] | buf[4] << 8
    return out


def burst_len(count):
    """The bytes of a burst frame with `count` records."""
    return BURST_HEADER_LEN + count * BURST_RECORD_LEN + 2


def burst_chunks(length):
    """How many 32-byte chunks carry a burst frame of `length` bytes."""
    return (length - 1 + BURST_CHUNK_BODY - 1) // BURST_CHUNK_BODY


def _popcount(mask):
    count = 0
    while mask:
        mask &= mask - 1
        count += 1
    return count


def decode_burst_record_into(cmd, buf, robot_id):
    """Check the burst frame at the start of `buf` whole (CRC-16, header, every record's fields)
    and fill `cmd` with robot `robot_id`'s record; returns the record's place (its reply slot),
    or -1 when the burst has none for that robot (`cmd` untouched). Bytes after the frame (its
    last chunk's padding) are not read. On any error it raises and `cmd` is left as it was."""
    if len(buf) < BURST_HEADER_LEN + 2:
        raise LengthError("burst of " + str(len(buf)) + " bytes")
    # The mask says how long the frame is, so it is read first; every other field only after
    # the CRC-16 over that length.
    # (bytes read by index: no tuple is allocated, as the radio IRQ calls this)
    header = buf[0]
    mask = buf[2] | buf[3] << 8
    count = _popcount(mask)
    length = burst_len(count)
    if len(buf) < length:
        raise LengthError("burst of " + str(len(buf)) + " bytes, its mask needs " + str(length))
    if crc16(buf, length - 2) != buf[length - 2] | buf[length - 1] << 8:
        raise CrcError("CRC-16 mismatch")
    seq = buf[1]
    if header >> 4 != TYPE_BURST:
        raise UnknownTypeError("frame type " + str(header >> 4) + ", expected 4")
    if header & 0x0F:
        raise FieldRangeError("reserved header bits set")
    if count == 0:
        raise FieldRangeError("a burst names no robot")
    for offset in range(BURST_HEADER_LEN, length - 2, BURST_RECORD_LEN):
        _check_motion(buf, offset)
    if not 0 <= robot_id <= ROBOT_ID_MAX or not mask >> robot_id & 1:
        return -1
    position = _popcount(mask & ((1 << robot_id) - 1))
    _unpack_motion_into(cmd, buf, BURST_HEADER_LEN + position * BURST_RECORD_LEN)
    cmd.robot_id = robot_id
    cmd.seq = seq
    return position


class BurstAssembler:
    """Rebuilds a burst frame from its chunks: chunk 0 (byte 0x40) starts a frame and its robot
    mask says how many chunks follow; each next chunk must carry the next index, so a lost chunk
    is seen at once (the frame is dropped, the next chunk 0 starts afresh). `feed` is True when
    `self.frame` holds all of a frame's chunks (decode_burst_record_into checks its CRC-16)."""

    def __init__(self):
        self.frame = bytearray(BURST_BUFFER_LEN)
        self.next_index = 0  # the chunk expected next; 0: waiting for a frame's first chunk
        self.chunks = 0  # chunks in the frame being assembled
        self.dropped = 0  # chunks that continued no frame (a gap, or none in progress)

    def feed(self, chunk):
        if len(chunk) != BROADCAST_CHUNK_LEN:
            self.next_index = 0
            raise LengthError("burst chunk of " + str(len(chunk)) + " bytes, expected 32")
        index = chunk[0] & 0x0F
        if index == 0:
            self.chunks = burst_chunks(burst_len(_popcount(chunk[2] | chunk[3] << 8)))
        elif index != self.next_index:
            self.next_index = 0
            self.dropped += 1
            return False
        frame = self.frame
        if index == 0:
            frame[0] = chunk[0]
        start = index * BURST_CHUNK_BODY
        for i in range(1, BROADCAST_CHUNK_LEN):  # a copy without a slice (nothing allocated)
            frame[start + i] = chunk[i]
        self.next_index = index + 1
        if self.next_index < self.chunks:
            return False
        self.next_index = 0
        return True


def is_burst_chunk(first_byte):
    """Whether a 32-byte packet that begins with this byte is a burst chunk."""
    return first_byte >> 4 == TYPE_BURST and first_byte & 0x0F < BURST_CHUNKS_MAX


def is_broadcast_start(first_byte):
    """Whether a 32-byte chunk that begins with this byte can start a broadcast frame."""
    return first_byte >> 4 == TYPE_BROADCAST and not first_byte & 0x0E


class BroadcastAssembler:
    """Gathers the four 32-byte chunks of a broadcast as they arrive over the radio.

    A chunk can only start a frame if its first byte is a broadcast header; a frame whose
    CRC-16 fails after four chunks is dropped (counted), so a lost chunk costs one frame, not a
    desynchronised stream.
    """

    def __init__(self):
        self.frame = bytearray(BROADCAST_LEN)
        self.chunks = 0
        self.bad_frames = 0

    def feed(self, chunk):
        """Add one chunk; True when `self.frame` holds a whole frame with a good CRC-16."""
        if len(chunk) != BROADCAST_CHUNK_LEN:
            self.chunks = 0
            raise LengthError("broadcast chunk of " + str(len(chunk)) + " bytes, expected 32")
        if is_broadcast_start(chunk[0]):
            self.chunks = 0
        elif self.chunks == 0:
            return False
        start = self.chunks * BROADCAST_CHUNK_LEN
        self.frame[start : start + BROADCAST_CHUNK_LEN] = chunk
        self.chunks += 1
        if self.chunks < BROADCAST_CHUNKS:
            return False
        self.chunks = 0
        if crc16(self.frame, BROADCAST_LEN - 2) != unpack_from("<H", self.frame, BROADCAST_LEN - 2)[0]:
            self.bad_frames += 1
            return False
        return True


def command_milli_into(out, cmd):
    """A decoded command's motion as integers in thousandths, into `out` (a list of 4 the caller
    owns): vx mm/s, vy mm/s, omega mrad/s, dribbler per mille. Exact: the raw integer the frame
    carried times its step, whatever the floats in between."""
    out[0] = round(cmd.vx_m_s * VEL_PER_M_S) * _VEL_STEP
    out[1] = round(cmd.vy_m_s * VEL_PER_M_S) * _VEL_STEP
    out[2] = round(cmd.omega_rad_s * OMEGA_CMD_PER_RAD_S) * _OMEGA_CMD_STEP
    out[3] = round(cmd.dribbler * DRIBBLER_PER_UNIT) * _DRIBBLER_STEP
    return out


def _steps(milli, step, lo, hi):
    # Nearest step, ties up ((x + step/2) // step is nearest for either sign; a floor would bias
    # every reading by half a step), then saturated at [lo, hi].
    raw = (milli + step // 2) // step
    return hi if raw > hi else (lo if raw < lo else raw)


def set_feedback_milli(fb, battery_mv, cap_mv, vx_mm_s, vy_mm_s, omega_mrad_s):
    """Set `fb`'s measured values from integers in thousandths, each rounded to the frame's
    nearest step and saturated at its field's range, so that whatever a sensor reads encodes.
    Signed readings saturate symmetrically (+-32.767 m/s, +-25.4 rad/s): a reading and its mirror
    image report alike."""
    fb.battery_v = _steps(battery_mv, _BATTERY_STEP, 0, 255) / BATTERY_PER_V
    fb.cap_v = _steps(cap_mv, _CAP_STEP, 0, 255) / CAP_PER_V
    fb.vx_m_s = _steps(vx_mm_s, _VEL_STEP, -32767, 32767) / VEL_PER_M_S
    fb.vy_m_s = _steps(vy_mm_s, _VEL_STEP, -32767, 32767) / VEL_PER_M_S
    fb.omega_rad_s = _steps(omega_mrad_s, _OMEGA_FB_STEP, -127, 127) / OMEGA_FB_PER_RAD_S
    return fb
