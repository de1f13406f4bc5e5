"""sim_radio.host: blocking programs in simulated time (sleep, clocks, hand-over at SPI/pin
actions, exactly one runner, errors surfacing, every thread stopped, what is patched)."""

import sys
import threading
import time
import types

import pytest

from basestation.profiles import get_profile
from sim_radio import Simulator
from sim_radio.host import CLOCK, Hosts, HostStopped, HostTimeout
from tests.sim_radio.wire import CONFIG, CRCO, EN_CRC, PRIM_RX, PWR_UP, RPD, Wire


def nop(node):
    """One CSN-framed NOP on the node's bus (what a driver polling STATUS does)."""
    back = bytearray(1)
    node.csn_pin.value(0)
    node.spi.write_readinto(b"\xff", back)
    node.csn_pin.value(1)
    return back[0]


def module_from(source, name="blocking_driver"):
    module = types.ModuleType(name)
    exec(compile(source, f"<{name}>", "exec"), module.__dict__)
    return module


def host_threads():
    return [t for t in threading.enumerate() if t.name.startswith("sim-host-")]


def test_sleep_wakes_the_program_at_its_node_time_plus_the_sleep():
    sim = Simulator()
    node = sim.add_node("n", driver=False)

    def program():
        t0 = CLOCK.monotonic_ns()
        CLOCK.sleep(0.0005)
        return t0, CLOCK.monotonic_ns()

    with Hosts(sim, clock_read_us=1.0) as hosts:
        program = hosts.start(node, program)
        t0, t1 = program.join()
    assert (t0, t1) == (1_000, 502_000)  # each read costs 1 us; the sleep 500 us
    assert program.finished_us == 502


def test_utime_names_read_and_sleep_on_the_node_clock():
    sim = Simulator()
    node = sim.add_node("n", driver=False)

    def program():
        t0 = CLOCK.ticks_us()
        CLOCK.sleep_us(250)
        CLOCK.sleep_ms(2)
        t1 = CLOCK.ticks_us()
        return CLOCK.ticks_diff(t1, t0), CLOCK.ticks_ms()

    with Hosts(sim, clock_read_us=1.0) as hosts:
        elapsed_us, ms = hosts.start(node, program).join()
    assert elapsed_us == 2251
    assert ms == 2  # at 2253 us


def test_inside_a_program_the_simulators_clock_follows_its_node():
    sim = Simulator()
    node = sim.add_node("n", driver=False)

    def program():
        CLOCK.sleep(0.0005)
        nop(node)  # 1 us CSN + 1 us byte at 8 MHz
        return sim.now_us

    with Hosts(sim) as hosts:
        assert hosts.start(node, program).join() == 502


def test_a_program_reads_rpd_at_its_own_time():
    """A 250 kbit/s packet is on air when the program starts listening; RPD, read 300 us later
    (past settling and AGC), has seen its carrier, with no simulator event in between."""
    sim = Simulator(get_profile("nrf24-2mbps").replace(name="slow", data_rate_bps=250_000))
    sender = sim.add_node("sender")
    sender.radio.open_tx_pipe(b"SCAN0")
    sim.schedule_at(3000, lambda: sender.radio.send_start(bytes(32), no_ack=True))
    node = sim.add_node("scanner", driver=False)
    wire = Wire(sim, node)

    def scanner():
        wire.write(CONFIG, EN_CRC | CRCO | PWR_UP | PRIM_RX)
        CLOCK.sleep((3300 - CLOCK.ticks_us()) / 1e6)
        wire.ce(1)
        CLOCK.sleep(0.0003)
        return wire.reg(RPD)

    with Hosts(sim) as hosts:
        assert hosts.start(node, scanner).join() == 1


def test_a_polling_program_sees_an_event_exactly_when_the_simulator_reaches_it():
    sim = Simulator()
    node = sim.add_node("n", driver=False)
    flag = []
    sim.schedule_at(1234, lambda: flag.append(sim.now_us))

    def program():
        before = 0
        while not flag:
            before = node.cursor_us
            nop(node)
        return before, node.cursor_us

    with Hosts(sim) as hosts:
        before_us, seen_us = hosts.start(node, program).join()
    poll_us = node.spi_transaction_us + node.us_per_byte
    assert before_us < 1234 <= seen_us <= 1234 + poll_us + 1


