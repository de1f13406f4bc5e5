"""World model, Get Ball and roles: tracker accuracy and delay compensation on synthetic vision,
Get Ball success and time over 100 seeded scenarios against a naive drive-to-the-ball baseline
(on ground truth, and through the tracker with noise, dropouts and latency), the Active role's
goals in seeded plays, and per-frame cost.

`python -m benchmarks skills`. Every figure is measured here on each run; nothing is stored.
"""

from __future__ import annotations

import math
import time

import numpy as np

from host_ai.geometry import from_angle, vec
from host_ai.roles.active import ActiveRole
from host_ai.roles.assignment import assign_roles
from host_ai.skills.command import RobotCommand
from host_ai.skills.get_ball import DriveToBall, GetBall, is_outgoing
from host_ai.world.state import BallState, RobotState, WorldState
from host_ai.world.tracker import Tracker, TrackerConfig
from sim.physics import SkillSim
from sim.trial import random_scenario, run_trial
from sim.vision import KickedBallPath, SyntheticVision

RATE_HZ = 60.0
NOISE_M = 0.003
DROPOUT = 0.1
VISION_LATENCY_S = 0.02
COMMAND_LATENCY_S = 0.03
SCENARIOS = 100
TRACKER_SEEDS = 10
ACTIVE_SCENARIOS = 20
RELOCK_POS_M = 0.01
RELOCK_VEL_M_S = 0.1


def _rms(values) -> float:
    return float(np.sqrt(np.mean(np.square(values)))) if len(values) else math.nan


def tracker_figures(rate_hz: float) -> dict[str, float]:
    """Errors over TRACKER_SEEDS runs of 8 s, a ball kicked four times in random directions."""
    raw, pos_all, vel_all, pos_steady, vel_steady, comp, uncomp = [], [], [], [], [], [], []
    relock = []
    for seed in range(TRACKER_SEEDS):
        rng = np.random.default_rng(seed)
        kicks = [(0.5 + 2.0 * k, vec(*(rng.uniform(1.0, 4.0) * np.array([math.cos(a), math.sin(a)]))))
                 for k, a in enumerate(rng.uniform(-math.pi, math.pi, 4))]
        path = KickedBallPath(vec(0.0, 0.0), kicks)
        vision = SyntheticVision(rng, noise_sigma_m=NOISE_M, dropout=DROPOUT, latency_s=VISION_LATENCY_S)
        tracker = Tracker(TrackerConfig(command_latency_s=COMMAND_LATENCY_S))
        kick_times = [k[0] for k in kicks]
        last_bad = {kick: kick for kick in kick_times}
        for k in range(int(8.0 * rate_hz)):
            t = k / rate_hz
            truth, truth_vel = path.at(t)
            frame, t_receive = vision.frame(t, truth)
            tracker.update(frame, t_receive)
            if tracker.ball is None or t < 0.2:
                continue
            now = tracker.state_at(t).ball
            ahead = tracker.state()
            e_pos = float(np.hypot(*(now.pos_m - truth)))
            e_vel = float(np.hypot(*(now.vel_m_s - truth_vel)))
            pos_all.append(e_pos)
            vel_all.append(e_vel)
            for kick in kick_times:
                if kick <= t < kick + 1.0 and (e_pos > RELOCK_POS_M or e_vel > RELOCK_VEL_M_S):
                    last_bad[kick] = t
            if frame.balls:
                raw.append(math.hypot(frame.balls[0].x_mm / 1e3 - truth[0], frame.balls[0].y_mm / 1e3 - truth[1]))
            if any(-0.1 <= t - kick < 0.15 for kick in kick_times):
                continue
            pos_steady.append(e_pos)
            vel_steady.append(e_vel)
            truth_ahead, _ = path.at(ahead.t_s)
            comp.append(float(np.hypot(*(ahead.ball.pos_m - truth_ahead))))
            uncomp.append(float(np.hypot(*(now.pos_m - truth_ahead))))
        relock.extend(last_bad[kick] + 1.0 / rate_hz - kick for kick in kick_times)
    return {
        "raw": _rms(raw), "pos_all": _rms(pos_all), "vel_all": _rms(vel_all),
        "pos_steady": _rms(pos_steady), "vel_steady": _rms(vel_steady),
        "comp": _rms(comp), "uncomp": _rms(uncomp),
        "relock_median": float(np.median(relock)), "relock_max": float(np.max(relock)),
    }


