# portable: the codec's errors are shared by the construct codec and the portable codec
"""Typed decode/encode errors: every problem with a frame is one of these, nothing else escapes.

Each names what is wrong so that a counter can be kept per cause. No message text is parsed.
"""


class ProtocolError(ValueError):
    """A frame or a message that the protocol cannot accept."""


class LengthError(ProtocolError):
    """The frame is not one of the defined lengths (12 or 128 bytes, 32 per broadcast chunk)."""


class CrcError(ProtocolError):
    """The CRC over the raw bytes does not match: the frame was corrupted."""


class UnknownTypeError(ProtocolError):
    """The frame-type field names no frame of this length, or not the one the caller expected."""


class BadIdError(ProtocolError):
    """A robot id outside 0..ROBOT_ID_MAX (protocol.portable)."""


class FieldRangeError(ProtocolError):
    """A field value that does not fit its range (on build), or a raw value outside it (on parse)."""
