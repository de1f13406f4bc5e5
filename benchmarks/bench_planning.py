"""Planner benchmark: 200 seeded SSL scenes (12 x 9 m, 21 obstacles of r = 0.18 m, 11 robots,
3 m/s and 3 m/s^2), planned by the hybrid planner and, on fewer scenes, by a plain RRT.

Prints per-robot plan time (median, p99), the share solved straight / parabola / ERRT, failures,
paths that collide under an exact check, path length over the visibility-graph shortest length,
eta over the bang-bang time of the straight distance, and the 11-robot `plan_batch` time in
process and as a round trip through the socket (a `python -m host_ai.planning` subprocess), the
latter once as is and once with the client's start-up objects frozen out of its collector.
`--figure PATH` instead draws the Fig. 3 comparison (plain RRT and parabola on one scene).

Run: `.venv/bin/python -m benchmarks planning` (part of `make bench`).
"""

import argparse
import gc
import os
import time

import numpy as np

from host_ai.field import ROBOT_RADIUS_M, Field
from host_ai.planning.client import PlannerClient, spawn_subprocess
from host_ai.planning.errt import PLAIN_RRT
from host_ai.planning.evaluation import VisibilityGraph, random_scene
from host_ai.planning.geometry import Scene
from host_ai.planning.messages import field_message
from host_ai.planning.planner import HybridPlanner, Limits, PlannerSettings, PlanRobot
from host_ai.planning.trajectory import rest_to_rest_time_s

SCENES = 200
RRT_SCENES = 40
SEED_BASE = 2020_000
LIMITS = Limits(3.0, 3.0)
DT_S = 0.016
FIELD = Field()


def _exact_scene(obstacles: np.ndarray) -> Scene:
    return Scene.build(
        FIELD, obstacles[:, :2], obstacles[:, 2], FIELD.defense_areas(ROBOT_RADIUS_M)
    )


def run_planner(planner: HybridPlanner, scene_count: int) -> dict:
    times_ms, cpu_ms, methods, ratios, eta_ratios = [], [], [], [], []
    colliding = 0
    for index in range(scene_count):
        scene = random_scene(SEED_BASE + index)
        exact = _exact_scene(scene.obstacles)
        graph = None
        for robot_id, (start, target) in enumerate(zip(scene.starts, scene.targets, strict=True)):
            robot = PlanRobot(robot_id, start, np.zeros(2), target)
            began, began_cpu = time.perf_counter(), time.thread_time()
            plan = planner.plan(FIELD, scene.obstacles, robot, LIMITS, DT_S)
            times_ms.append((time.perf_counter() - began) * 1e3)
            cpu_ms.append((time.thread_time() - began_cpu) * 1e3)
            methods.append(plan.method)
            if plan.method == "none":
                continue
            if not exact.polyline_free(plan.path):
                colliding += 1
            if plan.method == "straight":
                shortest = float(np.hypot(*(target - start)))
            else:
                graph = graph or VisibilityGraph(exact)
                shortest = graph.shortest_length(start, target)
            ratios.append(plan.length_m / shortest)
            bound = rest_to_rest_time_s(float(np.hypot(*(target - start))), 3.0, 3.0)
            eta_ratios.append(plan.eta_s / bound)
    times = np.array(times_ms)
    cpu = np.array(cpu_ms)
    methods = np.array(methods)
    return {
        "plans": len(methods),
        "share": {m: float((methods == m).mean()) for m in ("straight", "parabola", "errt")},
        "failures": int((methods == "none").sum()),
        "colliding": colliding,
        "median_ms": float(np.median(times)),
        "p99_ms": float(np.percentile(times, 99)),
        "cpu_median_ms": float(np.median(cpu)),
        "cpu_p99_ms": float(np.percentile(cpu, 99)),
        "by_method_ms": {
            m: float(np.median(times[methods == m]))
            for m in ("straight", "parabola", "errt")
            if (methods == m).any()
        },
        "length_ratio": float(np.mean(ratios)),
        "length_ratio_p95": float(np.percentile(ratios, 95)),
        "eta_ratio": float(np.mean(eta_ratios)),
    }


def batch_times(scene_count: int) -> tuple[np.ndarray, np.ndarray]:
    """(wall, CPU) milliseconds per in-process `plan_batch` of 11 robots (no socket, no JSON)."""
    planner = HybridPlanner()
    times, cpu = [], []
    for index in range(scene_count):
        scene = random_scene(SEED_BASE + index)
        robots = [
            PlanRobot(k, s, np.zeros(2), t)
            for k, (s, t) in enumerate(zip(scene.starts, scene.targets, strict=True))
        ]
        began, began_cpu = time.perf_counter(), time.thread_time()
        planner.plan_batch(FIELD, scene.obstacles, robots, LIMITS, DT_S)
        times.append((time.perf_counter() - began) * 1e3)
        cpu.append((time.thread_time() - began_cpu) * 1e3)
    return np.array(times), np.array(cpu)


