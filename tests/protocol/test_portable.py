# portable: these tests also run under the real micropython command (make test-mpy)
"""The struct-only codec against the golden vectors, its errors, and the broadcast and burst assemblers."""

from struct import unpack_from

from protocol import portable as pp
from protocol.addresses import robot_address
from protocol.burst import Burst, burst_chunk_into, encode_burst_into
from protocol.errors import (
    BadIdError,
    CrcError,
    FieldRangeError,
    LengthError,
    ProtocolError,
    UnknownTypeError,
)
from protocol.golden import BROADCASTS, BURSTS, COMMANDS, FEEDBACKS
from protocol.messages import Broadcast, Command, Feedback


def _hex(buf):
    return "".join("{:02x}".format(b) for b in buf)  # noqa: UP032 (MicroPython)


def _frame(hex_text):
    return bytearray(bytes.fromhex(hex_text))


def _raises(error, func, *args):
    try:
        func(*args)
    except error:
        return
    raise AssertionError("expected " + error.__name__)


def test_crc_check_values_match_the_named_algorithms():
    data = b"123456789"
    assert pp.crc8(data, 9) == 0xF4  # CRC-8/SMBUS check value
    assert pp.crc16(data, 9) == 0x29B1  # CRC-16/CCITT-FALSE check value


def test_commands_encode_to_golden_bytes():
    buf = bytearray(pp.COMMAND_LEN)
    for name, cmd, hex_text in COMMANDS:
        pp.encode_command_into(buf, cmd)
        assert _hex(buf) == hex_text, name


def test_commands_decode_from_golden_bytes():
    for name, cmd, hex_text in COMMANDS:
        assert pp.decode_command_into(Command(), _frame(hex_text)) == cmd, name


def test_feedback_encodes_to_golden_bytes():
    buf = bytearray(pp.FEEDBACK_LEN)
    for name, fb, hex_text in FEEDBACKS:
        pp.encode_feedback_into(buf, fb)
        assert _hex(buf) == hex_text, name


def test_feedback_decodes_from_golden_bytes():
    for name, fb, hex_text in FEEDBACKS:
        assert pp.decode_feedback_into(Feedback(), _frame(hex_text)) == fb, name


def test_broadcast_round_trips_golden_bytes():
    buf = bytearray(pp.BROADCAST_LEN)
    for name, frame, hex_text in BROADCASTS:
        pp.encode_broadcast_into(buf, frame)
        assert _hex(buf) == hex_text, name
        assert pp.decode_broadcast_into(Broadcast(), _frame(hex_text), Command) == frame, name


