"""Interferers: the channels they cover, their trains in time, switching on and off, the packets
they destroy (exactly those that overlap them, counted as lost), the RPD they set, and specs."""

import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim_radio import Simulator
from sim_radio.interference import (
    BurstSource,
    OtherBase,
    Schedule,
    WifiTransmitter,
    parse_interferer,
    parse_interferers,
    wifi_centre_mhz,
)
from tests.sim_radio.test_engine import ADDRESS, ready_us


def airtime_fraction(interferer, seconds, seed=1):
    """The fraction of `seconds` from switch-on the interferer is on air, and its transmissions."""
    end_us = int(seconds * 1e6)
    total, on_air = 0, []
    train = interferer.train(random.Random(seed), interferer.on_us)
    for start, end in train:
        if start >= end_us:
            break
        on_air.append((start, end))
        total += min(end, end_us) - start
    return total / (end_us - interferer.on_us), on_air


@pytest.mark.parametrize(("wifi_channel", "first", "last"), [(1, 1, 23), (6, 26, 48), (11, 51, 73)])
def test_wifi_covers_the_nrf24_channels_within_11_mhz_of_its_centre(wifi_channel, first, last):
    assert parse_interferer(f"wifi:ch={wifi_channel}").channels == list(range(first, last + 1))


def test_wifi_channel_centres_are_the_standards():
    assert [wifi_centre_mhz(c) for c in (1, 6, 11, 13, 14)] == [2412, 2437, 2462, 2472, 2484]


def test_other_base_covers_its_one_channel_and_a_burst_its_band():
    assert parse_interferer("base:ch=40").channels == [40]
    assert parse_interferer("burst:lo=2440,hi=2460").channels == list(range(40, 61))


@pytest.mark.parametrize("duty", [0.1, 0.5, 0.9])
def test_wifi_duty_is_its_long_run_airtime(duty):
    fraction, _ = airtime_fraction(WifiTransmitter(2437, duty=duty), 20.0)
    assert fraction == pytest.approx(duty, abs=0.02)


def test_wifi_frames_have_their_length_distribution():
    _, frames = airtime_fraction(WifiTransmitter(2437, frame_us=(200, 600)), 5.0)
    lengths = [end - start for start, end in frames]
    assert min(lengths) >= 200 and max(lengths) <= 600
    assert sum(lengths) / len(lengths) == pytest.approx(400, rel=0.03)


def test_full_duty_wifi_never_leaves_a_gap():
    _, frames = airtime_fraction(WifiTransmitter(2437, duty=1.0), 0.1)
    assert all(a[1] == b[0] for a, b in zip(frames, frames[1:], strict=False))


def test_other_base_sends_a_command_and_a_reply_every_period():
    base = OtherBase(40, period_us=1000)
    _, frames = airtime_fraction(base, 0.01)
    starts = [start for start, _ in frames]
    assert [b - a for a, b in zip(starts[::2], starts[2::2], strict=False)] == [1000] * (len(starts[::2]) - 1)
    assert frames[1][0] - frames[0][1] == 150  # command end to reply start


def test_burst_source_starts_on_average_every_period():
    fraction, bursts = airtime_fraction(BurstSource(2400, 2483, len_ms=2, every_ms=10), 20.0)
    assert len(bursts) == pytest.approx(2000, rel=0.07)
    assert fraction == pytest.approx(0.2, abs=0.015)


def test_nothing_on_air_before_switch_on_or_after_switch_off():
    schedule = Schedule(parse_interferer("wifi:ch=6,duty=1,on=0.01,off=0.02"), random.Random(3))
    assert not schedule.on_air(0, 10_000)
    assert schedule.on_air(10_000, 10_001)
    assert schedule.on_air(19_999, 20_000)
    assert not schedule.on_air(20_000, 1_000_000)


# ----- on the air -----

def link_on(channel, seed=0, interferers=()):
    sim = Simulator(seed=seed)
    for spec in interferers:
        sim.add_interferer(spec)
    tx, rx = sim.add_node("tx"), sim.add_node("rx")
    for node in (tx, rx):
        node.radio.set_channel(channel)
    tx.radio.open_tx_pipe(ADDRESS)
    rx.radio.open_rx_pipe(1, ADDRESS)
    rx.radio.start_listening()
    sim.run_for(ready_us(sim))
    return sim, tx, rx


def send_numbered(sim, tx, rx, count, spacing_us=400, no_ack=True):
    """`count` packets with distinct payloads (so the chip's duplicate check never bites)."""
    for i in range(count):
        tx.radio.send_start(i.to_bytes(2, "little") + bytes(10), no_ack=no_ack)
        sim.run_for(spacing_us)
        while rx.radio.any():
            rx.radio.recv()


