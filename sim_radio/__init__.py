"""A discrete-event 2.4 GHz channel with nRF24L01+ radios: datasheet timing, loss models and faults,
behind the same radio interface a real driver offers, so schedulers and firmware run on it unchanged.

CPython only. The model, its parameters and what it leaves out: docs/sim_radio.md. The timing
profiles it simulates are production's (basestation.profiles) and the interface constants are
protocol.radio's; this package re-exports neither.
"""

from sim_radio.bus import DigitalInOut, Pin, SpiBus
from sim_radio.chip import Nrf24Chip
from sim_radio.engine import (
    DROP_CAUSES,
    EVENT_KINDS,
    Clock,
    Event,
    Node,
    Periodic,
    Simulator,
    Timer,
)
from sim_radio.faults import Delivery, Packet, flip_byte
from sim_radio.loss import parse_loss_spec

__all__ = [
    "DROP_CAUSES",
    "EVENT_KINDS",
    "Clock",
    "Delivery",
    "DigitalInOut",
    "Event",
    "Node",
    "Nrf24Chip",
    "Packet",
    "Periodic",
    "Pin",
    "Simulator",
    "SpiBus",
    "Timer",
    "flip_byte",
    "parse_loss_spec",
]