def get_ball_figures(skill_factory, with_tracker: bool) -> dict[str, float]:
    times, speeds, classes, incoming_ok, incoming_n, outgoing_ok, outgoing_n = [], [], [], 0, 0, 0, 0
    for seed in range(SCENARIOS):
        scenario = random_scenario(np.random.default_rng(seed))
        vision = None
        latency = 0.0
        if with_tracker:
            vision = SyntheticVision(np.random.default_rng(10_000 + seed), NOISE_M, dropout=DROPOUT, latency_s=VISION_LATENCY_S)
            latency = COMMAND_LATENCY_S
        outcome = run_trial(scenario, skill_factory(), vision=vision, command_latency_s=latency)
        outgoing = is_outgoing(scenario.robot_pos_m, scenario.ball_pos_m, scenario.ball_vel_m_s, 0.1)
        speeds.append(float(np.hypot(*scenario.ball_vel_m_s)))
        classes.append("outgoing" if outgoing else "incoming")
        if outgoing:
            outgoing_n += 1
            outgoing_ok += outcome.success
        else:
            incoming_n += 1
            incoming_ok += outcome.success
        times.append(outcome.time_s if outcome.success else math.inf)
    t = np.array(times)
    ok = t[np.isfinite(t)]
    return {
        "success": float(np.mean(np.isfinite(t))),
        "median": float(np.median(ok)) if len(ok) else math.nan,
        "p90": float(np.percentile(ok, 90)) if len(ok) else math.nan,
        "incoming": f"{incoming_ok}/{incoming_n}",
        "outgoing": f"{outgoing_ok}/{outgoing_n}",
        "times": t,
        "speeds": np.array(speeds),
        "classes": np.array(classes),
    }


def active_play(seed: int) -> tuple[str, float]:
    """One Active robot against a still goalkeeper and three still opponents in their half; the
    ball anywhere at 0-3 m/s. ('goal', time), ('out', time) when the ball leaves the field
    unheld, or ('timeout', 12 s)."""
    rng = np.random.default_rng(seed)
    sim = SkillSim()
    sim.add_robot(0, vec(rng.uniform(-5.5, 3.0), rng.uniform(-4.0, 4.0)), rng.uniform(-math.pi, math.pi))
    sim.add_robot(0, vec(5.8, rng.uniform(-0.5, 0.5)), math.pi, ours=False)
    for i in range(1, 4):
        sim.add_robot(i, vec(rng.uniform(1.0, 4.5), rng.uniform(-3.0, 3.0)), math.pi, ours=False)
    for i in range(4):
        sim.command(i, RobotCommand(vel_m_s=vec(0.0, 0.0)), ours=False)
    sim.set_ball(vec(rng.uniform(-4.0, 3.0), rng.uniform(-3.5, 3.5)),
                 from_angle(rng.uniform(-math.pi, math.pi), rng.uniform(0.0, 3.0)))
    role = ActiveRole()
    field = sim.field
    while sim.t_s < 12.0:
        sim.command(0, role.step(sim.world(), 0))
        sim.step()
        if sim.ball.pos_m[0] > field.half_length_m and abs(sim.ball.pos_m[1]) < field.goal_width_m / 2.0:
            return "goal", sim.t_s
        if not field.contains(sim.ball.pos_m) and not sim.holds_ball(0):
            return "out", sim.t_s
    return "timeout", sim.t_s


def _full_world(seed: int) -> WorldState:
    rng = np.random.default_rng(seed)

    def spot():
        return vec(rng.uniform(-5.5, 5.5), rng.uniform(-4.0, 4.0))

    return WorldState(
        0.0, BallState(spot(), vec(1.0, 0.5), 0.64),
        {i: RobotState(i, spot(), 0.0) for i in range(11)},
        {i: RobotState(i, spot(), 0.0) for i in range(11)},
    )


def per_frame_costs() -> dict[str, float]:
    worlds = [_full_world(seed) for seed in range(30)]
    started = time.perf_counter()
    for world in worlds:
        assign_roles(world, goalie_id=0)
    assign_ms = (time.perf_counter() - started) / len(worlds) * 1e3
    role = ActiveRole()
    started = time.perf_counter()
    for world in worlds:
        role.step(world, 1)
    active_ms = (time.perf_counter() - started) / len(worlds) * 1e3
    skill = GetBall()
    started = time.perf_counter()
    for world in worlds:
        skill.step(world, 1, vec(6.0, 0.0))
    get_ball_ms = (time.perf_counter() - started) / len(worlds) * 1e3
    rng = np.random.default_rng(0)
    vision = SyntheticVision(rng)
    robots = {i: (vec(rng.uniform(-5, 5), rng.uniform(-4, 4)), 0.0) for i in range(11)}
    tracker = Tracker()
    frames = [vision.frame(k / RATE_HZ, vec(0.01 * k, 0.0), robots, robots) for k in range(120)]
    started = time.perf_counter()
    for frame, t_receive in frames:
        tracker.update(frame, t_receive)
        tracker.state()
    tracker_ms = (time.perf_counter() - started) / len(frames) * 1e3
    return {"assign": assign_ms, "active": active_ms, "get_ball": get_ball_ms, "tracker": tracker_ms}


