"""Cost of one firmware control tick (us) and bytes allocated per tick, under MicroPython and CPython.

The MicroPython figure runs the real `micropython` (unix port) on sim.tick_bench and parses its
one-line output; allocation there is `gc.mem_alloc()` deltas with the collector off. The CPython
figure runs the same function in-process; its allocation is tracemalloc's growth per tick of
memory held by firmware code (the slope between a 1000- and a 3000-tick window). CPython boxes
every int above 256 and frees it at once by reference counting, so its transient allocation is
not a collector concern and is not what this counts. A third row times the CPython
plant + firmware together (simulated seconds per wall second), which bounds the end-to-end demo;
last comes the table of closed-loop figures measured on the plant (sim.closed_loop).
It does not assert anything: the target (<= 200 us per tick under MicroPython) is compared in the
printed table and in docs/firmware.md.
"""

from __future__ import annotations

import re
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MICROPYTHON = ROOT / ".venv" / "bin" / "micropython"
TICKS = 10000
TARGET_TICK_US = 200.0


def micropython_figures(ticks: int = TICKS) -> dict[str, float]:
    script = f"import sys; sys.path.insert(0, {str(ROOT)!r}); from sim.tick_bench import main; main({ticks})"
    out = subprocess.run(
        [str(MICROPYTHON), "-c", script], capture_output=True, text=True, timeout=120, check=True
    ).stdout
    found = dict(re.findall(r"(\w+)=([-0-9.e]+)", out))
    return {key: float(value) for key, value in found.items()}


def _retained_growth(ticks: int) -> int:
    """Bytes more held by objects allocated in firmware code after `ticks` ticks than before."""
    from sim import tick_bench

    robot, hal, clock = tick_bench.build_robot()
    # Warm up past a log record (struct caches its format on first use) before measuring.
    for _ in range(300):
        clock.advance(1000)
        robot.link.last_valid_us = clock.now_us
        robot.control_tick()
    tracemalloc.start()
    before = tracemalloc.take_snapshot()
    for _ in range(ticks):
        clock.now_us += 1000
        robot.link.last_valid_us = clock.now_us
        for wheel in hal.wheels:
            wheel.counter.advance(150)
        robot.control_tick()
    after = tracemalloc.take_snapshot()
    tracemalloc.stop()
    firmware_dir = str(ROOT / "firmware")
    return sum(
        stat.size_diff
        for stat in after.compare_to(before, "filename")
        if stat.traceback[0].filename.startswith(firmware_dir)
    )


def cpython_figures(ticks: int = TICKS) -> dict[str, float]:
    from sim import tick_bench

    tick_us, _ = tick_bench.run(ticks)
    frame_us = tick_bench.run_frames(ticks // 4)
    # The state ints a tick leaves behind replace older ones (allocated before tracing began),
    # so a single window shows a constant offset; the slope between two windows is the growth.
    short, long = _retained_growth(1000), _retained_growth(3000)
    return {"tick_us": tick_us, "alloc_bytes": (long - short) / 2000, "frame_us": frame_us}


def plant_speed(sim_s: float = 1.0) -> float:
    from sim import closed_loop
    from sim.robot import SimRobot

    sim = SimRobot(1)
    sim.start()
    started = time.perf_counter()
    closed_loop.drive(sim, sim_s, vx_m_s=1.5, omega_rad_s=1.0)  # a command frame every 10 ms
    return sim_s / (time.perf_counter() - started)


def main() -> None:
    mp = micropython_figures()
    cp = cpython_figures()
    print("| interpreter | control tick (us) | bytes allocated per tick (MicroPython: gc.mem_alloc; CPython: retained growth) | one Command in the IRQ (us) | target |")
    print("|---|---|---|---|---|")
    verdict = "met" if mp["tick_us"] <= TARGET_TICK_US else "NOT met"
    print(
        f"| MicroPython unix ({TICKS} ticks) | {mp['tick_us']:.1f} | {mp['alloc_bytes']:.2f} "
        f"| {mp['frame_us']:.1f} | <= {TARGET_TICK_US:.0f} us: {verdict} |"
    )
    print(f"| CPython {sys.version.split()[0]} | {cp['tick_us']:.1f} | {cp['alloc_bytes']:.2f} | {cp['frame_us']:.1f} | - |")
    print()
    print(f"plant + firmware (CPython, one 1 ms plant step a tick): {plant_speed():.1f} simulated s per wall s per robot")
    print()
    closed_loop_table()


def closed_loop_table() -> None:
    """The issue's closed-loop figures, measured on the plant (the tests assert the targets)."""
    from sim import closed_loop

    print("| closed loop (plant) | measured | target |")
    print("|---|---|---|")
    for heading in (0.0, 90.0, 45.0):
        v = closed_loop.velocity_step(2.0, heading)
        print(
            f"| 0 -> 2 m/s step at {heading:.0f} deg: error 50 ms after the ramp / overshoot / ramp lag "
            f"| {100 * v.error_50ms_fraction:.2f} % / {100 * v.overshoot_fraction:.2f} % / {1000 * v.ramp_max_lag_m_s:.0f} mm/s "
            f"| <= 5 % / <= 5 % / - |"
        )
    from firmware.config import RobotConfig

    v = closed_loop.velocity_step(2.0, 0.0, RobotConfig(counts_per_motor_rev=48))
    print(
        f"| the same forward step on hall sensors alone (48 edges per motor turn): error 50 ms after / overshoot "
        f"| {100 * v.error_50ms_fraction:.2f} % / {100 * v.overshoot_fraction:.2f} % | <= 5 % / <= 5 % |"
    )
    c = closed_loop.current_step(2.0)
    print(f"| wheel current step 0 -> 2 A: settled to +-5 % after | {c.settle_ms:.0f} ms (first-sample overshoot {100 * c.overshoot_fraction:.0f} %) | <= 5 ms |")
    d = closed_loop.dribbler_load_change(0.5, 1.0, 1.6)
    print(f"| dribbler 1.5 A setpoint, ball load x1.6: worst deviation after the change | {100 * d.max_deviation_fraction:.1f} % | <= 10 % |")
    f = closed_loop.failsafe_stop(2.0)
    print(f"| failsafe from 2 m/s: stop commanded after the last valid command | {f.trip_ms:.0f} ms | <= {f.timeout_ms:.0f} ms |")
    print(
        f"| failsafe from 2 m/s: at rest (< 1 cm/s) after the last valid command | {f.rest_ms:.0f} ms "
        f"| {f.timeout_ms:.0f} + {f.braking_bound_ms:.0f} ms braking at the failsafe deceleration |"
    )
    for trim in (True, False):
        h = closed_loop.heading_rate(2.0, 0.027, trim)
        print(
            f"| spin at 2 rad/s on wheels 27 mm (configured 28 mm), gyro trim {'on' if trim else 'off'}: rate error "
            f"| {100 * h.error_fraction:.2f} % | {'< 1 %' if trim else '- (the encoders alone)'} |"
        )
    for chip in (False, True):
        k = closed_loop.kick(4.0, chip)
        print(f"| {'chip' if chip else 'flat kick'} at 4.0 m/s requested: ball speed (pulse) | {k.ball_m_s:.2f} m/s ({k.width_us} us) | 4.0 +- 0.2 m/s |")


if __name__ == "__main__":
    main()
