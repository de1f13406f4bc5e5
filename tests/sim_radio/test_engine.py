"""The engine: clocks and timers, generic events, observation, traces, link loss, faults, and
the one-by-one exchange timing against the profile's formula."""

import hashlib
import json
import math

import pytest

from basestation.profiles import get_profile, one_by_one_exchange_us, spi_call_us
from protocol.compat import TICKS_PERIOD, ticks_add, ticks_diff
from sim_radio import Delivery, Simulator, flip_byte
from sim_radio.loss import parse_loss_spec
from sim_radio.testbed import build_one_by_one, slot_us
from tests.sim_radio.test_loss import gilbert_elliott_sigma

ADDRESS = b"RXADR"


def make_link(**sim_options):
    sim = Simulator(**sim_options)
    tx, rx = sim.add_node("tx"), sim.add_node("rx")
    tx.radio.open_tx_pipe(ADDRESS)
    rx.radio.open_rx_pipe(1, ADDRESS)
    rx.radio.start_listening()
    sim.run_for(ready_us(sim))
    return sim, tx, rx


def ready_us(sim):
    """From the drivers' power-up to a listener that hears: Tpd2stby, then RX settling."""
    return sim.profile.power_up_us + sim.profile.settling_us + 100


def send_many(sim, tx, rx, count, payload=bytes(12)):
    received = 0
    for _ in range(count):
        tx.radio.send_start(payload, no_ack=True)
        sim.run_for(400)
        while rx.radio.any():
            rx.radio.recv()
            received += 1
    return received


def test_timer_fires_at_its_deadline_with_the_clock_reading_it():
    sim = Simulator()
    node = sim.add_node("n")  # its driver's initialisation has cost the MCU time already
    fired = []
    deadline = ticks_add(node.clock.ticks_us(), 250)
    node.timer.call_at(deadline, lambda: fired.append((sim.now_us, node.clock.ticks_us())))
    sim.run_for(1000)
    assert fired == [(deadline, deadline)]


def test_rearming_replaces_and_cancel_forgets():
    sim = Simulator()
    node = sim.add_node("n")
    fired = []
    node.timer.call_at(100, lambda: fired.append("first"))
    node.timer.call_at(200, lambda: fired.append("second"))
    sim.run_for(1000)
    node.timer.call_at(ticks_add(node.clock.ticks_us(), 10), lambda: fired.append("third"))
    node.timer.cancel()
    sim.run_for(1000)
    assert fired == ["second"]


def test_deadline_in_the_past_fires_at_once():
    sim = Simulator()
    node = sim.add_node("n")
    sim.run_for(500)
    fired = []
    node.timer.call_at(ticks_add(node.clock.ticks_us(), -100), lambda: fired.append(sim.now_us))
    sim.run_for(1)
    assert fired == [500]


def test_clock_and_timer_survive_the_tick_wrap():
    sim = Simulator()
    node = sim.add_node("n")
    sim.run_until(TICKS_PERIOD - 50)
    start = node.clock.ticks_us()
    seen = []
    node.timer.call_at(ticks_add(start, 100), lambda: seen.append(node.clock.ticks_us()))
    sim.run_for(200)
    assert seen == [50] and ticks_diff(seen[0], start) == 100


def test_schedule_at_runs_generic_callbacks_in_order():
    sim = Simulator()
    order = []
    sim.schedule_at(30, lambda: order.append(("b", sim.now_us)))
    sim.schedule_at(10, lambda: order.append(("a", sim.now_us)))
    sim.schedule_at(30, lambda: order.append(("c", sim.now_us)))
    sim.run_until(30)
    assert order == [("a", 10), ("b", 30), ("c", 30)] and sim.now_us == 30


def test_schedule_and_run_reject_the_past_and_non_integers():
    sim = Simulator()
    sim.run_for(100)
    with pytest.raises(ValueError, match="past"):
        sim.schedule_at(50, lambda: None)
    with pytest.raises(TypeError):
        sim.schedule_at(150.5, lambda: None)
    with pytest.raises(ValueError):
        sim.run_until(10)


def test_every_calls_at_each_period_from_now_by_default():
    sim = Simulator()
    sim.run_for(40)
    seen = []
    periodic = sim.every(100, lambda: seen.append(sim.now_us))
    sim.run_until(440)
    assert seen == [40, 140, 240, 340, 440]
    assert periodic.calls == 5 and periodic.next_us == 540 and periodic.active


