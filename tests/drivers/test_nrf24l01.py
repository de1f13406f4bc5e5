"""Our nRF24L01+ driver (drivers/nrf24l01.py) on the register-level chip: the radio interface's
behaviour (settling, addressing, auto-ACK, retransmissions and counters, ACK payloads, FIFOs,
collisions, power), its typed errors, and its SPI traffic held to basestation.profiles'
CALL_SPI_TRANSFERS table."""

from math import ceil

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from basestation.profiles import CALL_SPI_TRANSFERS, get_profile, spi_call_us, time_on_air_us
from drivers.nrf24l01 import NRF24L01
from protocol.radio import MAX_RT, RX_DR, SEND_FAILED, SEND_OK, TX_DS
from sim_radio import Delivery, Simulator
from tests.sim_radio.wire import (
    CONFIG,
    CRCO,
    DYNPD,
    EN_AA,
    EN_CRC,
    EN_RXADDR,
    FEATURE,
    FIFO_STATUS,
    PRX_ADDRESS,
    PTX_ADDRESS,
    PWR_UP,
    RF_CH,
    RF_SETUP,
    SETUP_AW,
    SETUP_RETR,
    TX_EMPTY,
    Wire,
    events_of,
)


class Recorder:
    """An IRQ handler that remembers (time, flags)."""

    def __init__(self, node):
        self.node = node
        self.irqs = []
        node.radio.irq(self)

    def __call__(self, flags):
        self.irqs.append((self.node.clock.ticks_us(), flags))


def irq_falls(node):
    """The instants the node's IRQ pin falls."""
    falls = []
    node.chip.trace = lambda kind, t: falls.append(t) if kind == "irq" else None
    return falls


def catch_up(sim, *nodes):
    """Run until every node's MCU work so far has happened; that instant."""
    t = max([sim.now_us] + [ceil(node.cursor_us) for node in nodes])
    sim.run_until(t)
    return t


def ready_us(sim):
    return sim.profile.power_up_us + sim.profile.settling_us + 100


def make_pair(profile="nrf24-2mbps", **sim_options):
    sim = Simulator(profile, **sim_options)
    ptx, prx = sim.add_node("ptx"), sim.add_node("prx")
    ptx.radio.open_tx_pipe(PRX_ADDRESS)
    prx.radio.open_rx_pipe(1, PRX_ADDRESS)
    prx.radio.start_listening()
    sim.run_for(ready_us(sim))
    return sim, ptx, prx


# ----- initialisation -----


@pytest.mark.parametrize(
    ("options", "registers"),
    [
        ({}, {RF_SETUP: 0x0E, SETUP_AW: 0x03, CONFIG: EN_CRC | CRCO | PWR_UP, SETUP_RETR: 0x03}),
        (
            {"data_rate_bps": 250_000, "address_width": 3, "crc_bytes": 1, "ard_us": 1500,
             "arc": 15, "channel": 76},
            {RF_SETUP: 0x26, SETUP_AW: 0x01, CONFIG: EN_CRC | PWR_UP, SETUP_RETR: 0x5F, RF_CH: 76},
        ),
        ({"data_rate_bps": 1_000_000}, {RF_SETUP: 0x06}),
    ],
)
def test_the_driver_configures_the_chip_from_its_arguments(options, registers):
    sim = Simulator()
    node = sim.add_node("n", driver=False)
    NRF24L01(node.spi, node.csn_pin, node.ce_pin, node.irq_pin, **options)
    wire = Wire(sim, node)
    common = {FEATURE: 0x07, DYNPD: 0x3F, EN_AA: 0x3F, EN_RXADDR: 0x00, FIFO_STATUS: 0x11}
    for reg, value in {**common, **registers}.items():
        assert wire.reg(reg) == value, hex(reg)
    assert node.chip.state == "start-up"


