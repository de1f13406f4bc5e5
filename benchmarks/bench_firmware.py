"""Cost of one firmware control tick (us) and bytes allocated per tick, under MicroPython and CPython.

The MicroPython figure runs the real `micropython` (unix port) on firmware.tick_bench and parses its
one-line output; allocation there is `gc.mem_alloc()` deltas with the collector off. The CPython
figure runs the same function in-process, allocation by tracemalloc. A third row times the CPython
plant + firmware together (simulated seconds per wall second), which bounds the end-to-end demo.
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
    script = f"import sys; sys.path.insert(0, {str(ROOT)!r}); from firmware.tick_bench import main; main({ticks})"
    out = subprocess.run(
        [str(MICROPYTHON), "-c", script], capture_output=True, text=True, timeout=120, check=True
    ).stdout
    found = dict(re.findall(r"(\w+)=([-0-9.e]+)", out))
    return {key: float(value) for key, value in found.items()}


def cpython_figures(ticks: int = TICKS) -> dict[str, float]:
    from firmware import tick_bench

    tick_us, _ = tick_bench.run(ticks)
    frame_us = tick_bench.run_frames(ticks // 4)
    robot, hal, clock = tick_bench.build_robot()
    for _ in range(50):
        clock.advance(1000)
        robot.control_tick()
    tracemalloc.start()
    before = tracemalloc.take_snapshot()
    for _ in range(1000):
        clock.now_us += 1000
        robot.link.last_valid_us = clock.now_us
        for wheel in hal.wheels:
            wheel.counter.advance(150)
        robot.control_tick()
    after = tracemalloc.take_snapshot()
    tracemalloc.stop()
    firmware_dir = str(ROOT / "firmware")
    grown = sum(
        stat.size_diff
        for stat in after.compare_to(before, "filename")
        if stat.traceback[0].filename.startswith(firmware_dir) and stat.size_diff > 0
    )
    return {"tick_us": tick_us, "alloc_bytes": grown / 1000, "frame_us": frame_us}


def plant_speed(sim_s: float = 1.0) -> float:
    from firmware.sim import SimRobot
    from protocol.messages import Command

    sim = SimRobot(1)
    sim.start()
    cmd = Command(robot_id=1, vx_m_s=1.5, omega_rad_s=1.0)
    started = time.perf_counter()
    for _ in range(round(sim_s * 1000)):
        sim.robot.link._accept(cmd)
        sim.tick()
    return sim_s / (time.perf_counter() - started)


def main() -> None:
    mp = micropython_figures()
    cp = cpython_figures()
    print("| interpreter | control tick (us) | bytes allocated per tick | one Command in the IRQ (us) | target |")
    print("|---|---|---|---|---|")
    verdict = "met" if mp["tick_us"] <= TARGET_TICK_US else "NOT met"
    print(
        f"| MicroPython unix ({TICKS} ticks) | {mp['tick_us']:.1f} | {mp['alloc_bytes']:.2f} "
        f"| {mp['frame_us']:.1f} | <= {TARGET_TICK_US:.0f} us: {verdict} |"
    )
    print(f"| CPython {sys.version.split()[0]} | {cp['tick_us']:.1f} | {cp['alloc_bytes']:.2f} | {cp['frame_us']:.1f} | - |")
    print()
    print(f"plant + firmware (CPython, 5 kHz plant sub-steps): {plant_speed():.1f} simulated s per wall s per robot")


if __name__ == "__main__":
    main()