def test_a_program_polling_with_nothing_queued_gives_run_until_back():
    sim = Simulator()
    node = sim.add_node("n", driver=False)

    def program():
        while True:
            nop(node)

    with Hosts(sim) as hosts:
        hosts.start(node, program)
        sim.run_until(5000)
        assert sim.now_us == 5000
        assert 4990 < node.cursor_us <= 5000 + 10
        sim.run_until(9000)
        assert 8990 < node.cursor_us <= 9000 + 10


def test_exactly_one_of_the_simulator_and_the_programs_runs_at_a_time():
    sim = Simulator()
    token = []
    clashes = []

    def hold(who):
        if token:
            clashes.append((who, token[0]))
        token.append(who)
        time.sleep(0.0005)  # wall time: the GIL is free, so a second runner would show here
        token.pop()

    def program(name, period_s):
        for _ in range(20):
            hold(name)
            CLOCK.sleep(period_s)

    sim.every(130, lambda: hold("simulator"))
    with Hosts(sim) as hosts:
        for name, period in (("a", 0.0001), ("b", 0.00017), ("c", 0.00023)):
            hosts.start(sim.add_node(name, driver=False), program, name, period)
        sim.run_until(6000)
    assert clashes == []


def test_interleaved_programs_run_in_simulated_time_order_every_time():
    def run():
        sim = Simulator()
        log = []

        def program(name, period_s):
            for _ in range(10):
                CLOCK.sleep(period_s)
                log.append((CLOCK.ticks_us(), name))

        with Hosts(sim, clock_read_us=1.0) as hosts:
            for name, period in (("a", 0.0001), ("b", 0.00015)):
                hosts.start(sim.add_node(name, driver=False), program, name, period)
            sim.run_until(3000)
        return log

    log = run()
    assert log == sorted(log)
    assert [t for t, name in log if name == "b"] == [151 * k for k in range(1, 11)]
    assert run() == log


def test_an_exception_in_a_program_surfaces_from_run_until():
    sim = Simulator()
    node = sim.add_node("n", driver=False)

    def program():
        CLOCK.sleep(0.0003)
        raise ValueError("driver gave up")

    with Hosts(sim) as hosts:
        failing = hosts.start(node, program)
        with pytest.raises(ValueError, match="driver gave up"):
            sim.run_until(1000)
        assert failing.finished_us == 300
        with pytest.raises(ValueError, match="driver gave up"):
            failing.join()


def test_the_other_programs_go_on_after_one_failed():
    sim = Simulator()

    def failing():
        CLOCK.sleep(0.0001)
        raise RuntimeError("boom")

    def counting():
        for _ in range(5):
            CLOCK.sleep(0.001)
        return sim.now_us

    with Hosts(sim) as hosts:
        hosts.start(sim.add_node("bad", driver=False), failing)
        good = hosts.start(sim.add_node("good", driver=False), counting)
        with pytest.raises(RuntimeError):
            sim.run_until(10_000)
        assert good.join() == 5000


def test_closing_stops_every_program_and_leaves_no_thread():
    sim = Simulator()
    unwound = []

    def program(name):
        try:
            while True:
                CLOCK.sleep(0.0001)
                nop(sim.node(name))
        finally:
            unwound.append(name)

    hosts = Hosts(sim)
    with hosts:
        for name in ("a", "b", "c"):
            hosts.start(sim.add_node(name, driver=False), program, name)
        sim.run_until(2000)
        assert len(host_threads()) == 3
    assert host_threads() == []
    assert sorted(unwound) == ["a", "b", "c"]
    assert all(not p.alive for p in hosts.programs)
    assert all(sim.node(name)._sync is None for name in ("a", "b", "c"))


def test_a_program_that_never_waits_raises_host_timeout():
    sim = Simulator()
    node = sim.add_node("n", driver=False)

    release = threading.Event()

    def program():
        while not release.is_set():  # never sleeps, reads CLOCK or touches the radio
            pass

    hosts = Hosts(sim, wall_timeout_s=0.1)
    hosts.start(node, program)
    with pytest.raises(HostTimeout, match="without waiting"):
        sim.run_until(100)
    with pytest.raises(HostTimeout, match="did not stop"):
        hosts.close()
    release.set()
    for thread in host_threads():
        thread.join(5)
    assert host_threads() == []


def test_a_loop_spinning_on_the_clock_moves_on():
    sim = Simulator()
    node = sim.add_node("n", driver=False)

    def program():
        t0 = CLOCK.monotonic_ns()
        t = t0
        while t - t0 < 100_000:
            t = CLOCK.monotonic_ns()
        return t

    with Hosts(sim, clock_read_us=1.0) as hosts:
        assert hosts.start(node, program).join() == 101_000