def observed(sim):
    events = []
    sim.subscribe(events.append)
    return events


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 10_000), duty=st.floats(0.05, 1.0), on_ms=st.integers(0, 200))
def test_a_packet_is_lost_exactly_when_it_overlaps_a_transmission(seed, duty, on_ms):
    spec = f"wifi:ch=6,duty={duty:.3f},frame=50-900,on={on_ms / 1000}"
    sim, tx, rx = link_on(30, seed, [spec])
    events = observed(sim)
    send_numbered(sim, tx, rx, 600)
    replay = Schedule(parse_interferer(spec), random.Random(f"{seed}/interferer0/{parse_interferer(spec).spec}"))
    starts = {}
    outcome = {}
    for e in events:
        if e.kind == "tx_start":
            starts[len(starts)] = e.t_us
        elif e.kind == "delivered":
            outcome[e.t_us] = None
        elif e.kind == "dropped":
            outcome[e.t_us] = e.cause
    ends = [e.t_us for e in events if e.kind == "tx_end"]
    assert len(ends) == 600 == len(outcome)  # every packet delivered or dropped, once
    for i, end in enumerate(ends):
        hit = replay.on_air(starts[i], end)
        assert outcome[end] == ("interference" if hit else None)


def test_an_uncovered_channel_is_untouched():
    sim, tx, rx = link_on(60, 1, ["wifi:ch=6,duty=1"])
    events = observed(sim)
    send_numbered(sim, tx, rx, 200)
    assert sum(e.kind == "delivered" for e in events) == 200


def test_acks_are_lost_to_interference_too():
    sim, tx, rx = link_on(30, 2, ["base:ch=30,period=400,reply=0"])
    events = observed(sim)
    send_numbered(sim, tx, rx, 300, spacing_us=3000, no_ack=False)
    lost_acks = [e for e in events if e.kind == "dropped" and e.is_ack]
    assert lost_acks and all(e.cause == "interference" for e in lost_acks)


def carrier_after_listening(channel, interferers, dwell_us=200):
    sim = Simulator(seed=5)
    for spec in interferers:
        sim.add_interferer(spec)
    node = sim.add_node("scanner")
    sim.run_for(ready_us(sim))
    node.radio.set_channel(channel)
    node.radio.start_listening()
    sim.run_for(130 + dwell_us)
    return node.radio.carrier()


def test_a_listener_on_a_covered_channel_reads_rpd():
    assert carrier_after_listening(30, ["wifi:ch=6,duty=1"])
    assert not carrier_after_listening(60, ["wifi:ch=6,duty=1"])
    assert not carrier_after_listening(30, [])


def test_rpd_stays_low_before_the_interferer_is_switched_on():
    assert not carrier_after_listening(30, ["wifi:ch=6,duty=1,on=1"])


def test_the_clean_air_has_no_jammers():
    sim = Simulator()
    assert sim._jammers is None and sim.interferers == []


# ----- specs -----

@pytest.mark.parametrize("spec", [
    "wifi:ch=6", "wifi:mhz=2450,duty=0.25,frame=300", "wifi:ch=11,duty=1,frame=10-20,width=20,on=2,off=5",
    "base:ch=40", "base:ch=3,period=900,len=32,reply=0,rate=1000000,on=1",
    "burst:lo=2440,hi=2470,len=3,every=40,off=9",
])
def test_specs_round_trip(spec):
    interferer = parse_interferer(spec)
    assert parse_interferer(interferer.spec).spec == interferer.spec
    assert vars(parse_interferer(interferer.spec)) == vars(interferer)


def test_several_specs_join_with_semicolons():
    kinds = [i.kind for i in parse_interferers("wifi:ch=6,on=20; base:ch=40")]
    assert kinds == ["wifi", "base"]
    assert parse_interferers("none") == parse_interferers("") == parse_interferers(None) == []


@pytest.mark.parametrize("spec", [
    "wifi", "wifi:", "wifi:ch=15", "wifi:ch=6,mhz=2437", "wifi:ch=6,duty=0", "wifi:ch=6,duty=1.5",
    "wifi:ch=6,frame=9-3", "wifi:ch=6,frame=a", "wifi:ch=6,ch=7", "wifi:ch=6,speed=3", "wifi:ch=6,on=-1",
    "wifi:ch=6,on=5,off=2", "wifi:ch=6,duty", "wifi:ch=6.5", "wifi:ch=6,duty=nan", "base:", "base:ch=126",
    "base:ch=4,len=33", "base:ch=4,period=100", "base:ch=4,rate=3", "burst:lo=2440", "burst:lo=2460,hi=2440",
    "burst:lo=2400,hi=2480,len=5,every=5", "laser:ch=3", 7,
])
def test_bad_specs_raise_one_line_value_errors(spec):
    with pytest.raises(ValueError) as info:
        parse_interferer(spec)
    assert "\n" not in str(info.value)
