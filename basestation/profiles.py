"""Timing profiles: the nRF24L01+ air timing and the host/MCU overheads, as data.

A `Profile` is a frozen record of named numbers; the engine reads them and has no branch on a
profile's name. `time_on_air_us`, `spi_call_us` and `one_by_one_exchange_us` turn a profile into
durations, and are the single place those formulas live (the engine and the docs' figures use
them). This module does not decide any schedule: the guard a scheduler waits is a profile field
the scheduler may read, not something the radio enforces.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from protocol.radio import DATA_RATES_BPS, MAX_PAYLOAD_BYTES, air_bits

# RF_CH: nRF24 channel n is at 2400 + n MHz (datasheet, section 6.3). Here rather than in
# protocol.radio: no station needs it on board, and the images' heaps have no byte to spare.
CHANNEL_BASE_MHZ = 2400

# What each radio-interface call moves over SPI with the project's driver (drivers/nrf24l01.py),
# in its steady state, one entry per CSN-framed transaction or pin write: "command" is a 1-byte
# command (NOP, FLUSH_*), "reg" a command byte + 1 data byte, "address" 1 + address width,
# "payload" 1 + n, "pin" one GPIO write (CE). "irq_rx"/"irq_tx" are the driver's interrupt entry
# (STATUS read and cleared in one transaction; at the end of a transmission CE goes low first).
# tests/drivers/test_nrf24l01.py holds the driver to this table on the register-level chip.
CALL_SPI_TRANSFERS: dict[str, tuple[str, ...]] = {
    "send_start": ("payload", "pin"),  # W_TX_PAYLOAD(_NOACK), CE high
    "recv": ("reg", "payload"),  # R_RX_PL_WID, R_RX_PAYLOAD
    "start_listening": ("reg", "pin"),  # CONFIG with PRIM_RX, CE high
    "stop_listening": ("pin", "reg"),  # CE low, CONFIG without PRIM_RX
    "open_tx_pipe": ("address", "address"),  # TX_ADDR and RX_ADDR_P0
    "open_rx_pipe": ("address", "reg"),  # RX_ADDR_P1, EN_RXADDR
    "write_ack_payload": ("payload",),  # W_ACK_PAYLOAD
    "set_channel": ("reg",),
    "set_retries": ("reg",),
    "observe_tx": ("reg",),
    "any": ("command",),  # NOP: STATUS.RX_P_NO
    "send_done": (),  # the IRQ already recorded the outcome
    "flush_tx": ("command",),
    "flush_rx": ("command",),
    "power_up": ("reg",),
    "power_down": ("pin", "reg"),
    "irq_rx": ("reg",),  # W_REGISTER STATUS: reads it and clears the flags
    "irq_tx": ("pin", "reg"),  # CE low first (the transmission is over), then the same
}


@dataclass(frozen=True)
class Profile:
    """Every number the simulated radio and its host use. Units are in the names."""

    name: str
    data_rate_bps: int = 2_000_000
    address_width_bytes: int = 5
    crc_bytes: int = 2
    settling_us: int = 130  # standby/RX -> TX and standby/TX -> RX (datasheet Tstby2a)
    power_up_us: int = 1500  # power-down -> standby with a crystal (datasheet Tpd2stby)
    ard_us: int = 250  # SETUP_RETR reset value
    arc: int = 3  # SETUP_RETR reset value
    ack_timeout_us: int = 0  # PTX gives up on an ACK with no address match; 0: 250 us, 500 at 250k
    spi_clock_hz: int = 8_000_000
    spi_transaction_overhead_us: float = 1.0  # CS toggling and driver call, per transaction
    gpio_write_us: float = 0.5  # one pin write (CE)
    irq_latency_us: int = 5  # IRQ pin -> handler running
    mcu_processing_us: float = 20.0  # per received packet (decode, act), after R_RX_PAYLOAD
    mcu_tx_us: float = 0.0  # per packet sent (build it, hand it over), after W_TX_PAYLOAD
    reply_guard_us: int = 20  # margin a one-by-one scheduler adds after the expected reply
    broadcast_period_us: int = 15_000  # the old broadcast scheme's frame period (MRL 2020)

    def __post_init__(self) -> None:
        if self.data_rate_bps not in DATA_RATES_BPS:
            raise ValueError(f"profile {self.name}: data_rate_bps must be one of {DATA_RATES_BPS}")
        if self.ack_timeout_us == 0:
            default_us = 500 if self.data_rate_bps == 250_000 else 250
            object.__setattr__(self, "ack_timeout_us", default_us)
        if not 3 <= self.address_width_bytes <= 5:
            raise ValueError(f"profile {self.name}: address_width_bytes must be 3..5")
        if self.crc_bytes not in (1, 2):
            raise ValueError(f"profile {self.name}: crc_bytes must be 1 or 2")
        check_retries(self.ard_us, self.arc)
        for field in ("settling_us", "power_up_us", "ack_timeout_us", "irq_latency_us",
                      "reply_guard_us", "broadcast_period_us"):
            value = getattr(self, field)
            if not isinstance(value, int) or value < 0:
                raise ValueError(f"profile {self.name}: {field} must be an integer >= 0")
        if not 0 < self.spi_clock_hz <= 10_000_000:
            raise ValueError(f"profile {self.name}: spi_clock_hz must be 1..10 MHz (the chip's limit)")
        if min(self.spi_transaction_overhead_us, self.gpio_write_us, self.mcu_processing_us,
               self.mcu_tx_us) < 0:
            raise ValueError(f"profile {self.name}: overheads must be >= 0")

    def replace(self, **changes: object) -> Profile:
        """A copy with some fields changed (validated again). A new data rate without an explicit
        ack_timeout_us re-derives the ACK timeout."""
        if "data_rate_bps" in changes and "ack_timeout_us" not in changes:
            changes["ack_timeout_us"] = 0
        return dataclasses.replace(self, **changes)


def check_retries(ard_us: int, arc: int) -> None:
    """Raise ValueError unless (ard_us, arc) is a value SETUP_RETR can hold."""
    if not isinstance(ard_us, int) or not 250 <= ard_us <= 4000 or ard_us % 250:
        raise ValueError(f"ARD must be 250..4000 us in 250 us steps, got {ard_us!r}")
    if not isinstance(arc, int) or not 0 <= arc <= 15:
        raise ValueError(f"ARC must be 0..15, got {arc!r}")


PROFILES: dict[str, Profile] = {
    "nrf24-2mbps": Profile(name="nrf24-2mbps"),
    "mrl-2020": Profile(
        name="mrl-2020",
        spi_clock_hz=4_000_000,
        spi_transaction_overhead_us=8.0,
        irq_latency_us=20,
        mcu_processing_us=10.0,
        mcu_tx_us=127.0,  # with the rest, MRL's measured 1.08 ms per one-by-one exchange
        reply_guard_us=27,
    ),
}


def get_profile(profile: str | Profile) -> Profile:
    """The profile of that name (or the Profile itself); ValueError names the known ones."""
    if isinstance(profile, Profile):
        return profile
    try:
        return PROFILES[profile]
    except (KeyError, TypeError):
        raise ValueError(
            f"unknown radio profile {profile!r} (have: {', '.join(sorted(PROFILES))})"
        ) from None


def time_on_air_us(payload_len: int, profile: str | Profile = "nrf24-2mbps") -> float:
    """Enhanced ShockBurst packet duration: (8 (1 + address + payload + CRC) + 9) / rate."""
    p = get_profile(profile)
    if not isinstance(payload_len, int) or not 0 <= payload_len <= MAX_PAYLOAD_BYTES:
        raise ValueError(f"payload length must be 0..{MAX_PAYLOAD_BYTES}, got {payload_len!r}")
    return air_bits(p.address_width_bytes, payload_len, p.crc_bytes) * 1e6 / p.data_rate_bps


def spi_call_us(profile: str | Profile, call: str, payload_len: int = 0) -> float:
    """Host time one radio-interface call spends on SPI and pins (excluding MCU processing)."""
    p = get_profile(profile)
    us_per_byte = 8e6 / p.spi_clock_hz
    overhead = p.spi_transaction_overhead_us
    lengths = {"command": 1, "reg": 2, "address": 1 + p.address_width_bytes, "payload": 1 + payload_len}
    total = 0.0
    for kind in CALL_SPI_TRANSFERS[call]:
        if kind == "pin":
            total += p.gpio_write_us
        else:
            total += overhead + lengths[kind] * us_per_byte
    return total


def receive_us(profile: str | Profile, payload_len: int) -> float:
    """An IRQ handler's work for one received packet, from its start (the IRQ latency before it
    excluded): the driver's STATUS read-and-clear, the RX FIFO drained as the firmware does
    (`any`, `recv`, `any` finding it empty) and the MCU's processing of the packet."""
    p = get_profile(profile)
    return (
        spi_call_us(p, "irq_rx")
        + 2 * spi_call_us(p, "any")
        + spi_call_us(p, "recv", payload_len)
        + p.mcu_processing_us
    )


