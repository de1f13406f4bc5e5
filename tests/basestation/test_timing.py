"""The timing the board's schedulers and the robots take from a radio profile agree."""

import pytest

from basestation.board.scheduler import SchedulerConfig
from basestation.profiles import PROFILES, time_on_air_us
from basestation.timing import SCHEMES, robot_radio_settings, scheduler_config
from firmware.config import REPLY_AUTO, REPLY_FAST, RobotConfig
from protocol.portable import BROADCAST_SLOTS, FEEDBACK_LEN

DEFAULT_PROFILE = "nrf24-2mbps"


@pytest.mark.parametrize("profile", sorted(PROFILES))
def test_every_robots_reply_falls_in_the_slot_the_board_listens_for(profile):
    robot = robot_radio_settings("slotted", profile)
    board = scheduler_config("slotted", profile)
    assert (robot["slot_first_us"], robot["slot_spacing_us"]) == (board.first_slot_us, board.reply_slot_us)
    on_air_us = time_on_air_us(FEEDBACK_LEN, profile)
    listen_us = board.first_slot_us + board.slot_lead_us + BROADCAST_SLOTS * board.reply_slot_us + board.slot_guard_us
    for position in range(BROADCAST_SLOTS):
        # From the IRQ of the frame's last chunk, as both ends count.
        start_us = robot["slot_first_us"] + position * robot["slot_spacing_us"] + board.slot_lead_us
        slot_us = board.first_slot_us + board.slot_lead_us + position * board.reply_slot_us
        assert slot_us <= start_us and start_us + on_air_us <= slot_us + board.reply_slot_us
        assert start_us + on_air_us + board.slot_guard_us <= listen_us


def test_robot_config_defaults_are_the_settings_for_the_default_profile():
    defaults = RobotConfig()
    for scheme in ("broadcast", "one-by-one", "slotted"):
        for name, value in robot_radio_settings(scheme, DEFAULT_PROFILE).items():
            assert getattr(defaults, name) == value, (scheme, name)


def test_only_the_fast_scheme_fixes_the_reply_mode():
    modes = {scheme: robot_radio_settings(scheme, DEFAULT_PROFILE)["reply_mode"] for scheme in SCHEMES}
    assert modes == {"broadcast": REPLY_AUTO, "one-by-one": REPLY_AUTO, "fast": REPLY_FAST, "slotted": REPLY_AUTO}


def test_a_robot_on_defaults_misses_the_slots_of_another_profile():
    # Why the robot must be configured for the profile the board uses: the slots move.
    assert RobotConfig().slot_first_us != robot_radio_settings("slotted", "mrl-2020")["slot_first_us"]


@pytest.mark.parametrize("scheme, needs", [
    ("one-by-one", ("reply_window_us",)),
    ("fast", ("ack_window_us",)),
    ("broadcast", ("period_us",)),
    ("slotted", ("first_slot_us", "reply_slot_us", "slot_lead_us", "slot_guard_us")),
])
def test_scheduler_config_fills_the_timing_its_scheme_reads(scheme, needs):
    for profile in PROFILES:
        config = scheduler_config(scheme, profile)
        assert isinstance(config, SchedulerConfig)
        for name in needs:
            assert isinstance(getattr(config, name), int) and getattr(config, name) > 0, (profile, name)


def test_scheduler_config_takes_overrides_and_rejects_a_misspelt_one():
    assert scheduler_config("one-by-one", DEFAULT_PROFILE, reply_window_us=900).reply_window_us == 900
    with pytest.raises(TypeError, match="reply_windw_us"):
        scheduler_config("one-by-one", DEFAULT_PROFILE, reply_windw_us=900)


def test_an_unknown_scheme_is_a_clear_error():
    for make in (scheduler_config, robot_radio_settings):
        with pytest.raises(ValueError, match="smoke-signals"):
            make("smoke-signals", DEFAULT_PROFILE)


def test_the_scheme_names_are_the_schedulers_the_board_offers():
    from basestation.board.scheduler import SCHEDULERS

    assert set(SCHEMES) == set(SCHEDULERS)
