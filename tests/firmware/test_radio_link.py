# portable: the radio handler: addresses, reply modes, bad frames counted and harmless
from firmware.config import REPLY_AUTO, REPLY_BROADCAST, REPLY_FAST, REPLY_ONE_BY_ONE, RobotConfig
from protocol.addresses import (
    BASE_ADDRESS,
    BROADCAST_ADDRESS,
    base_address,
    broadcast_address,
    robot_address,
)
from protocol.burst import Burst, burst_chunk_into, encode_burst_into
from protocol.messages import Broadcast, Command, Feedback
from protocol.portable import (
    BROADCAST_CHUNK_LEN,
    BROADCAST_LEN,
    BURST_BUFFER_LEN,
    burst_chunks,
    crc8_short,
    decode_feedback_into,
    encode_broadcast_into,
)
from tests.firmware.helpers import ROBOT_ID, command_frame, make_robot, outputs, tick


def test_start_listens_on_its_own_and_the_broadcast_address():
    robot, hal, clock, radio = make_robot()
    assert radio.rx_addresses[1] == robot_address(ROBOT_ID)
    assert radio.rx_addresses[2] == BROADCAST_ADDRESS
    assert radio.tx_address == BASE_ADDRESS and radio.listening
    assert radio.channel == RobotConfig().channel


def test_one_by_one_answers_with_a_feedback_echoing_seq():
    robot, hal, clock, radio = make_robot()
    radio.deliver(command_frame(seq=77, vx_m_s=1.0))
    assert len(radio.sent) == 1
    address, payload, no_ack = radio.sent[0]
    assert address == BASE_ADDRESS and no_ack
    fb = decode_feedback_into(Feedback(), payload)
    assert fb.robot_id == ROBOT_ID and fb.seq == 77
    assert radio.listening  # back to RX after TX_DS
    assert robot.link.stats.commands == 1 and robot.link.stats.replies == 1


def test_fast_mode_preloads_the_ack_payload_instead_of_sending():
    robot, hal, clock, radio = make_robot(RobotConfig(reply_mode=REPLY_FAST))
    assert len(radio.ack_payloads) == 1  # loaded at start for the first command's ACK
    radio.deliver(command_frame(seq=5))
    radio.deliver(command_frame(seq=6))
    assert radio.sent == []
    assert len(radio.ack_payloads) == 3
    pipe, payload = radio.ack_payloads[-1]
    assert pipe == 1 and decode_feedback_into(Feedback(), payload).seq == 6


def test_auto_mode_infers_fast_from_ack_payloads_leaving_and_falls_back():
    robot, hal, clock, radio = make_robot(RobotConfig(reply_mode=REPLY_AUTO))
    assert len(radio.ack_payloads) == 1  # kept loaded in case the base sends with auto-ACK
    radio.deliver(command_frame(seq=1))  # NO_ACK base: nothing left, so answer separately
    assert robot.link.mode == REPLY_ONE_BY_ONE and len(radio.sent) == 1
    assert len(radio.ack_payloads) == 2  # loaded again after the separate reply
    radio.handler(0x20)  # TX_DS while listening: the chip sent the ACK payload
    radio.deliver(command_frame(seq=2))
    assert robot.link.mode == REPLY_FAST and len(radio.sent) == 1
    pipe, payload = radio.ack_payloads[-1]
    assert decode_feedback_into(Feedback(), payload).seq == 2
    radio.deliver(command_frame(seq=3))  # no ACK payload left since seq 2: NO_ACK again
    assert robot.link.mode == REPLY_ONE_BY_ONE and len(radio.sent) == 2
    assert decode_feedback_into(Feedback(), radio.sent[-1][1]).seq == 3


def broadcast_chunks(records, seq=9):
    frame = bytearray(BROADCAST_LEN)
    encode_broadcast_into(frame, Broadcast(seq=seq, frame_index=0, frame_count=1, records=records))
    return [frame[i : i + BROADCAST_CHUNK_LEN] for i in range(0, BROADCAST_LEN, BROADCAST_CHUNK_LEN)]


def test_broadcast_takes_its_own_record_and_does_not_answer():
    robot, hal, clock, radio = make_robot()
    records = [None] * 12
    records[0] = Command(robot_id=1, vx_m_s=-1.0)
    records[5] = Command(robot_id=ROBOT_ID, vx_m_s=0.75, omega_rad_s=1.5)
    for chunk in broadcast_chunks(records):
        radio.deliver(chunk)
    assert radio.sent == []
    assert robot.link.mode == REPLY_BROADCAST and robot.link.stats.broadcasts == 1
    assert robot.limiter.target_vx_um_s == 750000 and robot.limiter.target_omega_urad_s == 1500000
    assert robot.link.command.vx_m_s == 0.75