def team_batch_times(scene_count: int) -> tuple[np.ndarray, np.ndarray, int, int]:
    """(wall, CPU) ms per in-process 11-robot `plan_batch` where every robot's body (a 0.18 m
    disc at its start) is an obstacle too and each robot ignores its own; also the number of
    escaped plans (a start inside an obstacle it does not ignore) and of colliding paths."""
    planner = HybridPlanner()
    times, cpu = [], []
    escaped = colliding = 0
    for index in range(scene_count):
        scene = random_scene(SEED_BASE + index)
        own = len(scene.obstacles)
        bodies = np.column_stack([scene.starts, np.full(len(scene.starts), 0.18)])
        obstacles = np.vstack([scene.obstacles, bodies])
        robots = [
            PlanRobot(k, s, np.zeros(2), t, ignore=(own + k,))
            for k, (s, t) in enumerate(zip(scene.starts, scene.targets, strict=True))
        ]
        began, began_cpu = time.perf_counter(), time.thread_time()
        plans = planner.plan_batch(FIELD, obstacles, robots, LIMITS, DT_S)
        times.append((time.perf_counter() - began) * 1e3)
        cpu.append((time.thread_time() - began_cpu) * 1e3)
        for k, plan in enumerate(plans):
            escaped += plan.escaped
            if plan.method != "none" and not plan.escaped:
                applies = np.delete(obstacles, own + k, axis=0)
                colliding += not _exact_scene(applies).polyline_free(plan.path)
    return np.array(times), np.array(cpu), escaped, colliding


