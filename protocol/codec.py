"""The PC-side codec: `encode(message) -> bytes` and `decode(data) -> message` over protocol.frames.

Decoding checks the length, then the CRC over the raw bytes, and only then parses, with
compiled structs where compiling pays (measured in benchmarks/bench_protocol.py). Every failure
is a ProtocolError subclass; nothing from struct or construct escapes, and a message is returned
whole or not at all. This module does not talk to any radio or port.
"""

from construct import Construct, ConstructError

from protocol import frames
from protocol import portable as p
from protocol.errors import CrcError, FieldRangeError, LengthError, ProtocolError, UnknownTypeError
from protocol.messages import Broadcast, Command, Feedback

Message = Command | Feedback | Broadcast


class FrameCodec:
    """The frame structs, either as declared or compiled; both produce identical bytes."""

    def __init__(self, compiled: bool) -> None:
        def prepare(struct: Construct) -> Construct:
            return struct.compile() if compiled else struct

        self.command = prepare(frames.COMMAND_BODY)
        self.feedback = prepare(frames.FEEDBACK_BODY)
        self.broadcast = prepare(frames.BROADCAST_BODY)
        self.record = prepare(frames.BROADCAST_RECORD)

    def encode(self, message: Message) -> bytes:
        try:
            if isinstance(message, Command):
                body = self.command.build(frames.command_fields(message, message.seq))
                return body + bytes((_crc8(body),))
            if isinstance(message, Feedback):
                body = self.feedback.build(frames.feedback_fields(message))
                return body + bytes((_crc8(body),))
            if isinstance(message, Broadcast):
                body = self.broadcast.build(frames.broadcast_fields(message, self.record))
                return body + _crc16(body).to_bytes(2, "little")
        except ConstructError as exc:
            raise FieldRangeError(f"cannot build {type(message).__name__}: {exc}") from None
        raise TypeError(f"not a protocol message: {type(message).__name__}")

    def decode(self, data: bytes) -> Message:
        n = len(data)
        if n == p.COMMAND_LEN:
            if _crc8(data[:11]) != data[11]:
                raise CrcError("CRC-8 mismatch")
            kind = data[0] >> 4
            try:
                if kind == p.TYPE_COMMAND:
                    return frames.command_from_fields(self.command.parse(data))
                if kind == p.TYPE_FEEDBACK:
                    return frames.feedback_from_fields(self.feedback.parse(data))
            except ConstructError as exc:
                raise FieldRangeError(str(exc)) from None
            raise UnknownTypeError(f"no 12-byte frame has type {kind}")
        if n == p.BROADCAST_LEN:
            if _crc16(data[:-2]) != int.from_bytes(data[-2:], "little"):
                raise CrcError("CRC-16 mismatch")
            if data[0] >> 4 != p.TYPE_BROADCAST:
                raise UnknownTypeError(f"no 128-byte frame has type {data[0] >> 4}")
            try:
                return frames.broadcast_from_fields(self.broadcast.parse(data), self.record)
            except ConstructError as exc:
                raise FieldRangeError(str(exc)) from None
        raise LengthError(f"frame of {n} bytes: frames are 12 or 128 bytes")


def _make_crcs():
    # crcmod's catalogue names: "crc-8" is CRC-8/SMBUS (poly 0x07, init 0), "crc-ccitt-false"
    # is CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF); the portable codec has the same two.
    import crcmod.predefined

    return crcmod.predefined.mkCrcFun("crc-8"), crcmod.predefined.mkCrcFun("crc-ccitt-false")


_crc8, _crc16 = _make_crcs()

PLAIN = FrameCodec(compiled=False)
COMPILED = FrameCodec(compiled=True)


def encode(message: Message) -> bytes:
    """The frame for a Command, Feedback or Broadcast; FieldRangeError/BadIdError when a value does not fit."""
    return COMPILED.encode(message)


def decode(data: bytes) -> Message:
    """The message in a 12- or 128-byte frame; a ProtocolError subclass for anything else."""
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise ProtocolError(f"frames are bytes, got {type(data).__name__}")
    return COMPILED.decode(bytes(data))
