"""The schedulers' timing constants, calculated from a radio profile (docs/basestation.md).

The board's scheduler is portable and takes plain integers; this CPython module is where they
come from, so the formula is written once and the docs quote it. It does not schedule anything.
"""

from math import ceil
from typing import Any

from protocol.addresses import DEFAULT_CHANNEL
from sim_radio.profiles import (
    Profile,
    get_profile,
    one_by_one_exchange_us,
    spi_call_us,
    time_on_air_us,
)

FRAME_LEN = 12


def reply_window_us(profile: str | Profile) -> int:
    """One-by-one: from the base's send call to giving up on the reply.

    window = base SPI (stop_listening + open_tx_pipe + send_start) + settling + command on air
           + robot IRQ + robot SPI recv + robot MCU + robot SPI stop_listening/send_start
           + settling + reply on air + base IRQ + base SPI recv + base MCU + guard
    (sim_radio.profiles.one_by_one_exchange_us is every term but the guard).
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
        + p.irq_latency_us + spi_call_us(p, "recv", FRAME_LEN) + p.mcu_processing_us + p.reply_guard_us
    )


def scheduler_config(scheme: str, profile: str | Profile, **overrides: Any) -> dict[str, Any]:
    """The config dict the portable scheduler of `scheme` takes."""
    p = get_profile(profile)
    config: dict[str, Any] = {"channel": DEFAULT_CHANNEL}
    if scheme == "one-by-one":
        config["reply_window_us"] = reply_window_us(p)
    elif scheme == "fast":
        config["ack_window_us"] = ack_window_us(p)
    elif scheme == "broadcast":
        config["period_us"] = p.broadcast_period_us
    else:
        raise ValueError(f"unknown scheme {scheme!r}; have broadcast, one-by-one, fast")
    config.update(overrides)
    return config
