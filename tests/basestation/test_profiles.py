"""Profiles: datasheet air timing, SPI costs, and the mrl-2020 calibration to 1.08 ms per robot."""

import pytest
from hypothesis import given
from hypothesis import strategies as st

from basestation.profiles import (
    PROFILES,
    Profile,
    get_profile,
    one_by_one_exchange_us,
    spi_call_us,
    time_on_air_us,
)


def test_twelve_byte_payload_at_2mbps_is_84_5_us():
    assert time_on_air_us(12, "nrf24-2mbps") == 84.5


def test_empty_ack_at_2mbps_is_36_5_us():
    assert time_on_air_us(0, "nrf24-2mbps") == 36.5


@given(
    payload_len=st.integers(0, 32),
    rate=st.sampled_from([250_000, 1_000_000, 2_000_000]),
    address=st.integers(3, 5),
    crc=st.sampled_from([1, 2]),
)
def test_time_on_air_counts_every_field_bit(payload_len, rate, address, crc):
    profile = Profile(name="p", data_rate_bps=rate, address_width_bytes=address, crc_bytes=crc)
    bits = 8 + 8 * address + 9 + 8 * payload_len + 8 * crc
    assert time_on_air_us(payload_len, profile) == pytest.approx(bits * 1e6 / rate)


@pytest.mark.parametrize("bad", [-1, 33, 1.5])
def test_time_on_air_rejects_impossible_payloads(bad):
    with pytest.raises(ValueError, match="payload length"):
        time_on_air_us(bad, "nrf24-2mbps")


def test_unknown_profile_names_the_known_ones():
    with pytest.raises(ValueError, match="mrl-2020"):
        get_profile("nrf25")


@pytest.mark.parametrize(
    "changes",
    [
        {"data_rate_bps": 500_000},
        {"address_width_bytes": 6},
        {"crc_bytes": 0},
        {"ard_us": 300},
        {"arc": 16},
        {"settling_us": -1},
        {"spi_clock_hz": 0},
    ],
)
def test_profile_rejects_values_the_chip_cannot_have(changes):
    with pytest.raises(ValueError):
        PROFILES["nrf24-2mbps"].replace(**changes)


def test_profiles_are_frozen_data():
    profile = get_profile("nrf24-2mbps")
    with pytest.raises(AttributeError):
        profile.settling_us = 0
    assert get_profile(profile) is profile


def test_spi_cost_follows_clock_and_bytes():
    profile = get_profile("nrf24-2mbps")  # 8 MHz: 1 us per byte, 1 us per transaction
    # W_TX_PAYLOAD (13 B, one transaction) and the CE pin write
    assert spi_call_us(profile, "send_start", 12) == pytest.approx(1.0 + 13 * 1.0 + 0.5)
    # R_RX_PL_WID (2 B) and R_RX_PAYLOAD (13 B), two transactions
    assert spi_call_us(profile, "recv", 12) == pytest.approx(2 * 1.0 + 15 * 1.0)
    slow = profile.replace(spi_clock_hz=4_000_000)
    assert spi_call_us(slow, "recv", 12) == pytest.approx(2 * 1.0 + 15 * 2.0)


def test_mrl_profile_costs_about_1_08_ms_per_robot():
    # 1.06 ms is the one slot that puts all four of the paper's one-by-one rows within 5 %
    profile = get_profile("mrl-2020")
    slot_us = one_by_one_exchange_us(profile) + profile.reply_guard_us
    assert slot_us == pytest.approx(1060, abs=1)
    assert slot_us == pytest.approx(1080, rel=0.02)


def test_datasheet_profile_sits_near_the_physical_floor():
    floor_us = 130 + 84.5 + 130 + 84.5
    exchange_us = one_by_one_exchange_us("nrf24-2mbps")
    assert floor_us < exchange_us < 1.5 * floor_us


def test_ack_timeout_follows_the_data_rate():
    profile = get_profile("nrf24-2mbps")
    assert profile.ack_timeout_us == 250
    assert profile.replace(data_rate_bps=250_000).ack_timeout_us == 500
    assert profile.replace(data_rate_bps=250_000, ack_timeout_us=750).ack_timeout_us == 750
