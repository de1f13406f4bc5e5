"""A channel switch on the simulated nRF24L01+ costs what it costs on the chip: RF_CH written
while listening settles RX again (130 us, Tstby2a), and a packet that starts meanwhile is missed
(channel agility's move, docs/basestation.md, rests on it). A packet starts 130 us after its
sender's CE rise, so a receiver that switches just after that rise is still settling at its
first bit, and one that switched just before it has settled."""

from tests.sim_radio.wire import RF_CH, bare_pair, events_of


def _first_attempt(switch_first):
    sim, ptx, prx = bare_pair()
    seen = events_of(sim, {"delivered", "dropped"})
    ptx.write(RF_CH, 40)
    if switch_first:
        prx.write(RF_CH, 40)
        sim.run_for(20)
    ptx.send(b"move")  # its packet starts 130 us after the CE rise
    if not switch_first:
        prx.write(RF_CH, 40)  # 15 us after the rise: settled 145 us after it
    sim.run_for(2_000)
    return seen[0]


def test_a_packet_that_starts_while_the_new_channel_settles_is_missed():
    event = _first_attempt(switch_first=False)
    assert event.kind == "dropped" and event.cause == "not_listening" and event.channel == 40


def test_a_packet_that_starts_once_the_new_channel_settled_is_heard():
    event = _first_attempt(switch_first=True)
    assert event.kind == "delivered" and event.channel == 40
