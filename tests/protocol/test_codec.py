"""Property tests of the public codec: round trips, construct == portable, and hostile bytes."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import protocol
from protocol import codec
from protocol import portable as pp
from protocol.burst import Burst, encode_burst_into
from protocol.golden import ALL
from protocol.messages import BROADCAST_SLOTS, Broadcast, Command, Feedback
from protocol.portable import ROBOT_COUNT_MAX


def grid(per_unit: int, lo: int, hi: int) -> st.SearchStrategy[float]:
    """Values exactly on a field's raw grid, so decode(encode(m)) == m holds exactly."""
    return st.integers(lo, hi).map(lambda raw: raw / per_unit)


ids = st.integers(0, 15)
seqs = st.integers(0, 255)
velocity = grid(pp.VEL_PER_M_S, -32768, 32767)


def motion(**fixed):
    return st.builds(
        Command,
        robot_id=ids,
        seq=fixed.get("seq", seqs),
        vx_m_s=velocity,
        vy_m_s=velocity,
        omega_rad_s=grid(pp.OMEGA_CMD_PER_RAD_S, -32768, 32767),
        kick_m_s=grid(pp.KICK_PER_M_S, 0, pp.KICK_RAW_MAX),
        chip=st.booleans(),
        dribbler=grid(pp.DRIBBLER_PER_UNIT, 0, pp.DRIBBLER_RAW_MAX),
        estop=st.booleans(),
        kicker_arm=st.booleans(),
    )


commands = motion()
feedbacks = st.builds(
    Feedback,
    robot_id=ids,
    seq=seqs,
    battery_v=grid(pp.BATTERY_PER_V, 0, 255),
    cap_v=grid(pp.CAP_PER_V, 0, 255),
    ball_in_dribbler=st.booleans(),
    vx_m_s=velocity,
    vy_m_s=velocity,
    omega_rad_s=grid(pp.OMEGA_FB_PER_RAD_S, -128, 127),
    wheel_fault=st.booleans(),
    dribbler_fault=st.booleans(),
    low_battery=st.booleans(),
    kicker_fault=st.booleans(),
    telemetry_index=st.integers(0, 7),
    telemetry_byte=st.integers(0, 255),
)


@st.composite
def broadcasts(draw: st.DrawFn) -> Broadcast:
    seq = draw(seqs)
    count = draw(st.integers(1, 255))
    slots = draw(st.lists(st.one_of(st.none(), motion(seq=st.just(seq))), min_size=0, max_size=BROADCAST_SLOTS))
    return Broadcast(seq, draw(st.integers(0, count - 1)), count, slots, reply_slots=draw(st.booleans()))


@st.composite
def bursts(draw: st.DrawFn) -> Burst:
    seq = draw(seqs)
    robot_ids = sorted(draw(st.sets(st.integers(0, ROBOT_COUNT_MAX - 1), min_size=1)))
    records = []
    for robot_id in robot_ids:
        record = draw(motion(seq=st.just(seq)))
        record.robot_id = robot_id
        records.append(record)
    return Burst(seq, records)


messages = st.one_of(commands, feedbacks, broadcasts(), bursts())


def portable_encode(message: Command | Feedback | Broadcast | Burst) -> bytes:
    if isinstance(message, Command):
        return bytes(pp.encode_command_into(bytearray(pp.COMMAND_LEN), message))
    if isinstance(message, Feedback):
        return bytes(pp.encode_feedback_into(bytearray(pp.FEEDBACK_LEN), message))
    if isinstance(message, Burst):
        buf = bytearray(pp.BURST_BUFFER_LEN)
        return bytes(buf[: encode_burst_into(buf, message)])
    return bytes(pp.encode_broadcast_into(bytearray(pp.BROADCAST_LEN), message))


def portable_decode(data: bytes) -> Command | Feedback | Broadcast | Burst:
    if len(data) not in (pp.COMMAND_LEN, pp.BROADCAST_LEN):  # any other length can only be a burst
        records = []
        for robot_id in range(ROBOT_COUNT_MAX):  # the robot's decoder reads its own record
            cmd = Command()
            if pp.decode_burst_record_into(cmd, data, robot_id) >= 0:
                records.append(cmd)
        if len(data) != pp.burst_len(len(records)):
            raise protocol.LengthError(f"burst of {len(data)} bytes")
        return Burst(data[1], records)
    if len(data) == pp.BROADCAST_LEN:
        return pp.decode_broadcast_into(Broadcast(), data, Command)
    if pp.frame_type(data) == pp.TYPE_FEEDBACK:
        return pp.decode_feedback_into(Feedback(), data)
    return pp.decode_command_into(Command(), data)


@given(messages)
def test_build_parse_build_round_trip(message):
    frame = protocol.encode(message)
    assert len(frame) in (12, 128) or len(frame) == pp.burst_len(message.count)
    decoded = protocol.decode(frame)
    assert decoded == message
    assert protocol.encode(decoded) == frame


@given(messages)
def test_construct_and_portable_codecs_agree_byte_for_byte(message):
    frame = protocol.encode(message)
    assert portable_encode(message) == frame
    assert portable_decode(frame) == message


@given(messages)
def test_plain_and_compiled_construct_agree(message):
    frame = codec.PLAIN.encode(message)
    assert codec.COMPILED.encode(message) == frame
    assert codec.PLAIN.decode(frame) == codec.COMPILED.decode(frame)


