"""Update rate per scheme and robot count (the paper's Table 1 on mrl-2020; every scheme on
both profiles), a robot switched off mid-run, and the loss accounting under Gilbert-Elliott loss.

The figures come from the same code as `mrl-sim bench`: the portable schedulers and the
firmware's radio handler on sim_radio, 2 simulated seconds per row.
"""

import time

from sim.board import SimSystem
from sim.cli import bench_markdown, bench_rows

ROBOTS = [8, 11, 14, 16]
SECONDS = 2.0


def robot_off() -> None:
    system = SimSystem("fast", 11, "nrf24-2mbps", seed=4)
    before = system.run_for(1.0)
    system.set_powered(5, False)
    during = system.run_for(1.5)  # the 1 s statistics window then holds only the "off" time
    others_before = min(r["rate_hz"] for r in before["robots"] if r["robot"] != 5)
    others_during = min(r["window_rate_hz"] for r in during["robots"] if r["robot"] != 5)
    off = next(r for r in during["robots"] if r["robot"] == 5)
    system.set_powered(5, True)
    back_at = None
    received = off["received"]
    for step in range(1, 201):
        system.sim.run_for(1000)
        if system.stats.robots[5].received > received:
            back_at = step
            break
    print("\nRobot 5 of 11 switched off for 1.5 s (fast, nrf24-2mbps):\n")
    print("| figure | value | target |")
    print("|---|---:|---|")
    print(f"| slowest other robot before | {others_before:.1f} Hz | |")
    print(f"| slowest other robot while off (1 s window) | {others_during:.1f} Hz | drop <= 10 % |")
    print(f"| change | {100 * (others_during / others_before - 1):+.1f} % | |")
    print(f"| robot 5 loss while off (1 s window) | {off['window_loss_pct']:.1f} % | 100 % |")
    print(f"| robot 5 answered again after | {back_at} ms | <= 100 ms |")


def accounting() -> None:
    print("\nAccounting under ge:0.05 loss, 11 robots, 5 simulated s:\n")
    print("| scheme | sent | received | lost (timeout/crc/gap) | pending | sent == received + lost + pending |")
    print("|---|---:|---:|---|---:|---|")
    for scheme in ("one-by-one", "fast", "slotted"):
        snap = SimSystem(scheme, 11, "nrf24-2mbps", "ge:0.05", seed=9).run_for(5.0)
        causes = {c: sum(r["lost_by_cause"][c] for r in snap["robots"]) for c in ("timeout", "crc", "gap")}
        pending = sum(r["pending"] for r in snap["robots"])
        exact = snap["sent"] == snap["received"] + snap["lost"] + pending
        print(f"| {scheme} | {snap['sent']} | {snap['received']} | {snap['lost']} "
              f"({causes['timeout']}/{causes['crc']}/{causes['gap']}) | {pending} | {exact} |")


def main() -> None:
    for profile in ("mrl-2020", "nrf24-2mbps"):
        schemes = ["broadcast", "one-by-one", "fast", "slotted"]
        started = time.perf_counter()
        rows = bench_rows(schemes, ROBOTS, profile, "none", SECONDS)
        print(f"\nProfile {profile}, {SECONDS:g} simulated s per row ({time.perf_counter() - started:.1f} s wall):\n")
        print(bench_markdown(rows))
    print("\nTargets: mrl-2020 one-by-one within +-5 % of 115/84/70/57 Hz, broadcast within +-10 % of "
          "58/45/35/29 Hz; fast on nrf24-2mbps >= 190 Hz (11 robots) and >= 130 Hz (16).")
    robot_off()
    accounting()
