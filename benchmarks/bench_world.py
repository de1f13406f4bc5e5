"""How fast the simulated world runs, and how well `--realtime` keeps pace with the wall clock.

1. The world without the AI (sim.world.SimWorld as the match builds it): 11 robots, each its
   portable firmware ticking at 1 kHz on its plant, the board's scheduler, the air, the field
   physics at 120 Hz with 11 opponent bodies and the ball. Instead of the AI a fixed pattern
   (a different slow figure of eight per robot, new commands at 60 Hz) goes into the board's
   CommandTable, as the board's pc_link puts commands there. Simulated seconds per wall second
   and per CPU second of this process (the machine is shared: CPU time is the steadier figure).
2. `make run` as a whole (sim.match, seed 1, the AI and its planner subprocess included), the
   same ratio.
3. `--realtime` (sim.match paced to the wall clock by sim.realtime) for about REALTIME_S of wall
   time, with the default referee script (sim.referee) so that a goal does not end the scene: the
   AI frames that missed their deadline (one frame period at 60 Hz) and by how much. A world that
   cannot keep pace would take longer than REALTIME_S for REALTIME_S simulated, so the run is then
   REALTIME_S times the scene's speed measured in 2. (the summary says how far it got).

`python -m benchmarks world`; BENCH_WORLD_REALTIME_S=0 leaves the live run out. The targets
(issue 14: >= 3x, >= 1.2x, <= 1 % late and none later than a frame period) are printed beside
the figures, never asserted. State the machine's load (`uptime`) with the figures.
"""

from __future__ import annotations

import math
import os
import time
from typing import Any

from basestation.profiles import get_profile
from basestation.stats import LinkStats
from host_ai.field import Field
from protocol.addresses import DEFAULT_CHANNEL, DEFAULT_TEAM_KEY
from protocol.messages import Command
from sim.world import SimWorld
from sim_radio import Simulator

ROBOTS = 11
WORLD_S = 5.0
MATCH_S = 5.0
REALTIME_S = float(os.environ.get("BENCH_WORLD_REALTIME_S", "60"))
PATTERN_PERIOD_US = 16_667  # new commands at the vision rate, as the AI sends them
TARGET_WORLD_X = 3.0
TARGET_MATCH_X = 1.2
TARGET_LATE_FRACTION = 0.01


def pattern_command(robot_id: int, t_s: float) -> Command:
    """Robot `robot_id`'s command at `t_s`: a slow figure of eight (<= 1.2 m/s, <= 1.5 rad/s),
    phase-shifted per robot, the dribbler on half the time and a kick every 2 s for odd ids."""
    phase = 2.0 * math.pi * (t_s / 4.0) + robot_id
    return Command(
        robot_id=robot_id,
        vx_m_s=1.2 * math.sin(phase),
        vy_m_s=0.8 * math.sin(2.0 * phase),
        omega_rad_s=1.5 * math.cos(phase),
        dribbler=0.5 if math.sin(phase) > 0.0 else 0.0,
        kick_m_s=3.0 if robot_id % 2 and (t_s % 2.0) < PATTERN_PERIOD_US / 1e6 else 0.0,
        kicker_arm=robot_id % 2 == 1,
    )


def build_world(seed: int = 1, scheme: str = "fast", profile: str = "nrf24-2mbps") -> tuple[Simulator, SimWorld]:
    """The match's field without its AI, commanded by `pattern_command` (started)."""
    from sim.match import OUR_START, THEIR_START

    sim = Simulator(get_profile(profile), seed=seed)
    world = SimWorld(sim, Field(), get_profile(profile), scheme)
    ids = list(range(ROBOTS))
    stats = LinkStats(ids, clock=lambda: sim.now_us / 1e6)
    team = world.add_team("yellow", {i: OUR_START[i] for i in ids}, stats, board_name="board", node_prefix="",
                          channel=DEFAULT_CHANNEL, team_key=DEFAULT_TEAM_KEY)
    for robot_id in ids:
        x, y = THEIR_START[robot_id]
        world.add_body("blue", robot_id, x, y, math.pi)
    world.place_ball((0.8, 1.6), (-1.1, -0.9))
    world.start()

    def command() -> None:
        t_s = sim.now_us / 1e6
        for robot_id in ids:
            team.table.set(pattern_command(robot_id, t_s))

    sim.every(PATTERN_PERIOD_US, command)
    return sim, world


