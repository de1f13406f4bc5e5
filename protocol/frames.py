"""The construct definitions of every frame: the single source of truth for the bytes on the air.

Each frame is a flat Struct of named fields; scaled units are Adapters, so what comes out is
SI (and a message object from protocol.messages). CRCs are computed and verified outside the
structs, over the raw bytes, in protocol.codec: these structs never see a corrupted frame.
The scale factors and raw ranges are shared with the portable codec (protocol.portable), so the
two cannot drift apart; the golden vectors in docs/protocol.md check that they do not.
"""

from typing import Any

from construct import (
    Adapter,
    Array,
    Bytes,
    Construct,
    Container,
    Int8sl,
    Int8ul,
    Int16sl,
    Int16ul,
    Struct,
)

from protocol import portable as p
from protocol.errors import FieldRangeError, UnknownTypeError
from protocol.messages import BROADCAST_SLOTS, Broadcast, Command, Feedback


class Scaled(Adapter):
    """An integer field carrying `value * per_unit`; build raises FieldRangeError when it does not fit."""

    def __init__(self, subcon: Construct, per_unit: int, lo: int, hi: int, name: str) -> None:
        super().__init__(subcon)
        self.per_unit, self.lo, self.hi, self.field = per_unit, lo, hi, name

    def _decode(self, obj: int, context: Any, path: str) -> float:
        if obj < self.lo or obj > self.hi:
            raise FieldRangeError(f"{self.field} raw value {obj} is outside {self.lo}..{self.hi}")
        return obj / self.per_unit

    def _encode(self, obj: float, context: Any, path: str) -> int:
        return p.to_raw(obj, self.per_unit, self.lo, self.hi, self.field)


class Flags(Adapter):
    """A byte of named bit flags (bit 0 first); set reserved bits are a FieldRangeError."""

    def __init__(self, *names: str) -> None:
        super().__init__(Int8ul)
        self.names = names
        self.mask = (1 << len(names)) - 1

    def _decode(self, obj: int, context: Any, path: str) -> Container:
        if obj & ~self.mask:
            raise FieldRangeError(f"reserved flag bits set in 0x{obj:02x}")
        return Container({name: bool(obj >> bit & 1) for bit, name in enumerate(self.names)})

    def _encode(self, obj: Any, context: Any, path: str) -> int:
        return sum(1 << bit for bit, name in enumerate(self.names) if obj[name])


class Header(Adapter):
    """Byte 0 of a 12-byte frame: frame type in the high nibble, robot id in the low one."""

    def __init__(self, frame_type: int) -> None:
        super().__init__(Int8ul)
        self.frame_type = frame_type

    def _decode(self, obj: int, context: Any, path: str) -> int:
        if obj >> 4 != self.frame_type:
            raise UnknownTypeError(f"frame type {obj >> 4}, expected {self.frame_type}")
        return obj & 0x0F

    def _encode(self, obj: int, context: Any, path: str) -> int:
        return self.frame_type << 4 | p.check_id(obj)


class Bounded(Adapter):
    """A plain integer field with a range (seq, counters): out of range raises on build and parse."""

    def __init__(self, subcon: Construct, lo: int, hi: int, name: str) -> None:
        super().__init__(subcon)
        self.lo, self.hi, self.field = lo, hi, name

    def _decode(self, obj: int, context: Any, path: str) -> int:
        return p.check_int(obj, self.lo, self.hi, self.field)

    def _encode(self, obj: int, context: Any, path: str) -> int:
        return p.check_int(obj, self.lo, self.hi, self.field)


def _velocity(name: str) -> Scaled:
    return Scaled(Int16sl, p.VEL_PER_M_S, -32768, 32767, name)


def _motion_fields() -> list[Construct]:
    return [
        "vx_m_s" / _velocity("vx_m_s"),
        "vy_m_s" / _velocity("vy_m_s"),
        "omega_rad_s" / Scaled(Int16sl, p.OMEGA_CMD_PER_RAD_S, -32768, 32767, "omega_rad_s"),
        "kick_m_s" / Scaled(Int8ul, p.KICK_PER_M_S, 0, p.KICK_RAW_MAX, "kick_m_s"),
        "dribbler" / Scaled(Int8ul, p.DRIBBLER_PER_UNIT, 0, p.DRIBBLER_RAW_MAX, "dribbler"),
        "flags" / Flags("estop", "kicker_arm", "chip"),
    ]


def command_from_fields(fields: Container) -> Command:
    flags = fields.flags
    return Command(
        robot_id=fields.robot_id, seq=fields.seq, vx_m_s=fields.vx_m_s, vy_m_s=fields.vy_m_s,
        omega_rad_s=fields.omega_rad_s, kick_m_s=fields.kick_m_s, chip=flags.chip,
        dribbler=fields.dribbler, estop=flags.estop, kicker_arm=flags.kicker_arm,
    )


def command_fields(cmd: Command, seq: int) -> dict[str, Any]:
    return dict(
        robot_id=cmd.robot_id, seq=seq, vx_m_s=cmd.vx_m_s, vy_m_s=cmd.vy_m_s,
        omega_rad_s=cmd.omega_rad_s, kick_m_s=cmd.kick_m_s, dribbler=cmd.dribbler,
        flags=dict(estop=cmd.estop, kicker_arm=cmd.kicker_arm, chip=cmd.chip),
    )


COMMAND_BODY = Struct(
    "robot_id" / Header(p.TYPE_COMMAND),
    "seq" / Bounded(Int8ul, 0, 255, "seq"),
    *_motion_fields(),
)
"""Bytes 0..10 of the command frame; byte 11 is the CRC-8 of bytes 0..10."""