@pytest.mark.parametrize(
    "options",
    [{"data_rate_bps": 500_000}, {"address_width": 2}, {"crc_bytes": 0}, {"ard_us": 100},
     {"arc": 16}, {"channel": 126}],
)
def test_bad_driver_settings_raise_value_error(options):
    sim = Simulator()
    node = sim.add_node("n", driver=False)
    with pytest.raises(ValueError):
        NRF24L01(node.spi, node.csn_pin, node.ce_pin, node.irq_pin, **options)


# ----- sending and settling -----


def test_packet_starts_after_the_calls_spi_and_130_us_settling():
    sim, ptx, prx = make_pair()
    seen = events_of(sim, {"tx_start", "tx_end"})
    t0 = catch_up(sim, ptx)
    ptx.radio.send_start(bytes(12), no_ack=True)
    sim.run_for(1000)
    spi_us = spi_call_us(sim.profile, "send_start", 12)
    assert seen[0].t_us == t0 + ceil(spi_us) + 130
    assert seen[1].t_us - seen[0].t_us == 85  # 84.5 us rounded up to whole microseconds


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


def test_recv_into_fills_the_buffer_and_returns_the_length():
    sim, ptx, prx = make_pair()
    ptx.radio.send_start(b"abc", no_ack=True)
    sim.run_for(1000)
    buf = bytearray(32)
    assert prx.radio.recv_into(buf) == 3 and buf[:3] == b"abc" and not prx.radio.any()


def test_receiver_still_settling_misses_the_packet():
    sim = Simulator()
    ptx, prx = sim.add_node("ptx"), sim.add_node("prx")
    ptx.radio.open_tx_pipe(PRX_ADDRESS)
    prx.radio.open_rx_pipe(1, PRX_ADDRESS)
    sim.run_for(sim.profile.power_up_us + 100)
    drops = events_of(sim, {"dropped"})
    ptx.radio.send_start(b"x", no_ack=True)  # on air 15 + 130 us from now
    sim.run_for(100)
    prx.radio.start_listening()  # hears only from 100 + 4 + 130 us
    sim.run_for(1000)
    assert not prx.radio.any()
    assert [d.cause for d in drops] == ["not_listening"]


def test_turnaround_rx_to_tx_costs_130_us_settling():
    sim, ptx, prx = make_pair()
    starts = events_of(sim, {"tx_start"})
    rises = []
    prx.chip.trace = lambda kind, t: rises.append(t) if kind == "ce_rise" else None
    prx.radio.open_tx_pipe(PTX_ADDRESS)
    prx.radio.stop_listening()
    prx.radio.send_start(b"reply", no_ack=True)
    sim.run_for(1000)
    assert starts[0].t_us == rises[0] + 130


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


def test_pipes_2_to_5_need_pipe_1s_upper_bytes():
    sim, ptx, prx = make_pair()
    with pytest.raises(ValueError, match="pipe 1"):
        prx.radio.open_rx_pipe(2, b"XRX02")
    prx.radio.open_rx_pipe(2, b"Q" + PRX_ADDRESS[1:])
    ptx.radio.open_tx_pipe(b"Q" + PRX_ADDRESS[1:])
    ptx.radio.send_start(b"to pipe 2")
    sim.run_for(1000)
    assert ptx.radio.send_done() == SEND_OK and prx.radio.recv() == b"to pipe 2"


def test_a_driver_without_an_irq_pin_polls_status_in_send_done():
    sim = Simulator()
    node, prx = sim.add_node("ptx", driver=False), sim.add_node("prx")
    radio = NRF24L01(node.spi, node.csn_pin, node.ce_pin)
    radio.open_tx_pipe(PRX_ADDRESS)
    prx.radio.open_rx_pipe(1, PRX_ADDRESS)
    prx.radio.start_listening()
    sim.run_for(ready_us(sim))
    radio.send_start(b"polled")
    assert radio.send_done() is None
    sim.run_for(1000)
    assert radio.send_done() == SEND_OK and prx.radio.recv() == b"polled"
    radio.open_tx_pipe(b"NOONE")
    radio.send_start(b"lost")
    sim.run_for(5000)
    assert radio.send_done() == SEND_FAILED
    sim.run_for(5000)
    assert radio.observe_tx() == (1, 3)  # no attempt after the poll cleared MAX_RT
    assert Wire(sim, node).reg(FIFO_STATUS) & TX_EMPTY