def test_every_starts_at_start_us():
    sim = Simulator()
    seen = []
    sim.every(250, lambda: seen.append(sim.now_us), start_us=1000)
    sim.run_until(1999)
    assert seen == [1000, 1250, 1500, 1750]


def test_every_cancel_stops_it_from_outside_and_from_inside_the_callback():
    sim = Simulator()
    outside, inside = [], []
    first = sim.every(10, lambda: outside.append(sim.now_us))

    def count_to_three():
        inside.append(sim.now_us)
        if len(inside) == 3:
            second.cancel()

    second = sim.every(7, count_to_three, start_us=5)
    sim.run_until(25)
    first.cancel()
    first.cancel()
    sim.run_until(1000)
    assert outside == [0, 10, 20] and inside == [5, 12, 19]
    assert not first.active and first.next_us is None and not second.active


def test_every_runs_in_scheduling_order_with_events_at_the_same_instant():
    sim = Simulator()
    order = []
    sim.schedule_at(100, lambda: order.append("scheduled before"))
    sim.every(100, lambda: order.append(f"every at {sim.now_us}"), start_us=100)
    sim.schedule_at(100, lambda: order.append("scheduled after"))
    # Call two is queued when call one runs: after this event, queued before that.
    sim.schedule_at(200, lambda: order.append("queued before call one ran"))
    sim.run_until(100)
    sim.schedule_at(200, lambda: order.append("queued after call one ran"))
    sim.run_until(200)
    assert order == [
        "scheduled before", "every at 100", "scheduled after",
        "queued before call one ran", "every at 200", "queued after call one ran",
    ]


def test_every_does_not_drift_over_many_periods():
    sim = Simulator()
    seen = []
    sim.every(8333, lambda: seen.append(sim.now_us), start_us=17)
    sim.run_until(17 + 100_000 * 8333)
    assert len(seen) == 100_001
    assert seen[-1] == 17 + 100_000 * 8333
    assert all(t == 17 + k * 8333 for k, t in enumerate(seen))


def test_every_rejects_bad_periods_and_starts():
    sim = Simulator()
    sim.run_for(100)
    with pytest.raises(ValueError, match="positive"):
        sim.every(0, lambda: None)
    with pytest.raises(TypeError):
        sim.every(1000.0, lambda: None)
    with pytest.raises(TypeError):
        sim.every(1000, None)
    with pytest.raises(TypeError):
        sim.every(1000, lambda: None, start_us=150.5)
    with pytest.raises(ValueError, match="past"):
        sim.every(1000, lambda: None, start_us=50)


def test_node_clock_now_us_is_the_simulators_time_without_the_nodes_costs():
    sim = Simulator()
    node = sim.add_node("n")
    node.radio.open_tx_pipe(ADDRESS)
    seen = []

    def busy():
        node.radio.send_start(bytes(12), no_ack=True)  # charges SPI time to the node's cursor
        seen.append((sim.now_us, node.clock.now_us, node.clock.ticks_us()))

    sim.schedule_at(TICKS_PERIOD + 500, busy)
    sim.run_until(TICKS_PERIOD + 1000)
    [(now, clock_now, ticks)] = seen
    assert clock_now == now == TICKS_PERIOD + 500
    assert ticks > 500  # wrapped, and later by the node's own SPI time


def test_duplicate_node_names_are_refused():
    sim = Simulator()
    sim.add_node("a")
    with pytest.raises(ValueError, match="already"):
        sim.add_node("a")


def test_switched_off_node_timer_does_not_fire():
    sim = Simulator()
    node = sim.add_node("n")
    fired = []
    node.timer.call_at(100, lambda: fired.append(1))
    node.powered = False
    sim.run_for(1000)
    assert fired == []


def test_events_carry_the_contract_fields():
    sim, tx, rx = make_link()
    events = []
    sim.subscribe(events.append)
    tx.radio.send_start(b"abc", no_ack=True)
    sim.run_for(1000)
    assert [e.kind for e in events] == ["tx_start", "tx_end", "delivered"]
    delivered = events[-1]
    assert (delivered.src, delivered.dst, delivered.channel, delivered.length) == ("tx", "rx", 2, 3)
    assert delivered.t_us == events[1].t_us and delivered.cause is None
    sim.unsubscribe(events.append)
    send_many(sim, tx, rx, 1)
    assert len(events) == 3