@given(st.binary(max_size=140))
def test_random_bytes_only_raise_protocol_errors(data):
    try:
        protocol.decode(data)
    except protocol.ProtocolError:
        pass


@given(st.sampled_from([12, 128]).flatmap(lambda n: st.binary(min_size=n, max_size=n)))
def test_random_frames_of_valid_length_only_raise_protocol_errors(data):
    for decode in (protocol.decode, portable_decode):
        try:
            decode(data)
        except protocol.ProtocolError:
            pass


@settings(max_examples=200)
@given(messages, st.data())
def test_a_flipped_bit_always_fails_the_crc(message, data):
    frame = bytearray(protocol.encode(message))
    bit = data.draw(st.integers(0, len(frame) * 8 - 1))
    frame[bit // 8] ^= 1 << (bit % 8)
    with pytest.raises(protocol.CrcError):
        protocol.decode(bytes(frame))
    # a burst's mask says how long it is: a flipped mask bit may make the frame too short for it
    mask_bit = isinstance(message, Burst) and 2 <= bit // 8 <= 3
    with pytest.raises((protocol.CrcError, protocol.LengthError) if mask_bit else protocol.CrcError):
        portable_decode(bytes(frame))


@given(st.floats(allow_nan=True, allow_infinity=True))
def test_velocity_out_of_range_raises_on_build_in_both_codecs(value):
    message = Command(vx_m_s=value)
    fits = value == value and -32.7685 < value < 32.7675
    for encode in (protocol.encode, portable_encode):
        if fits:
            encode(message)
        else:
            with pytest.raises(protocol.FieldRangeError):
                encode(message)


@pytest.mark.parametrize("name, message, hex_text", ALL)
def test_golden_vectors_through_the_public_api(name, message, hex_text):
    assert protocol.encode(message).hex() == hex_text
    assert protocol.decode(bytes.fromhex(hex_text)) == message


def test_decode_rejects_non_bytes_with_a_protocol_error():
    with pytest.raises(protocol.ProtocolError):
        protocol.decode("1000000000000000000000f7")  # type: ignore[arg-type]


def test_encode_rejects_what_is_not_a_message():
    with pytest.raises(TypeError):
        protocol.encode(object())  # type: ignore[arg-type]


def test_broadcast_with_data_in_an_empty_slot_is_rejected():
    frame = bytearray(protocol.encode(Broadcast(seq=1, records=[Command(robot_id=1, seq=1)])))
    frame[6 + 10 * 5] = 3  # slot 5 is not in the mask
    frame[126:128] = pp.crc16(frame, 126).to_bytes(2, "little")
    with pytest.raises(protocol.FieldRangeError):
        protocol.decode(bytes(frame))


def test_broadcast_record_with_a_bad_robot_id_is_a_bad_id_error():
    frame = bytearray(protocol.encode(Broadcast(seq=1, records=[Command(robot_id=1, seq=1)])))
    frame[6] = pp.ROBOT_ID_MAX + 1
    frame[126:128] = pp.crc16(frame, 126).to_bytes(2, "little")
    with pytest.raises(protocol.BadIdError):
        protocol.decode(bytes(frame))
    with pytest.raises(protocol.BadIdError):
        portable_decode(bytes(frame))


def test_burst_records_out_of_id_order_are_refused_by_both_codecs():
    burst = Burst(1, [Command(robot_id=6), Command(robot_id=2)])
    for encode in (protocol.encode, portable_encode):
        with pytest.raises(protocol.FieldRangeError):
            encode(burst)


def test_a_burst_whose_length_does_not_fit_its_mask_is_refused():
    frame = protocol.encode(Burst(1, [Command(robot_id=3)]))[:-2] + bytes(9)
    frame += pp.crc16(frame, len(frame)).to_bytes(2, "little")
    with pytest.raises(protocol.FieldRangeError):
        protocol.decode(frame)


def test_docs_list_every_golden_vector():
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[2] / "docs" / "protocol.md").read_text()
    flat = doc.replace("\n", "").replace(" ", "")
    for name, _message, hex_text in ALL:
        assert hex_text in flat, name


anything = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=32), st.integers(-70000, 70000),
    st.booleans(), st.text(max_size=2), st.none(),
)


def outcome(encode, message):
    try:
        return encode(message)
    except protocol.ProtocolError as exc:
        return type(exc)


@settings(max_examples=300)
@given(st.builds(
    Command, robot_id=st.one_of(ids, st.integers(-2, 20)), seq=st.one_of(seqs, anything), vx_m_s=anything,
    vy_m_s=anything, omega_rad_s=anything, kick_m_s=anything, dribbler=anything,
))
def test_both_encoders_accept_and_refuse_the_same_commands(message):
    assert outcome(portable_encode, message) == outcome(protocol.encode, message)


@settings(max_examples=300)
@given(st.builds(
    Feedback, robot_id=st.one_of(ids, st.integers(-2, 20)), seq=st.one_of(seqs, anything), battery_v=anything,
    cap_v=anything, vx_m_s=anything, vy_m_s=anything, omega_rad_s=anything,
    telemetry_index=st.one_of(st.integers(-1, 9), anything), telemetry_byte=st.one_of(st.integers(-1, 300), anything),
))
def test_both_encoders_accept_and_refuse_the_same_feedback(message):
    assert outcome(portable_encode, message) == outcome(protocol.encode, message)
