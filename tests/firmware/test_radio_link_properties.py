"""Property tests: whatever arrives on the air, the robot's outputs move only for valid commands,
and every packet is accounted for exactly once (CPython, hypothesis)."""

from hypothesis import given, settings
from hypothesis import strategies as st

from protocol import portable as pp
from tests.firmware.helpers import ROBOT_ID, command_frame, make_robot, outputs, tick

COUNTERS = ("commands", "bad_crc", "bad_length", "bad_type", "bad_field", "other_robot")


def running():
    robot, hal, clock, radio = make_robot()
    radio.deliver(command_frame(seq=1, vx_m_s=1.0, dribbler=0.5, kicker_arm=True))
    tick(robot, clock, 20)
    return robot, hal, clock, radio


def counts(stats):
    return [getattr(stats, name) for name in COUNTERS]


@settings(max_examples=150, deadline=None)
@given(st.one_of(st.binary(max_size=40), st.binary(min_size=12, max_size=12), st.binary(min_size=32, max_size=32)))
def test_random_packets_are_counted_once_and_move_nothing_unless_valid(packet):
    robot, hal, clock, radio = running()
    twin, twin_hal, twin_clock, _ = running()
    before = counts(robot.link.stats)
    radio.deliver(packet)
    tick(robot, clock, 3)
    tick(twin, twin_clock, 3)
    after = counts(robot.link.stats)
    changed = [after[i] - before[i] for i in range(len(COUNTERS))]
    # a broadcast's first chunk, or a burst's whose mask says more chunks follow: kept, not counted
    is_chunk_start = len(packet) == 32 and (
        packet[0] in (0x30, 0x31)
        or packet[0] == 0x40 and pp.burst_chunks(pp.burst_len(bin(packet[2] | packet[3] << 8).count("1"))) > 1
    )
    assert sum(changed) == (0 if is_chunk_start else 1), (packet, changed)
    if changed[0] == 0:
        assert outputs(hal) == outputs(twin_hal)
        assert robot.link.command.seq == 1


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 11), st.integers(0, 7))
def test_any_single_bit_flip_of_a_valid_command_is_caught(byte, bit):
    robot, hal, clock, radio = running()
    frame = bytearray(command_frame(robot_id=ROBOT_ID, seq=2, vx_m_s=-1.5, omega_rad_s=2.0))
    frame[byte] ^= 1 << bit
    radio.deliver(frame)
    assert robot.link.command.seq == 1
    assert robot.link.stats.bad_frames == 1
