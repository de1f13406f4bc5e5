"""How fast sim_radio runs: simulated seconds per wall-clock second, 16 robots.

Every node is the project's nRF24L01+ driver on a register-level chip (sim_radio.chip) through
simulated SPI and pins. The first table is sim_radio.testbed's minimal one-by-one base and
echoing robots (the radio alone); the second is the board's real scheduler with every robot's
firmware radio handler (sim.board.SimSystem), the cost a match pays for its radio. Both report
wall time and the process's CPU time (the machine is shared: CPU time is the steadier figure),
and the SPI transactions per simulated second that bound the speed.
"""

from __future__ import annotations

import heapq
import itertools
import tempfile
import time

from basestation.profiles import get_profile
from sim_radio.testbed import build_one_by_one, slot_us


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


class _CountingTransfers:
    """Counts CSN-framed SPI transactions on every chip of a simulator."""

    def __init__(self, sim) -> None:
        self.count = 0
        for node in sim.nodes:
            select = node.chip.spi_select

            def counted(select=select) -> None:
                self.count += 1
                select()

            node.chip.spi_select = counted


def _timed_run(sim, base, profile_name, robot_count, sim_seconds) -> dict[str, float]:
    started = time.perf_counter()
    cpu_started = time.process_time()
    sim.run_for(int(sim_seconds * 1e6))
    wall_s = time.perf_counter() - started
    cpu_s = time.process_time() - cpu_started
    return {
        "speed_x": sim_seconds / wall_s,
        "cpu_speed_x": sim_seconds / cpu_s,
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
          "| sim s / CPU s | events / wall s | replies / commands |")
    print("|---|---|---|---|---|---|---|---|---|")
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
            f"| {best['frame_hz']:.1f} | {best['speed_x']:.1f}x | {best['cpu_speed_x']:.1f}x "
            f"| {best['events_per_s'] / 1e3:.0f} k | {best['replies']}/{best['exchanges']} |"
        )
    print("\n(target: >= 10x real time for nrf24-2mbps with 16 robots, tracing off; best of 3 runs "
          "of 5 simulated seconds, 1 s with observation)")
    print()
    print("| board scheduler | robots | rate (Hz) | sim s / wall s | sim s / CPU s "
          "| SPI transactions / sim s | CPU us per transaction |")
    print("|---|---|---|---|---|---|---|")
    for scheme in ("one-by-one", "fast", "slotted"):
        figures = measure_system(scheme, 16, 2.0)
        print(f"| {scheme} | 16 | {figures['rate_hz']:.1f} | {figures['speed_x']:.1f}x "
              f"| {figures['cpu_speed_x']:.1f}x | {figures['transactions_per_s'] / 1e3:.1f} k "
              f"| {figures['cpu_us_per_transaction']:.1f} |")
    print("\n(nrf24-2mbps, 2 simulated seconds each; the CPU time per transaction includes "
          "everything else the run does, so it is the bound on speed, not the SPI model alone)")


def measure_system(scheme: str, robot_count: int, sim_seconds: float) -> dict[str, float]:
    """The board's real scheduler and the robots' firmware radio handlers, all on chips."""
    from sim.board import SimSystem

    system = SimSystem(scheme, robot_count, "nrf24-2mbps")
    system.start()
    counter = _CountingTransfers(system.sim)
    started = time.perf_counter()
    cpu_started = time.process_time()
    snapshot = system.run_for(sim_seconds)
    wall_s = time.perf_counter() - started
    cpu_s = time.process_time() - cpu_started
    return {
        "rate_hz": snapshot["cycle_hz"],
        "speed_x": sim_seconds / wall_s,
        "cpu_speed_x": sim_seconds / cpu_s,
        "transactions_per_s": counter.count / sim_seconds,
        "cpu_us_per_transaction": cpu_s * 1e6 / max(counter.count, 1),
    }


if __name__ == "__main__":
    main()