def trace_digest(tmp_path, seed, name):
    path = tmp_path / name
    with build_one_by_one(4, seed=seed, trace_path=str(path), loss="ge:0.2")[0] as sim:
        sim.run_for(200_000)
    return hashlib.sha256(path.read_bytes()).hexdigest(), path


def test_same_seed_gives_the_same_trace(tmp_path):
    first, path = trace_digest(tmp_path, 7, "a.jsonl")
    second, _ = trace_digest(tmp_path, 7, "b.jsonl")
    assert first == second
    assert '"cause":"loss"' in path.read_text()


def test_trace_lines_are_the_events_as_json(tmp_path):
    path = tmp_path / "t.jsonl"
    events = []
    with build_one_by_one(2, trace_path=str(path), loss="bern:0.3", seed=2)[0] as sim:
        sim.subscribe(events.append)
        sim.run_for(20_000)
    lines = path.read_text().splitlines()
    assert [json.loads(line) for line in lines] == [event.as_dict() for event in events]


def test_other_seed_gives_another_trace(tmp_path):
    assert trace_digest(tmp_path, 7, "a.jsonl")[0] != trace_digest(tmp_path, 8, "b.jsonl")[0]


def test_simulated_bernoulli_loss_within_3_sigma():
    sim, tx, rx = make_link(loss="bern:0.1", seed=3)
    count = 4000
    loss = 1 - send_many(sim, tx, rx, count) / count
    assert abs(loss - 0.1) < 3 * math.sqrt(0.1 * 0.9 / count)


def test_simulated_gilbert_elliott_mean_loss_within_3_sigma():
    sim, tx, rx = make_link(loss="ge:0.1", seed=5)
    count = 6000
    loss = 1 - send_many(sim, tx, rx, count) / count
    model = parse_loss_spec("ge:0.1")
    assert abs(loss - 0.1) < 3 * gilbert_elliott_sigma(model, count)


def test_per_node_link_quality_beats_the_default():
    sim = Simulator(loss="bern:0.5", seed=1)
    tx, good, lossy = sim.add_node("tx"), sim.add_node("good", link="none"), sim.add_node("x")
    tx.radio.open_tx_pipe(ADDRESS)
    for node in (good, lossy):
        node.radio.open_rx_pipe(1, ADDRESS)
        node.radio.start_listening()
    sim.run_for(ready_us(sim))
    received = []
    sim.subscribe(lambda e: received.append(e.dst) if e.kind == "delivered" else None)
    for _ in range(400):
        send_many(sim, tx, good, 1)
        lossy.radio.flush_rx()
    assert received.count("good") == 400
    assert 160 < received.count("x") < 240  # 200 +- 4 sigma


def test_link_override_applies_to_one_pair_only():
    sim, tx, rx = make_link()
    sim.set_link_loss("tx", "rx", "bern:1")
    assert send_many(sim, tx, rx, 20) == 0
    sim.set_link_loss("tx", "rx", None)
    assert send_many(sim, tx, rx, 20) == 20


def broadcast_outcomes(sim, tx, receivers, count, spacing_us=400):
    """For each of `count` NO_ACK packets, the names of the receivers that got it."""
    got = []
    for _ in range(count):
        tx.radio.send_start(bytes(12), no_ack=True)
        sim.run_for(spacing_us)
        heard = set()
        for node in receivers:
            while node.radio.any():
                node.radio.recv()
                heard.add(node.name)
        got.append(heard)
    return got


def test_time_model_state_is_the_channels_so_every_link_loses_together():
    sim = Simulator(loss="ge-t:0.2,2", seed=4)
    tx, a, b = sim.add_node("tx"), sim.add_node("a"), sim.add_node("b")
    tx.radio.open_tx_pipe(ADDRESS)
    for node in (a, b):
        node.radio.open_rx_pipe(1, ADDRESS)
        node.radio.start_listening()
    sim.run_for(ready_us(sim))
    got = broadcast_outcomes(sim, tx, (a, b), 3000)
    assert all(heard in ({"a", "b"}, set()) for heard in got)
    loss = sum(not heard for heard in got) / len(got)
    assert 0.1 < loss < 0.3  # 1.2 s at a 2 ms bad mean: loose, the mean is tested in test_loss


