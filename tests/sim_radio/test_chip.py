"""The nRF24L01+ at register level (sim_radio.chip), driven by hand through a bare node's SPI bus
and pins: SPI framing, every command, the register file, FIFOs, CE and IRQ, the state machine and
Enhanced ShockBurst, against the Nordic nRF24L01+ Product Specification v1.0."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from basestation.profiles import get_profile, time_on_air_us
from protocol.radio import MAX_RT, RX_DR, TX_DS
from sim_radio import Simulator
from tests.sim_radio.wire import (
    ACTIVATE,
    CONFIG,
    CRCO,
    DYNPD,
    EN_AA,
    EN_ACK_PAY,
    EN_CRC,
    EN_DPL,
    EN_DYN_ACK,
    EN_RXADDR,
    FEATURE,
    FIFO_STATUS,
    FIFO_TX_FULL,
    FLUSH_RX,
    FLUSH_TX,
    MASK_MAX_RT,
    MASK_RX_DR,
    MASK_TX_DS,
    NOP,
    OBSERVE_TX,
    PRIM_RX,
    PRX_ADDRESS,
    PWR_UP,
    R_RX_PL_WID,
    REUSE_TX_PL,
    RF_1MBPS,
    RF_2MBPS,
    RF_250KBPS,
    RF_CH,
    RF_SETUP,
    RPD,
    RX_ADDR_P0,
    RX_ADDR_P1,
    RX_ADDR_P2,
    RX_EMPTY,
    RX_FULL,
    RX_PW_P0,
    SETUP_AW,
    SETUP_RETR,
    STATUS,
    TX_ADDR,
    TX_EMPTY,
    TX_REUSE,
    W_ACK_PAYLOAD,
    W_REGISTER,
    W_TX_PAYLOAD,
    W_TX_PAYLOAD_NOACK,
    Wire,
    bare_pair,
    events_of,
)

RX_P_NO_EMPTY = 0x0E  # STATUS.RX_P_NO = 7


def bare(sim=None, name="n"):
    sim = sim or Simulator()
    return sim, Wire(sim, sim.add_node(name, driver=False))


def fifo(wire):
    return wire.reg(FIFO_STATUS)


def flagged_ptx():
    """A PTX whose STATUS has RX_DR, TX_DS and MAX_RT set: an ACK with a payload came back, then
    a packet to nobody ran out of retransmits. CE is low; the lost payload is still queued."""
    sim, ptx, prx = bare_pair()
    prx.command(W_ACK_PAYLOAD | 1, b"ack")
    ptx.send(b"cmd")
    sim.run_for(1000)
    ptx.write(TX_ADDR, *b"NOONE")
    ptx.send(b"lost")
    sim.run_for(3000)
    return sim, ptx


# ----- SPI framing -----


@settings(max_examples=60, deadline=None)
@given(command=st.integers(0, 255), extra=st.integers(0, 5))
def test_first_miso_byte_is_status_whatever_the_command(command, extra):
    sim, ptx = flagged_ptx()
    status = ptx.status()
    assert ptx.transaction(command, *([NOP] * extra))[0] == status


def test_miso_floats_high_and_nothing_happens_without_csn():
    sim, wire = bare()
    back = bytearray(2)
    wire.node.spi.write_readinto(bytes((W_REGISTER | RF_CH, 40)), back)
    assert back == b"\xff\xff"
    assert wire.reg(RF_CH) == 2


def test_a_command_takes_effect_when_csn_rises():
    sim, wire = bare()
    node = wire.node
    node.csn_pin.value(0)
    node.spi.write(bytes((0x20 | CONFIG, PWR_UP | EN_CRC)))
    assert node.chip.state == "power-down"
    node.csn_pin.value(1)
    assert node.chip.state == "start-up"


def test_one_transaction_per_csn_frame_the_next_byte_is_a_new_command():
    sim, wire = bare()
    node = wire.node
    node.csn_pin.value(0)
    node.spi.write(bytes((0x20 | RF_CH, 40)))
    node.csn_pin.value(1)
    node.csn_pin.value(0)
    back = bytearray(2)
    node.spi.write_readinto(bytes((RF_CH, NOP)), back)
    node.csn_pin.value(1)
    assert back[1] == 40


# ----- the register file -----

# (register, bytes) at power-on reset, from the datasheet's register map (section 9.1).
RESET_VALUES = {
    CONFIG: b"\x08", EN_AA: b"\x3f", EN_RXADDR: b"\x03", SETUP_AW: b"\x03", SETUP_RETR: b"\x03",
    RF_CH: b"\x02", RF_SETUP: b"\x0e", STATUS: b"\x0e", OBSERVE_TX: b"\x00", RPD: b"\x00",
    RX_ADDR_P0: b"\xe7" * 5, RX_ADDR_P1: b"\xc2" * 5, 0x0C: b"\xc3", 0x0D: b"\xc4", 0x0E: b"\xc5",
    0x0F: b"\xc6", TX_ADDR: b"\xe7" * 5, 0x11: b"\x00", 0x12: b"\x00", 0x13: b"\x00",
    0x14: b"\x00", 0x15: b"\x00", 0x16: b"\x00", FIFO_STATUS: b"\x11", DYNPD: b"\x00",
    FEATURE: b"\x00",
}


@pytest.mark.parametrize(("reg", "value"), sorted(RESET_VALUES.items()))
def test_registers_start_at_their_datasheet_reset_values(reg, value):
    sim, wire = bare()
    assert wire.read(reg, len(value)) == value


def test_the_chip_starts_in_power_down():
    sim, wire = bare()
    sim.run_for(10_000)
    assert wire.node.chip.state == "power-down"


@settings(max_examples=40, deadline=None)
@given(value=st.integers(0, 255))
def test_rf_ch_holds_seven_bits(value):
    sim, wire = bare()
    wire.write(RF_CH, value)
    assert wire.reg(RF_CH) == value & 0x7F


@settings(max_examples=40, deadline=None)
@given(
    reg=st.sampled_from((RX_ADDR_P0, RX_ADDR_P1, TX_ADDR)),
    address=st.binary(min_size=5, max_size=5),
)
def test_five_byte_address_registers_read_back_lsbyte_first(reg, address):
    sim, wire = bare()
    wire.write(reg, *address)
    assert wire.read(reg, 5) == address


@settings(max_examples=60, deadline=None)
@given(flags=st.integers(0, 7).map(lambda bits: bits << 4), written=st.integers(0, 255))
def test_status_flags_clear_by_writing_one_and_nothing_else_changes(flags, written):
    sim, ptx = flagged_ptx()
    ptx.write(STATUS, 0x70 & ~flags)  # keep exactly `flags` set
    before = ptx.status()
    assert before & 0x70 == flags
    ptx.write(STATUS, written)
    after = ptx.status()
    assert after & 0x70 == flags & ~written
    assert after & 0x0F == before & 0x0F  # RX_P_NO and TX_FULL are read-only


def test_activate_is_ignored_and_feature_is_writable_without_it():
    sim, wire = bare()
    wire.write(FEATURE, EN_DPL)
    before = [wire.reg(reg) for reg in range(0x1E)]
    wire.command(ACTIVATE, b"\x73")
    assert [wire.reg(reg) for reg in range(0x1E)] == before
    assert wire.reg(FEATURE) == EN_DPL


def test_nop_reads_status_and_changes_nothing():
    sim, ptx = flagged_ptx()
    before = [ptx.reg(reg) for reg in range(0x1E)]
    assert ptx.command(NOP) == before[STATUS]
    assert [ptx.reg(reg) for reg in range(0x1E)] == before


# ----- FIFOs and their commands -----


def test_tx_fifo_is_three_deep_and_a_fourth_write_is_ignored():
    sim, wire = bare()
    assert fifo(wire) & TX_EMPTY
    for i in range(3):
        assert not wire.command(W_TX_PAYLOAD, b"%d" % i) & 0x01
    assert fifo(wire) & FIFO_TX_FULL and wire.status() & 0x01
    wire.command(W_TX_PAYLOAD, b"4")
    wire.command(FLUSH_TX)
    assert fifo(wire) & TX_EMPTY and not wire.status() & 0x01


def test_w_tx_payload_noack_needs_en_dyn_ack():
    sim, wire = bare()
    wire.command(W_TX_PAYLOAD_NOACK, b"x")
    assert fifo(wire) & TX_EMPTY
    wire.write(FEATURE, EN_DYN_ACK)
    wire.command(W_TX_PAYLOAD_NOACK, b"x")
    assert not fifo(wire) & TX_EMPTY


def test_w_ack_payload_needs_en_ack_pay_and_shares_the_tx_fifo():
    sim, wire = bare()
    wire.command(W_ACK_PAYLOAD | 1, b"a")
    assert fifo(wire) & TX_EMPTY
    wire.write(FEATURE, EN_ACK_PAY)
    wire.command(W_TX_PAYLOAD, b"t1")
    wire.command(W_TX_PAYLOAD, b"t2")
    wire.command(W_ACK_PAYLOAD | 3, b"a")
    assert fifo(wire) & FIFO_TX_FULL
    wire.command(W_ACK_PAYLOAD | 1, b"b")
    wire.command(FLUSH_TX)
    assert fifo(wire) & TX_EMPTY


def test_no_ack_packet_is_not_acknowledged_and_tx_ds_comes_at_its_end():
    sim, ptx, prx = bare_pair()
    seen = events_of(sim, {"tx_start", "tx_end"})
    ptx.send(b"one way", W_TX_PAYLOAD_NOACK)
    sim.run_for(1000)
    assert [event.is_ack for event in seen] == [False, False]
    assert ptx.status() & 0x70 == TX_DS and prx.read_payload() == b"one way"


def test_r_rx_payload_pops_a_payload_only_once_it_is_fully_read():
    sim, ptx, prx = bare_pair()
    ptx.send(b"12345")
    sim.run_for(1000)
    assert prx.transaction(R_RX_PL_WID, NOP)[1] == 5
    assert prx.read_payload(3) == b"123"
    assert not fifo(prx) & RX_EMPTY and prx.status() & RX_P_NO_EMPTY == 1 << 1
    assert prx.read_payload(5) == b"12345"
    assert fifo(prx) & RX_EMPTY and prx.status() & RX_P_NO_EMPTY == RX_P_NO_EMPTY


def test_r_rx_pl_wid_reads_the_oldest_payloads_width_and_flush_rx_empties():
    sim, ptx, prx = bare_pair()
    for payload in (b"ab", b"cdef"):
        ptx.send(payload)
        sim.run_for(1000)
    assert prx.transaction(R_RX_PL_WID, NOP)[1] == 2
    prx.command(FLUSH_RX)
    assert fifo(prx) & RX_EMPTY


def test_rx_fifo_full_shows_in_fifo_status():
    sim, ptx, prx = bare_pair()
    for i in range(3):
        ptx.send(b"%d" % i)
        sim.run_for(1000)
    assert fifo(prx) & RX_FULL
    assert [prx.read_payload() for _ in range(3)] == [b"0", b"1", b"2"]
    assert fifo(prx) & (RX_FULL | RX_EMPTY) == RX_EMPTY


def test_reuse_tx_pl_keeps_the_payload_and_sends_it_again_on_each_ce_pulse():
    sim, ptx, prx = bare_pair()
    seen = events_of(sim, {"tx_start", "dropped"})
    ptx.command(W_TX_PAYLOAD, b"again")
    ptx.command(REUSE_TX_PL)
    for _ in range(2):
        ptx.pulse_ce(15)
        sim.run_for(1000)
        assert ptx.status() & TX_DS
        assert fifo(ptx) & (TX_REUSE | TX_EMPTY) == TX_REUSE  # sent, acknowledged, still queued
        ptx.write(STATUS, TX_DS)
    data = [e for e in seen if e.kind == "tx_start" and not e.is_ack]
    assert len(data) == 2
    # the same PID and CRC: the PRX acknowledges the copy and discards it
    assert [e.cause for e in seen if e.kind == "dropped"] == ["duplicate"]
    assert prx.read_payload() == b"again" and fifo(prx) & RX_EMPTY
    ptx.command(W_TX_PAYLOAD, b"new")  # a new payload ends the reuse
    assert not fifo(ptx) & TX_REUSE


# ----- OBSERVE_TX -----


def test_plos_cnt_counts_lost_packets_saturates_at_15_and_rf_ch_resets_it():
    sim, ptx, prx = bare_pair()
    prx.ce(0)
    ptx.write(SETUP_RETR, 0x02)  # ARD 250 us, ARC 2
    for count in range(1, 18):
        ptx.command(FLUSH_TX)
        ptx.write(STATUS, MAX_RT)
        ptx.send(b"lost")
        sim.run_for(3000)
        assert ptx.reg(OBSERVE_TX) == (min(count, 15) << 4) | 2
    ptx.write(RF_CH, 2)
    assert ptx.reg(OBSERVE_TX) == 2


def test_arc_cnt_is_the_retransmits_of_the_last_packet():
    sim, ptx, prx = bare_pair()
    lost = []
    sim.set_manipulator(lambda p: (lost.append(p), [])[1] if len(lost) < 2 and not p.is_ack else None)
    ptx.send(b"cmd")
    sim.run_for(5000)
    assert ptx.status() & TX_DS and ptx.reg(OBSERVE_TX) == 0x02
    ptx.write(STATUS, TX_DS)
    ptx.send(b"cmd2")
    sim.run_for(5000)
    assert ptx.reg(OBSERVE_TX) == 0x00


# ----- RPD -----


def listening_with_a_stranger():
    """A PRX on channel 2 and another node that sends to an address nobody has."""
    sim, ptx, prx = bare_pair()
    stranger = Wire(sim, sim.add_node("stranger", driver=False))
    stranger.as_ptx(b"OTHER")
    return sim, prx, stranger


def test_rpd_is_set_by_another_transmitter_on_the_channel_while_listening():
    sim, prx, stranger = listening_with_a_stranger()
    sim.run_for(1000)
    assert prx.reg(RPD) == 0
    stranger.send(bytes(32), W_TX_PAYLOAD_NOACK)
    sim.run_for(1000)
    assert prx.reg(RPD) == 1 and fifo(prx) & RX_EMPTY


def test_rpd_ignores_other_channels_and_clears_when_rx_is_left():
    sim, prx, stranger = listening_with_a_stranger()
    stranger.write(RF_CH, 40)
    stranger.send(bytes(32), W_TX_PAYLOAD_NOACK)
    sim.run_for(1000)
    assert prx.reg(RPD) == 0
    stranger.write(RF_CH, 2)
    stranger.send(bytes(32), W_TX_PAYLOAD_NOACK)
    sim.run_for(1000)
    assert prx.reg(RPD) == 1
    prx.ce(0)
    assert prx.reg(RPD) == 0
    prx.ce(1)
    sim.run_for(1000)
    assert prx.reg(RPD) == 0  # a new RX period: nothing heard yet


# ----- pipes and addresses -----


def test_a_disabled_pipe_hears_nothing():
    sim, ptx, prx = bare_pair()
    drops = events_of(sim, {"dropped"})
    prx.write(EN_RXADDR, 0x01)  # pipe 1 off
    ptx.send(b"x", W_TX_PAYLOAD_NOACK)
    sim.run_for(1000)
    assert fifo(prx) & RX_EMPTY and [d.cause for d in drops] == ["address"]


def test_pipes_2_to_5_set_their_low_byte_and_share_pipe_1s_upper_bytes():
    sim, ptx, prx = bare_pair()
    prx.write(RX_ADDR_P2, 0x42)
    prx.write(EN_RXADDR, 0x07)
    assert prx.read(RX_ADDR_P2, 2) == b"\x42\x00"
    ptx.write(TX_ADDR, 0x42, *PRX_ADDRESS[1:])
    ptx.write(RX_ADDR_P0, 0x42, *PRX_ADDRESS[1:])
    ptx.send(b"to pipe 2")
    sim.run_for(1000)
    assert prx.status() & RX_P_NO_EMPTY == 2 << 1
    assert ptx.status() & TX_DS and prx.read_payload() == b"to pipe 2"


def test_en_aa_per_pipe_a_pipe_without_it_takes_the_packet_but_sends_no_ack():
    sim, ptx, prx = bare_pair()
    seen = events_of(sim, {"tx_start"})
    prx.write(EN_AA, 0x3F & ~0x02)
    ptx.write(SETUP_RETR, 0x01)
    ptx.send(b"cmd")
    sim.run_for(3000)
    assert not any(e.is_ack for e in seen) and len(seen) == 2
    assert ptx.status() & 0x70 == MAX_RT and ptx.reg(OBSERVE_TX) == 0x11
    assert prx.read_payload() == b"cmd" and fifo(prx) & RX_EMPTY


def static_pair(width):
    """A PTX without dynamic payloads and a PRX whose pipe 1 is static, RX_PW_P1 = `width`."""
    sim = Simulator()
    ptx, prx = Wire(sim, sim.add_node("ptx", driver=False)), Wire(sim, sim.add_node("prx", driver=False))
    ptx.write(TX_ADDR, *PRX_ADDRESS)
    ptx.write(RX_ADDR_P0, *PRX_ADDRESS)
    ptx.power_up()
    prx.write(RX_ADDR_P1, *PRX_ADDRESS)
    prx.write(RX_PW_P0 + 1, width)
    prx.power_up(EN_CRC | CRCO | PRIM_RX)
    prx.ce(1)
    sim.run_for(200)
    return sim, ptx, prx


def test_rx_pw_a_static_pipe_takes_packets_of_its_width_only():
    sim, ptx, prx = static_pair(4)
    drops = events_of(sim, {"dropped"})
    ptx.send(b"four")
    sim.run_for(1000)
    assert ptx.status() & TX_DS and prx.read_payload(4) == b"four"
    ptx.write(STATUS, TX_DS)
    ptx.write(SETUP_RETR, 0x00)
    ptx.send(b"five!")
    sim.run_for(1000)
    assert ptx.status() & MAX_RT and fifo(prx) & RX_EMPTY
    assert [d.cause for d in drops] == ["format"]


def test_dynpd_per_pipe_a_dynamic_packet_is_not_taken_by_a_static_pipe():
    sim, ptx, prx = static_pair(4)
    drops = events_of(sim, {"dropped"})
    ptx.dynamic()
    ptx.write(SETUP_RETR, 0x00)
    ptx.send(b"four")
    sim.run_for(1000)
    assert fifo(prx) & RX_EMPTY and [d.cause for d in drops] == ["format"]
    prx.dynamic()
    ptx.write(STATUS, MAX_RT)
    ptx.command(FLUSH_TX)
    ptx.send(b"four")
    sim.run_for(1000)
    assert prx.read_payload() == b"four"


def test_three_byte_addresses_with_setup_aw():
    sim = Simulator()
    ptx, prx = Wire(sim, sim.add_node("ptx", driver=False)), Wire(sim, sim.add_node("prx", driver=False))
    for wire in (ptx, prx):
        wire.write(SETUP_AW, 0x01)
    ptx.write(TX_ADDR, *b"abc")
    ptx.write(RX_ADDR_P0, *b"abc")
    ptx.as_ptx(b"abcde")  # only the first three bytes count
    prx.as_prx(b"abcXY")
    ptx.send(b"short address")
    sim.run_for(1000)
    assert ptx.status() & TX_DS and prx.read_payload() == b"short address"


def test_any_en_aa_bit_forces_the_crc_on():
    sim = Simulator()
    ptx, prx = Wire(sim, sim.add_node("ptx", driver=False)), Wire(sim, sim.add_node("prx", driver=False))
    seen = events_of(sim, {"tx_start", "tx_end"})
    ptx.as_ptx(config=0)  # EN_CRC clear, EN_AA at its reset value: a 1-byte CRC all the same
    prx.as_prx(config=EN_CRC)
    ptx.send(bytes(12))
    sim.run_for(1000)
    assert ptx.status() & TX_DS and prx.read_payload() == bytes(12)
    one_byte_crc = get_profile("nrf24-2mbps").replace(crc_bytes=1)
    assert seen[1].t_us - seen[0].t_us == round(time_on_air_us(12, one_byte_crc) + 0.5)


def test_without_en_aa_a_clear_en_crc_sends_no_crc():
    sim = Simulator()
    ptx, prx = Wire(sim, sim.add_node("ptx", driver=False)), Wire(sim, sim.add_node("prx", driver=False))
    drops = events_of(sim, {"dropped"})
    ptx.write(EN_AA, 0)
    ptx.as_ptx(config=0)
    prx.as_prx(config=EN_CRC)
    ptx.send(b"no crc", W_TX_PAYLOAD_NOACK)
    sim.run_for(1000)
    assert fifo(prx) & RX_EMPTY and [d.cause for d in drops] == ["format"]


@pytest.mark.parametrize(
    ("setting", "ptx_value", "prx_value"),
    [
        (RF_SETUP, RF_2MBPS, RF_1MBPS),
        (RF_SETUP, RF_1MBPS, RF_250KBPS),
        (RF_SETUP, RF_250KBPS, RF_2MBPS),
        (CONFIG, EN_CRC | CRCO, EN_CRC),
        (SETUP_AW, 0x03, 0x02),
    ],
)
def test_nodes_with_differing_settings_do_not_hear_each_other(setting, ptx_value, prx_value):
    sim = Simulator()
    ptx, prx = Wire(sim, sim.add_node("ptx", driver=False)), Wire(sim, sim.add_node("prx", driver=False))
    seen = events_of(sim, {"delivered", "ack"})
    config = {"ptx": EN_CRC | CRCO, "prx": EN_CRC | CRCO}
    for wire, value in ((ptx, ptx_value), (prx, prx_value)):
        if setting == CONFIG:
            config[wire.node.name] = value
        else:
            wire.write(setting, value)
    ptx.as_ptx(PRX_ADDRESS, config["ptx"])
    prx.as_prx(PRX_ADDRESS, config["prx"])
    ptx.send(b"hello?")
    sim.run_for(5000)
    assert seen == [] and fifo(prx) & RX_EMPTY and ptx.status() & MAX_RT
    assert prx.reg(RPD) == 1  # noise on the channel all the same


# ----- CE -----


@settings(max_examples=30, deadline=None)
@given(width_us=st.integers(1, 30))
def test_a_ce_pulse_under_10_us_starts_no_transmission(width_us):
    sim, ptx, prx = bare_pair()
    starts = events_of(sim, {"tx_start"})
    rises = []
    ptx.node.chip.trace = lambda kind, t: rises.append(t) if kind == "ce_rise" else None
    ptx.command(W_TX_PAYLOAD_NOACK, b"x")
    ptx.pulse_ce(width_us)
    sim.run_for(1000)
    if width_us < 10:
        assert starts == [] and not fifo(ptx) & TX_EMPTY
        assert ptx.node.chip.state == "standby-I"
    else:
        assert [e.t_us for e in starts] == [rises[0] + 130]
        assert prx.read_payload() == b"x"


def test_ce_held_high_goes_to_standby_ii_and_a_new_payload_starts_at_once():
    sim, ptx, prx = bare_pair()
    starts = events_of(sim, {"tx_start"})
    ptx.command(W_TX_PAYLOAD_NOACK, b"first")
    ptx.ce(1)
    sim.run_for(1000)
    assert ptx.node.chip.state == "standby-II"
    ptx.command(W_TX_PAYLOAD_NOACK, b"second")
    written = ptx.now()
    sim.run_for(1000)
    assert starts[-1].t_us == written + 130
    assert [prx.read_payload(), prx.read_payload()] == [b"first", b"second"]
    ptx.ce(0)
    assert ptx.node.chip.state == "standby-I"


def test_ce_held_high_streams_the_tx_fifo_each_packet_settling_first():
    sim, ptx, prx = bare_pair()
    seen = events_of(sim, {"tx_start", "tx_end"})
    for i in range(3):
        ptx.command(W_TX_PAYLOAD_NOACK, bytes(12) + b"%d" % i)
    ptx.ce(1)
    sim.run_for(2000)
    data = [e for e in seen if e.src == "ptx"]
    ends, starts = [e.t_us for e in data[1::2]], [e.t_us for e in data[0::2]]
    assert [b - a for a, b in zip(ends, starts[1:], strict=False)] == [130, 130]
    assert [prx.read_payload()[-1:] for _ in range(3)] == [b"0", b"1", b"2"]
    assert fifo(ptx) & TX_EMPTY and ptx.node.chip.state == "standby-II"


# ----- IRQ -----


@settings(max_examples=40, deadline=None)
@given(flags=st.integers(0, 7).map(lambda b: b << 4), masks=st.integers(0, 7).map(lambda b: b << 4))
def test_irq_is_active_low_and_the_or_of_the_unmasked_flags(flags, masks):
    sim, ptx = flagged_ptx()
    ptx.write(STATUS, 0x70 & ~flags)
    ptx.write(CONFIG, EN_CRC | CRCO | PWR_UP | masks)
    assert ptx.node.irq_pin.value() == (0 if flags & ~masks else 1)


def test_irq_falls_with_the_flag_and_rises_when_it_is_cleared():
    sim, ptx, prx = bare_pair()
    calls = []
    prx.node.irq_pin.irq(lambda pin: calls.append((sim.now_us, pin.value())))
    falls = []
    prx.node.chip.trace = lambda kind, t: falls.append(t) if kind == "irq" else None
    ends = events_of(sim, {"tx_end"})
    assert prx.node.irq_pin.value() == 1
    ptx.send(b"x", W_TX_PAYLOAD_NOACK)
    sim.run_for(1000)
    latency = sim.profile.irq_latency_us
    assert falls == [ends[0].t_us] and calls == [(ends[0].t_us + latency, 0)]
    prx.write(STATUS, RX_DR)
    assert prx.node.irq_pin.value() == 1


@pytest.mark.parametrize(
    ("mask", "flag"), [(MASK_RX_DR, RX_DR), (MASK_TX_DS, TX_DS), (MASK_MAX_RT, MAX_RT)]
)
def test_a_masked_flag_is_set_but_does_not_pull_irq(mask, flag):
    sim, ptx, prx = bare_pair()
    for wire in (ptx, prx):
        wire.write(CONFIG, wire.reg(CONFIG) | mask)
    if flag == MAX_RT:
        prx.ce(0)
    ptx.send(b"x")
    sim.run_for(3000)
    wire = prx if flag == RX_DR else ptx
    assert wire.status() & flag and wire.node.irq_pin.value() == 1


# ----- states -----


@pytest.mark.parametrize("power_up_us", [1500, 150])
def test_start_up_takes_tpd2stby_after_pwr_up(power_up_us):
    sim = Simulator(get_profile("nrf24-2mbps").replace(power_up_us=power_up_us))
    sim, wire = bare(sim)
    wire.write(CONFIG, EN_CRC | PWR_UP)
    written = wire.now()
    chip = wire.node.chip
    assert chip.state == "start-up"
    sim.run_until(written + power_up_us - 1)
    assert chip.state == "start-up"
    sim.run_until(written + power_up_us)
    assert chip.state == "standby-I"


def test_listening_asked_for_during_start_up_begins_when_the_chip_is_ready():
    sim = Simulator()
    ptx, prx = Wire(sim, sim.add_node("ptx", driver=False)), Wire(sim, sim.add_node("prx", driver=False))
    ptx.as_ptx()
    prx.dynamic()
    prx.write(RX_ADDR_P1, *PRX_ADDRESS)
    prx.write(CONFIG, EN_CRC | CRCO | PWR_UP | PRIM_RX)
    ready = prx.now() + 1500
    prx.ce(1)
    assert prx.node.chip.state == "start-up"
    delivered = events_of(sim, {"delivered"})
    sim.run_until(ready - 100)  # on air 130 us after the PTX's CE: while the PRX settles
    ptx.send(b"early", W_TX_PAYLOAD_NOACK)
    sim.run_until(ready + 130)
    assert prx.node.chip.state == "rx" and delivered == []
    ptx.send(b"in time", W_TX_PAYLOAD_NOACK)
    sim.run_for(1000)
    assert prx.read_payload() == b"in time"


def test_states_through_an_acknowledged_send():
    sim, ptx, prx = bare_pair()
    chip = ptx.node.chip
    assert chip.state == "standby-I" and prx.node.chip.state == "rx"
    ptx.command(W_TX_PAYLOAD, bytes(12))
    ptx.ce(1)
    t0 = ptx.now()
    timeline = []
    for offset in (50, 150, 260, 360, 400):  # settling, on air, turnaround, ACK on air, done
        sim.run_until(t0 + offset)
        timeline.append(chip.state)
    assert timeline == ["tx", "tx", "tx", "tx", "standby-II"]
    ptx.ce(0)
    assert chip.state == "standby-I"
    ptx.write(CONFIG, EN_CRC | CRCO)
    assert chip.state == "power-down"


def test_power_down_keeps_the_registers_and_ignores_ce():
    sim, ptx, prx = bare_pair()
    starts = events_of(sim, {"tx_start"})
    ptx.write(RF_CH, 40)
    ptx.write(CONFIG, EN_CRC | CRCO)
    ptx.command(W_TX_PAYLOAD, b"x")
    ptx.ce(1)
    sim.run_for(3000)
    assert starts == [] and ptx.node.chip.state == "power-down"
    assert ptx.reg(RF_CH) == 40 and ptx.read(TX_ADDR, 5) == PRX_ADDRESS
    assert not fifo(ptx) & TX_EMPTY


def test_switching_the_supply_off_and_on_is_a_power_on_reset():
    sim, ptx, prx = bare_pair()
    ptx.write(RF_CH, 40)
    ptx.command(W_TX_PAYLOAD, b"x")
    ptx.node.powered = False
    assert ptx.node.irq_pin.value() == 0 and ptx.node.chip.state == "power-down"
    ptx.node.powered = True
    assert [ptx.read(reg, len(v)) for reg, v in sorted(RESET_VALUES.items())] == [
        v for _, v in sorted(RESET_VALUES.items())]


# ----- Enhanced ShockBurst -----


def test_max_rt_keeps_the_payload_and_blocks_until_it_is_cleared():
    sim, ptx, prx = bare_pair()
    prx.ce(0)
    starts = events_of(sim, {"tx_start"})
    ptx.write(SETUP_RETR, 0x01)  # ARD 250 us, ARC 1
    ptx.command(W_TX_PAYLOAD, b"held")
    ptx.ce(1)  # and held high
    sim.run_for(3000)
    assert ptx.status() & MAX_RT and len(starts) == 2 and not fifo(ptx) & TX_EMPTY
    ptx.command(W_TX_PAYLOAD, b"next")
    sim.run_for(3000)
    assert len(starts) == 2  # blocked
    prx.ce(1)
    sim.run_for(200)
    ptx.write(STATUS, MAX_RT)
    sim.run_for(3000)
    assert [prx.read_payload(), prx.read_payload()] == [b"held", b"next"]
    assert fifo(ptx) & TX_EMPTY and ptx.status() & TX_DS


def test_prx_acknowledges_a_duplicate_again_and_drops_it():
    sim, ptx, prx = bare_pair()
    seen = events_of(sim, {"tx_start", "dropped"})
    lost = []
    sim.set_manipulator(lambda p: (lost.append(p), [])[1] if p.is_ack and not lost else None)
    ptx.send(b"cmd")
    sim.run_for(3000)
    assert [(e.kind, e.is_ack) for e in seen if e.kind == "tx_start"] == [
        ("tx_start", False), ("tx_start", True)] * 2
    assert [e.cause for e in seen if e.kind == "dropped"] == ["fault", "duplicate"]
    assert ptx.status() & TX_DS and ptx.reg(OBSERVE_TX) == 0x01
    assert prx.read_payload() == b"cmd" and fifo(prx) & RX_EMPTY


def test_a_full_rx_fifo_means_no_ack():
    sim, ptx, prx = bare_pair()
    for i in range(3):
        ptx.send(b"%d" % i)
        sim.run_for(1000)
        ptx.write(STATUS, TX_DS)
    seen = events_of(sim, {"tx_start", "dropped"})
    ptx.write(SETUP_RETR, 0x01)
    ptx.send(b"3")
    sim.run_for(3000)
    assert not any(e.is_ack for e in seen if e.kind == "tx_start")
    assert {e.cause for e in seen if e.kind == "dropped"} == {"rx_fifo_full"}
    assert ptx.status() & MAX_RT
    assert [prx.read_payload() for _ in range(3)] == [b"0", b"1", b"2"]


def test_ack_payloads_go_out_per_pipe():
    sim, ptx, prx = bare_pair()
    prx.write(RX_ADDR_P2, 0x42)
    prx.write(EN_RXADDR, 0x07)
    prx.command(W_ACK_PAYLOAD | 1, b"for pipe 1")
    prx.command(W_ACK_PAYLOAD | 2, b"for pipe 2")
    for address in (bytes((0x42,)) + PRX_ADDRESS[1:], PRX_ADDRESS):
        ptx.write(TX_ADDR, *address)
        ptx.write(RX_ADDR_P0, *address)
        ptx.send(b"cmd")
        sim.run_for(1000)
        assert ptx.status() & (TX_DS | RX_DR) == TX_DS | RX_DR and ptx.status() >> 1 & 7 == 0
        ptx.write(STATUS, 0x70)
    assert [ptx.read_payload(), ptx.read_payload()] == [b"for pipe 2", b"for pipe 1"]
    assert fifo(prx) & TX_EMPTY


@pytest.mark.parametrize(("setup", "rate", "ack_wait_us"), [(RF_2MBPS, 2_000_000, 250),
                                                          (RF_1MBPS, 1_000_000, 250),
                                                          (RF_250KBPS, 250_000, 500)])
def test_an_unanswered_ptx_waits_250_us_for_an_ack_500_at_250_kbps(setup, rate, ack_wait_us):
    """With ARD at 250 us the ACK wait decides: the next attempt settles from the wait's end,
    and MAX_RT comes at the last attempt's end + the wait."""
    sim = Simulator(get_profile("nrf24-2mbps").replace(data_rate_bps=rate))
    ptx = Wire(sim, sim.add_node("ptx", driver=False))
    seen = events_of(sim, {"tx_start", "tx_end"})
    falls = []
    ptx.node.chip.trace = lambda kind, t: falls.append(t) if kind == "irq" else None
    ptx.write(RF_SETUP, setup)
    ptx.as_ptx()
    ptx.write(SETUP_RETR, 0x01)
    ptx.send(bytes(12))
    sim.run_for(10_000)
    (start1, end1, start2, end2) = (e.t_us for e in seen)
    assert start2 - end1 == ack_wait_us + 130
    assert falls == [end2 + ack_wait_us] and ptx.status() & MAX_RT