# ----- auto-ACK and retransmission -----


def test_auto_ack_succeeds_without_retransmits():
    sim, ptx, prx = make_pair()
    ptx_irqs = Recorder(ptx)
    falls = irq_falls(ptx)
    acks = events_of(sim, {"ack"})
    ptx.radio.send_start(b"cmd")
    sim.run_for(2000)
    assert ptx.radio.send_done() == SEND_OK
    assert ptx.radio.observe_tx() == (0, 0)
    assert falls == [acks[0].t_us]
    assert [flags for _, flags in ptx_irqs.irqs] == [TX_DS]


def test_ack_starts_130_us_after_the_packet_and_ends_on_the_exact_sum():
    sim, ptx, prx = make_pair()
    seen = events_of(sim, {"tx_start", "tx_end"})
    ptx.radio.send_start(b"cmd")
    sim.run_for(2000)
    data_start, data_end, ack_start, ack_end = seen[:4]
    assert ack_start.is_ack and ack_start.src == "prx" and ack_start.dst == "ptx"
    assert ack_start.t_us - data_end.t_us == 130
    exact = time_on_air_us(3, sim.profile) + 130 + time_on_air_us(0, sim.profile)
    assert ack_end.t_us - data_start.t_us == exact  # 48.5 + 130 + 36.5


@pytest.mark.parametrize("rate", [250_000, 1_000_000, 2_000_000])
def test_an_acknowledged_send_takes_the_timing_formula_from_ce_rise_to_tx_ds(rate):
    """The driver sets the profile's data rate; CE's rise to the IRQ on TX_DS (with a 12-byte
    ACK payload) is settling + packet + turnaround + ACK, to the microsecond."""
    profile = get_profile("nrf24-2mbps").replace(data_rate_bps=rate)
    sim, ptx, prx = make_pair(profile)
    prx.radio.write_ack_payload(1, bytes(12))
    trace = []
    ptx.chip.trace = lambda kind, t: trace.append((kind, t))
    ptx.radio.send_start(bytes(12))
    sim.run_for(5000)
    assert ptx.radio.send_done() == SEND_OK and ptx.radio.recv() == bytes(12)
    assert [kind for kind, _ in trace] == ["ce_rise", "irq"]
    expected_us = 130 + time_on_air_us(12, profile) + 130 + time_on_air_us(12, profile)
    assert trace[1][1] - trace[0][1] == expected_us


def test_unanswered_packet_retransmits_arc_times_then_max_rt():
    sim, ptx, prx = make_pair()
    prx.radio.stop_listening()
    ptx_irqs = Recorder(ptx)
    falls = irq_falls(ptx)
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
    assert falls == [starts[-1].t_us + 85 + 250]  # the ACK wait is 250 us at 2 Mbit/s
    assert [flags for _, flags in ptx_irqs.irqs] == [MAX_RT]


def test_max_rt_flushes_the_payload_so_the_next_send_is_the_newest():
    sim, ptx, prx = make_pair()
    prx.radio.stop_listening()
    ptx.radio.set_retries(250, 1)
    ptx.radio.send_start(b"stale")
    sim.run_for(3000)
    assert ptx.radio.send_done() == SEND_FAILED
    assert Wire(sim, ptx).reg(FIFO_STATUS) & TX_EMPTY
    prx.radio.start_listening()
    sim.run_for(300)
    ptx.radio.send_start(b"newest")
    sim.run_for(3000)
    assert ptx.radio.send_done() == SEND_OK
    assert prx.radio.recv() == b"newest" and not prx.radio.any()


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