def test_time_model_channels_have_their_own_bad_periods():
    outcomes = []
    for channel in (10, 80):
        sim = Simulator(loss="ge-t:0.2,2", seed=4)
        tx, rx = sim.add_node("tx"), sim.add_node("rx")
        for node in (tx, rx):
            node.radio.set_channel(channel)
        tx.radio.open_tx_pipe(ADDRESS)
        rx.radio.open_rx_pipe(1, ADDRESS)
        rx.radio.start_listening()
        sim.run_for(ready_us(sim))
        outcomes.append([bool(heard) for heard in broadcast_outcomes(sim, tx, (rx,), 1000)])
    assert outcomes[0] != outcomes[1]


def test_time_model_serves_as_a_nodes_link():
    sim = Simulator(seed=2)
    tx, rx = sim.add_node("tx"), sim.add_node("rx", link="ge-t:0.3,1")
    tx.radio.open_tx_pipe(ADDRESS)
    rx.radio.open_rx_pipe(1, ADDRESS)
    rx.radio.start_listening()
    sim.run_for(ready_us(sim))
    received = send_many(sim, tx, rx, 2000)
    assert 0.2 < 1 - received / 2000 < 0.4


def test_manipulator_sees_the_packet_and_can_corrupt_past_the_crc():
    sim, tx, rx = make_link()
    seen = []

    def corrupt(packet):
        seen.append(packet)
        return [Delivery(flip_byte(packet.payload, 0))]

    sim.set_manipulator(corrupt)
    tx.radio.send_start(b"\x01\x02", no_ack=True)
    sim.run_for(1000)
    assert rx.radio.recv() == b"\xfe\x02"
    assert (seen[0].src, seen[0].dst, seen[0].payload, seen[0].is_ack) == ("tx", "rx", b"\x01\x02",
                                                                           False)


def test_manipulator_delay_and_duplicate():
    sim, tx, rx = make_link()
    arrivals = []
    sim.subscribe(lambda e: arrivals.append(e.t_us) if e.kind == "delivered" else None)
    sim.set_manipulator(lambda p: [Delivery(p.payload), Delivery(p.payload, delay_us=300)])
    tx.radio.send_start(b"dup", no_ack=True)
    sim.run_for(1000)
    assert arrivals[1] - arrivals[0] == 300
    assert [rx.radio.recv(), rx.radio.recv()] == [b"dup", b"dup"]


def test_manipulator_drop_is_reported_as_fault():
    sim, tx, rx = make_link()
    causes = []
    sim.subscribe(lambda e: causes.append(e.cause) if e.kind == "dropped" else None)
    sim.set_manipulator(lambda packet: [])
    assert send_many(sim, tx, rx, 3) == 0
    assert causes == ["fault"] * 3


def test_manipulator_must_answer_deliveries():
    sim, tx, rx = make_link()
    sim.set_manipulator(lambda packet: [b"raw bytes"])
    tx.radio.send_start(b"x", no_ack=True)
    with pytest.raises(TypeError, match="Delivery"):
        sim.run_for(1000)


@pytest.mark.parametrize("profile_name", ["nrf24-2mbps", "mrl-2020"])
def test_simulated_exchange_matches_the_profile_formula(profile_name):
    profile = get_profile(profile_name)
    sim, base, robots = build_one_by_one(3, profile_name)
    sim.run_for(20 * slot_us(profile))
    # base's reply IRQ comes before its recv() and processing, the formula's last terms
    expected_us = (
        one_by_one_exchange_us(profile)
        - 2 * spi_call_us(profile, "any")
        - spi_call_us(profile, "recv", 12)
        - profile.mcu_processing_us
    )
    # replies are timed from the start of their slot (the clock reads the base's own SPI time)
    replies, starts = base.reply_times_us[1:], base.slot_starts_us[1 : len(base.reply_times_us)]
    offsets = [reply - start for reply, start in zip(replies, starts, strict=True)]
    assert len(offsets) == 19
    assert all(expected_us <= offset <= expected_us + 3 for offset in offsets)


def test_sixteen_robots_one_by_one_get_every_reply_without_loss():
    sim, base, robots = build_one_by_one(16, "mrl-2020")
    sim.run_for(16 * 1060 * 10)
    assert all(robot.commands == 10 for robot in robots)
    assert base.replies == [10] * 16


def test_mrl_profile_slot_gives_the_papers_frame_rates():
    slot = slot_us(get_profile("mrl-2020"))
    for robots, paper_fps in ((8, 115), (11, 84), (14, 70), (16, 57)):
        assert 1e6 / (slot * robots) == pytest.approx(paper_fps, rel=0.06)