def test_the_sender_waits_for_the_ack_on_pipe_0():
    sim, ptx, prx = bare_pair()
    ptx.write(RX_ADDR_P0, *b"WRONG")
    ptx.write(SETUP_RETR, 0x00)
    ptx.send(b"cmd")
    sim.run_for(2000)
    assert ptx.status() & 0x70 == MAX_RT and prx.read_payload() == b"cmd"


@settings(max_examples=60, deadline=None)
@given(
    arc=st.integers(0, 15),
    ard_steps=st.integers(1, 16),
    lost_attempts=st.integers(0, 16),
    lose_acks=st.booleans(),
)
def test_retransmit_accounting(arc, ard_steps, lost_attempts, lose_acks):
    """However many attempts are lost: ARC_CNT, PLOS_CNT, the attempts on air and their spacing
    (the packet, ARD, settling), the flag raised and one delivery at most."""
    sim, ptx, prx = bare_pair()
    starts = events_of(sim, {"tx_start"})
    hits = []

    def lose_first_attempts(packet):
        if packet.is_ack == lose_acks and len(hits) < lost_attempts:
            hits.append(packet)
            return []
        return None

    sim.set_manipulator(lose_first_attempts)
    ptx.write(SETUP_RETR, ((ard_steps - 1) << 4) | arc)
    ptx.send(bytes(12))
    sim.run_for(16 * (4000 + 400))
    data_starts = [e.t_us for e in starts if not e.is_ack]
    gaps = {b - a for a, b in zip(data_starts, data_starts[1:], strict=False)}
    assert gaps <= {85 + 250 * ard_steps + 130}
    if lost_attempts <= arc:
        assert ptx.status() & 0x70 == TX_DS
        assert ptx.reg(OBSERVE_TX) == lost_attempts
        assert len(data_starts) == lost_attempts + 1 and fifo(ptx) & TX_EMPTY
    else:
        assert ptx.status() & 0x70 == MAX_RT
        assert ptx.reg(OBSERVE_TX) == 0x10 | arc
        assert len(data_starts) == arc + 1 and not fifo(ptx) & TX_EMPTY
    delivered = 0
    while not fifo(prx) & RX_EMPTY:
        prx.read_payload()
        delivered += 1
    assert delivered == (1 if lose_acks and lost_attempts > 0 else int(lost_attempts <= arc))