def test_manipulator_corruption_caught_by_radio_crc_is_dropped():
    sim, ptx, prx = make_pair()
    drops = events_of(sim, {"dropped"})
    sim.set_manipulator(lambda packet: [Delivery(b"junk", crc_ok=False)])
    ptx.radio.send_start(b"cmd")
    sim.run_for(5000)
    assert ptx.radio.send_done() == SEND_FAILED
    assert {d.cause for d in drops} == {"crc"}


# ----- ACK payloads -----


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
    exact = time_on_air_us(3, sim.profile) + 130 + time_on_air_us(12, sim.profile)
    assert seen[3].t_us - seen[0].t_us == exact  # 48.5 + 130 + 84.5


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


# ----- the shared air -----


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
    sim.run_for(ready_us(sim))
    a.radio.send_start(bytes(12), no_ack=True)  # on air from 15 + 130 us, for 85 us
    sim.run_for(50)
    b.radio.send_start(bytes(4), no_ack=True)  # from 50 + 7 + 130 us: while a is on air
    sim.run_for(1000)
    assert {event.src for event in collisions} == {"a", "b"}
    assert [(d.dst, d.cause) for d in drops if d.src == "a"] == [
        ("rx1", "collision"), ("rx2", "collision")]
    assert not rx1.radio.any() and not rx2.radio.any()


def test_back_to_back_packets_do_not_collide():
    sim, ptx, prx = make_pair()
    other = sim.add_node("other")
    other.radio.open_tx_pipe(b"OTHER")
    sim.run_for(ready_us(sim))
    collisions = events_of(sim, {"collision"})
    seen = events_of(sim, {"tx_start", "tx_end"})
    ptx.radio.send_start(bytes(12), no_ack=True)  # 15 us SPI + 130 settling + 85 on air
    sim.run_for(85)
    other.radio.send_start(bytes(12), no_ack=True)  # starts 85 + 15 + 130 us: at ptx's end
    sim.run_for(1000)
    ptx_end = next(e.t_us for e in seen if e.kind == "tx_end" and e.src == "ptx")
    other_start = next(e.t_us for e in seen if e.kind == "tx_start" and e.src == "other")
    assert ptx_end == other_start
    assert collisions == [] and prx.radio.recv() == bytes(12)


def test_carrier_reads_rpd_while_listening():
    sim, ptx, prx = make_pair()
    assert not prx.radio.carrier()
    ptx.radio.open_tx_pipe(b"OTHER")
    ptx.radio.send_start(bytes(32), no_ack=True)
    sim.run_for(1000)
    assert prx.radio.carrier() and not prx.radio.any()
    prx.radio.stop_listening()
    assert not prx.radio.carrier()


# ----- power -----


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


def test_switched_back_on_node_boots_a_fresh_driver_and_listens_after_start_up():
    sim, ptx, prx = make_pair()
    old_radio = prx.radio
    prx.powered = False
    sim.run_for(100)
    prx.powered = True
    assert prx.radio is not old_radio and prx.chip.state == "start-up"
    prx.radio.open_rx_pipe(1, PRX_ADDRESS)  # the firmware's boot configures it again
    prx.radio.start_listening()
    sim.run_for(sim.profile.power_up_us - 200)
    ptx.radio.send_start(b"too early", no_ack=True)
    sim.run_for(ready_us(sim))
    ptx.radio.send_start(b"cmd", no_ack=True)
    sim.run_for(1000)
    assert prx.radio.recv() == b"cmd" and not prx.radio.any()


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
    assert ptx.chip.state == "power-down"
    with pytest.raises(RuntimeError, match="power_up"):
        ptx.radio.send_start(b"x")
    with pytest.raises(RuntimeError, match="power_up"):
        ptx.radio.start_listening()
    ptx.radio.power_up()
    starts = events_of(sim, {"tx_start"})
    t0 = sim.now_us
    ptx.radio.send_start(b"x", no_ack=True)
    sim.run_for(3000)
    assert starts[0].t_us >= t0 + 1500 + 130
    assert prx.radio.recv() == b"x"


