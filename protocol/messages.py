# portable: the message classes are the same objects on the PC and on the robot
"""The messages the frames carry, in SI units: Command, Feedback and the old Broadcast (the
slotted scheme's Burst is protocol.burst's).

Plain classes (no dataclasses) so that the firmware can fill one preallocated instance in place.
They hold values only; ranges and resolutions are the codec's business (docs/protocol.md).
"""

from protocol.errors import FieldRangeError
from protocol.portable import BROADCAST_SLOTS

_COMMAND_FIELDS = (
    "robot_id", "seq", "vx_m_s", "vy_m_s", "omega_rad_s", "kick_m_s", "chip", "dribbler",
    "estop", "kicker_arm",
)
_FEEDBACK_FIELDS = (
    "robot_id", "seq", "battery_v", "cap_v", "ball_in_dribbler", "vx_m_s", "vy_m_s",
    "omega_rad_s", "wheel_fault", "dribbler_fault", "low_battery", "kicker_fault",
    "telemetry_index", "telemetry_byte",
)


def _repr(obj, fields):
    parts = []
    for name in fields:
        parts.append(name + "=" + repr(getattr(obj, name)))
    return type(obj).__name__ + "(" + ", ".join(parts) + ")"


def _same(a, b, fields):
    if type(a) is not type(b):
        return False
    for name in fields:
        if getattr(a, name) != getattr(b, name):
            return False
    return True


class Command:
    """Base -> one robot: body velocity in the robot frame, kick, dribbler, safety flags."""

    def __init__(
        self, robot_id=0, seq=0, vx_m_s=0.0, vy_m_s=0.0, omega_rad_s=0.0, kick_m_s=0.0,
        chip=False, dribbler=0.0, estop=False, kicker_arm=False,
    ):
        self.robot_id = robot_id
        self.seq = seq
        self.vx_m_s = vx_m_s
        self.vy_m_s = vy_m_s
        self.omega_rad_s = omega_rad_s
        self.kick_m_s = kick_m_s
        self.chip = chip
        self.dribbler = dribbler
        self.estop = estop
        self.kicker_arm = kicker_arm

    def copy_from(self, other):
        for name in _COMMAND_FIELDS:
            setattr(self, name, getattr(other, name))
        return self

    def __eq__(self, other):
        return _same(self, other, _COMMAND_FIELDS)

    def __repr__(self):
        return _repr(self, _COMMAND_FIELDS)


class Feedback:
    """One robot -> base: power, measured body velocity, faults and one rotating telemetry byte."""

    def __init__(
        self, robot_id=0, seq=0, battery_v=0.0, cap_v=0.0, ball_in_dribbler=False, vx_m_s=0.0,
        vy_m_s=0.0, omega_rad_s=0.0, wheel_fault=False, dribbler_fault=False, low_battery=False,
        kicker_fault=False, telemetry_index=0, telemetry_byte=0,
    ):
        self.robot_id = robot_id
        self.seq = seq
        self.battery_v = battery_v
        self.cap_v = cap_v
        self.ball_in_dribbler = ball_in_dribbler
        self.vx_m_s = vx_m_s
        self.vy_m_s = vy_m_s
        self.omega_rad_s = omega_rad_s
        self.wheel_fault = wheel_fault
        self.dribbler_fault = dribbler_fault
        self.low_battery = low_battery
        self.kicker_fault = kicker_fault
        self.telemetry_index = telemetry_index
        self.telemetry_byte = telemetry_byte

    def copy_from(self, other):
        for name in _FEEDBACK_FIELDS:
            setattr(self, name, getattr(other, name))
        return self

    def __eq__(self, other):
        return _same(self, other, _FEEDBACK_FIELDS)

    def __repr__(self):
        return _repr(self, _FEEDBACK_FIELDS)


class Broadcast:
    """One frame with a slot for each of 12 robots; `records[i]` is slot i's Command or None.
    More than 12 robots take more frames (frame_index of frame_count). The records' own `seq`
    is not on the air: every record carries the frame's `seq`. With `reply_slots` (the slotted
    scheme) each robot with a record answers in its own reply slot after the frame; without it
    (the old scheme) nobody answers.
    """

    def __init__(self, seq=0, frame_index=0, frame_count=1, records=None, reply_slots=False):
        self.seq = seq
        self.frame_index = frame_index
        self.frame_count = frame_count
        self.reply_slots = reply_slots
        slots = [None] * BROADCAST_SLOTS
        if records is not None:
            if len(records) > BROADCAST_SLOTS:
                raise FieldRangeError("broadcast holds at most 12 records")
            for i in range(len(records)):
                slots[i] = records[i]
        self.records = slots

    def commands(self):
        """The records that hold a command, in slot order."""
        return [record for record in self.records if record is not None]

    def __eq__(self, other):
        return (
            type(other) is Broadcast
            and self.seq == other.seq
            and self.frame_index == other.frame_index
            and self.frame_count == other.frame_count
            and self.reply_slots == other.reply_slots
            and self.records == other.records
        )

    def __repr__(self):
        return (
            f"Broadcast(seq={self.seq!r}, frame_index={self.frame_index!r}, "
            f"frame_count={self.frame_count!r}, records={self.records!r}, "
            f"reply_slots={self.reply_slots!r})"
        )