def test_join_times_out_in_simulated_time():
    sim = Simulator()
    node = sim.add_node("n", driver=False)
    with Hosts(sim) as hosts:
        sleeper = hosts.start(node, CLOCK.sleep, 1.0)
        with pytest.raises(TimeoutError):
            sleeper.join(timeout_us=5000)
        assert sim.now_us == 5000
        assert sleeper.join() is None
        assert sleeper.finished_us == 1_000_000


def test_closing_raises_host_stopped_inside_the_program():
    sim = Simulator()
    node = sim.add_node("n", driver=False)
    caught = []

    def program():
        try:
            CLOCK.sleep(1.0)
        except BaseException as exc:
            caught.append(type(exc))
            raise

    with Hosts(sim) as hosts:
        hosts.start(node, program)
        sim.run_until(10)
    assert caught == [HostStopped]


def test_patching_rebinds_the_time_names_and_closing_restores_them():
    module = module_from(
        "import time\nimport math\nfrom time import sleep, monotonic_ns as mono\n"
        "from math import sqrt\n"
    )
    with Hosts(Simulator(), modules=[module]):
        assert module.time is CLOCK
        assert module.sleep == CLOCK.sleep
        assert module.mono == CLOCK.monotonic_ns
        assert module.sqrt is __import__("math").sqrt
        assert sorted(Hosts.patched_names(module)) == ["mono", "sleep", "time"]
    assert module.time is time
    assert module.sleep is time.sleep
    assert module.mono is time.monotonic_ns


def test_nested_hosts_restore_a_shared_module_once_the_last_closes():
    module = module_from("import time\n")
    outer = Hosts(Simulator(), modules=[module])
    inner = Hosts(Simulator(), modules=[module])
    inner.close()
    assert module.time is CLOCK
    outer.close()
    assert module.time is time


def test_one_driver_module_serves_programs_on_several_nodes():
    module = module_from(
        "import time\n"
        "def stamp(pause_s):\n"
        "    time.sleep(pause_s)\n"
        "    return time.monotonic_ns() // 1000\n"
    )
    sim = Simulator()
    with Hosts(sim, modules=[module], clock_read_us=1.0) as hosts:
        a = hosts.start(sim.add_node("a", driver=False), module.stamp, 0.002)
        sim.run_until(700)
        b = hosts.start(sim.add_node("b", driver=False), module.stamp, 0.0005)
        assert b.join() == 700 + 500 + 1
        assert a.join() == 2001


def test_clock_outside_a_program_is_the_real_clock():
    before = time.monotonic()
    reading = CLOCK.monotonic()
    assert before <= reading <= time.monotonic()
    assert CLOCK.strftime is time.strftime


def test_a_micropython_style_driver_imports_with_clock_as_utime(monkeypatch):
    monkeypatch.setitem(sys.modules, "utime", CLOCK)
    module = module_from(
        "import utime\n"
        "def pulse_ce(ce, us):\n"
        "    t0 = utime.ticks_us()\n"
        "    ce.value(1)\n"
        "    utime.sleep_us(us)\n"
        "    ce.value(0)\n"
        "    return utime.ticks_diff(utime.ticks_us(), t0)\n"
    )
    sim = Simulator()
    node = sim.add_node("n", driver=False)
    rises = []
    node.chip.trace = lambda kind, t_us: rises.append(t_us) if kind == "ce_rise" else None
    with Hosts(sim, clock_read_us=1.0) as hosts:
        elapsed_us = hosts.start(node, module.pulse_ce, node.ce_pin, 15).join()
    assert node.gpio_write_us == 0.5
    assert rises == [2]  # the read (1 us), then the CE write (0.5 us) acts at the next whole us
    assert elapsed_us == 17  # CE write 0.5 + 15 + CE write 0.5 + the second read 1


def test_one_node_runs_one_program_at_a_time():
    sim = Simulator()
    node = sim.add_node("n", driver=False)
    with Hosts(sim) as hosts:
        hosts.start(node, CLOCK.sleep, 0.001)
        with pytest.raises(ValueError, match="already runs"):
            hosts.start(node, CLOCK.sleep, 0.001)


def test_a_closed_hosts_starts_nothing():
    sim = Simulator()
    hosts = Hosts(sim)
    hosts.close()
    with pytest.raises(RuntimeError, match="closed"):
        hosts.start(sim.add_node("n", driver=False), CLOCK.sleep, 0.001)
