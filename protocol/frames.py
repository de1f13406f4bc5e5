"""The construct definitions of every frame: the single source of truth for the bytes on the air.

Each frame is a flat Struct of integer fields (which compiles to fast code) wrapped in one
Adapter that turns raw integers into a message object in SI units through a declared table of
(field, scale, raw range). CRCs are computed and verified outside the structs, over the raw
bytes, in protocol.codec: these structs never see a corrupted frame. Scales and ranges are the
portable codec's own constants, so the two codecs cannot drift apart; the golden vectors in
docs/protocol.md check that they do not.
"""

from typing import Any

from construct import (
    Adapter,
    Array,
    Bytes,
    Construct,
    Container,
    GreedyBytes,
    Int8sl,
    Int8ul,
    Int16sl,
    Int16ul,
    Struct,
)

from protocol import portable as p
from protocol.burst import Burst
from protocol.errors import BadIdError, FieldRangeError, UnknownTypeError
from protocol.messages import Broadcast, Command, Feedback
from protocol.move import SWITCH_IN_MAX_US, Move
from protocol.radio import CHANNEL_MAX

# A scaled field: (message attribute, raw field, raw units per SI unit, raw min, raw max).
Scale = tuple[str, str, int, int, int]
# A flag: (message attribute, raw field, bit mask).
Flag = tuple[str, str, int]

MOTION_SCALES: tuple[Scale, ...] = (
    ("vx_m_s", "vx", p.VEL_PER_M_S, -32768, 32767),
    ("vy_m_s", "vy", p.VEL_PER_M_S, -32768, 32767),
    ("omega_rad_s", "omega", p.OMEGA_CMD_PER_RAD_S, -32768, 32767),
    ("kick_m_s", "kick", p.KICK_PER_M_S, 0, p.KICK_RAW_MAX),
    ("dribbler", "dribbler", p.DRIBBLER_PER_UNIT, 0, p.DRIBBLER_RAW_MAX),
)
MOTION_FLAGS: tuple[Flag, ...] = (
    ("estop", "flags", p.CMD_ESTOP),
    ("kicker_arm", "flags", p.CMD_KICKER_ARM),
    ("chip", "flags", p.CMD_CHIP),
)
FEEDBACK_SCALES: tuple[Scale, ...] = (
    ("battery_v", "battery", p.BATTERY_PER_V, 0, 255),
    ("cap_v", "cap", p.CAP_PER_V, 0, 255),
    ("vx_m_s", "vx", p.VEL_PER_M_S, -32768, 32767),
    ("vy_m_s", "vy", p.VEL_PER_M_S, -32768, 32767),
    ("omega_rad_s", "omega", p.OMEGA_FB_PER_RAD_S, -128, 127),
)
FEEDBACK_FLAGS: tuple[Flag, ...] = (
    ("ball_in_dribbler", "status", p.FB_BALL),
    ("wheel_fault", "status", p.FB_WHEEL_FAULT),
    ("dribbler_fault", "status", p.FB_DRIBBLER_FAULT),
    ("low_battery", "status", p.FB_LOW_BATTERY),
    ("kicker_fault", "status", p.FB_KICKER_FAULT),
)

_MOTION_RAW = (
    "vx" / Int16sl,
    "vy" / Int16sl,
    "omega" / Int16sl,
    "kick" / Int8ul,
    "dribbler" / Int8ul,
    "flags" / Int8ul,
)

COMMAND_RAW = Struct("header" / Int8ul, "seq" / Int8ul, *_MOTION_RAW)
"""Bytes 0..10 of the command frame; byte 11 is the CRC-8 of bytes 0..10."""

FEEDBACK_RAW = Struct(
    "header" / Int8ul,
    "seq" / Int8ul,
    "battery" / Int8ul,
    "cap" / Int8ul,
    "vx" / Int16sl,
    "vy" / Int16sl,
    "omega" / Int8sl,
    "status" / Int8ul,  # bits 0-4 flags, bits 5-7 the telemetry index
    "telemetry_byte" / Int8ul,
)
"""Bytes 0..10 of the feedback frame; byte 11 is the CRC-8 of bytes 0..10."""

