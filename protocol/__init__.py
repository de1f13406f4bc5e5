# portable: the names every station imports from the package (the construct codec only under CPython)
"""The radio frames every station speaks: one definition of each frame, nothing else packs bytes.

`encode`/`decode` (construct, CPython) and `protocol.portable` (struct only, MicroPython) agree byte for byte.
"""

import sys

from protocol.errors import (
    BadIdError,
    CrcError,
    FieldRangeError,
    LengthError,
    ProtocolError,
    UnknownTypeError,
)
from protocol.messages import Broadcast, Command, Feedback

if sys.implementation.name != "micropython":
    from protocol.burst import Burst  # the board's (the robot's image has no protocol.burst)
    from protocol.codec import decode, encode

__all__ = [
    "BadIdError",
    "Broadcast",
    "Burst",
    "Command",
    "CrcError",
    "Feedback",
    "FieldRangeError",
    "LengthError",
    "ProtocolError",
    "UnknownTypeError",
    "decode",
    "encode",
]
