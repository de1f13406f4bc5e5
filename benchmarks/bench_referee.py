"""Playing by the referee: the default referee script (sim.referee, every game state) over seeded
runs of the simulated match, with the opponents as they are and with the opponents crowding the
ball's circle (`--adversarial`), each state's rule numbers measured on the ground truth
(sim.fouls): the worst figure over all runs beside the rule, the violations, and our ball
placements (share done, median time).

`python -m benchmarks referee` (`make bench` runs it with the others) runs the seeds in
BENCH_REFEREE_SEEDS (default 1,2) in both modes, two runs at a time (each with its own planner
subprocess) on two cores. The note's figures come from
`BENCH_REFEREE_SEEDS=1,2,3,4,5,6 python -m benchmarks referee` (docs/host_ai.md).
"""

from __future__ import annotations

import gc
import os
import statistics
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from sim.fouls import FIGURE_RULES
from sim.match import Match, MatchConfig
from sim.referee import load_script

SEEDS = tuple(int(s) for s in os.environ.get("BENCH_REFEREE_SEEDS", "").split(",") if s) or (1, 2)
WORKERS = 2


def run_scripted(seed: int, adversarial: bool) -> dict[str, Any]:
    """One run of the default script: its foul report, timing and the script's steps."""
    match = Match(MatchConfig(seed=seed, referee_script=load_script("default", seed), adversarial=adversarial,
                              duration_s=600.0))
    gc.collect()
    gc.freeze()
    summary = match.run()
    return {"seed": seed, "adversarial": adversarial, "fouls": summary["fouls"], "wall_s": summary["wall_s"],
            "simulated_s": summary["simulated_s"], "steps": summary["referee"]["steps"],
            "ai_ms_per_frame": summary["ai_ms_per_frame"]}


def _run(args: tuple[int, bool]) -> dict[str, Any]:
    return run_scripted(*args)


def aggregate(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Per state and figure, the worst over the runs (with its seed); violations summed; our
    placements over all runs; the script's waits that ended by timeout."""
    states: dict[str, dict[str, Any]] = {}
    placements: dict[str, Any] = {"count": 0, "done": 0, "times_s": []}
    timeouts = 0
    for run in runs:
        fouls = run["fouls"]
        timeouts += sum(1 for step in run["steps"] if step["waited"] == "timeout")
        for key, entry in fouls.items():
            if key in ("placements", "violations"):
                continue
            state = states.setdefault(key, {"visits": 0, "worst": {}, "violations": {}})
            state["visits"] += entry["visits"]
            for name, value in entry["worst"].items():
                if value is None:
                    continue
                kind = FIGURE_RULES[name][1]
                old = state["worst"].get(name)
                if old is None or (value < old[0] if kind == "min" else value > old[0]):
                    state["worst"][name] = (value, run["seed"])
            for rule, count in entry["violations"].items():
                state["violations"][rule] = state["violations"].get(rule, 0) + count
        p = fouls["placements"]
        placements["count"] += p["count"]
        placements["done"] += p["done"]
        placements["times_s"] += p["times_s"]
    return {"states": states, "placements": placements, "step_timeouts": timeouts,
            "violations": sum(run["fouls"]["violations"] for run in runs)}


def main() -> None:
    started = time.perf_counter()
    jobs = [(seed, adversarial) for adversarial in (False, True) for seed in SEEDS]
    with ProcessPoolExecutor(max_workers=WORKERS) as pool:
        runs = list(pool.map(_run, jobs))
    wall_s = time.perf_counter() - started
    load = os.getloadavg()[0]
    for mode in (False, True):
        mine = [r for r in runs if r["adversarial"] is mode]
        summary = aggregate(mine)
        title = "opponents crowding the ball (adversarial)" if mode else "opponents as scripted"
        sim_s = sum(r["simulated_s"] for r in mine)
        print(f"### {title}: {len(mine)} runs (seeds {', '.join(map(str, SEEDS))}), {sim_s:.0f} simulated s\n")
        print("| state | visits | figure | worst (seed) | rule | violations |")
        print("|---|---|---|---|---|---|")
        for key, state in sorted(summary["states"].items()):
            broken = ", ".join(f"{rule} x{n}" for rule, n in state["violations"].items()) or "0"
            if not state["worst"]:
                print(f"| {key} | {state['visits']} | - | - | - | {broken} |")
                continue
            for k, (name, (value, seed)) in enumerate(sorted(state["worst"].items())):
                bound, kind = FIGURE_RULES[name]
                first = k == 0
                print(f"| {key if first else ''} | {state['visits'] if first else ''} | {name} | {value:.3f} ({seed}) "
                      f"| {'>=' if kind == 'min' else '<='} {bound:g} | {broken if first else ''} |")
        p = summary["placements"]
        share = f"{100.0 * p['done'] / p['count']:.0f} %" if p["count"] else "n/a"
        median = f"{statistics.median(p['times_s']):.2f} s" if p["times_s"] else "n/a"
        print(f"\nour ball placements: {p['done']}/{p['count']} done ({share}), median time {median}; "
              f"violations in all: {summary['violations']}; script waits that timed out: {summary['step_timeouts']}")
        wall = sum(r["wall_s"] for r in mine)
        ai = statistics.mean(r["ai_ms_per_frame"] for r in mine)
        print(f"wall {wall:.0f} s for {sim_s:.0f} simulated s ({wall / max(sim_s, 1e-9):.2f} wall s per sim s), "
              f"AI {ai:.1f} ms per frame\n")
    print(f"({len(runs)} runs, {WORKERS} at a time, {wall_s:.0f} s wall, load {load:.1f} at the end)")


if __name__ == "__main__":
    main()
