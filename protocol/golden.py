# portable: golden vectors shared by the CPython and the MicroPython test runs
"""Golden frames: each message and the exact bytes every codec must produce for it.

docs/protocol.md lists the same hex strings (a test keeps the two in step).
"""

from protocol.burst import Burst
from protocol.messages import Broadcast, Command, Feedback
from protocol.move import Move

COMMANDS = [
    ("command_zero", Command(robot_id=0, seq=0), "1000000000000000000000f7"),
    (
        "command_full",
        Command(robot_id=3, seq=5, vx_m_s=1.0, vy_m_s=-2.0, omega_rad_s=3.0, kick_m_s=6.5,
                chip=True, dribbler=0.5, kicker_arm=True),
        "1305e80330f8b80b826406f0",
    ),
    (
        "command_estop_limits",
        Command(robot_id=15, seq=255, vx_m_s=-32.768, vy_m_s=32.767, omega_rad_s=-20.0, estop=True),
        "1fff0080ff7fe0b100000175",
    ),
]

FEEDBACKS = [
    (
        "feedback_typical",
        Feedback(robot_id=2, seq=9, battery_v=16.8, cap_v=230.0, ball_in_dribbler=True, vx_m_s=0.5,
                 vy_m_s=-0.25, omega_rad_s=-3.2, dribbler_fault=True, kicker_fault=True,
                 telemetry_index=5, telemetry_byte=0xAB),
        "2209a8e6f40106fff0b5ab28",
    ),
    (
        "feedback_faults",
        Feedback(robot_id=11, seq=200, battery_v=13.9, cap_v=0.0, wheel_fault=True, low_battery=True,
                 omega_rad_s=25.4, telemetry_index=7, telemetry_byte=0),
        "2bc88b00000000007fea002c",
    ),
]

BROADCASTS = [
    (
        "broadcast_two_slots",
        Broadcast(seq=42, frame_index=0, frame_count=2, records=[
            Command(robot_id=0, seq=42, vx_m_s=1.5),
            None,
            Command(robot_id=7, seq=42, vy_m_s=-0.75, kick_m_s=3.0, kicker_arm=True),
        ]),
        "302a0002050000dc05000000000000000000000000000000000007000012fd00"
        "003c000200000000000000000000000000000000000000000000000000000000"
        "0000000000000000000000000000000000000000000000000000000000000000"
        "000000000000000000000000000000000000000000000000000000000000d17e",
    ),
]

BROADCASTS.append((
    "broadcast_reply_slots",
    Broadcast(seq=9, frame_index=0, frame_count=1, reply_slots=True, records=[
        Command(robot_id=4, seq=9, vx_m_s=0.25),
        Command(robot_id=5, seq=9, omega_rad_s=1.0),
    ]),
(
        "31090001030004fa00000000000000000500000000e803000000000000000000"
        "0000000000000000000000000000000000000000000000000000000000000000"
        "0000000000000000000000000000000000000000000000000000000000000000"
        "0000000000000000000000000000000000000000000000000000000000005ba3"
    ),
))

BURSTS = [
    (
        "burst_two_robots",
        Burst(seq=9, records=[Command(robot_id=4, seq=9, vx_m_s=0.25), Command(robot_id=5, seq=9, omega_rad_s=1.0)]),
        "40093000fa000000000000000000000000e803000000ea55",
    ),
    (
        "burst_sixteen_robots",
        Burst(seq=200, records=[
            Command(robot_id=i, seq=200, vx_m_s=(i - 8) / 10, vy_m_s=-i / 20, omega_rad_s=(1 if i % 2 else -1) / 2,
                    kick_m_s=6.5 if i == 7 else 0.0, kicker_arm=i == 7, chip=i == 7,
                    dribbler=0.5 if i == 3 else 0.0, estop=i == 15)
            for i in range(16)
        ]),
        "40c8ffffe0fc00000cfe00000044fdcefff401000000a8fd9cff0cfe0000000c"
        "fe6afff40100640070fe38ff0cfe000000d4fe06fff40100000038ffd4fe0cfe"
        "0000009cffa2fef401820006000070fe0cfe00000064003efef401000000c800"
        "0cfe0cfe0000002c01dafdf4010000009001a8fd0cfe000000f40176fdf40100"
        "0000580244fd0cfe000000bc0212fdf4010000011f38",
    ),
]

MOVES = [
    ("move_notice", Move(epoch=7, channel=21, switch_in_us=8000), "500715401f000000000000d4"),
    ("move_beacon", Move(epoch=0, channel=100, switch_in_us=0, count=1), "5000640000010000000000ff"),
    ("move_limits", Move(epoch=255, channel=125, switch_in_us=65535, count=255), "50ff7dffffff0000000000f6"),
]

ALL = COMMANDS + FEEDBACKS + BROADCASTS + BURSTS + MOVES