def one_by_one_exchange_us(
    profile: str | Profile, command_len: int = 12, reply_len: int = 12
) -> float:
    """Expected time from the base starting one exchange to having read the robot's reply.

    The call sequence is the plain one-by-one exchange without auto-ACK: the base
    `stop_listening`, `open_tx_pipe`, `send_start(command)` (+ MCU TX work); TX settling; the
    command on air; the robot's IRQ, `recv` (+ MCU processing), `stop_listening`,
    `send_start(reply)` (+ MCU TX work); TX settling;
    the reply on air; the base's IRQ and `recv` (+ MCU processing). Each IRQ starts with the
    driver's STATUS read-and-clear (`irq_rx`); each side drains its RX FIFO the way the firmware
    does (`any`, `recv`, `any` finding it empty). TX settling counts from CE's rise, the last
    step of `send_start`. The base's own
    `start_listening` after its TX_DS runs in parallel with the robot and is off the critical path.
    A one-by-one slot is this plus `profile.reply_guard_us`.
    """
    p = get_profile(profile)
    base_send = (
        spi_call_us(p, "stop_listening")
        + spi_call_us(p, "open_tx_pipe")
        + spi_call_us(p, "send_start", command_len)
        + p.mcu_tx_us
    )
    robot_turn = (
        p.irq_latency_us
        + receive_us(p, command_len)
        + spi_call_us(p, "stop_listening")
        + spi_call_us(p, "send_start", reply_len)
        + p.mcu_tx_us
    )
    base_read = p.irq_latency_us + receive_us(p, reply_len)
    return (
        base_send
        + p.settling_us
        + time_on_air_us(command_len, p)
        + robot_turn
        + p.settling_us
        + time_on_air_us(reply_len, p)
        + base_read
    )