# ----- errors and mode changes -----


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
        (lambda r: r.write_ack_payload(6, b"x"), ValueError),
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


def test_channel_change_while_listening_settles_again():
    sim, ptx, prx = make_pair()
    drops = events_of(sim, {"dropped"})
    ptx.radio.send_start(b"x", no_ack=True)  # on air 15 + 130 us from now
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
    assert ptx.chip.state == "standby-I" and ptx.radio.send_done() is None
    sim.run_for(20_000)
    assert len(starts) == 1
    prx.radio.start_listening()
    sim.run_for(500)
    ptx.radio.send_start(b"next")
    sim.run_for(2000)
    assert ptx.radio.send_done() == SEND_OK and prx.radio.recv() == b"next"


def test_states_through_a_send_that_runs_out_of_retransmits():
    sim, ptx, prx = make_pair()
    prx.radio.stop_listening()  # no ACK: the PTX goes through the whole retransmit cycle
    ptx.radio.set_retries(1000, 1)
    rises = []
    ptx.chip.trace = lambda kind, t: rises.append(t) if kind == "ce_rise" else None
    ptx.radio.send_start(bytes(12))
    # from CE's rise: settling, on air +130..+215, ACK wait to +465, ARD to +1215, settling,
    # on air +1345..+1430, ACK wait to +1680: MAX_RT, CE still high (standby-II) until the
    # driver's interrupt, 5 us later, takes it low (standby-I)
    timeline = []
    for offset in (50, 200, 300, 600, 1300, 1400, 1500, 1682, 1900):
        sim.run_until(rises[0] + offset)
        timeline.append(ptx.chip.state)
    assert timeline == ["tx"] * 7 + ["standby-II", "standby-I"]
    assert ptx.radio.send_done() == SEND_FAILED


def test_a_listener_is_in_rx_from_start_listening_and_leaves_it_with_stop_listening():
    sim, ptx, prx = make_pair()
    assert prx.chip.state == "rx"
    prx.radio.stop_listening()
    assert prx.chip.state == "standby-I"
    prx.powered = False
    assert prx.chip.state == "power-down"


# ----- the SPI traffic of each call, against basestation.profiles.CALL_SPI_TRANSFERS -----


class BusSpy:
    """Records what a driver does on a node's wires: the byte count of each CSN-framed
    transaction, and "pin" for each CE write. Installed before the driver is built (it binds
    the pins' and the bus's methods once)."""

    def __init__(self, node):
        self.log = []
        self._frame = None
        csn_value, ce_value = node.csn_pin.value, node.ce_pin.value
        transfer = node.spi.write_readinto

        def csn(level=None):
            if level is not None:
                if level:
                    self.log.append(self._frame)
                    self._frame = None
                else:
                    self._frame = 0
            return csn_value(level)

        def ce(level=None):
            if level is not None:
                self.log.append("pin")
            return ce_value(level)

        def write_readinto(out_buf, in_buf, *args):
            self._frame += len(out_buf)
            return transfer(out_buf, in_buf, *args)

        node.csn_pin.value = csn
        node.ce_pin.value = ce
        node.spi.write_readinto = write_readinto


def spied_pair(profile):
    """make_pair's two nodes, each with a BusSpy under the project's driver."""
    sim = Simulator(profile)
    ptx, prx = sim.add_node("ptx", driver=False), sim.add_node("prx", driver=False)
    for node in (ptx, prx):
        node.spy = BusSpy(node)
        node.radio = node._boot_driver()  # the driver a driver=True node boots, from the profile
    ptx.radio.open_tx_pipe(PRX_ADDRESS)
    prx.radio.open_rx_pipe(1, PRX_ADDRESS)
    prx.radio.start_listening()
    sim.run_for(ready_us(sim))
    return sim, ptx, prx


