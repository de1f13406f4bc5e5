"""How fast sim_radio runs: simulated seconds per wall-clock second, 16 robots one-by-one.

The base and robots here are a minimal one-by-one driver written only against the radio
interface (the real scheduler lives in basestation/): the base sends a 12-byte command with
NO_ACK, arms its timer for one slot (`one_by_one_exchange_us + reply_guard_us`), and moves to the
next robot when the timer fires; each robot answers every command with a 12-byte reply. The
tests reuse these classes. It does not measure the basestation's own code.
"""

from __future__ import annotations

import heapq
import itertools
import tempfile
import time
from math import ceil

from basestation.profiles import Profile
from protocol.compat import ticks_add
from sim_radio import RX_DR, TX_DS, Simulator, get_profile, one_by_one_exchange_us

COMMAND_LEN = 12
REPLY_LEN = 12
BASE_ADDRESS = b"BASE0"


def robot_address(index: int) -> bytes:
    return b"RB%03d" % index


def slot_us(profile: Profile) -> int:
    """One one-by-one slot: the expected exchange plus the profile's guard."""
    return ceil(one_by_one_exchange_us(profile, COMMAND_LEN, REPLY_LEN)) + profile.reply_guard_us


class OneByOneBase:
    """Polls each robot in turn, one slot each; counts the replies it reads."""

    def __init__(self, radio, clock, timer, robot_count: int, slot_len_us: int) -> None:
        self.radio = radio
        self.clock = clock
        self.timer = timer
        self.addresses = [robot_address(i) for i in range(robot_count)]
        self.slot_len_us = slot_len_us
        self.command = bytearray(COMMAND_LEN)
        self.replies = [0] * robot_count
        self.reply_times_us: list[int] = []
        self.slot_starts_us: list[int] = []
        self.sent = 0
        self.current = 0
        radio.open_rx_pipe(1, BASE_ADDRESS)
        radio.irq(self.on_irq)

    def start(self) -> None:
        self.timer.call_at(self.clock.ticks_us(), self.next_slot)

    def next_slot(self) -> None:
        start = self.clock.ticks_us()
        self.slot_starts_us.append(start)
        deadline = ticks_add(start, self.slot_len_us)
        index = self.sent % len(self.addresses)
        self.current = index
        self.command[0] = index
        self.command[1] = self.sent & 0xFF
        self.radio.stop_listening()
        self.radio.open_tx_pipe(self.addresses[index])
        self.radio.send_start(self.command, no_ack=True)
        self.sent += 1
        self.timer.call_at(deadline, self.next_slot)

    def on_irq(self, flags: int) -> None:
        if flags & TX_DS:
            self.radio.start_listening()
        if flags & RX_DR:
            self.reply_times_us.append(self.clock.ticks_us())
            while self.radio.any():
                reply = self.radio.recv()
                self.replies[reply[0] % len(self.replies)] += 1


class EchoRobot:
    """Answers every command with a 12-byte reply carrying its index and the command's seq."""

    def __init__(self, radio, index: int) -> None:
        self.radio = radio
        self.index = index
        self.reply = bytearray(REPLY_LEN)
        self.reply[0] = index
        self.commands = 0
        radio.open_rx_pipe(1, robot_address(index))
        radio.open_tx_pipe(BASE_ADDRESS)
        radio.irq(self.on_irq)
        radio.start_listening()

    def on_irq(self, flags: int) -> None:
        if flags & RX_DR:
            command = None
            while self.radio.any():
                command = self.radio.recv()
            if command is None:
                return
            self.commands += 1
            self.reply[1] = command[1]
            self.radio.stop_listening()
            self.radio.send_start(self.reply, no_ack=True)
        if flags & TX_DS:
            self.radio.start_listening()


def build_one_by_one(
    robot_count: int, profile: str | Profile = "nrf24-2mbps", seed: int = 0, **sim_options
) -> tuple[Simulator, OneByOneBase, list[EchoRobot]]:
    profile = get_profile(profile)
    sim = Simulator(profile, seed=seed, **sim_options)
    base_node = sim.add_node("base")
    robots = [EchoRobot(sim.add_node(f"robot{i}").radio, i) for i in range(robot_count)]
    base = OneByOneBase(
        base_node.radio, base_node.clock, base_node.timer, robot_count, slot_us(profile)
    )
    base.start()
    return sim, base, robots