# ----- the timing model -----


@settings(max_examples=40, deadline=None)
@given(
    rate=st.sampled_from((250_000, 1_000_000, 2_000_000)),
    payload_len=st.integers(1, 32),
    ack_len=st.integers(0, 32),
)
def test_ce_rise_to_tx_ds_is_settling_air_turnaround_and_ack_air_exactly(rate, payload_len, ack_len):
    """The must-show of issue 11: one acknowledged exchange, from the PTX's CE rising to its IRQ
    falling on TX_DS, is the timing model's sum, to the microsecond."""
    profile = get_profile("nrf24-2mbps").replace(data_rate_bps=rate)
    sim = Simulator(profile)
    ptx, prx = Wire(sim, sim.add_node("ptx", driver=False)), Wire(sim, sim.add_node("prx", driver=False))
    setup = {250_000: RF_250KBPS, 1_000_000: RF_1MBPS, 2_000_000: RF_2MBPS}[rate]
    for wire in (ptx, prx):
        wire.write(RF_SETUP, setup)
    ptx.as_ptx()
    prx.as_prx()
    if ack_len:
        prx.command(W_ACK_PAYLOAD | 1, bytes(ack_len))
    trace = []
    ptx.node.chip.trace = lambda kind, t: trace.append((kind, t))
    ptx.command(W_TX_PAYLOAD, bytes(payload_len))
    ptx.ce(1)
    sim.run_for(10_000)
    assert [kind for kind, _ in trace] == ["ce_rise", "irq"] and ptx.status() & TX_DS
    rise, fall = trace[0][1], trace[1][1]
    expected_us = (
        profile.settling_us + time_on_air_us(payload_len, profile)
        + profile.settling_us + time_on_air_us(ack_len, profile)
    )
    assert fall - rise == expected_us