def socket_round_trips(
    scene_count: int, freeze_client: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """(round trip, server's elapsed_ms) per 11-robot plan_batch to a fresh subprocess server.

    The round trip includes this (client) process's own garbage collector: a full pass over its
    heap of imports takes 10-20 ms and falls into about one request in a hundred (decoding a
    reply makes ~2000 lists). With `freeze_client` the objects alive before the loop are moved
    out of the collector's reach (`gc.freeze()`, what a latency-sensitive caller does after
    start-up), and put back afterwards.
    """
    server = spawn_subprocess()
    field = field_message(FIELD)
    limits = {"v_max": LIMITS.v_max_m_s, "a_max": LIMITS.a_max_m_s2}
    trips, served = [], []
    if freeze_client:
        gc.collect()
        gc.freeze()
    try:
        with PlannerClient(server.host, server.port) as client:
            for index in range(scene_count):
                scene = random_scene(SEED_BASE + index)
                obstacles = [{"x": x, "y": y, "r": r} for x, y, r in scene.obstacles.tolist()]
                robots = [
                    {"id": k, "pos": s.tolist(), "vel": [0.0, 0.0], "target": t.tolist()}
                    for k, (s, t) in enumerate(zip(scene.starts, scene.targets, strict=True))
                ]
                message = {"op": "plan_batch", "field": field, "obstacles": obstacles}
                message.update(robots=robots, limits=limits, dt=DT_S)
                began = time.perf_counter()
                reply = client.request(message)
                trips.append((time.perf_counter() - began) * 1e3)
                served.append(reply["elapsed_ms"])
    finally:
        server.stop()
        gc.unfreeze()
    return np.array(trips), np.array(served)


def _row(name: str, scenes: int, r: dict) -> str:
    share = r["share"]
    return (
        f"| {name} | {scenes} | {r['plans']} | {share['straight']:.1%} | {share['parabola']:.1%} | "
        f"{share['errt']:.1%} | {r['failures']} | {r['colliding']} | {r['median_ms']:.3f} | "
        f"{r['p99_ms']:.2f} | {r['length_ratio']:.3f} | {r['length_ratio_p95']:.3f} | "
        f"{r['eta_ratio']:.3f} |"
    )


def main() -> None:
    print(f"load average before: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores\n")
    hybrid = run_planner(HybridPlanner(), SCENES)
    plain = run_planner(
        HybridPlanner(PlannerSettings(use_straight=False, use_parabola=False, errt=PLAIN_RRT)),
        RRT_SCENES,
    )
    batches, batches_cpu = batch_times(SCENES)
    team, team_cpu, team_escaped, team_colliding = team_batch_times(SCENES)
    trips, served = socket_round_trips(SCENES)
    frozen_trips, frozen_served = socket_round_trips(SCENES, freeze_client=True)
    print(
        "| planner | scenes | plans | straight | parabola | ERRT | failures | colliding | "
        "median ms/robot | p99 ms/robot | length / shortest (mean) | length / shortest (p95) | "
        "eta / bang-bang (mean) |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    print(_row("hybrid (straight, parabola, ERRT)", SCENES, hybrid))
    print(_row("plain RRT (first scenes only)", RRT_SCENES, plain))
    print(
        f"\nhybrid per-robot CPU time: median {hybrid['cpu_median_ms']:.3f} ms, "
        f"p99 {hybrid['cpu_p99_ms']:.2f} ms (wall times above include waiting for the CPU)"
    )
    by_method = ", ".join(f"{m} {ms:.3f} ms" for m, ms in hybrid["by_method_ms"].items())
    print(f"\nhybrid median plan time by method: {by_method}")
    print(
        "\n| 11-robot plan_batch | requests | median ms | p99 ms | max ms |\n|---|---|---|---|---|"
    )
    rows = (
        ("in-process planning, wall", batches),
        ("in-process planning, CPU time", batches_cpu),
        ("in-process, robots as obstacles (ignore own), wall", team),
        ("in-process, robots as obstacles (ignore own), CPU", team_cpu),
        ("server planning (elapsed_ms)", served),
        ("round trip through the socket, wall", trips),
        ("server planning (elapsed_ms), 2nd server", frozen_served),
        ("round trip, client after gc.freeze(), wall", frozen_trips),
    )
    for name, ms in rows:
        print(
            f"| {name} | {len(ms)} | {np.median(ms):.2f} | {np.percentile(ms, 99):.2f} | "
            f"{ms.max():.2f} |"
        )
    print(
        f"\nrobots as obstacles: {team_escaped} of {len(team) * 11} plans escaped (a start inside "
        f"another robot's or an obstacle's clearance), {team_colliding} colliding paths"
    )
    print(
        "\ntargets: median <= 0.5 ms, p99 <= 5 ms per robot; round trip p99 <= 10 ms; "
        "0 colliding; mean length <= 1.10 x shortest"
    )


def figure(path: str, seed: int = SEED_BASE + 3) -> None:
    """Fig. 3 after the paper: one robot's plain-RRT path and parabola path on one scene."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Rectangle

    scene = random_scene(seed)
    hybrid = HybridPlanner()
    plain = HybridPlanner(PlannerSettings(use_straight=False, use_parabola=False, errt=PLAIN_RRT))
    chosen = None
    for robot_id, (start, target) in enumerate(zip(scene.starts, scene.targets, strict=True)):
        robot = PlanRobot(robot_id, start, np.zeros(2), target)
        plan = hybrid.plan(FIELD, scene.obstacles, robot, LIMITS, DT_S)
        if plan.method == "parabola" and np.hypot(*(target - start)) > 6.0:
            chosen = robot, plan
            break
    if chosen is None:
        raise SystemExit(f"scene {seed} has no long parabola; pick another seed")
    robot, parabola = chosen
    rrt = plain.plan(FIELD, scene.obstacles, robot, LIMITS, DT_S)
    fig, ax = plt.subplots(figsize=(9, 6.9))
    b = FIELD.bounds
    ax.add_patch(Rectangle(b[:2], *(b[2:] - b[:2]), fill=False, color="0.3"))
    for rect in FIELD.defense_areas(ROBOT_RADIUS_M):
        ax.add_patch(Rectangle(rect[:2], *(rect[2:] - rect[:2]), color="0.85"))
    for x, y, r in scene.obstacles:
        ax.add_patch(Circle((x, y), r, color="tab:red", alpha=0.35))
        ax.add_patch(Circle((x, y), ROBOT_RADIUS_M, color="tab:red"))
    ax.plot(
        *rrt.path.T,
        color="tab:blue",
        lw=1.4,
        label=f"plain RRT: {rrt.length_m:.2f} m, eta {rrt.eta_s:.2f} s",
    )
    ax.plot(
        *parabola.path.T,
        color="tab:green",
        lw=2.2,
        label=f"parabola: {parabola.length_m:.2f} m, eta {parabola.eta_s:.2f} s",
    )
    ax.plot(*robot.pos, "ko")
    ax.plot(*robot.target, "k*", ms=12)
    ax.set_xlim(b[0] - 0.3, b[2] + 0.3)
    ax.set_ylim(b[1] - 0.3, b[3] + 0.3)
    ax.set_aspect("equal")
    ax.set_title(f"RRT and parabola path planners on one scene (seed {seed})")
    ax.legend(loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--figure", help="write the Fig. 3 comparison PNG here instead")
    args = parser.parse_args()
    if args.figure:
        figure(args.figure)
    else:
        main()
