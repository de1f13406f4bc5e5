"""The schedulers' timing constants, calculated from a radio profile (docs/basestation.md).

The board's scheduler is portable and takes plain integers; this CPython module is where they
come from, so the formula is written once and the docs quote it. The robots' radio settings come
from the same functions (`robot_radio_settings`), so a robot answers in the slots the board
listens for. It does not schedule anything.
"""

from math import ceil
from typing import Any

from basestation.board.scheduler import SchedulerConfig
from basestation.profiles import (
    Profile,
    get_profile,
    one_by_one_exchange_us,
    receive_us,
    spi_call_us,
    time_on_air_us,
)
from firmware.config import REPLY_AUTO, REPLY_FAST
from protocol.addresses import DEFAULT_CHANNEL

FRAME_LEN = 12
SCHEMES = ("broadcast", "one-by-one", "fast", "slotted")
"""Every scheme the board's scheduler offers (basestation.board.scheduler.SCHEDULERS, in this order)."""


def reply_window_us(profile: str | Profile) -> int:
    """One-by-one: from the base's send call to giving up on the reply.

    window = base SPI (stop_listening + open_tx_pipe + send_start) + settling + command on air
           + robot IRQ + robot SPI recv + robot MCU + robot SPI stop_listening/send_start
           + settling + reply on air + base IRQ + base SPI recv + base MCU + guard
    (basestation.profiles.one_by_one_exchange_us is every term but the guard).
    """
    p = get_profile(profile)
    return ceil(one_by_one_exchange_us(p, FRAME_LEN, FRAME_LEN) + p.reply_guard_us)


def ack_window_us(profile: str | Profile) -> int:
    """Fast scheme: a safety deadline from the send call. The chip reports the outcome itself
    (TX_DS with the ACK payload, or MAX_RT after its ACK timeout); this only catches a lost IRQ.

    window = base SPI send + settling + command on air + ACK timeout + ACK (12-byte payload) on
           air + base IRQ + base SPI recv + guard
    """
    p = get_profile(profile)
    return ceil(
        spi_call_us(p, "open_tx_pipe") + spi_call_us(p, "send_start", FRAME_LEN) + p.settling_us
        + time_on_air_us(FRAME_LEN, p) + p.ack_timeout_us + time_on_air_us(FRAME_LEN, p)
        + p.irq_latency_us + spi_call_us(p, "irq_tx") + spi_call_us(p, "recv", FRAME_LEN)
        + p.mcu_processing_us + p.reply_guard_us
    )


SLOT_SPACING_GUARD_US = 10  # between two robots' replies: IRQ jitter and rounding


def slotted_timing(profile: str | Profile) -> dict[str, int]:
    """Slotted scheme: when each robot answers, counted from the IRQ of the frame's last chunk
    (at the board, that chunk's TX_DS; at every robot, its RX_DR: the same air event).

    first_slot_us = robot IRQ handling of the chunk: SPI(irq_rx) + 2 SPI(any) + SPI(recv, 32 B)
                    + mcu_processing + 10
    slot_lead_us  = a robot's SPI(stop_listening) + SPI(send_start, 12 B) + mcu_tx + settling
    reply_slot_us = time_on_air(12) + SLOT_SPACING_GUARD_US
    slot_guard_us = board IRQ + SPI(irq_rx) + 2 SPI(any) + SPI(recv, 12 B) + mcu_processing + 10
                    (the last reply)
    robot p sends at origin + first_slot_us + p * reply_slot_us; its reply is on air from
    origin + first_slot_us + slot_lead_us + p * reply_slot_us.
    """
    p = get_profile(profile)
    return {
        "first_slot_us": ceil(receive_us(p, 32) + 10),
        "slot_lead_us": ceil(spi_call_us(p, "stop_listening") + spi_call_us(p, "send_start", FRAME_LEN)
                             + p.mcu_tx_us + p.settling_us),
        "reply_slot_us": ceil(time_on_air_us(FRAME_LEN, p)) + SLOT_SPACING_GUARD_US,
        "slot_guard_us": ceil(p.irq_latency_us + receive_us(p, FRAME_LEN) + 10),
    }


def _check_scheme(scheme: str) -> None:
    if scheme not in SCHEMES:
        raise ValueError(f"unknown scheme {scheme!r}; have {', '.join(SCHEMES)}")


def scheduler_config(scheme: str, profile: str | Profile, **overrides: Any) -> SchedulerConfig:
    """The SchedulerConfig the portable scheduler of `scheme` takes on `profile`; `overrides`
    are SchedulerConfig settings (an unknown name raises TypeError)."""
    _check_scheme(scheme)
    p = get_profile(profile)
    timing: dict[str, Any] = {"channel": DEFAULT_CHANNEL}
    if scheme == "one-by-one":
        timing["reply_window_us"] = reply_window_us(p)
    elif scheme == "fast":
        timing["ack_window_us"] = ack_window_us(p)
    elif scheme == "broadcast":
        timing["period_us"] = p.broadcast_period_us
    else:
        timing.update(slotted_timing(p))
    return SchedulerConfig(**{**timing, **overrides})


def robot_radio_settings(scheme: str, profile: str | Profile) -> dict[str, int]:
    """The robot's radio settings (firmware.config.RobotConfig names) that match a board running
    `scheme` on `profile`: the board's channel; the reply mode (FAST for the fast scheme, whose
    first command must already find a feedback in the ACK payload; AUTO follows every other
    scheme); and the reply slots of the slotted scheme, from the same slotted_timing the board's
    scheduler waits by (a robot sends at first_slot_us + p * reply_slot_us after the IRQ of the
    frame's last chunk). RobotConfig's defaults are these for nrf24-2mbps."""
    _check_scheme(scheme)
    slots = slotted_timing(profile)
    return {
        "channel": DEFAULT_CHANNEL,
        "reply_mode": REPLY_FAST if scheme == "fast" else REPLY_AUTO,
        "slot_first_us": slots["first_slot_us"],
        "slot_spacing_us": slots["reply_slot_us"],
    }