RECORD_RAW = Struct("robot_id" / Int8ul, *_MOTION_RAW)
"""One 10-byte slot of the broadcast frame."""

BROADCAST_RAW = Struct(
    "header" / Int8ul,
    "seq" / Int8ul,
    "frame_index" / Int8ul,
    "frame_count" / Int8ul,
    "slot_mask" / Int16ul,
    "records" / Array(p.BROADCAST_SLOTS, Bytes(p.BROADCAST_RECORD_LEN)),
)
"""Bytes 0..125 of the broadcast frame; bytes 126..127 are the CRC-16 (little-endian).
Records stay raw bytes here: an empty slot is ten zero bytes and is never parsed as a command."""

MOTION_RAW = Struct(*_MOTION_RAW)
"""One 9-byte record of the burst frame: a command's bytes 2..10 (its robot id is the mask's)."""

BURST_RAW = Struct(
    "header" / Int8ul,
    "seq" / Int8ul,
    "robot_mask" / Int16ul,  # bit i set = robot i has a record; records in increasing id
    "records" / GreedyBytes,
)
"""The burst frame without its last two bytes, the CRC-16 (little-endian); the records stay raw
bytes here, 9 per set bit of the mask. On the air it goes in 32-byte chunks (docs/protocol.md)."""


MOVE_RAW = Struct(
    "header" / Int8ul,
    "epoch" / Int8ul,
    "channel" / Int8ul,
    "switch_in_us" / Int16ul,
    "count" / Int8ul,
    "reserved" / Bytes(5),
)
"""Bytes 0..10 of the move notice (protocol.move); byte 11 is the CRC-8 of bytes 0..10."""


def _decode_scaled(raw: Container, message: Any, scales: tuple[Scale, ...], flags: tuple[Flag, ...],
                   flag_mask: int, flag_field: str) -> None:
    if raw[flag_field] & ~flag_mask:
        raise FieldRangeError(f"reserved bits set in {flag_field} 0x{raw[flag_field]:02x}")
    for attr, field, per_unit, lo, hi in scales:
        value = raw[field]
        if value < lo or value > hi:
            raise FieldRangeError(f"{attr} raw value {value} is outside {lo}..{hi}")
        setattr(message, attr, value / per_unit)
    for attr, field, mask in flags:
        setattr(message, attr, raw[field] & mask != 0)


def _encode_scaled(message: Any, raw: dict[str, int], scales: tuple[Scale, ...], flags: tuple[Flag, ...]) -> None:
    for attr, field, per_unit, lo, hi in scales:
        raw[field] = p.to_raw(getattr(message, attr), per_unit, lo, hi, attr)
    for attr, field, mask in flags:
        if getattr(message, attr):
            raw[field] = raw.get(field, 0) | mask
        else:
            raw.setdefault(field, 0)


def _header(frame_type: int, robot_id: Any) -> int:
    return frame_type << 4 | p.check_id(robot_id)


def _check_type(header: int, frame_type: int) -> None:
    if header >> 4 != frame_type:
        raise UnknownTypeError(f"frame type {header >> 4}, expected {frame_type}")


class CommandAdapter(Adapter):
    """COMMAND_RAW <-> Command."""

    def _decode(self, raw: Container, context: Any, path: str) -> Command:
        _check_type(raw.header, p.TYPE_COMMAND)
        cmd = Command(robot_id=raw.header & 0x0F, seq=raw.seq)
        _decode_scaled(raw, cmd, MOTION_SCALES, MOTION_FLAGS, p.CMD_FLAGS_MASK, "flags")
        return cmd

    def _encode(self, cmd: Command, context: Any, path: str) -> dict[str, int]:
        raw = {"header": _header(p.TYPE_COMMAND, cmd.robot_id), "seq": p.check_int(cmd.seq, 0, 255, "seq")}
        _encode_scaled(cmd, raw, MOTION_SCALES, MOTION_FLAGS)
        return raw