def main() -> None:
    rates = (60.0, 75.0)
    figures = [tracker_figures(rate) for rate in rates]
    print(f"### Tracker ({TRACKER_SEEDS} x 8 s, ball kicked 4 times at 1-4 m/s, "
          f"noise {NOISE_M * 1e3:.0f} mm per axis, {DROPOUT:.0%} dropouts)\n")
    print("| figure | " + " | ".join(f"{rate:.0f} Hz" for rate in rates) + " |")
    print("|---|" + "---|" * len(rates))
    total = (VISION_LATENCY_S + COMMAND_LATENCY_S) * 1e3
    rows = (
        ("raw detection error (RMS, radial)", "raw", 1e3, "mm"),
        ("filtered position error, all frames", "pos_all", 1e3, "mm"),
        ("filtered position error, away from kicks", "pos_steady", 1e3, "mm"),
        ("velocity error, all frames", "vel_all", 1.0, "m/s"),
        ("velocity error, away from kicks", "vel_steady", 1.0, "m/s"),
        (f"error when the command acts ({total:.0f} ms later), compensated", "comp", 1e3, "mm"),
        ("same, uncompensated (estimate at capture time)", "uncomp", 1e3, "mm"),
        ("after a kick, back within 10 mm and 0.1 m/s for good: median", "relock_median", 1e3, "ms"),
        ("same, worst of 40 kicks", "relock_max", 1e3, "ms"),
    )
    for label, key, scale, unit_name in rows:
        digits = {"mm": 2, "ms": 0}.get(unit_name, 3)
        print(f"| {label} | " + " | ".join(f"{f[key] * scale:.{digits}f} {unit_name}" for f in figures) + " |")
    print(f"\n### Get Ball ({SCENARIOS} seeded scenarios: ball 0-4 m/s any direction, robot anywhere, "
          "target the goal centre; success = in the dribbler, within 0.12 m, facing within 10 deg; 10 s limit)\n")
    print("| skill | perception | success | median time | p90 time | incoming ok | outgoing ok |")
    print("|---|---|---|---|---|---|---|")
    results = {}
    for name, factory in (("GetBall", GetBall), ("naive drive-to-ball", DriveToBall)):
        for with_tracker in (False, True):
            r = get_ball_figures(factory, with_tracker)
            results[(name, with_tracker)] = r
            perception = (f"tracker ({NOISE_M * 1e3:.0f} mm, {DROPOUT:.0%} drop, "
                          f"{(VISION_LATENCY_S + COMMAND_LATENCY_S) * 1e3:.0f} ms)") if with_tracker else "ground truth"
            print(f"| {name} | {perception} | {r['success']:.0%} | {r['median']:.2f} s | {r['p90']:.2f} s "
                  f"| {r['incoming']} | {r['outgoing']} |")
    for with_tracker in (False, True):
        a = results[("GetBall", with_tracker)]["times"]
        b = results[("naive drive-to-ball", with_tracker)]["times"]
        faster = float(np.mean(a < b))
        both = np.isfinite(a) & np.isfinite(b)
        label = "tracker" if with_tracker else "ground truth"
        print(f"\nPaired, {label}: GetBall faster in {faster:.0%} of scenarios; "
              f"mean time {np.mean(a[both]):.2f} s vs {np.mean(b[both]):.2f} s where both succeed.")
    a = results[("GetBall", False)]
    b = results[("naive drive-to-ball", False)]
    print("\nBy initial class and ball speed, ground truth (mean of naive minus GetBall time, "
          "where both succeed; positive = GetBall faster):\n")
    print("| class | 0-1 m/s | 1-2 m/s | 2-3 m/s | 3-4 m/s |")
    print("|---|---|---|---|---|")
    for cls in ("incoming", "outgoing"):
        cells = []
        for lo in range(4):
            pick = (a["classes"] == cls) & (a["speeds"] >= lo) & (a["speeds"] < lo + 1)
            pick &= np.isfinite(a["times"]) & np.isfinite(b["times"])
            gain = b["times"][pick] - a["times"][pick]
            cells.append(f"{np.mean(gain):+.2f} s (n={pick.sum()})" if pick.any() else "-")
        print(f"| {cls} | " + " | ".join(cells) + " |")
    plays = [active_play(seed) for seed in range(ACTIVE_SCENARIOS)]
    goals = [t for outcome, t in plays if outcome == "goal"]
    outs = sum(1 for outcome, _ in plays if outcome == "out")
    print(f"\n### Active role ({ACTIVE_SCENARIOS} seeded plays: one robot vs a still goalkeeper and "
          "3 still opponents, ball anywhere at 0-3 m/s, 12 s limit)\n")
    print("| goals | median time to goal | ball left the field first | timeouts |")
    print("|---|---|---|---|")
    print(f"| {len(goals)}/{ACTIVE_SCENARIOS} | {np.median(goals):.2f} s | {outs} | "
          f"{ACTIVE_SCENARIOS - len(goals) - outs} |")
    costs = per_frame_costs()
    print("\n### Per-frame compute (11 v 11)\n")
    print("| step | mean |")
    print("|---|---|")
    print(f"| tracker.update + state (ball + 22 robots) | {costs['tracker']:.2f} ms |")
    print(f"| GetBall.step | {costs['get_ball']:.2f} ms |")
    print(f"| ActiveRole.step | {costs['active']:.2f} ms |")
    print(f"| assign_roles | {costs['assign']:.2f} ms |")


if __name__ == "__main__":
    main()