def test_flipped_bit_fails_the_crc_and_leaves_the_message_untouched():
    frame = _frame(COMMANDS[1][2])
    target = Command(robot_id=9, seq=1, vx_m_s=0.25)
    before = Command().copy_from(target)
    for bit in range(pp.COMMAND_LEN * 8):
        flipped = bytearray(frame)
        flipped[bit // 8] ^= 1 << (bit % 8)
        _raises(CrcError, pp.decode_command_into, target, flipped)
        assert target == before


def test_wrong_length_is_a_length_error():
    _raises(LengthError, pp.decode_command_into, Command(), bytearray(11))
    _raises(LengthError, pp.decode_feedback_into, Feedback(), bytearray(13))
    _raises(LengthError, pp.decode_broadcast_into, Broadcast(), bytearray(127), Command)


def test_feedback_frame_is_not_a_command():
    _raises(UnknownTypeError, pp.decode_command_into, Command(), _frame(FEEDBACKS[0][2]))
    _raises(UnknownTypeError, pp.decode_feedback_into, Feedback(), _frame(COMMANDS[0][2]))


def test_out_of_range_values_raise_instead_of_saturating():
    buf = bytearray(pp.COMMAND_LEN)
    for bad in (
        Command(vx_m_s=32.768), Command(kick_m_s=6.6), Command(kick_m_s=-0.1), Command(dribbler=1.01),
        Command(omega_rad_s=float("nan")), Command(vy_m_s=float("inf")), Command(seq=256),
        Command(vx_m_s="fast"),
    ):
        _raises(FieldRangeError, pp.encode_command_into, buf, bad)
    _raises(BadIdError, pp.encode_command_into, buf, Command(robot_id=16))
    _raises(FieldRangeError, pp.encode_feedback_into, buf, Feedback(telemetry_index=8))
    _raises(FieldRangeError, pp.encode_feedback_into, buf, Feedback(omega_rad_s=25.8))


def test_every_id_check_accepts_exactly_0_to_robot_id_max():
    buf = bytearray(pp.COMMAND_LEN)
    assert pp.ROBOT_ID_MAX == 0x0F  # the frame's id nibble
    assert pp.ROBOT_COUNT_MAX == pp.ROBOT_ID_MAX + 1
    pp.encode_command_into(buf, Command(robot_id=pp.ROBOT_ID_MAX))
    pp.encode_feedback_into(buf, Feedback(robot_id=pp.ROBOT_ID_MAX))
    assert robot_address(pp.ROBOT_ID_MAX)[0] == 0xA0 | pp.ROBOT_ID_MAX
    for bad in (-1, pp.ROBOT_ID_MAX + 1):
        _raises(BadIdError, pp.check_id, bad)
        _raises(BadIdError, robot_address, bad)
        _raises(BadIdError, pp.encode_command_into, buf, Command(robot_id=bad))
        _raises(BadIdError, pp.encode_feedback_into, buf, Feedback(robot_id=bad))
    frame = bytearray(pp.BROADCAST_LEN)
    pp.encode_broadcast_into(frame, Broadcast(records=[Command(robot_id=pp.ROBOT_ID_MAX)]))
    frame[pp.BROADCAST_HEADER_LEN] = pp.ROBOT_ID_MAX + 1
    frame[pp.BROADCAST_LEN - 2 :] = pp.crc16(frame, pp.BROADCAST_LEN - 2).to_bytes(2, "little")
    _raises(BadIdError, pp.decode_broadcast_into, Broadcast(), frame, Command)


def test_raw_kick_above_the_limit_is_rejected_on_decode():
    frame = bytearray(pp.COMMAND_LEN)
    pp.encode_command_into(frame, Command(robot_id=1))
    frame[8] = pp.KICK_RAW_MAX + 1
    frame[11] = pp.crc8(frame, 11)
    _raises(FieldRangeError, pp.decode_command_into, Command(), frame)


def test_command_milli_is_the_raw_integer_times_the_frames_step():
    out = [0, 0, 0, 0]
    for _name, message, _hex_text in COMMANDS:
        frame = pp.encode_command_into(bytearray(pp.COMMAND_LEN), message)
        vx, vy, omega, _kick, dribbler = unpack_from("<hhhBB", frame, 2)
        pp.command_milli_into(out, pp.decode_command_into(Command(), frame))
        assert out == [
            vx * 1000 // pp.VEL_PER_M_S, vy * 1000 // pp.VEL_PER_M_S,
            omega * 1000 // pp.OMEGA_CMD_PER_RAD_S, dribbler * 1000 // pp.DRIBBLER_PER_UNIT,
        ]


def _feedback_milli(battery_mv=0, cap_mv=0, vx_mm_s=0, vy_mm_s=0, omega_mrad_s=0):
    return pp.set_feedback_milli(Feedback(), battery_mv, cap_mv, vx_mm_s, vy_mm_s, omega_mrad_s)


def test_feedback_milli_rounds_to_the_nearest_step_for_either_sign():
    for omega_mrad_s, expected in ((-150, -0.2), (-50, 0.0), (99, 0.0), (100, 0.2), (290, 0.2), (310, 0.4)):
        assert abs(_feedback_milli(omega_mrad_s=omega_mrad_s).omega_rad_s - expected) < 1e-9
    assert abs(_feedback_milli(battery_mv=15649).battery_v - 15.6) < 1e-9
    assert abs(_feedback_milli(battery_mv=15650).battery_v - 15.7) < 1e-9
    assert _feedback_milli(cap_mv=199499).cap_v == 199 and _feedback_milli(cap_mv=199500).cap_v == 200
    assert _feedback_milli(vx_mm_s=-1234, vy_mm_s=567).vx_m_s == -1.234


def test_feedback_milli_saturates_so_any_reading_encodes():
    buf = bytearray(pp.FEEDBACK_LEN)
    for sign in (1, -1):
        fb = _feedback_milli(sign * 300000, sign * 300000, sign * 40000, sign * 40000, sign * 40000)
        pp.encode_feedback_into(buf, fb)
        assert fb.battery_v == (25.5 if sign > 0 else 0) and fb.cap_v == (255 if sign > 0 else 0)
        assert fb.vx_m_s == fb.vy_m_s == sign * 32.767
        assert abs(fb.omega_rad_s - sign * 25.4) < 1e-9


def test_every_error_is_a_protocol_error():
    for error in (LengthError, CrcError, UnknownTypeError, BadIdError, FieldRangeError):
        assert issubclass(error, ProtocolError)
        assert issubclass(error, ValueError)


def _chunks(frame_hex):
    frame = _frame(frame_hex)
    return [frame[i : i + pp.BROADCAST_CHUNK_LEN] for i in range(0, pp.BROADCAST_LEN, pp.BROADCAST_CHUNK_LEN)]


def test_assembler_rebuilds_a_broadcast_from_its_four_chunks():
    assembler = pp.BroadcastAssembler()
    results = [assembler.feed(chunk) for chunk in _chunks(BROADCASTS[0][2])]
    assert results == [False, False, False, True]
    assert _hex(assembler.frame) == BROADCASTS[0][2]


def test_assembler_drops_a_frame_with_a_lost_chunk_and_recovers():
    chunks = _chunks(BROADCASTS[0][2])
    assembler = pp.BroadcastAssembler()
    results = [assembler.feed(c) for c in (chunks[0], chunks[1], chunks[3])]
    results += [assembler.feed(c) for c in chunks]
    assert results == [False, False, False, False, False, False, True]


def test_assembler_ignores_chunks_until_a_frame_start():
    chunks = _chunks(BROADCASTS[0][2])
    assembler = pp.BroadcastAssembler()
    assert not assembler.feed(chunks[2])
    assert assembler.chunks == 0


def _burst_chunks(hex_text):
    frame = bytearray(pp.BURST_BUFFER_LEN)
    data = bytes.fromhex(hex_text)
    frame[: len(data)] = data
    return [bytes(burst_chunk_into(bytearray(pp.BROADCAST_CHUNK_LEN), frame, i))
            for i in range(pp.burst_chunks(len(data)))]


def _records(buf):
    """Every robot's record of the burst in buf, decoded one robot at a time, with its place."""
    found = []
    for robot_id in range(pp.ROBOT_COUNT_MAX):
        cmd = Command()
        position = pp.decode_burst_record_into(cmd, buf, robot_id)
        if position >= 0:
            found.append((position, cmd))
    return found


def test_burst_round_trips_golden_bytes():
    buf = bytearray(pp.BURST_BUFFER_LEN)
    for name, burst, hex_text in BURSTS:
        n = encode_burst_into(buf, burst)
        assert _hex(buf[:n]) == hex_text, name
        found = _records(_frame(hex_text))
        assert [p for p, _ in found] == list(range(burst.count)), name  # each robot's place
        assert [c for _, c in found] == burst.commands(), name


def test_a_robot_without_a_record_gets_minus_one_and_its_command_untouched():
    cmd = Command(robot_id=9, seq=3, vx_m_s=0.5)
    assert pp.decode_burst_record_into(cmd, _frame(BURSTS[0][2]), 9) == -1
    assert cmd == Command(robot_id=9, seq=3, vx_m_s=0.5)


def test_sixteen_robots_fit_one_burst_of_five_chunks():
    assert pp.BURST_LEN_MAX == 150 and pp.BURST_CHUNKS_MAX == 5
    assert len(_burst_chunks(BURSTS[1][2])) == 5
    assert len(_burst_chunks(BURSTS[0][2])) == 1


def test_burst_assembler_rebuilds_the_frame_from_its_chunks():
    for name, burst, hex_text in BURSTS:
        assembler = pp.BurstAssembler()
        chunks = _burst_chunks(hex_text)
        results = [assembler.feed(chunk) for chunk in chunks]
        assert results == [False] * (len(chunks) - 1) + [True], name
        assert [c for _, c in _records(assembler.frame)] == burst.commands(), name


def test_burst_chunks_carry_their_index_and_pad_with_zeros():
    chunks = _burst_chunks(BURSTS[1][2])
    assert [c[0] for c in chunks] == [0x40, 0x41, 0x42, 0x43, 0x44]
    assert all(pp.is_burst_chunk(c[0]) for c in chunks)
    assert chunks[-1][1 + 150 - 1 - 4 * 31 :] == bytes(32 - (150 - 4 * 31))


def test_burst_assembler_drops_a_frame_with_a_lost_chunk_and_takes_the_next():
    chunks = _burst_chunks(BURSTS[1][2])
    assembler = pp.BurstAssembler()
    results = [assembler.feed(c) for c in (chunks[0], chunks[1], chunks[3], chunks[4])]
    results += [assembler.feed(c) for c in chunks]
    assert results == [False] * 8 + [True]
    assert assembler.dropped == 2  # a gap in the indices is seen at once: chunks 3 and 4 continued nothing


def test_burst_assembler_ignores_chunks_until_a_first_chunk():
    chunks = _burst_chunks(BURSTS[1][2])
    assembler = pp.BurstAssembler()
    assert not assembler.feed(chunks[2])
    assert assembler.next_index == 0


def test_a_flipped_bit_in_a_burst_fails_its_crc_and_leaves_the_command_untouched():
    frame = _frame(BURSTS[0][2])
    for bit in range(4 * 8, len(frame) * 8):  # past the header (a changed mask changes the length)
        flipped = bytearray(frame)
        flipped[bit // 8] ^= 1 << (bit % 8)
        target = Command(robot_id=4, seq=1)
        _raises(CrcError, pp.decode_burst_record_into, target, flipped, 4)
        assert target == Command(robot_id=4, seq=1)


def test_burst_records_out_of_id_order_or_too_many_are_refused():
    buf = bytearray(pp.BURST_BUFFER_LEN)
    _raises(FieldRangeError, encode_burst_into, buf, Burst(records=[Command(robot_id=5), Command(robot_id=4)]))
    _raises(FieldRangeError, encode_burst_into, buf, Burst(records=[Command(robot_id=5), Command(robot_id=5)]))
    _raises(FieldRangeError, encode_burst_into, buf, Burst(records=[]))
    _raises(FieldRangeError, Burst, 0, [Command(robot_id=i % 16) for i in range(17)])


def test_a_burst_without_robots_or_with_a_short_buffer_is_refused():
    frame = _frame(BURSTS[0][2])
    _raises(LengthError, pp.decode_burst_record_into, Command(), frame[:-1], 4)
    empty = bytearray(b"\x40\x01\x00\x00")
    empty += bytes(((pp.crc16(empty, 4) & 0xFF), pp.crc16(empty, 4) >> 8))
    _raises(FieldRangeError, pp.decode_burst_record_into, Command(), empty, 4)
    other = bytearray(frame)
    other[0] = 0x41
    crc = pp.crc16(other, len(other) - 2)
    other[-2] = crc & 0xFF
    other[-1] = crc >> 8
    _raises(FieldRangeError, pp.decode_burst_record_into, Command(), other, 4)
    _raises(CrcError, pp.decode_burst_record_into, Command(), frame[:-2] + b"\x00\x00", 4)


def test_the_burst_assembler_allocates_nothing_per_chunk_under_micropython():
    import sys

    if sys.implementation.name != "micropython":
        return  # gc.mem_alloc is MicroPython's
    import gc

    chunks = _burst_chunks(BURSTS[1][2])
    assembler = pp.BurstAssembler()
    for chunk in chunks:
        assembler.feed(chunk)
    gc.collect()
    gc.disable()
    try:
        before = gc.mem_alloc()
        for _ in range(20):
            for chunk in chunks:
                assembler.feed(chunk)
        assert gc.mem_alloc() == before
    finally:
        gc.enable()