class FeedbackAdapter(Adapter):
    """FEEDBACK_RAW <-> Feedback."""

    def _decode(self, raw: Container, context: Any, path: str) -> Feedback:
        _check_type(raw.header, p.TYPE_FEEDBACK)
        fb = Feedback(
            robot_id=raw.header & 0x0F, seq=raw.seq, telemetry_byte=raw.telemetry_byte,
            telemetry_index=raw.status >> p.FB_TELEMETRY_SHIFT,
        )
        _decode_scaled(raw, fb, FEEDBACK_SCALES, FEEDBACK_FLAGS, 0xFF, "status")
        return fb

    def _encode(self, fb: Feedback, context: Any, path: str) -> dict[str, int]:
        # Checked in the portable codec's order, so both raise the same error for a bad message.
        raw = {"header": _header(p.TYPE_FEEDBACK, fb.robot_id), "seq": p.check_int(fb.seq, 0, 255, "seq")}
        _encode_scaled(fb, raw, FEEDBACK_SCALES, ())
        index = p.check_int(fb.telemetry_index, 0, 7, "telemetry_index")
        raw["telemetry_byte"] = p.check_int(fb.telemetry_byte, 0, 255, "telemetry_byte")
        raw["status"] = index << p.FB_TELEMETRY_SHIFT
        _encode_scaled(fb, raw, (), FEEDBACK_FLAGS)
        return raw


class BroadcastAdapter(Adapter):
    """BROADCAST_RAW <-> Broadcast; each filled slot goes through RECORD_RAW."""

    def __init__(self, subcon: Construct, record: Construct) -> None:
        super().__init__(subcon)
        self.record = record

    def _decode(self, raw: Container, context: Any, path: str) -> Broadcast:
        _check_type(raw.header, p.TYPE_BROADCAST)
        if raw.header & 0x0F & ~p.BROADCAST_REPLY_SLOTS or raw.frame_count < 1 or raw.frame_index >= raw.frame_count:
            raise FieldRangeError(f"frame {raw.frame_index} of {raw.frame_count}, header 0x{raw.header:02x}")
        if raw.slot_mask >> p.BROADCAST_SLOTS:
            raise FieldRangeError(f"slot mask 0x{raw.slot_mask:04x} names slots past 12")
        records: list[Command | None] = []
        for slot, data in enumerate(raw.records):
            if not raw.slot_mask >> slot & 1:
                if any(data):
                    raise FieldRangeError(f"empty slot {slot} holds data")
                records.append(None)
                continue
            fields = self.record.parse(data)
            if fields.robot_id > p.ROBOT_ID_MAX:
                raise BadIdError(f"slot {slot} robot id {fields.robot_id}")
            cmd = Command(robot_id=fields.robot_id, seq=raw.seq)
            _decode_scaled(fields, cmd, MOTION_SCALES, MOTION_FLAGS, p.CMD_FLAGS_MASK, "flags")
            records.append(cmd)
        return Broadcast(raw.seq, raw.frame_index, raw.frame_count, records,
                         reply_slots=bool(raw.header & p.BROADCAST_REPLY_SLOTS))

    def _encode(self, frame: Broadcast, context: Any, path: str) -> dict[str, Any]:
        if len(frame.records) != p.BROADCAST_SLOTS:
            raise FieldRangeError("broadcast needs exactly 12 slots")
        count = p.check_int(frame.frame_count, 1, 255, "frame_count")
        datas, mask = [], 0
        for slot, record in enumerate(frame.records):
            if record is None:
                datas.append(bytes(p.BROADCAST_RECORD_LEN))
                continue
            mask |= 1 << slot
            fields = {"robot_id": p.check_id(record.robot_id)}
            _encode_scaled(record, fields, MOTION_SCALES, MOTION_FLAGS)
            datas.append(self.record.build(fields))
        return {
            "header": p.TYPE_BROADCAST << 4 | (p.BROADCAST_REPLY_SLOTS if frame.reply_slots else 0),
            "seq": p.check_int(frame.seq, 0, 255, "seq"),
            "frame_index": p.check_int(frame.frame_index, 0, count - 1, "frame_index"),
            "frame_count": count, "slot_mask": mask, "records": datas,
        }