def test_auto_mode_goes_back_to_one_by_one_on_a_unicast_command():
    robot, hal, clock, radio = make_robot(RobotConfig(reply_mode=REPLY_AUTO))
    records = [None] * 12
    records[2] = Command(robot_id=ROBOT_ID, vx_m_s=0.5)
    for chunk in broadcast_chunks(records):
        radio.deliver(chunk)
    assert robot.link.mode == REPLY_BROADCAST
    radio.deliver(command_frame(seq=3))
    assert robot.link.mode == REPLY_ONE_BY_ONE and len(radio.sent) == 1


def test_a_broadcast_without_this_robot_is_counted_and_ignored():
    robot, hal, clock, radio = make_robot()
    records = [None] * 12
    records[0] = Command(robot_id=ROBOT_ID + 1, vx_m_s=2.0)
    for chunk in broadcast_chunks(records):
        radio.deliver(chunk)
    assert robot.link.stats.not_in_broadcast == 1 and robot.link.last_valid_us is None


def running_robot():
    """A robot driving on a valid command for a while: its outputs are live and non-trivial."""
    robot, hal, clock, radio = make_robot()
    radio.deliver(command_frame(seq=1, vx_m_s=1.0, dribbler=0.5, kicker_arm=True))
    tick(robot, clock, 20)
    return robot, hal, clock, radio


def bad_frames():
    good = command_frame(seq=2, vx_m_s=-2.0, omega_rad_s=3.0, dribbler=1.0)
    crc = bytearray(good)
    crc[11] ^= 0x5A
    flipped = bytearray(good)
    flipped[3] ^= 0x01  # payload bit flip: CRC no longer matches
    other = command_frame(robot_id=ROBOT_ID + 1, seq=2, vx_m_s=-2.0)
    wrong_type = bytearray(good)
    wrong_type[0] = (2 << 4) | ROBOT_ID
    return [
        ("bad crc", crc, "bad_crc"),
        ("bit flip", flipped, "bad_crc"),
        ("other robot", other, "other_robot"),
        ("garbage", bytes(range(200, 212)), "bad_crc"),
        ("truncated", good[:7], "bad_length"),
        ("empty", b"", "bad_length"),
        ("too long", good + b"\x00", "bad_length"),
        ("wrong type", wrong_type, "bad_crc"),
    ]


def test_bad_frames_never_change_an_output_and_are_counted():
    for name, frame, counter in bad_frames():
        robot, hal, clock, radio = running_robot()
        stats = robot.link.stats
        before_counter = getattr(stats, counter)
        before_bad = stats.bad_frames
        # A twin robot that receives nothing from here on is the reference for the outputs.
        twin, twin_hal, twin_clock, twin_radio = running_robot()
        radio.deliver(frame)
        tick(robot, clock, 5)
        tick(twin, twin_clock, 5)
        assert outputs(hal) == outputs(twin_hal), name
        assert getattr(stats, counter) == before_counter + 1, name
        assert stats.bad_frames == before_bad + 1, name
        assert len(radio.sent) == len(twin_radio.sent), name  # no reply to a bad frame
        assert robot.link.command.seq == 1, name


def test_a_wrong_type_with_a_valid_crc_is_counted_as_a_type_error():
    robot, hal, clock, radio = running_robot()
    frame = bytearray(command_frame(seq=2))
    frame[0] = (2 << 4) | ROBOT_ID
    frame[11] = crc8_short(frame)
    radio.deliver(frame)
    assert robot.link.stats.bad_type == 1 and robot.link.command.seq == 1


def test_an_out_of_range_field_with_a_valid_crc_is_refused():
    robot, hal, clock, radio = running_robot()
    frame = bytearray(command_frame(seq=2))
    frame[8] = 200  # kick raw above 130 (6.5 m/s)
    frame[11] = crc8_short(frame)
    radio.deliver(frame)
    assert robot.link.stats.bad_field == 1 and robot.link.command.seq == 1


def test_stray_chunks_and_a_broadcast_with_a_bad_crc_are_counted():
    robot, hal, clock, radio = running_robot()
    radio.deliver(bytes(32))  # 32 bytes that do not start a broadcast
    assert robot.link.stats.bad_type == 1
    records = [None] * 12
    records[0] = Command(robot_id=ROBOT_ID, vx_m_s=-2.0)
    chunks = broadcast_chunks(records)
    chunks[2] = bytearray(chunks[2])
    chunks[2][5] ^= 0x40
    for chunk in chunks:
        radio.deliver(chunk)
    assert robot.link.stats.bad_crc == 1 and robot.link.stats.broadcasts == 0
    assert robot.link.command.seq == 1 and robot.limiter.target_vx_um_s == 1000000


