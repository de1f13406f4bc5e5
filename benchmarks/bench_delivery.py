"""Delivery of 60 Hz AI frames (issue 16): per scheme, robot count and channel, the % of
robot-frames applied by the robot within 5 ms and 10 ms of entering the board's table, the worst
delay and the frames never delivered; beside the targets, and beside what a scheduler that knew
the channel could reach on the Gilbert-Elliott row.

The same code as `mrl-sim delivery` (sim.delivery), SECONDS simulated seconds per row (the docs'
table is the CLI's 60 s run, whose Wi-Fi station comes on at 20 s; here at WIFI_ON_S), with
channel agility on (the board's default); the Wi-Fi row's recovery (sim.delivery.recovery, on
BIN_S bins) beside the target of issue 16, and the stale commands the robots applied.
"""

import time

from sim.delivery import (
    OTHER_BASE_ROW,
    delivery_markdown,
    delivery_rows,
    ideal_delivery,
    recovery,
    wifi_row,
)

SECONDS = 8.0
WIFI_ON_S = 4.0
GE_ROW = "ge-t:0.10,2"
CONDITIONS = ("none", "bern:0.1", GE_ROW, wifi_row(WIFI_ON_S), OTHER_BASE_ROW)
BIN_S = 0.01
BACK_WITHIN_S = 0.15  # issue 16: delivery back to >= 99 % within 5 ms no later than this after the start


def main() -> None:
    started = time.perf_counter()
    rows = delivery_rows(conditions=CONDITIONS, seconds=SECONDS, bin_s=BIN_S)
    print(f"\nnrf24-2mbps, 60 Hz AI frames, {SECONDS:g} simulated s per row "
          f"({time.perf_counter() - started:.1f} s wall):\n")
    print(delivery_markdown(rows))
    by = {(r["loss"], r["scheme"], r["robots"]): r for r in rows}
    print("\n| target | measured | met |")
    print("|---|---|---|")
    for scheme in ("slotted", "fast"):
        r = by[(GE_ROW, scheme, 11)]
        met = r["within_5ms_pct"] >= 99.0 and r["within_10ms_pct"] >= 99.9
        print(f"| {scheme}, 11 robots, {GE_ROW}: >= 99 % within 5 ms, >= 99.9 % within 10 ms | "
              f"{r['within_5ms_pct']:.2f} % / {r['within_10ms_pct']:.2f} % | {'yes' if met else 'no'} |")
    for scheme in ("slotted", "fast"):
        r = by[(wifi_row(WIFI_ON_S), scheme, 11)]
        rec = recovery(r, WIFI_ON_S)
        back = rec["back_s"]
        move = "none" if rec["first_move_s"] is None else f"{1000 * rec['first_move_s']:.0f} ms"
        print(f"| {scheme}, 11 robots, Wi-Fi from {WIFI_ON_S:g} s: back to >= 99 % within 5 ms "
              f"({BIN_S * 1000:g} ms bins) by {BACK_WITHIN_S * 1000:g} ms | move after {move}, back "
              f"{'never' if back is None else f'after {1000 * back:.0f} ms'} | "
              f"{'yes' if back is not None and back <= BACK_WITHIN_S else 'no'} |")
    stale = sum(r["stale_applied"] for r in rows)
    print(f"| no robot applies a stale command (every row) | {stale} applied | {'yes' if stale == 0 else 'no'} |")
    r = by[("none", "slotted", 16)]
    print(f"| slotted, 16 robots, clean: >= 280 Hz, exact accounting | {r['cycle_hz']:.1f} Hz, "
          f"{'exact' if r['exact'] else 'NOT exact'} | {'yes' if r['cycle_hz'] >= 280 and r['exact'] else 'no'} |")
    print(f"\nThe bound on {GE_ROW} for a scheduler that knew the channel (sim.delivery.ideal_delivery):\n")
    print("| commands' air time | within 5 ms % | within 10 ms % |")
    print("|---|---:|---:|")
    for need_us, what in ((400, "one 12-byte command (0.4 ms)"), (1200, "the 11-robot burst (1.2 ms)")):
        bound = ideal_delivery(GE_ROW, need_us)
        print(f"| {what} | {bound['within_5ms_pct']:.2f} | {bound['within_10ms_pct']:.2f} |")
