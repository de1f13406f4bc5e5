"""Fault injection on the simulated channel: what a manipulator sees and what it may answer.

`Simulator.set_manipulator(fn)` calls `fn(packet)` for every packet (data or ACK) that has
survived collisions and link loss and is about to reach a receiver. `fn` returns None (deliver it
unchanged) or a list of `Delivery`: an empty list drops it (cause "fault"); one Delivery with other
bytes corrupts it; a delay postpones it; several Deliveries duplicate it. This module holds no
policy: which packets to hit is the test's business.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Packet:
    """A packet about to be delivered to `dst` (names of simulator nodes)."""

    src: str
    dst: str
    channel: int
    payload: bytes
    t_us: int  # end of the packet on air: when the receiver would have it
    is_ack: bool
    pid: int


@dataclass(frozen=True)
class Delivery:
    """One copy to hand to the receiver.

    delay_us: after the packet's end (copies with a delay are not ACKed and skip the chip's
    duplicate detection: the delay models what happens beyond the radio chip).
    crc_ok: False means the radio's CRC catches the corruption: the copy is discarded (cause
    "crc") and not ACKed. True with changed bytes is a corruption the radio CRC missed.
    For ACK packets only the first Delivery counts, and its delay is ignored.
    """

    payload: bytes
    delay_us: int = 0
    crc_ok: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.delay_us, int) or self.delay_us < 0:
            raise ValueError(f"Delivery.delay_us must be an integer >= 0, got {self.delay_us!r}")


def flip_byte(payload: bytes, index: int, mask: int = 0xFF) -> bytes:
    """`payload` with the byte at `index` XORed with `mask` (a corruption for a Delivery)."""
    if not 0 <= index < len(payload):
        raise ValueError(f"byte index {index} outside a {len(payload)}-byte payload")
    if not 1 <= mask <= 0xFF:
        raise ValueError(f"mask must be 1..255, got {mask}")
    data = bytearray(payload)
    data[index] ^= mask
    return bytes(data)
