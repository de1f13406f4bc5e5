"""A driver we did not write: circuitpython-nrf24l01's RF24 (unmodified, blocking, polling
STATUS, on Blinka's busio/digitalio shapes) against the register-level chip, with another
RF24 and with the project's own IRQ-driven driver (drivers/nrf24l01.py) on callback nodes."""

import struct

import adafruit_bus_device.spi_device
import circuitpython_nrf24l01.rf24
import pytest
from circuitpython_nrf24l01.rf24 import RF24

from basestation.profiles import get_profile
from protocol.radio import MAX_RT, RX_DR, SEND_OK, TX_DS
from sim_radio import Simulator
from sim_radio.host import CLOCK, Hosts

MODULES = (circuitpython_nrf24l01.rf24, adafruit_bus_device.spi_device)
PACKETS = 1000  # the must-show count, each way
ADDRESS = b"1Node"
SECOND_ADDRESS = b"2Node"  # pipe 2: shares pipe 1's upper bytes
START_US = 5000  # senders begin once every receiver listens (power-up 1.5 ms + settling)
STEP_US = 1_000_000  # generous simulated deadlines for the programs


def command(i, pipe=1):
    """The i-th command of the sender that sends to pipe `pipe` of the receiver."""
    return b"cmd" + bytes((pipe,)) + struct.pack("<I", i)


def reply(i, pipe=1):
    return b"ack" + bytes((pipe,)) + struct.pack("<I", i)


def make_rf24(node):
    return RF24(node.spi, node.digital_io("csn"), node.digital_io("ce"))


def read_defaults():
    """RF24's own configuration after its constructor, read back through the chip."""
    sim = Simulator()
    node = sim.add_node("probe", driver=False)

    def probe():
        nrf = make_rf24(node)
        return {
            "data_rate_bps": nrf.data_rate * 1_000_000 if nrf.data_rate < 250 else 250_000,
            "channel": nrf.channel,
            "ard_us": nrf.ard,
            "arc": nrf.arc,
            "address_width": nrf.address_length,
            "crc_bytes": nrf.crc,
            "dynamic_payloads": nrf.dynamic_payloads,
            "auto_ack": nrf.auto_ack,
        }

    with Hosts(sim, modules=MODULES) as hosts:
        return hosts.start(node, probe).join()


DEFAULTS = read_defaults()
PROFILE = get_profile("nrf24-2mbps").replace(
    name="rf24-defaults",
    data_rate_bps=DEFAULTS["data_rate_bps"],
    address_width_bytes=DEFAULTS["address_width"],
    crc_bytes=DEFAULTS["crc_bytes"],
    ard_us=DEFAULTS["ard_us"],
    arc=DEFAULTS["arc"],
)


# ----- the programs (each runs in its own thread, on its node's clock) -----


def rf24_sender(node, count, ack_payloads=True, pipe=1, address=ADDRESS, slot=None):
    """RF24.send() `count` commands to `address`, back to back, or each at its own time when
    `slot` = (offset_us, period_us); per send its result and the IRQ flags it saw after
    (irq_dr, irq_ds, irq_df)."""
    nrf = make_rf24(node)
    nrf.ack = ack_payloads
    nrf.open_tx_pipe(address)
    nrf.listen = False
    sent = []
    for i in range(count):
        at_us = START_US if slot is None else START_US + slot[0] + i * slot[1]
        CLOCK.sleep(max(0, at_us - CLOCK.ticks_us()) / 1e6)
        result = nrf.send(command(i, pipe))
        sent.append((bytes(result) if isinstance(result, bytearray) else result,
                     nrf.irq_dr, nrf.irq_ds, nrf.irq_df))
    return sent


def rf24_receiver(node, count, ack_payloads=True):
    """RF24 listening on pipe 1, loading the next ACK payload after each packet; what it read
    and the RX_DR flag `available()` saw with it."""
    nrf = make_rf24(node)
    nrf.ack = ack_payloads
    nrf.open_rx_pipe(1, ADDRESS)
    nrf.listen = True
    if ack_payloads:
        nrf.load_ack(reply(0), 1)
    received = []
    while len(received) < count:
        if nrf.available():
            flagged = nrf.irq_dr
            received.append((bytes(nrf.read()), flagged))
            if ack_payloads:
                nrf.load_ack(reply(len(received)), 1)
    return received


# ----- the project's driver, callback-driven -----


class OurReceiver:
    """drivers/nrf24l01.py as a PRX: on each RX_DR interrupt it reads the packets and queues
    the next ACK payload for the pipe of the sender (named in the command)."""

    def __init__(self, node, pipes=((1, ADDRESS),), ack_payloads=True):
        self.radio = radio = node.radio
        self.received = []
        self.counts = {}
        self.ack_payloads = ack_payloads
        radio.set_channel(DEFAULTS["channel"])
        for pipe, address in pipes:
            radio.open_rx_pipe(pipe, address)
            self.counts[pipe] = 0
            if ack_payloads:
                radio.write_ack_payload(pipe, reply(0, pipe))
        radio.irq(self._on_irq)
        radio.start_listening()

    def _on_irq(self, flags):
        radio = self.radio
        buf = bytearray(32)
        while radio.any():
            n = radio.recv_into(buf)
            pipe = buf[3]
            self.received.append((pipe, bytes(buf[:n])))
            self.counts[pipe] += 1
            if self.ack_payloads:
                radio.write_ack_payload(pipe, reply(self.counts[pipe], pipe))