class BurstAdapter(Adapter):
    """BURST_RAW <-> Burst; each record goes through MOTION_RAW."""

    def __init__(self, subcon: Construct, record: Construct) -> None:
        super().__init__(subcon)
        self.record = record

    def _decode(self, raw: Container, context: Any, path: str) -> Burst:
        _check_type(raw.header, p.TYPE_BURST)
        if raw.header & 0x0F:
            raise FieldRangeError(f"reserved header bits set: 0x{raw.header:02x}")
        ids = [robot_id for robot_id in range(p.ROBOT_COUNT_MAX) if raw.robot_mask >> robot_id & 1]
        if not ids:
            raise FieldRangeError("a burst names no robot")
        if len(raw.records) != len(ids) * p.BURST_RECORD_LEN:
            raise FieldRangeError(f"{len(raw.records)} record bytes for {len(ids)} robots")
        records = []
        for i, robot_id in enumerate(ids):
            fields = self.record.parse(raw.records[i * p.BURST_RECORD_LEN : (i + 1) * p.BURST_RECORD_LEN])
            cmd = Command(robot_id=robot_id, seq=raw.seq)
            _decode_scaled(fields, cmd, MOTION_SCALES, MOTION_FLAGS, p.CMD_FLAGS_MASK, "flags")
            records.append(cmd)
        return Burst(raw.seq, records)

    def _encode(self, burst: Burst, context: Any, path: str) -> dict[str, Any]:
        seq = p.check_int(burst.seq, 0, 255, "seq")
        if not 1 <= burst.count <= p.ROBOT_COUNT_MAX:
            raise FieldRangeError(f"a burst holds 1..{p.ROBOT_COUNT_MAX} records, got {burst.count}")
        datas, mask, last = [], 0, -1
        for record in burst.commands():
            robot_id = p.check_id(record.robot_id)
            if robot_id <= last:
                raise FieldRangeError("burst records must be in increasing robot id")
            last = robot_id
            mask |= 1 << robot_id
            fields: dict[str, int] = {}
            _encode_scaled(record, fields, MOTION_SCALES, MOTION_FLAGS)
            datas.append(self.record.build(fields))
        return {"header": p.TYPE_BURST << 4, "seq": seq, "robot_mask": mask, "records": b"".join(datas)}


class MoveAdapter(Adapter):
    """MOVE_RAW <-> Move."""

    def _decode(self, raw: Container, context: Any, path: str) -> Move:
        _check_type(raw.header, p.TYPE_MOVE)
        if raw.header & 0x0F or any(raw.reserved):
            raise FieldRangeError(f"move notice: reserved bits set (header 0x{raw.header:02x})")
        if raw.channel > CHANNEL_MAX:
            raise FieldRangeError(f"move notice: channel {raw.channel} is outside 0..{CHANNEL_MAX}")
        return Move(raw.epoch, raw.channel, raw.switch_in_us, raw.count)

    def _encode(self, move: Move, context: Any, path: str) -> dict[str, Any]:
        return {
            "header": p.TYPE_MOVE << 4, "epoch": p.check_int(move.epoch, 0, 255, "epoch"),
            "channel": p.check_int(move.channel, 0, CHANNEL_MAX, "channel"),
            "switch_in_us": p.check_int(move.switch_in_us, 0, SWITCH_IN_MAX_US, "switch_in_us"),
            "count": p.check_int(move.count, 0, 255, "count"), "reserved": bytes(5),
        }


def frame_structs(compiled: bool) -> tuple[Construct, Construct, Construct, Construct, Construct]:
    """(command, feedback, broadcast, burst, move) message structs, with the raw structs compiled or not."""

    def raw(struct: Construct) -> Construct:
        return struct.compile() if compiled else struct

    return (
        CommandAdapter(raw(COMMAND_RAW)),
        FeedbackAdapter(raw(FEEDBACK_RAW)),
        BroadcastAdapter(raw(BROADCAST_RAW), raw(RECORD_RAW)),
        BurstAdapter(raw(BURST_RAW), raw(MOTION_RAW)),
        MoveAdapter(raw(MOVE_RAW)),
    )
