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

from protocol.radio import MAX_PAYLOAD_BYTES

DATA_RATES_BPS = (250_000, 1_000_000, 2_000_000)

# What each radio-interface call moves over SPI, after micropython-lib's nrf24l01 driver (trimmed):
# (register operations, address writes, payload transfers). A register operation is
# `spi_register_op_bytes` long, an address write is 1 + address width, a payload transfer 1 + n.
CALL_SPI_TRANSFERS: dict[str, tuple[int, int, int]] = {
    "send_start": (2, 0, 1),  # read-modify-write CONFIG (PRIM_RX=0), W_TX_PAYLOAD, then CE pulse
    "recv": (2, 0, 1),  # R_RX_PL_WID, R_RX_PAYLOAD, clear RX_DR in STATUS
    "start_listening": (3, 0, 0),  # read-modify-write CONFIG (PRIM_RX=1), clear STATUS, CE high
    "stop_listening": (1, 0, 0),  # CE low, one register write
    "open_tx_pipe": (0, 2, 0),  # TX_ADDR and RX_ADDR_P0
    "open_rx_pipe": (2, 1, 0),  # RX_ADDR_Pn, RX_PW_Pn / EN_RXADDR
    "write_ack_payload": (0, 0, 1),  # W_ACK_PAYLOAD
    "set_channel": (1, 0, 0),
    "set_retries": (1, 0, 0),
    "observe_tx": (1, 0, 0),
    "any": (1, 0, 0),  # FIFO_STATUS
    "send_done": (1, 0, 0),  # STATUS
    "flush_tx": (1, 0, 0),
    "flush_rx": (1, 0, 0),
    "power_up": (2, 0, 0),
    "power_down": (2, 0, 0),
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
    spi_register_op_bytes: int = 2  # command byte + one data byte
    spi_transaction_overhead_us: float = 1.0  # CS toggling and driver call, per transaction
    irq_latency_us: int = 5  # IRQ pin -> handler running
    mcu_processing_us: float = 20.0  # per received packet (decode, act), charged on recv()
    mcu_tx_us: float = 0.0  # per packet sent (build it, hand it over), charged on send_start()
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
        if self.spi_clock_hz <= 0 or self.spi_register_op_bytes < 1:
            raise ValueError(f"profile {self.name}: SPI clock and op bytes must be positive")
        if self.spi_transaction_overhead_us < 0 or self.mcu_processing_us < 0 or self.mcu_tx_us < 0:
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
        mcu_tx_us=100.0,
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
    bits = 8 * (1 + p.address_width_bytes + payload_len + p.crc_bytes) + 9
    return bits * 1e6 / p.data_rate_bps


def spi_call_us(profile: str | Profile, call: str, payload_len: int = 0) -> float:
    """Host time one radio-interface call spends on SPI (excluding MCU processing)."""
    p = get_profile(profile)
    ops, addresses, payloads = CALL_SPI_TRANSFERS[call]
    us_per_byte = 8e6 / p.spi_clock_hz
    overhead = p.spi_transaction_overhead_us
    return (
        ops * (overhead + p.spi_register_op_bytes * us_per_byte)
        + addresses * (overhead + (1 + p.address_width_bytes) * us_per_byte)
        + payloads * (overhead + (1 + payload_len) * us_per_byte)
    )


def one_by_one_exchange_us(
    profile: str | Profile, command_len: int = 12, reply_len: int = 12
) -> float:
    """Expected time from the base starting one exchange to having read the robot's reply.

    The call sequence is the plain one-by-one exchange without auto-ACK: the base
    `stop_listening`, `open_tx_pipe`, `send_start(command)` (+ MCU TX work); TX settling; the
    command on air; the robot's IRQ, `recv` (+ MCU processing), `stop_listening`,
    `send_start(reply)` (+ MCU TX work); TX settling;
    the reply on air; the base's IRQ and `recv` (+ MCU processing). Each side drains its RX FIFO
    the way a driver does (`any`, `recv`, `any` finding it empty). The base's own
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
    # The handlers drain the RX FIFO as a driver does: any() -> recv() -> any() (empty).
    robot_turn = (
        p.irq_latency_us
        + 2 * spi_call_us(p, "any")
        + spi_call_us(p, "recv", command_len)
        + p.mcu_processing_us
        + spi_call_us(p, "stop_listening")
        + spi_call_us(p, "send_start", reply_len)
        + p.mcu_tx_us
    )
    base_read = (
        p.irq_latency_us + 2 * spi_call_us(p, "any") + spi_call_us(p, "recv", reply_len) + p.mcu_processing_us
    )
    return (
        base_send
        + p.settling_us
        + time_on_air_us(command_len, p)
        + robot_turn
        + p.settling_us
        + time_on_air_us(reply_len, p)
        + base_read
    )
