"""The PC-side codec: `encode(message) -> bytes` and `decode(data) -> message` over protocol.frames.

Decoding checks the length, then the CRC over the raw bytes, and only then parses, with
compiled structs where compiling pays (measured in benchmarks/bench_protocol.py). Every failure
is a ProtocolError subclass; nothing from struct or construct escapes, and a message is returned
whole or not at all. This module does not talk to any radio or port.
"""

from construct import ConstructError

from protocol import frames
from protocol import portable as p
from protocol.burst import Burst
from protocol.errors import CrcError, FieldRangeError, LengthError, ProtocolError, UnknownTypeError
from protocol.messages import Broadcast, Command, Feedback
from protocol.move import Move

Message = Command | Feedback | Broadcast | Burst | Move


class FrameCodec:
    """The frame structs, either as declared or compiled; both produce identical bytes."""

    def __init__(self, compiled: bool) -> None:
        self.command, self.feedback, self.broadcast, self.burst, self.move = frames.frame_structs(compiled)

    def encode(self, message: Message) -> bytes:
        try:
            if isinstance(message, Command):
                body = self.command.build(message)
                return body + bytes((_crc8(body),))
            if isinstance(message, Feedback):
                body = self.feedback.build(message)
                return body + bytes((_crc8(body),))
            if isinstance(message, Move):
                body = self.move.build(message)
                return body + bytes((_crc8(body),))
            if isinstance(message, Broadcast):
                body = self.broadcast.build(message)
                return body + _crc16(body).to_bytes(2, "little")
            if isinstance(message, Burst):
                body = self.burst.build(message)
                return body + _crc16(body).to_bytes(2, "little")
        except ConstructError as exc:
            raise FieldRangeError(f"cannot build {type(message).__name__}: {exc}") from None
        raise TypeError(f"not a protocol message: {type(message).__name__}")

    def decode(self, data: bytes) -> Message:
        n = len(data)
        try:
            if n == p.COMMAND_LEN:
                if _crc8(data[:11]) != data[11]:
                    raise CrcError("CRC-8 mismatch")
                kind = data[0] >> 4
                if kind == p.TYPE_COMMAND:
                    return self.command.parse(data)
                if kind == p.TYPE_FEEDBACK:
                    return self.feedback.parse(data)
                if kind == p.TYPE_MOVE:
                    return self.move.parse(data)
                raise UnknownTypeError(f"no 12-byte frame has type {kind}")
            if n == p.BROADCAST_LEN:
                if _crc16(data[:-2]) != int.from_bytes(data[-2:], "little"):
                    raise CrcError("CRC-16 mismatch")
                return self.broadcast.parse(data)
            if n >= p.burst_len(1):  # any other length can only be a burst
                if _crc16(data[:-2]) != int.from_bytes(data[-2:], "little"):
                    raise CrcError("CRC-16 mismatch")
                if data[0] >> 4 != p.TYPE_BURST:
                    raise UnknownTypeError(f"no {n}-byte frame has type {data[0] >> 4}")
                return self.burst.parse(data[:-2])
        except ConstructError as exc:
            raise FieldRangeError(str(exc)) from None
        raise LengthError(f"frame of {n} bytes: frames are 12 or 128 bytes, or a burst (type 4)")


def _make_crcs():
    # crcmod's catalogue names: "crc-8" is CRC-8/SMBUS (poly 0x07, init 0), "crc-ccitt-false"
    # is CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF); the portable codec has the same two.
    import crcmod.predefined

    return crcmod.predefined.mkCrcFun("crc-8"), crcmod.predefined.mkCrcFun("crc-ccitt-false")


_crc8, _crc16 = _make_crcs()

PLAIN = FrameCodec(compiled=False)
COMPILED = FrameCodec(compiled=True)


def encode(message: Message) -> bytes:
    """The frame for a Command, Feedback, Broadcast, Burst or Move; FieldRangeError/BadIdError when a value does not fit."""
    return COMPILED.encode(message)


def decode(data: bytes) -> Message:
    """The message in a 12- or 128-byte frame or a burst; a ProtocolError subclass for anything else."""
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise ProtocolError(f"frames are bytes, got {type(data).__name__}")
    return COMPILED.decode(bytes(data))
