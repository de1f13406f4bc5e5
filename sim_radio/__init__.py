"""A discrete-event 2.4 GHz channel with nRF24L01+ radios: datasheet timing, loss models and faults,
behind the same radio interface a real driver offers, so schedulers and firmware run on it unchanged.

CPython only. The model, its parameters and what it leaves out: docs/sim_radio.md.
"""

from basestation.profiles import (
    PROFILES,
    Profile,
    get_profile,
    one_by_one_exchange_us,
    spi_call_us,
    time_on_air_us,
)
from protocol.radio import MAX_RT, RX_DR, SEND_FAILED, SEND_OK, TX_DS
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
from sim_radio.radio import SimRadio

__all__ = [
    "DROP_CAUSES",
    "EVENT_KINDS",
    "MAX_RT",
    "PROFILES",
    "RX_DR",
    "SEND_FAILED",
    "SEND_OK",
    "TX_DS",
    "Clock",
    "Delivery",
    "Event",
    "Node",
    "Packet",
    "Periodic",
    "Profile",
    "SimRadio",
    "Simulator",
    "Timer",
    "flip_byte",
    "get_profile",
    "one_by_one_exchange_us",
    "parse_loss_spec",
    "spi_call_us",
    "time_on_air_us",
]