FEEDBACK_STATUS = Flags("ball_in_dribbler", "wheel_fault", "dribbler_fault", "low_battery", "kicker_fault")


class FeedbackStatus(Adapter):
    """Byte 8 of feedback: five flags (bits 0-4) and the 3-bit telemetry index (bits 5-7)."""

    def __init__(self) -> None:
        super().__init__(Int8ul)

    def _decode(self, obj: int, context: Any, path: str) -> Container:
        flags = FEEDBACK_STATUS._decode(obj & 0x1F, context, path)
        flags.telemetry_index = obj >> p.FB_TELEMETRY_SHIFT
        return flags

    def _encode(self, obj: Any, context: Any, path: str) -> int:
        index = p.check_int(obj["telemetry_index"], 0, 7, "telemetry_index")
        return FEEDBACK_STATUS._encode(obj, context, path) | index << p.FB_TELEMETRY_SHIFT


FEEDBACK_BODY = Struct(
    "robot_id" / Header(p.TYPE_FEEDBACK),
    "seq" / Bounded(Int8ul, 0, 255, "seq"),
    "battery_v" / Scaled(Int8ul, p.BATTERY_PER_V, 0, 255, "battery_v"),
    "cap_v" / Scaled(Int8ul, p.CAP_PER_V, 0, 255, "cap_v"),
    "vx_m_s" / _velocity("vx_m_s"),
    "vy_m_s" / _velocity("vy_m_s"),
    "omega_rad_s" / Scaled(Int8sl, p.OMEGA_FB_PER_RAD_S, -128, 127, "omega_rad_s"),
    "status" / FeedbackStatus(),
    "telemetry_byte" / Bounded(Int8ul, 0, 255, "telemetry_byte"),
)
"""Bytes 0..10 of the feedback frame; byte 11 is the CRC-8 of bytes 0..10."""

EMPTY_RECORD = bytes(p.BROADCAST_RECORD_LEN)

BROADCAST_RECORD = Struct(
    "robot_id" / Bounded(Int8ul, 0, 15, "robot_id"),
    *_motion_fields(),
)

BROADCAST_BODY = Struct(
    "type" / Bounded(Int8ul, p.TYPE_BROADCAST << 4, p.TYPE_BROADCAST << 4, "type"),
    "seq" / Bounded(Int8ul, 0, 255, "seq"),
    "frame_index" / Int8ul,
    "frame_count" / Int8ul,
    "slot_mask" / Bounded(Int16ul, 0, (1 << BROADCAST_SLOTS) - 1, "slot_mask"),
    "records" / Array(BROADCAST_SLOTS, Bytes(p.BROADCAST_RECORD_LEN)),
)
"""Bytes 0..125 of the broadcast frame; bytes 126..127 are the CRC-16 (little-endian).
Records stay raw here: an empty slot is ten zero bytes and is never parsed as a command."""


def feedback_from_fields(fields: Container) -> Feedback:
    status = fields.status
    return Feedback(
        robot_id=fields.robot_id, seq=fields.seq, battery_v=fields.battery_v, cap_v=fields.cap_v,
        ball_in_dribbler=status.ball_in_dribbler, vx_m_s=fields.vx_m_s, vy_m_s=fields.vy_m_s,
        omega_rad_s=fields.omega_rad_s, wheel_fault=status.wheel_fault,
        dribbler_fault=status.dribbler_fault, low_battery=status.low_battery,
        kicker_fault=status.kicker_fault, telemetry_index=status.telemetry_index,
        telemetry_byte=fields.telemetry_byte,
    )


def feedback_fields(fb: Feedback) -> dict[str, Any]:
    return dict(
        robot_id=fb.robot_id, seq=fb.seq, battery_v=fb.battery_v, cap_v=fb.cap_v,
        vx_m_s=fb.vx_m_s, vy_m_s=fb.vy_m_s, omega_rad_s=fb.omega_rad_s,
        status=dict(
            ball_in_dribbler=fb.ball_in_dribbler, wheel_fault=fb.wheel_fault,
            dribbler_fault=fb.dribbler_fault, low_battery=fb.low_battery,
            kicker_fault=fb.kicker_fault, telemetry_index=fb.telemetry_index,
        ),
        telemetry_byte=fb.telemetry_byte,
    )


def broadcast_from_fields(fields: Container, record_parser: Construct) -> Broadcast:
    if fields.frame_count < 1 or fields.frame_index >= fields.frame_count:
        raise FieldRangeError(f"frame {fields.frame_index} of {fields.frame_count}")
    records: list[Command | None] = []
    for slot, raw in enumerate(fields.records):
        if fields.slot_mask >> slot & 1:
            record = record_parser.parse(raw)
            record.seq = fields.seq
            records.append(command_from_fields(record))
        elif raw != EMPTY_RECORD:
            raise FieldRangeError(f"empty slot {slot} holds data")
        else:
            records.append(None)
    return Broadcast(fields.seq, fields.frame_index, fields.frame_count, records)


def broadcast_fields(frame: Broadcast, record_builder: Construct) -> dict[str, Any]:
    if len(frame.records) != BROADCAST_SLOTS:
        raise FieldRangeError("broadcast needs exactly 12 slots")
    count = p.check_int(frame.frame_count, 1, 255, "frame_count")
    raws, mask = [], 0
    for slot, record in enumerate(frame.records):
        if record is None:
            raws.append(EMPTY_RECORD)
            continue
        mask |= 1 << slot
        fields = command_fields(record, frame.seq)
        del fields["seq"]
        raws.append(record_builder.build(fields))
    return dict(
        type=p.TYPE_BROADCAST << 4, seq=frame.seq, slot_mask=mask, records=raws,
        frame_index=p.check_int(frame.frame_index, 0, count - 1, "frame_index"), frame_count=count,
    )