def slotted_chunks(records, seq=21):
    frame = bytearray(BROADCAST_LEN)
    encode_broadcast_into(frame, Broadcast(seq=seq, records=records, reply_slots=True))
    return [frame[i : i + BROADCAST_CHUNK_LEN] for i in range(0, BROADCAST_LEN, BROADCAST_CHUNK_LEN)]


def test_a_slotted_broadcast_is_answered_in_the_robots_own_slot():
    config = RobotConfig(slot_first_us=80, slot_spacing_us=95)
    robot, hal, clock, radio = make_robot(config)
    records = [Command(robot_id=ROBOT_ID + 1), Command(robot_id=ROBOT_ID + 2), Command(robot_id=ROBOT_ID, vx_m_s=0.5)]
    for chunk in slotted_chunks(records):
        radio.deliver(chunk)
    origin = clock.ticks_us()
    assert radio.sent == []  # not before its slot
    assert hal.timer.deadline == origin + 80 + 2 * 95
    clock.advance(80 + 2 * 95)
    hal.timer.poll()
    assert len(radio.sent) == 1
    address, payload, no_ack = radio.sent[0]
    assert address == BASE_ADDRESS and no_ack
    assert decode_feedback_into(Feedback(), payload).seq == 21
    assert robot.link.command.vx_m_s == 0.5


def test_a_slotted_broadcast_without_this_robot_arms_no_reply():
    robot, hal, clock, radio = make_robot()
    for chunk in slotted_chunks([Command(robot_id=ROBOT_ID + 1)]):
        radio.deliver(chunk)
    assert hal.timer.deadline is None and radio.sent == []


def burst_chunks_of(records, seq=33):
    frame = bytearray(BURST_BUFFER_LEN)
    length = encode_burst_into(frame, Burst(seq, records))
    return [burst_chunk_into(bytearray(BROADCAST_CHUNK_LEN), frame, i) for i in range(burst_chunks(length))]


def _sixteen(vx_m_s=0.5):
    return [Command(robot_id=i, vx_m_s=vx_m_s if i == ROBOT_ID else 0.0) for i in range(16)]


def test_a_burst_is_applied_and_answered_in_the_slot_of_the_robots_record():
    config = RobotConfig(slot_first_us=80, slot_spacing_us=95)
    robot, hal, clock, radio = make_robot(config)
    for chunk in burst_chunks_of(_sixteen()):
        radio.deliver(chunk)
    origin = clock.ticks_us()
    assert robot.link.command.vx_m_s == 0.5 and robot.link.command.seq == 33
    assert hal.timer.deadline == origin + 80 + ROBOT_ID * 95
    clock.advance(80 + ROBOT_ID * 95)
    hal.timer.poll()
    assert len(radio.sent) == 1
    assert decode_feedback_into(Feedback(), radio.sent[0][1]).seq == 33


def test_a_burst_with_a_lost_chunk_is_not_applied_and_the_next_one_is():
    robot, hal, clock, radio = make_robot()
    chunks = burst_chunks_of(_sixteen(), seq=1)
    for chunk in chunks[:2] + chunks[3:]:
        radio.deliver(chunk)
    assert robot.link.accepted == 0 and hal.timer.deadline is None
    for chunk in burst_chunks_of(_sixteen(0.25), seq=2):
        radio.deliver(chunk)
    assert robot.link.accepted == 1 and robot.link.command.vx_m_s == 0.25
    assert robot.link.stats.bad_type == 2  # the chunks after the gap continued nothing


def test_a_burst_without_this_robot_arms_no_reply():
    robot, hal, clock, radio = make_robot()
    for chunk in burst_chunks_of([Command(robot_id=ROBOT_ID + 1)]):
        radio.deliver(chunk)
    assert hal.timer.deadline is None and radio.sent == []
    assert robot.link.stats.not_in_broadcast == 1


def test_a_team_key_moves_every_pipe_to_that_teams_addresses():
    key = 7
    robot, hal, clock, radio = make_robot(RobotConfig(team_key=key))
    assert radio.rx_addresses[1] == robot_address(ROBOT_ID, key)
    assert radio.rx_addresses[2] == broadcast_address(key)
    assert radio.tx_address == base_address(key)
    assert radio.rx_addresses[1] != robot_address(ROBOT_ID)


def test_a_bad_team_key_is_refused_before_the_radio_is_touched():
    try:
        make_robot(RobotConfig(team_key=256))
    except ValueError:
        return
    raise AssertionError("team_key=256 accepted")