class OurSender:
    """drivers/nrf24l01.py as a PTX: sends the next command when the last one ended."""

    def __init__(self, sim, node, count):
        self.radio = radio = node.radio
        self.count = count
        self.results = []
        self.acks = []
        radio.set_channel(DEFAULTS["channel"])
        radio.open_tx_pipe(ADDRESS)
        radio.irq(self._on_irq)
        sim.schedule_at(START_US, self._send_next)

    def _send_next(self):
        self.radio.send_start(command(len(self.results)))

    def _on_irq(self, flags):
        if not flags & (TX_DS | MAX_RT):
            return
        radio = self.radio
        self.results.append(radio.send_done())
        while radio.any():
            self.acks.append(radio.recv())
        if len(self.results) < self.count:
            self._send_next()


# ----- helpers -----


def simulator(loss="none"):
    return Simulator(PROFILE, loss=loss)


def bare(sim, name):
    return sim.add_node(name, driver=False)


class Air:
    """The simulator's events, for retry spacing and delivery counts."""

    def __init__(self, sim):
        self.events = []
        sim.subscribe(self.events.append)

    def count(self, kind, cause=None):
        return sum(1 for e in self.events if e.kind == kind and (cause is None or e.cause == cause))

    def retry_gaps_us(self, sender):
        """For every retransmission by `sender`: its start minus the end of the attempt before."""
        gaps = []
        last_end = None
        retrying = False
        for e in self.events:
            if e.src != sender or e.is_ack:
                continue
            if e.kind == "retransmit":
                retrying = True
            elif e.kind == "tx_end":
                last_end = e.t_us
            elif e.kind == "tx_start" and retrying:
                gaps.append(e.t_us - last_end)
                retrying = False
        return gaps


# ----- RF24's configuration -----


def test_rf24_configures_the_chip_as_its_documentation_says():
    assert DEFAULTS == {
        "data_rate_bps": 1_000_000, "channel": 76, "ard_us": 1500, "arc": 15,
        "address_width": 5, "crc_bytes": 2, "dynamic_payloads": 0x3F, "auto_ack": 0x3F,
    }


# ----- RF24 with RF24 -----


def test_rf24_sends_to_rf24():
    sim = simulator()
    with Hosts(sim, modules=MODULES) as hosts:
        receiver = hosts.start(bare(sim, "rx"), rf24_receiver, sim.node("rx"), 20, False)
        sender = hosts.start(bare(sim, "tx"), rf24_sender, sim.node("tx"), 20, False)
        sent = sender.join(STEP_US)
        received = receiver.join(STEP_US)
    assert [result for result, *_ in sent] == [True] * 20
    assert [payload for payload, _ in received] == [command(i) for i in range(20)]


def test_rf24_exchanges_ack_payloads_with_rf24():
    sim = simulator()
    with Hosts(sim, modules=MODULES) as hosts:
        receiver = hosts.start(bare(sim, "rx"), rf24_receiver, sim.node("rx"), 20)
        sender = hosts.start(bare(sim, "tx"), rf24_sender, sim.node("tx"), 20)
        sent = sender.join(STEP_US)
        received = receiver.join(STEP_US)
    assert [result for result, *_ in sent] == [reply(i) for i in range(20)]
    assert [payload for payload, _ in received] == [command(i) for i in range(20)]


def test_rf24_irq_flags_after_an_acknowledged_send_with_an_ack_payload():
    sim = simulator()
    with Hosts(sim, modules=MODULES) as hosts:
        receiver = hosts.start(bare(sim, "rx"), rf24_receiver, sim.node("rx"), 3)
        sender = hosts.start(bare(sim, "tx"), rf24_sender, sim.node("tx"), 3)
        sent = sender.join(STEP_US)
        received = receiver.join(STEP_US)
    assert [flags for _, *flags in sent] == [[True, True, False]] * 3  # irq_dr, irq_ds, irq_df
    assert [flagged for _, flagged in received] == [True] * 3


def test_rf24_irq_df_after_sending_to_nobody():
    sim = simulator()
    air = Air(sim)
    node = bare(sim, "tx")

    def lonely():
        nrf = make_rf24(node)
        nrf.open_tx_pipe(ADDRESS)
        nrf.listen = False
        result = nrf.send(command(0))
        return result, nrf.irq_ds, nrf.irq_df, nrf.last_tx_arc, node.irq_pin.value()

    with Hosts(sim, modules=MODULES) as hosts:
        result, irq_ds, irq_df, arc_cnt, pin = hosts.start(node, lonely).join(STEP_US)
    assert (result, irq_ds, irq_df) == (False, False, True)
    assert arc_cnt == DEFAULTS["arc"]
    assert air.count("tx_start") == 1 + DEFAULTS["arc"]
    assert pin == 0  # MAX_RT is unmasked: IRQ asserted until RF24 clears it


