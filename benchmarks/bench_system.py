"""The end-to-end simulation (sim.match) over seeded scenes: how often the Active robot
collects the moving ball, shoots and scores, how soon, the radio's cycle rate and loss, the
planner's per-frame latency, and the wall time per simulated second.

`python -m benchmarks system` (`make bench` runs it with the others). Seed 1 is `make run`'s
default scene; every other seed moves the ball's start and velocity (sim.match.ball_start).
Scenes run two at a time (each with its own planner subprocess) to keep the whole run short on
two cores; a scene stops 0.3 s after a goal. Every figure is measured on each run.
"""

from __future__ import annotations

import gc
import os
import statistics
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from sim.match import Match, MatchConfig, ball_start

SEEDS = tuple(int(s) for s in os.environ.get("BENCH_SEEDS", "").split(",") if s) or tuple(range(1, 11))
DURATION_S = 10.0
WORKERS = 2


def run_scene(seed: int, duration_s: float = DURATION_S, loss: str = "none") -> dict[str, Any]:
    """One scene's summary with its seed and the planner's raw per-frame latencies."""
    match = Match(MatchConfig(seed=seed, duration_s=duration_s, loss=loss))
    gc.collect()  # as mrl-sim match's main does: the scene's objects out of full collections
    gc.freeze()
    summary = match.run()
    summary["seed"] = seed
    summary["plan_ms"] = list(match.hub.plan_latencies_ms)
    summary.pop("link", None)
    return summary


def _median(values: list[float]) -> str:
    return f"{statistics.median(values):.2f} s" if values else "n/a"


def _share(count: int, total: int) -> str:
    return f"{count}/{total} ({100.0 * count / total:.0f} %)"


def _percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))] if ordered else float("nan")


def main() -> None:
    started = time.perf_counter()
    with ProcessPoolExecutor(max_workers=WORKERS) as pool:
        runs = list(pool.map(run_scene, SEEDS))
    bench_wall_s = time.perf_counter() - started

    print(f"{len(runs)} scenes, 11 v 11, up to {DURATION_S:.0f} simulated s each, no radio loss\n")
    print("| seed | ball start (m, m/s) | collected | first shot at goal (kicks) | goal | cycle Hz | loss % | plan p50 / p99 ms | wall s / sim s |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in runs:
        o, radio = r["outcome"], r["radio"]
        (x, y), (vx, vy) = ball_start(r["seed"])

        def at(value: float | None) -> str:
            return "-" if value is None else f"{value:.2f} s"

        print(
            f"| {r['seed']} | ({x:+.2f}, {y:+.2f}) at ({vx:+.2f}, {vy:+.2f}) | {at(o['ball_collected_s'])} "
            f"(robot {o['collected_by']}) | {at(o['shot_s'])} ({o['kicks']}) | {at(o['goal_s'])} | {radio['cycle_hz']:.1f} "
            f"| {radio['loss_pct']:.2f} | {_percentile(r['plan_ms'], 0.5):.1f} / {_percentile(r['plan_ms'], 0.99):.1f} "
            f"| {r['wall_s'] / r['simulated_s']:.2f} |"
        )
    print()
    for r in runs:
        if not r["outcome"]["goal"]:
            events = "; ".join(e.strip() for e in r["outcome"]["events"]) or "none"
            print(f"- seed {r['seed']}, no goal; events: {events}")
    n = len(runs)
    collected = [r["outcome"]["ball_collected_s"] for r in runs if r["outcome"]["ball_collected_s"] is not None]
    shots = [r["outcome"]["shot_s"] for r in runs if r["outcome"]["shot_s"] is not None]
    goals = [r["outcome"]["goal_s"] for r in runs if r["outcome"]["goal"]]
    plan = [ms for r in runs for ms in r["plan_ms"]]
    wall = sum(r["wall_s"] for r in runs)
    simulated = sum(r["simulated_s"] for r in runs)
    print()
    print("| figure | value |")
    print("|---|---|")
    print(f"| ball collected | {_share(len(collected), n)}, median {_median(collected)} |")
    print(f"| shot at their goal | {_share(len(shots), n)}, median {_median(shots)} |")
    print(f"| goal | {_share(len(goals), n)}, median {_median(goals)} |")
    print(f"| radio cycle rate | median {statistics.median(r['radio']['cycle_hz'] for r in runs):.1f} Hz, "
          f"slowest robot {min(r['radio']['slowest_robot_hz'] for r in runs):.1f} Hz |")
    print(f"| radio loss | max {max(r['radio']['loss_pct'] for r in runs):.2f} % |")
    print(f"| planner per frame (all robots) | p50 {_percentile(plan, 0.5):.1f} ms, p99 {_percentile(plan, 0.99):.1f} ms, "
          f"{sum(r['planner']['errors'] for r in runs)} errors |")
    print(f"| wall time per simulated second | {wall / simulated:.2f} s (one scene at a time; "
          f"{simulated:.1f} simulated s in {bench_wall_s:.0f} s wall with {WORKERS} at a time) |")


if __name__ == "__main__":
    main()
