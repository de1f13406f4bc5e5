"""The simulated nRF24L01+: settling, addressing, auto-ACK, retransmission, counters, FIFOs."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from basestation.profiles import get_profile, spi_call_us
from protocol.radio import MAX_RT, RX_DR, SEND_FAILED, SEND_OK, TX_DS
from sim_radio import Delivery, Simulator

PTX_ADDRESS = b"PTX01"
PRX_ADDRESS = b"PRX01"


class Recorder:
    """An IRQ handler that remembers (time, flags)."""

    def __init__(self, node):
        self.node = node
        self.irqs = []
        node.radio.irq(self)

    def __call__(self, flags):
        self.irqs.append((self.node.clock.ticks_us(), flags))


def make_pair(profile="nrf24-2mbps", **sim_options):
    sim = Simulator(profile, **sim_options)
    ptx, prx = sim.add_node("ptx"), sim.add_node("prx")
    ptx.radio.open_tx_pipe(PRX_ADDRESS)
    prx.radio.open_rx_pipe(1, PRX_ADDRESS)
    prx.radio.start_listening()
    sim.run_for(1000)
    return sim, ptx, prx


def events_of(sim, kinds):
    seen = []
    sim.subscribe(lambda event: seen.append(event) if event.kind in kinds else None)
    return seen


def test_packet_starts_after_spi_and_130_us_settling():
    sim, ptx, prx = make_pair()
    starts = events_of(sim, {"tx_start", "tx_end"})
    t0 = sim.now_us
    ptx.radio.send_start(bytes(12), no_ack=True)
    sim.run_for(1000)
    spi_us = spi_call_us(get_profile("nrf24-2mbps"), "send_start", 12)
    assert starts[0].t_us == t0 + round(spi_us + 0.5) + 130
    assert starts[1].t_us - starts[0].t_us == 85  # 84.5 us rounded up to whole microseconds


def test_no_ack_send_is_done_at_packet_end_and_delivered():
    sim, ptx, prx = make_pair()
    ptx_irqs, prx_irqs = Recorder(ptx), Recorder(prx)
    ptx.radio.send_start(b"hello", no_ack=True)
    assert ptx.radio.send_done() is None
    sim.run_for(1000)
    assert ptx.radio.send_done() == SEND_OK
    assert ptx_irqs.irqs[0][1] == TX_DS
    assert prx_irqs.irqs[0][1] == RX_DR
    assert prx.radio.any() and prx.radio.recv() == b"hello"


def test_receiver_still_settling_misses_the_packet():
    sim = Simulator()
    ptx, prx = sim.add_node("ptx"), sim.add_node("prx")
    ptx.radio.open_tx_pipe(PRX_ADDRESS)
    prx.radio.open_rx_pipe(1, PRX_ADDRESS)
    drops = events_of(sim, {"dropped"})
    ptx.radio.send_start(b"x", no_ack=True)  # on air at ~t=135..
    sim.run_for(100)
    prx.radio.start_listening()  # hears only from ~t=230
    sim.run_for(1000)
    assert not prx.radio.any()
    assert [d.cause for d in drops] == ["not_listening"]


def test_turnaround_rx_to_tx_costs_130_us_settling():
    sim, ptx, prx = make_pair()
    starts = events_of(sim, {"tx_start"})
    prx.radio.open_tx_pipe(PTX_ADDRESS)
    prx.radio.stop_listening()
    t_call = prx.radio.busy_until_us
    prx.radio.send_start(b"reply", no_ack=True)
    t_ce = prx.radio.busy_until_us
    sim.run_for(1000)
    assert t_ce > t_call
    assert starts[0].t_us == round(t_ce + 0.5) + 130


def test_wrong_channel_and_wrong_address_are_not_heard():
    sim, ptx, prx = make_pair()
    drops = events_of(sim, {"dropped"})
    prx.radio.set_channel(40)
    sim.run_for(1000)
    ptx.radio.send_start(b"a", no_ack=True)
    sim.run_for(1000)
    ptx.radio.set_channel(40)
    ptx.radio.open_tx_pipe(b"OTHER")
    ptx.radio.send_start(b"b", no_ack=True)
    sim.run_for(1000)
    assert not prx.radio.any()
    assert [d.cause for d in drops] == ["channel", "address"]


def test_auto_ack_succeeds_without_retransmits():
    sim, ptx, prx = make_pair()
    ptx_irqs = Recorder(ptx)
    acks = events_of(sim, {"ack"})
    ptx.radio.send_start(b"cmd")
    sim.run_for(2000)
    assert ptx.radio.send_done() == SEND_OK
    assert ptx.radio.observe_tx() == (0, 0)
    assert ptx_irqs.irqs == [(acks[0].t_us + 5, TX_DS)]


def test_ack_starts_130_us_after_the_packet_and_lasts_36_5_us():
    sim, ptx, prx = make_pair()
    seen = events_of(sim, {"tx_start", "tx_end"})
    ptx.radio.send_start(b"cmd")
    sim.run_for(2000)
    data_end, ack_start, ack_end = seen[1], seen[2], seen[3]
    assert ack_start.is_ack and ack_start.src == "prx" and ack_start.dst == "ptx"
    assert ack_start.t_us - data_end.t_us == 130
    assert ack_end.t_us - ack_start.t_us == 37  # 36.5 us rounded up


def test_unanswered_packet_retransmits_arc_times_then_max_rt():
    sim, ptx, prx = make_pair()
    prx.radio.stop_listening()
    ptx_irqs = Recorder(ptx)
    starts = events_of(sim, {"tx_start"})
    ptx.radio.set_retries(500, 5)
    ptx.radio.send_start(bytes(12))
    sim.run_for(10_000)
    assert ptx.radio.send_done() == SEND_FAILED
    assert ptx.radio.observe_tx() == (1, 5)
    assert len(starts) == 6
    # ARD is from the end of one transmission to the next one starting (its settling first)
    gaps = {b.t_us - a.t_us for a, b in zip(starts, starts[1:], strict=False)}
    assert gaps == {85 + 500 + 130}
    assert ptx_irqs.irqs == [(starts[-1].t_us + 85 + 250 + 5, MAX_RT)]


def test_plos_counts_lost_packets_and_rf_ch_write_resets_it():
    sim, ptx, prx = make_pair()
    prx.radio.stop_listening()
    ptx.radio.set_retries(250, 1)
    for _ in range(3):
        ptx.radio.send_start(b"lost")
        sim.run_for(5000)
    assert ptx.radio.observe_tx() == (3, 1)
    ptx.radio.set_channel(2)
    assert ptx.radio.observe_tx() == (0, 1)


def test_lost_first_attempts_count_in_arc_cnt():
    sim, ptx, prx = make_pair()
    dropped = []

    def drop_first_two(packet):
        if not packet.is_ack and len(dropped) < 2:
            dropped.append(packet)
            return []
        return None

    sim.set_manipulator(drop_first_two)
    ptx.radio.send_start(b"cmd")
    sim.run_for(5000)
    assert ptx.radio.send_done() == SEND_OK
    assert ptx.radio.observe_tx() == (0, 2)
    assert prx.radio.recv() == b"cmd" and not prx.radio.any()


def test_ack_payload_reaches_the_sender():
    sim, ptx, prx = make_pair()
    ptx_irqs = Recorder(ptx)
    assert prx.radio.write_ack_payload(1, b"feedback12by")
    ptx.radio.send_start(b"cmd")
    sim.run_for(2000)
    assert ptx_irqs.irqs[0][1] == TX_DS | RX_DR
    assert ptx.radio.recv() == b"feedback12by"


def test_ack_payload_ack_takes_its_length_on_air():
    sim, ptx, prx = make_pair()
    seen = events_of(sim, {"tx_start", "tx_end"})
    prx.radio.write_ack_payload(1, bytes(12))
    ptx.radio.send_start(b"cmd")
    sim.run_for(2000)
    assert seen[3].t_us - seen[2].t_us == 85


def test_lost_ack_gives_a_discarded_duplicate_and_the_same_ack_payload():
    sim, ptx, prx = make_pair()
    prx_irqs = Recorder(prx)
    drops = events_of(sim, {"dropped"})
    acks_dropped = []

    def drop_first_ack(packet):
        if packet.is_ack and not acks_dropped:
            acks_dropped.append(packet)
            return []
        return None

    sim.set_manipulator(drop_first_ack)
    prx.radio.write_ack_payload(1, b"fb1")
    prx.radio.write_ack_payload(1, b"fb2")
    ptx.radio.send_start(b"cmd")
    sim.run_for(3000)
    assert ptx.radio.observe_tx() == (0, 1)
    assert ptx.radio.recv() == b"fb1"
    assert prx.radio.recv() == b"cmd" and not prx.radio.any()
    assert [d.cause for d in drops] == ["fault", "duplicate"]
    # the PRX learns its ACK payload arrived only from the next new packet
    assert [flags for _, flags in prx_irqs.irqs] == [RX_DR]
    ptx.radio.send_start(b"cmd2")
    sim.run_for(3000)
    assert [flags for _, flags in prx_irqs.irqs] == [RX_DR, RX_DR | TX_DS]
    assert ptx.radio.recv() == b"fb2"


def test_no_ack_packet_is_not_acknowledged():
    sim, ptx, prx = make_pair()
    acks = events_of(sim, {"ack", "tx_start"})
    prx.radio.write_ack_payload(1, b"kept")
    ptx.radio.send_start(b"cmd", no_ack=True)
    sim.run_for(2000)
    assert [event.is_ack for event in acks] == [False]


def test_ack_fifo_holds_three_payloads():
    sim, ptx, prx = make_pair()
    assert all(prx.radio.write_ack_payload(1, b"%d" % i) for i in range(3))
    assert not prx.radio.write_ack_payload(1, b"4")
    prx.radio.flush_tx()
    assert prx.radio.write_ack_payload(1, b"5")


def test_full_rx_fifo_drops_and_does_not_ack():
    sim, ptx, prx = make_pair()
    drops = events_of(sim, {"dropped"})
    for i in range(4):
        ptx.radio.send_start(b"%d" % i)
        sim.run_for(3000)
    assert ptx.radio.send_done() == SEND_FAILED
    assert "rx_fifo_full" in {d.cause for d in drops}
    assert [prx.radio.recv() for _ in range(3)] == [b"0", b"1", b"2"]


def test_overlapping_packets_collide_at_every_receiver():
    sim = Simulator()
    a, b, rx1, rx2 = (sim.add_node(name) for name in ("a", "b", "rx1", "rx2"))
    for rx in (rx1, rx2):
        rx.radio.open_rx_pipe(1, b"SHARE")
        rx.radio.start_listening()
    a.radio.open_tx_pipe(b"SHARE")
    b.radio.open_tx_pipe(b"OTHER")  # not addressed to them, but on the same channel
    collisions = events_of(sim, {"collision"})
    drops = events_of(sim, {"dropped"})
    sim.run_for(1000)
    a.radio.send_start(bytes(12), no_ack=True)
    sim.run_for(50)  # a is on air from 1150 to 1235; b from 1050 + 12 (SPI) + 130 = 1192
    b.radio.send_start(bytes(4), no_ack=True)
    sim.run_for(1000)
    assert {event.src for event in collisions} == {"a", "b"}
    assert [(d.dst, d.cause) for d in drops if d.src == "a"] == [
        ("rx1", "collision"), ("rx2", "collision")]
    assert not rx1.radio.any() and not rx2.radio.any()


def test_back_to_back_packets_do_not_collide():
    sim, ptx, prx = make_pair()
    other = sim.add_node("other")
    other.radio.open_tx_pipe(b"OTHER")
    collisions = events_of(sim, {"collision"})
    seen = events_of(sim, {"tx_start", "tx_end"})
    ptx.radio.send_start(bytes(12), no_ack=True)  # 20 us SPI + 130 settling + 85 on air
    sim.run_for(85)
    other.radio.send_start(bytes(12), no_ack=True)  # starts 20 + 130 us later: at ptx's end
    sim.run_for(1000)
    ptx_end = next(e.t_us for e in seen if e.kind == "tx_end" and e.src == "ptx")
    other_start = next(e.t_us for e in seen if e.kind == "tx_start" and e.src == "other")
    assert ptx_end == other_start
    assert collisions == [] and prx.radio.recv() == bytes(12)


def test_switched_off_node_neither_hears_nor_sends():
    sim, ptx, prx = make_pair()
    drops = events_of(sim, {"dropped", "tx_start"})
    prx.powered = False
    ptx.radio.send_start(b"cmd", no_ack=True)
    sim.run_for(1000)
    assert [d.cause for d in drops if d.kind == "dropped"] == ["powered_off"]
    ptx.powered = False
    count = len(drops)
    ptx.radio.send_start(b"cmd", no_ack=True)
    sim.run_for(1000)
    assert len(drops) == count


def test_switched_back_on_node_listens_again_after_power_up():
    sim, ptx, prx = make_pair()
    prx.powered = False
    sim.run_for(100)
    prx.powered = True
    sim.run_for(1500 + 130)
    ptx.radio.send_start(b"cmd", no_ack=True)
    sim.run_for(1000)
    assert prx.radio.recv() == b"cmd"


def test_sender_cut_off_mid_packet_fails_the_receivers_crc():
    sim, ptx, prx = make_pair()
    drops = events_of(sim, {"dropped"})
    ptx.radio.send_start(bytes(32), no_ack=True)
    sim.run_for(200)  # on air
    ptx.powered = False
    sim.run_for(1000)
    assert [d.cause for d in drops] == ["crc"]


def test_power_down_needs_power_up_before_use():
    sim, ptx, prx = make_pair()
    ptx.radio.power_down()
    assert ptx.radio.mode == "power-down"
    with pytest.raises(RuntimeError, match="power_up"):
        ptx.radio.send_start(b"x")
    ptx.radio.power_up()
    starts = events_of(sim, {"tx_start"})
    t0 = sim.now_us
    ptx.radio.send_start(b"x", no_ack=True)
    sim.run_for(3000)
    assert starts[0].t_us >= t0 + 1500 + 130


@pytest.mark.parametrize(
    ("call", "error"),
    [
        (lambda r: r.set_channel(126), ValueError),
        (lambda r: r.set_retries(100, 3), ValueError),
        (lambda r: r.set_retries(250, 16), ValueError),
        (lambda r: r.open_tx_pipe(b"abc"), ValueError),
        (lambda r: r.open_rx_pipe(6, b"ABCDE"), ValueError),
        (lambda r: r.send_start(b""), ValueError),
        (lambda r: r.send_start(bytes(33)), ValueError),
        (lambda r: r.write_ack_payload(1, bytes(33)), ValueError),
        (lambda r: r.recv(), RuntimeError),
    ],
)
def test_bad_calls_raise_typed_errors(call, error):
    sim, ptx, prx = make_pair()
    with pytest.raises(error):
        call(ptx.radio)


def test_send_while_sending_is_refused():
    sim, ptx, prx = make_pair()
    ptx.radio.send_start(b"a")
    with pytest.raises(RuntimeError, match="in progress"):
        ptx.radio.send_start(b"b")
    with pytest.raises(RuntimeError, match="in progress"):
        ptx.radio.start_listening()


def test_manipulator_corruption_caught_by_radio_crc_is_dropped():
    sim, ptx, prx = make_pair()
    drops = events_of(sim, {"dropped"})
    sim.set_manipulator(lambda packet: [Delivery(b"junk", crc_ok=False)])
    ptx.radio.send_start(b"cmd")
    sim.run_for(5000)
    assert ptx.radio.send_done() == SEND_FAILED
    assert {d.cause for d in drops} == {"crc"}


@settings(max_examples=60, deadline=None)
@given(
    arc=st.integers(0, 15),
    ard_steps=st.integers(1, 16),
    lost_attempts=st.integers(0, 16),
    lose_acks=st.booleans(),
)
def test_retransmit_accounting(arc, ard_steps, lost_attempts, lose_acks):
    sim, ptx, prx = make_pair()
    starts = events_of(sim, {"tx_start"})
    hits = []

    def lose_first_attempts(packet):
        if packet.is_ack == lose_acks and len(hits) < lost_attempts:
            hits.append(packet)
            return []
        return None

    sim.set_manipulator(lose_first_attempts)
    ptx.radio.set_retries(250 * ard_steps, arc)
    ptx.radio.send_start(b"cmd")
    sim.run_for(16 * (4000 + 400))
    data_starts = [e for e in starts if not e.is_ack]
    if lost_attempts <= arc:
        assert ptx.radio.send_done() == SEND_OK
        assert ptx.radio.observe_tx() == (0, lost_attempts)
        assert len(data_starts) == lost_attempts + 1
    else:
        assert ptx.radio.send_done() == SEND_FAILED
        assert ptx.radio.observe_tx() == (1, arc)
        assert len(data_starts) == arc + 1
    # the PRX delivers the packet once however often it was sent
    delivered = 0
    while prx.radio.any():
        prx.radio.recv()
        delivered += 1
    assert delivered == (1 if lose_acks and lost_attempts > 0 else int(lost_attempts <= arc))


def test_ack_payload_scheme_robot_keeps_newest_feedback_loaded():
    sim, ptx, prx = make_pair()
    replies = []

    def robot_irq(flags):
        if flags & RX_DR:
            command = prx.radio.recv()
            prx.radio.flush_tx()
            prx.radio.write_ack_payload(1, b"fb" + command)

    def base_irq(flags):
        if flags & RX_DR:
            replies.append(ptx.radio.recv())

    prx.radio.irq(robot_irq)
    ptx.radio.irq(base_irq)
    prx.radio.write_ack_payload(1, b"fb-none")
    for i in range(3):
        ptx.radio.send_start(b"c%d" % i)
        sim.run_for(1000)
    # each ACK carries the feedback loaded before its command arrived
    assert replies == [b"fb-none", b"fbc0", b"fbc1"]


def test_channel_change_while_listening_settles_again():
    sim, ptx, prx = make_pair()
    drops = events_of(sim, {"dropped"})
    ptx.radio.send_start(b"x", no_ack=True)  # on air 20 + 130 us from now
    sim.run_for(100)
    prx.radio.set_channel(2)  # retune: deaf until 100 + 3 + 130 us
    sim.run_for(1000)
    assert not prx.radio.any()
    assert [d.cause for d in drops] == ["not_listening"]


def test_flush_tx_stops_retransmissions_and_frees_the_radio():
    sim, ptx, prx = make_pair()
    prx.radio.stop_listening()
    starts = events_of(sim, {"tx_start"})
    ptx.radio.set_retries(1000, 15)
    ptx.radio.send_start(b"lost")
    sim.run_for(500)  # first attempt over, waiting ARD
    ptx.radio.flush_tx()
    assert ptx.radio.mode == "standby" and ptx.radio.send_done() is None
    sim.run_for(20_000)
    assert len(starts) == 1
    prx.radio.start_listening()
    sim.run_for(500)
    ptx.radio.send_start(b"next")
    sim.run_for(2000)
    assert ptx.radio.send_done() == SEND_OK and prx.radio.recv() == b"next"


def test_mode_follows_the_chip_through_an_acknowledged_send():
    sim, ptx, prx = make_pair()
    prx.radio.stop_listening()  # no ACK: the PTX goes through the whole retransmit cycle
    ptx.radio.set_retries(1000, 1)
    t0 = sim.now_us
    # CE at +20, on air +150..+235, ACK wait to +485; retransmit settles from +1235, on air
    # +1365..+1450, ACK wait to +1700, then MAX_RT
    ptx.radio.send_start(bytes(12))
    timeline = []
    for offset in (10, 100, 200, 300, 400, 600, 1300, 1400, 1500, 1600, 1900):
        sim.run_until(t0 + offset)
        timeline.append(ptx.radio.mode)
    assert timeline == ["standby", "tx_settling", "tx", "rx_settling", "rx", "standby",
                        "tx_settling", "tx", "rx_settling", "rx", "standby"]
    assert ptx.radio.send_done() == SEND_FAILED


def test_mode_of_a_listener_settles_then_listens():
    sim = Simulator()
    node = sim.add_node("n")
    node.radio.start_listening()
    assert node.radio.mode == "rx_settling"
    sim.run_for(200)
    assert node.radio.mode == "rx"
    node.powered = False
    assert node.radio.mode == "power-down"