def test_rf24_interrupt_config_masks_the_irq_pin():
    sim = simulator()
    node = bare(sim, "tx")

    def masked():
        nrf = make_rf24(node)
        nrf.interrupt_config(data_recv=True, data_sent=True, data_fail=False)
        nrf.open_tx_pipe(ADDRESS)
        nrf.listen = False
        nrf.send(command(0))
        masked_pin = node.irq_pin.value()
        nrf.interrupt_config()  # all unmasked again: MAX_RT still set pulls IRQ low
        return nrf.irq_df, masked_pin, node.irq_pin.value()

    with Hosts(sim, modules=MODULES) as hosts:
        assert hosts.start(node, masked).join(STEP_US) == (True, 1, 0)


# ----- RF24 with the project's driver: the must-show -----


@pytest.mark.parametrize("loss", ["none", "bern:0.1"])
def test_rf24_send_to_our_driver_with_ack_payloads(loss):
    sim = simulator(loss)
    air = Air(sim)
    ours = OurReceiver(sim.add_node("ours"))
    with Hosts(sim, modules=MODULES) as hosts:
        sender = hosts.start(bare(sim, "rf24"), rf24_sender, sim.node("rf24"), PACKETS)
        sent = sender.join(PACKETS * 20_000)
    assert ours.received == [(1, command(i)) for i in range(PACKETS)]  # none lost, none twice
    assert [result for result, *_ in sent] == [reply(i) for i in range(PACKETS)]
    assert {tuple(flags) for _, *flags in sent} == {(True, True, False)}  # dr, ds, not df
    assert air.count("delivered") == PACKETS
    check_retries(air, "rf24", loss)


@pytest.mark.parametrize("loss", ["none", "bern:0.1"])
def test_our_driver_sends_to_rf24_with_ack_payloads(loss):
    sim = simulator(loss)
    air = Air(sim)
    ours = OurSender(sim, sim.add_node("ours"), PACKETS)
    with Hosts(sim, modules=MODULES) as hosts:
        receiver = hosts.start(bare(sim, "rf24"), rf24_receiver, sim.node("rf24"), PACKETS)
        received = receiver.join(PACKETS * 20_000)
        sim.run_for(10_000)  # the last ACK reaches our sender
    assert [payload for payload, _ in received] == [command(i) for i in range(PACKETS)]
    assert all(flagged for _, flagged in received)  # irq_dr with every packet
    assert ours.results == [SEND_OK] * PACKETS
    assert ours.acks == [reply(i) for i in range(PACKETS)]
    assert air.count("delivered") == PACKETS
    check_retries(air, "ours", loss)


def check_retries(air, sender, loss):
    """At 0 % nothing is retried; at 10 % retries happen (data or ACK lost), each starting
    ARD + settling after the end of the attempt before, and ~10 % of packets are lost."""
    gaps = air.retry_gaps_us(sender)
    if loss == "none":
        assert gaps == [] and air.count("dropped") == 0
        return
    assert len(gaps) == air.count("retransmit") > 0
    assert set(gaps) == {PROFILE.ard_us + PROFILE.settling_us}
    on_air = air.count("tx_start")
    assert 0.07 < air.count("dropped", "loss") / on_air < 0.13


# ----- several drivers at once -----


def test_two_rf24_senders_share_one_of_our_receivers():
    sim = simulator()
    ours = OurReceiver(sim.add_node("ours"), pipes=((1, ADDRESS), (2, SECOND_ADDRESS)))
    with Hosts(sim, modules=MODULES) as hosts:
        # each in its own time slot (back to back they would contend for the channel, and a
        # packet can then run out of retries, as on hardware)
        one = hosts.start(bare(sim, "one"), rf24_sender, sim.node("one"), 30, slot=(0, 2000))
        two = hosts.start(bare(sim, "two"), rf24_sender, sim.node("two"), 30, pipe=2,
                          address=SECOND_ADDRESS, slot=(1000, 2000))
        sent_one = one.join(STEP_US)
        sent_two = two.join(STEP_US)
    assert [p for pipe, p in ours.received if pipe == 1] == [command(i) for i in range(30)]
    assert [p for pipe, p in ours.received if pipe == 2] == [command(i, 2) for i in range(30)]
    assert [result for result, *_ in sent_one] == [reply(i, 1) for i in range(30)]
    assert [result for result, *_ in sent_two] == [reply(i, 2) for i in range(30)]


def test_our_driver_gets_one_rx_dr_interrupt_per_rf24_packet():
    sim = simulator()
    ours = OurReceiver(sim.add_node("ours"))
    seen = []
    ours.radio.irq(lambda flags: (seen.append(flags & RX_DR), ours._on_irq(flags)))
    with Hosts(sim, modules=MODULES) as hosts:
        hosts.start(bare(sim, "rf24"), rf24_sender, sim.node("rf24"), 5).join(STEP_US)
    assert seen == [RX_DR] * 5  # one falling edge per packet, each with RX_DR