def world_speed(sim_s: float = WORLD_S) -> dict[str, float]:
    sim, _ = build_world()
    sim.run_for(100_000)  # past the first commands
    wall, cpu = time.perf_counter(), time.process_time()
    sim.run_for(round(sim_s * 1e6))
    wall_s, cpu_s = time.perf_counter() - wall, time.process_time() - cpu
    return {"sim_s": sim_s, "wall_s": wall_s, "speed_x": sim_s / wall_s, "cpu_speed_x": sim_s / cpu_s}


def match_speed(sim_s: float = MATCH_S, realtime: bool = False) -> dict[str, Any]:
    """A make-run scene's summary (seed 1); `realtime`: paced, and with the default referee
    script so that it runs its whole `sim_s`."""
    import gc

    from sim.match import Match, MatchConfig
    from sim.referee import load_script

    match = Match(MatchConfig(seed=1, duration_s=sim_s, realtime=True, referee_script=load_script("default", 1))
                  if realtime else MatchConfig(seed=1, duration_s=sim_s))
    gc.collect()  # as mrl-sim match's main does
    gc.freeze()
    cpu = time.process_time()
    summary = match.run()
    summary["cpu_s"] = time.process_time() - cpu
    return summary


def _load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.2f} (1 min), {five:.2f} (5 min) on {os.cpu_count()} cores"


def main() -> None:
    print(f"machine: {_load()} before the runs\n")
    w = world_speed()
    m = match_speed()
    match_x = m["simulated_s"] / m["wall_s"]
    print("| run | simulated s | wall s | simulated s per wall s | per CPU s | target |")
    print("|---|---|---|---|---|---|")
    print(f"| world without the AI ({ROBOTS} robots, firmware at 1 kHz, plant, board, air, physics) "
          f"| {w['sim_s']:.1f} | {w['wall_s']:.2f} | {w['speed_x']:.2f} | {w['cpu_speed_x']:.2f} "
          f"| >= {TARGET_WORLD_X:g}x: {'met' if w['speed_x'] >= TARGET_WORLD_X else 'NOT met'} |")
    print(f"| make run (seed 1, 11 v 11, AI and planner included) | {m['simulated_s']:.1f} | {m['wall_s']:.2f} "
          f"| {match_x:.2f} | {m['simulated_s'] / m['cpu_s']:.2f} (this process) "
          f"| >= {TARGET_MATCH_X:g}x: {'met' if match_x >= TARGET_MATCH_X else 'NOT met'} |")
    print(f"\nAI per frame in that run: {m['ai_ms_per_frame']:.2f} ms mean")
    if REALTIME_S > 0:
        r = match_speed(round(REALTIME_S * min(1.0, match_x), 1), realtime=True)
        late = r["realtime"]
        ok = late["late_fraction"] <= TARGET_LATE_FRACTION and late["late_ms_max"] <= late["frame_period_ms"]
        print()
        print("| --realtime run | frames | late (count, %) | lateness p50 / p99 / max ms | world behind the wall clock max ms | target |")
        print("|---|---|---|---|---|---|")
        print(f"| {r['simulated_s']:.1f} simulated s in {r['wall_s']:.1f} s wall | {late['frames']} "
              f"| {late['late']} ({100 * late['late_fraction']:.2f} %) "
              f"| {late['late_ms_p50']:.1f} / {late['late_ms_p99']:.1f} / {late['late_ms_max']:.1f} "
              f"| {late['behind_ms_max']:.1f} "
              f"| <= {100 * TARGET_LATE_FRACTION:g} % late, none over {late['frame_period_ms']:.1f} ms: "
              f"{'met' if ok else 'NOT met'} |")
    print(f"\nmachine: {_load()} after the runs")


if __name__ == "__main__":
    main()
