"""sim_radio.air, the engine's portable base: by itself it delivers packets between chips as the
engine does (address, channel, data rate, collisions), at the engine's instants."""

from basestation.profiles import get_profile
from protocol.radio import MAX_RT, RX_DR, TX_DS
from sim_radio import Simulator
from sim_radio.air import Air, AirNode
from sim_radio.engine import driver_settings, node_costs

PROFILE = "nrf24-2mbps"
ADDRESS = b"\x11\x22\x33\x44\x55"
READY_US = 3_000  # past the chips' start-up and RX settling
COMMAND = bytes(range(12))
FEEDBACK = bytes(range(100, 112))


def _air_pair(air, robot_radio=None):
    base = AirNode(air, "base", **node_costs(PROFILE)).driver(**driver_settings(PROFILE))
    robot_node = AirNode(air, "robot", **node_costs(PROFILE))
    robot = robot_node.driver(**(robot_radio or driver_settings(PROFILE)))
    return base, robot


def _exchange(base, robot, now, schedule):
    """The robot listens with FEEDBACK as its ACK payload; the base sends COMMAND at READY_US.
    What each saw: (time, flags, packets read) per IRQ."""
    seen = {"base": [], "robot": []}

    def handler(name, radio):
        def on_irq(flags):
            packets = []
            while radio.any():
                packets.append(radio.recv())
            seen[name].append((now(), flags, packets))
        return on_irq

    robot.open_rx_pipe(1, ADDRESS)
    robot.start_listening()
    robot.write_ack_payload(1, FEEDBACK)
    robot.irq(handler("robot", robot))
    base.irq(handler("base", base))

    def send():
        base.open_tx_pipe(ADDRESS)
        base.send_start(COMMAND)

    schedule(READY_US, send)
    return seen


def _on_air(robot_radio=None, run_us=READY_US + 5_000):
    air = Air()
    base, robot = _air_pair(air, robot_radio)
    seen = _exchange(base, robot, lambda: air.now_us, lambda t, fn: air._push(t, lambda _: fn(), None))
    air.run_until(run_us)
    return seen, air


def _on_engine():
    sim = Simulator(PROFILE)
    base = sim.add_node("base").radio
    robot = sim.add_node("robot").radio
    seen = _exchange(base, robot, lambda: sim.now_us, sim.schedule_at)
    sim.run_until(READY_US + 5_000)
    return seen


def test_an_acknowledged_exchange_happens_at_the_engines_instants():
    seen, _ = _on_air()
    assert seen == _on_engine()
    assert seen["robot"][0][1] & RX_DR and seen["robot"][0][2] == [COMMAND]
    assert seen["base"][0][1] & TX_DS and seen["base"][0][2] == [FEEDBACK]


def test_a_packet_to_an_address_nobody_listens_on_is_not_delivered():
    air = Air()
    base, robot = _air_pair(air)
    robot.open_rx_pipe(1, b"\x99\x99\x99\x99\x99")
    robot.start_listening()
    results = []
    base.irq(results.append)
    air._push(READY_US, lambda _: (base.open_tx_pipe(ADDRESS), base.send_start(COMMAND)), None)
    air.run_until(READY_US + 10_000)
    assert results and results[-1] & MAX_RT
    assert air.counts.get("delivered", 0) == 0 and air.counts["dropped:address"] >= 1


def test_a_receiver_at_another_data_rate_does_not_hear_the_packet():
    other_rate = dict(driver_settings(PROFILE), data_rate_bps=1_000_000)
    seen, air = _on_air(other_rate, run_us=READY_US + 10_000)
    assert seen["robot"] == []
    assert seen["base"][-1][1] & MAX_RT
    assert air.counts.get("delivered", 0) == 0


def test_two_transmissions_that_overlap_are_lost_at_the_receiver():
    air = Air()
    base, robot = _air_pair(air)
    other = AirNode(air, "other", **node_costs(PROFILE)).driver(**driver_settings(PROFILE))
    robot.open_rx_pipe(1, ADDRESS)
    robot.start_listening()
    for sender in (base, other):
        air._push(READY_US, lambda _, s=sender: (s.open_tx_pipe(ADDRESS), s.send_start(COMMAND, True)), None)
    air.run_until(READY_US + 2_000)
    assert air.counts["dropped:collision"] == 2 and not robot.any()


class _Recorder:
    """A scheduler listener keeping every call (short runs only)."""

    def __init__(self):
        self.calls = []

    def on_sent(self, robot_id, seq, t):
        self.calls.append(("sent", robot_id, seq, t))

    def on_reply(self, robot_id, seq, latency_us, fb):
        self.calls.append(("reply", robot_id, seq, latency_us))

    def on_lost(self, robot_id, seq, cause):
        self.calls.append(("lost", robot_id, seq, cause))

    def on_cycle(self, t, polled):
        self.calls.append(("cycle", t, polled))


def test_the_fast_scheduler_serving_16_robots_runs_as_on_the_engine():
    from basestation.board.scheduler import CommandTable, make_scheduler
    from basestation.timing import scheduler_config
    from firmware.radio_link import RadioLink
    from sim.board import SimSystem, radios_ready_us, robot_radio_config

    run_us = 200_000
    on_engine = _Recorder()
    SimSystem("fast", 16, profile=PROFILE, listener=on_engine).run_for(run_us / 1e6)

    profile = get_profile(PROFILE)
    air = Air()
    on_air = _Recorder()
    for robot_id in range(16):
        node = AirNode(air, f"robot{robot_id}", **node_costs(PROFILE))
        link = RadioLink(robot_id, node.driver(**driver_settings(PROFILE)), node.clock,
                         robot_radio_config("fast", profile), lambda cmd: None, lambda fb: None,
                         node.timer)
        link.start()
    base = AirNode(air, "base", **node_costs(PROFILE))
    scheduler = make_scheduler("fast", base.driver(**driver_settings(PROFILE)), base.clock, base.timer,
                               CommandTable(range(16)), on_air, scheduler_config("fast", profile))
    air.run_until(radios_ready_us(profile))
    scheduler.start()
    air.run_until(radios_ready_us(profile) + run_us)
    assert len(on_air.calls) > 16 * 20
    assert on_air.calls == on_engine.calls