def measure(
    profile_name: str, robot_count: int, sim_seconds: float, observe: str = "off"
) -> dict[str, float]:
    """observe: "off", "subscriber" (one counting callback) or "trace" (JSONL to a temp file)."""
    with tempfile.TemporaryDirectory() as folder:
        trace_path = f"{folder}/trace.jsonl" if observe == "trace" else None
        sim, base, _ = build_one_by_one(robot_count, profile_name, trace_path=trace_path)
        if observe == "subscriber":
            seen = []
            sim.subscribe(lambda event: seen.append(event.kind))
        with sim:
            return _timed_run(sim, base, profile_name, robot_count, sim_seconds)


def _timed_run(sim, base, profile_name, robot_count, sim_seconds) -> dict[str, float]:
    started = time.perf_counter()
    sim.run_for(int(sim_seconds * 1e6))
    wall_s = time.perf_counter() - started
    return {
        "speed_x": sim_seconds / wall_s,
        "events_per_s": sim.events_processed / wall_s,
        "exchanges": base.sent,
        "replies": sum(base.replies),
        "frame_hz": 1e6 / (slot_us(get_profile(profile_name)) * robot_count),
        "wall_s": wall_s,
    }


def heapq_core_events_per_s(processes: int = 17, events: int = 200_000) -> float:
    """Bare engine cost: `processes` callbacks each rescheduling itself, as sim_radio's loop does."""
    heap: list = []
    seq = itertools.count()

    def step(period_us: int) -> None:
        heapq.heappush(heap, (now[0] + period_us, next(seq), step, period_us))

    now = [0]
    for i in range(processes):
        heapq.heappush(heap, (i, next(seq), step, 100 + i))
    started = time.perf_counter()
    for _ in range(events):
        t, _, fn, arg = heapq.heappop(heap)
        now[0] = t
        fn(arg)
    return events / (time.perf_counter() - started)


def simpy_core_events_per_s(processes: int = 17, events: int = 200_000) -> float | None:
    """The same pattern as SimPy processes yielding timeouts; None if SimPy is not installed."""
    try:
        import simpy
    except ImportError:
        return None
    env = simpy.Environment()

    def process(period_us: int):
        while True:
            yield env.timeout(period_us)

    for i in range(processes):
        env.process(process(100 + i))
    started = time.perf_counter()
    for _ in range(events):
        env.step()
    return events / (time.perf_counter() - started)


def main() -> None:
    heapq_rate = heapq_core_events_per_s()
    simpy_rate = simpy_core_events_per_s()
    print("| engine core (17 self-rescheduling processes) | events / wall s |")
    print("|---|---|")
    print(f"| heapq of (t_us, seq, fn, arg) tuples | {heapq_rate / 1e3:.0f} k |")
    print(f"| SimPy 4 processes yielding timeouts | "
          f"{'not installed' if simpy_rate is None else f'{simpy_rate / 1e3:.0f} k'} |")
    print()
    print("| profile | robots | observation | slot (us) | frame rate (Hz) | sim s / wall s "
          "| events / wall s | replies / commands |")
    print("|---|---|---|---|---|---|---|---|")
    runs = [("nrf24-2mbps", n, "off") for n in (8, 11, 14, 16)] + [
        ("mrl-2020", 16, "off"), ("nrf24-2mbps", 16, "subscriber"), ("nrf24-2mbps", 16, "trace")]
    for profile_name, robot_count, observe in runs:
        seconds = 5.0 if observe == "off" else 1.0
        best = max(
            (measure(profile_name, robot_count, seconds, observe) for _ in range(3)),
            key=lambda figures: figures["speed_x"],
        )
        print(
            f"| {profile_name} | {robot_count} | {observe} "
            f"| {slot_us(get_profile(profile_name))} "
            f"| {best['frame_hz']:.1f} | {best['speed_x']:.1f}x "
            f"| {best['events_per_s'] / 1e3:.0f} k | {best['replies']}/{best['exchanges']} |"
        )
    print("\n(target: >= 10x real time for nrf24-2mbps with 16 robots, tracing off; best of 3 runs "
          "of 5 simulated seconds, 1 s with observation)")


if __name__ == "__main__":
    main()