def expand(profile, call, payload_len):
    sizes = {"command": 1, "reg": 2, "address": 1 + profile.address_width_bytes,
             "payload": 1 + payload_len}
    return [kind if kind == "pin" else sizes[kind] for kind in CALL_SPI_TRANSFERS[call]]


def steady(call, sim, ptx, prx):
    """Bring the pair to where `call` is in its steady state; the node and the call to make (None
    for the interrupt entries, whose traffic comes from running the simulator)."""
    n = 12
    radio = ptx.radio
    if call == "send_start":
        return ptx, lambda: radio.send_start(bytes(n), no_ack=True)
    if call in ("recv", "irq_rx"):
        prx.radio.irq(lambda flags: None)
        radio.send_start(bytes(n), no_ack=True)
        if call == "irq_rx":
            return prx, None
        sim.run_for(1000)
        return prx, prx.radio.recv
    if call == "irq_tx":
        radio.send_start(bytes(n), no_ack=True)
        return ptx, None
    if call == "start_listening":
        prx.radio.stop_listening()
        return prx, prx.radio.start_listening
    if call == "stop_listening":
        return prx, prx.radio.stop_listening
    if call == "power_up":
        radio.power_down()
        return ptx, radio.power_up
    calls = {
        "open_tx_pipe": lambda: radio.open_tx_pipe(PTX_ADDRESS),
        "open_rx_pipe": lambda: radio.open_rx_pipe(1, PTX_ADDRESS),
        "write_ack_payload": lambda: radio.write_ack_payload(1, bytes(n)),
        "set_channel": lambda: radio.set_channel(40),
        "set_retries": lambda: radio.set_retries(500, 5),
        "observe_tx": radio.observe_tx,
        "any": radio.any,
        "send_done": radio.send_done,
        "flush_tx": radio.flush_tx,
        "flush_rx": radio.flush_rx,
        "power_down": radio.power_down,
    }
    return ptx, calls[call]


@pytest.mark.parametrize("profile_name", ["nrf24-2mbps", "mrl-2020"])
@pytest.mark.parametrize("call", sorted(CALL_SPI_TRANSFERS))
def test_each_call_moves_what_the_profiles_table_says(call, profile_name):
    """The transactions and pin writes of one call are its row of CALL_SPI_TRANSFERS, and the MCU
    time the bus charges for them is spi_call_us (plus the MCU's own work around a payload)."""
    sim, ptx, prx = spied_pair(profile_name)
    profile = sim.profile
    node, invoke = steady(call, sim, ptx, prx)
    if invoke is not None:
        sim.run_for(1000)
    start = catch_up(sim, node)
    node.spy.log.clear()
    if invoke is None:
        sim.run_for(1000)  # the interrupt comes and is served
    else:
        invoke()
    assert node.spy.log == expand(profile, call, 12)
    if invoke is not None:
        mcu_us = {"send_start": profile.mcu_tx_us, "recv": profile.mcu_processing_us}.get(call, 0)
        charged = max(node.cursor_us, start) - start
        assert charged == pytest.approx(spi_call_us(profile, call, 12) + mcu_us)


def test_a_send_wanting_an_ack_after_listening_also_enables_pipe_0():
    """Outside the table's steady state: pipe 0 listens for ACKs only while a send wants one,
    so a node that alternates listening and acknowledged sends pays one EN_RXADDR write each way."""
    sim, ptx, prx = spied_pair("nrf24-2mbps")
    prx.radio.open_tx_pipe(PTX_ADDRESS)
    prx.radio.stop_listening()
    prx.spy.log.clear()
    prx.radio.send_start(bytes(12))
    assert prx.spy.log == [2, 13, "pin"]
    assert Wire(sim, prx).reg(EN_RXADDR) & 0x01
