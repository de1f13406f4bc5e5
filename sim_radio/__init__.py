# portable: under MicroPython only the chip, its wiring and the small air (the image heap runs)
"""A discrete-event 2.4 GHz channel with nRF24L01+ radios: datasheet timing, loss models and faults,
behind the same radio interface a real driver offers, so schedulers and firmware run on it unchanged.

The engine is CPython only; the chip (sim_radio.chip), its wiring (sim_radio.bus) and the small air
of the image heap runs (sim_radio.air) are portable, so under MicroPython this package imports
without the names below. The model, its parameters and what it leaves out: docs/sim_radio.md. The
timing profiles it simulates are production's (basestation.profiles) and the interface constants
are protocol.radio's; this package re-exports neither.
"""

import sys

if sys.implementation.name != "micropython":
    from sim_radio.air import Clock, Periodic, Timer
    from sim_radio.bus import DigitalInOut, Pin, SpiBus
    from sim_radio.chip import Nrf24Chip
    from sim_radio.engine import DROP_CAUSES, EVENT_KINDS, Event, Node, Simulator
    from sim_radio.faults import Delivery, Packet, flip_byte
    from sim_radio.interference import parse_interferer, parse_interferers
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
    "parse_interferer",
    "parse_interferers",
    "parse_loss_spec",
]
