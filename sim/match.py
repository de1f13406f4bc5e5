"""The whole system in simulation, the project's main job (`make run`, `python -m sim.match`).

    host_ai (tracker -> roles -> skills) -> planner service (a subprocess, over its socket)
      -> basestation scheduler (portable, on the wireless board) -> sim_radio (nRF24L01+ air)
        -> firmware (each robot's portable firmware on its simulated hardware and plant)
          -> field physics (ball, opponents, dribbler capture, kicks) -> simulated vision -> host_ai

Everything runs on one discrete-event clock (sim_radio's), faster than real time: the robots'
1 kHz control ticks, every radio packet, the 60 Hz camera with its noise, dropouts and latency,
and the AI, whose commands act a fixed processing latency after the frame that caused them.
The PC-to-board serial link is not in this loop (the AI writes the board's command table
directly); basestation's emulator and tests cover that link. Opponents stand in a formation and
only their goalie moves; the ball and the capture/kick rules are sim.physics's.
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

from basestation.board.scheduler import CommandTable, make_scheduler
from basestation.cli import OneLineParser, UsageError
from basestation.profiles import get_profile
from basestation.stats import LinkStats, percentile, render_markdown, render_rich
from basestation.timing import scheduler_config
from host_ai.field import Field
from host_ai.geometry import wrap_angle
from host_ai.planning.client import PlannerClient, PlannerError, RunningServer, spawn_subprocess
from host_ai.roles.active import ActiveConfig, ActiveRole
from host_ai.roles.assignment import ACTIVE
from host_ai.roles.team import TeamAI
from host_ai.skills.command import RobotCommand
from host_ai.skills.get_ball import GetBall, GetBallConfig
from host_ai.skills.motion import MotionLimits
from host_ai.world.kalman import RobotFilterConfig
from host_ai.world.tracker import Tracker, TrackerConfig, VisionFrame
from protocol.messages import Command, Feedback
from sim.board import ROBOTS_READY_US, SCHEMES, robot_radio_config
from sim.physics import SkillSim
from sim.robot import SimRobot
from sim.vision import SyntheticVision
from sim_radio import Simulator
from sim_radio.loss import parse_loss_spec

PHYSICS_HZ = 120  # ball, opponents and contacts; our robots' own physics runs at 1 kHz
VISION_HZ = 60
OBSTACLE_CLEARANCE_M = 0.20  # two robot radii and a margin, centre to centre
PASS_DISCOUNT = 0.5  # no attacker here runs to meet a pass, so passes must be clearly better than a shot
BALL_CLEARANCE_M = 0.30  # a robot radius, the ball's and a margin for a moving ball and a fast robot
HEADING_GAIN = 5.0  # rad/s per rad of heading error, for target-heading commands
OMEGA_MAX_RAD_S = 8.0
DRIBBLER_ON = 0.6
LIMITS = {"v_max": 2.5, "a_max": 3.0}
BRAKE_M_S2 = 2.4  # the firmware's limiter brakes at 3 m/s^2; the AI counts on less, for margin
# A command acts about 10 ms after its frame arrives (the wheels start 6 ms after the AI writes the
# table, measured, docs/host_ai.md) and holds until the next frame's, 16.7 ms on (33 ms when vision
# drops a frame): braking asked for later starts this much later than the tracked state shows.
LOOP_LATENCY_S = 0.045
RADIO_FIRMWARE_DELAY_S = 0.004  # table -> command acting: kick 2.3 ms, wheels 6 ms (measured)
FIELD_MARGIN_M = 0.02
FEEDBACK_OMEGA_SIGMA_RAD_S = 100.0
PLAIN_TABLE_EVERY_S = 3.0  # without a terminal the live table is printed this often instead

# Our formation (x, y, heading) attacking +x; the goalie is robot 0. Opponents mirror a part of it.
OUR_START = [
    (-5.6, 0.0, 0.0), (-3.5, 1.5, 0.0), (-3.5, -1.5, 0.0), (-2.0, 3.0, 0.0), (-2.0, -3.0, 0.0),
    (-1.5, 0.0, 0.0), (-0.8, 2.0, 0.0), (-0.8, -2.0, 0.0), (-4.5, 3.5, 0.0), (-4.5, -3.5, 0.0),
    (-3.0, 0.0, 0.0),
]
THEIR_START = [
    (5.6, 0.0), (4.2, 1.2), (4.2, -1.2), (3.0, 2.8), (3.0, -2.8), (2.0, 0.8),
    (2.2, -1.8), (1.0, 3.5), (1.0, -3.5), (3.2, 0.3), (4.8, 2.6),
]
BALL_START = ((0.8, 1.6), (-1.1, -0.9))  # a moving ball in midfield, rolling toward our half


def ball_start(seed: int) -> tuple[tuple[float, float], tuple[float, float]]:
    """The ball's start (position, velocity) for a seed: seed 1 is the default scene; any other
    seed draws, deterministically, a ball in midfield rolling at 0.6..1.6 m/s into our half."""
    if seed == 1:
        return BALL_START
    rng = np.random.default_rng([seed, 0xBA11])
    x, y = rng.uniform(-0.5, 1.5), rng.uniform(-2.0, 2.0)
    speed = rng.uniform(0.6, 1.6)
    angle = math.pi + rng.uniform(-0.9, 0.9) - 0.25 * y  # mostly toward our half, inwards
    return (round(x, 3), round(y, 3)), (round(speed * math.cos(angle), 3), round(speed * math.sin(angle), 3))


@dataclass
class MatchConfig:
    robots: int = 11
    opponents: int = 11
    scheme: str = "fast"
    profile: str = "nrf24-2mbps"
    loss: str = "none"
    seed: int = 1
    duration_s: float = 12.0
    vision_noise_m: float = 0.003
    vision_dropout: float = 0.05
    vision_latency_s: float = 0.015
    ai_latency_s: float = 0.004
    record: Path | None = None


@dataclass
class Outcome:
    collected_s: float | None = None
    collected_by: int | None = None
    shot_s: float | None = None
    shot_by: int | None = None
    shot_speed_m_s: float | None = None
    goal_s: float | None = None
    kicks: int = 0
    """Every kick, passes included; shot_* is the first kick aimed at their goal mouth."""
    events: list[str] = field(default_factory=list)


class _Listener:
    """The scheduler's events go to the statistics and, for replies, to the tracker."""

    def __init__(self, match: Match) -> None:
        self.match = match

    def on_sent(self, robot_id: int, seq: int, t: int) -> None:
        self.match.stats.on_sent(robot_id, seq, t)

    def on_reply(self, robot_id: int, seq: int, latency_us: int, feedback: Feedback) -> None:
        self.match.stats.on_reply(robot_id, seq, latency_us, feedback)
        self.match.tracker.update_feedback(feedback, self.match.now_s)

    def on_lost(self, robot_id: int, seq: int, cause: str) -> None:
        self.match.stats.on_lost(robot_id, seq, cause)

    def on_cycle(self, t: int, polled: int) -> None:
        self.match.stats.on_cycle(t, polled)


class Match:
    """One simulated game scene, built from a MatchConfig; `run()` plays it."""

    def __init__(self, config: MatchConfig, planner_port: int | None = None) -> None:
        if not 1 <= config.robots <= len(OUR_START):
            raise ValueError(f"robots must be 1..{len(OUR_START)}, got {config.robots}")
        if not 0 <= config.opponents <= len(THEIR_START):
            raise ValueError(f"opponents must be 0..{len(THEIR_START)}, got {config.opponents}")
        if config.scheme not in SCHEMES or config.scheme == "broadcast":
            raise ValueError(f"scheme must be one of {', '.join(s for s in SCHEMES if s != 'broadcast')}"
                             " (broadcast returns no feedback)")
        parse_loss_spec(config.loss)
        self.config = config
        self.field = Field()
        self.profile = get_profile(config.profile)
        self.outcome = Outcome()
        self.rng = np.random.default_rng(config.seed)
        ids = list(range(config.robots))

        self.sim = Simulator(self.profile, seed=config.seed, loss=config.loss)
        board = self.sim.add_node("board")
        self.table = CommandTable(ids)
        self.stats = LinkStats(ids)
        self.robots: dict[int, SimRobot] = {}
        for robot_id in ids:
            node = self.sim.add_node(f"robot{robot_id}")
            robot = SimRobot(robot_id, node.radio, node.clock, node.timer,
                             robot_radio_config(config.scheme, self.profile))
            x, y, heading = OUR_START[robot_id]
            robot.set_pose(x, y, heading)
            robot.start()
            robot.schedule_on(self.sim)
            self.robots[robot_id] = robot
        self.scheduler = make_scheduler(
            config.scheme, board.radio, board.clock, board.timer, self.table, _Listener(self),
            scheduler_config(config.scheme, self.profile),
        )

        self.physics = SkillSim(self.field, frame_dt_s=1.0 / PHYSICS_HZ, substeps=2)
        for robot_id, robot in self.robots.items():
            x, y, heading = robot.pose
            self.physics.add_robot(robot_id, np.array([x, y]), heading, ours=True)
        for robot_id in range(config.opponents):
            x, y = THEIR_START[robot_id]
            self.physics.add_robot(robot_id, np.array([x, y]), math.pi, ours=False)
        self.their_spots = {i: np.array(THEIR_START[i]) for i in range(config.opponents)}
        ball_pos, ball_vel = ball_start(config.seed)
        self.physics.set_ball(np.array(ball_pos), np.array(ball_vel))
        self.kicks_seen = {robot_id: 0 for robot_id in ids}

        self.tracker = Tracker(TrackerConfig(
            our_color="yellow", attack_positive_x=True,
            command_latency_s=config.ai_latency_s + RADIO_FIRMWARE_DELAY_S,
            # The feedback's omega comes in 0.2 rad/s steps that the firmware floors (its
            # `// 200`), a -0.1 rad/s bias that tilted the tracked heading by -0.025 rad on
            # average (measured); vision alone gives the heading rate here.
            robot=RobotFilterConfig(feedback_omega_sigma_rad_s=FEEDBACK_OMEGA_SIGMA_RAD_S),
        ))
        self.vision = SyntheticVision(self.rng, noise_sigma_m=config.vision_noise_m,
                                      dropout=config.vision_dropout, latency_s=config.vision_latency_s)
        self.team = TeamAI(goalie_id=0 if 0 in ids else None, active=ActiveRole(
            ActiveConfig(pass_discount=PASS_DISCOUNT), GetBall(loop_get_ball_config())))
        self.server: RunningServer | None = None
        if planner_port is None:
            self.server = spawn_subprocess()
            planner_port = self.server.port
        self.planner = PlannerClient("127.0.0.1", planner_port)
        self.plan_latencies_ms: list[float] = []
        self.planner_errors = 0
        self.last_paths: dict[int, list[list[float]]] = {}
        self.last_cmd_vel: dict[int, np.ndarray] = {}
        self.ai_frames = 0
        self.ai_wall_s = 0.0
        self.record: IO[str] | None = open(config.record, "w", encoding="utf-8") if config.record else None  # noqa: SIM115

    # ----- time -----
    @property
    def now_s(self) -> float:
        return self.sim.now_us / 1e6

    def _every(self, period_us: int, callback: Any, start_us: int = 0) -> None:
        def fire(t_us: int = start_us) -> None:
            callback()
            self.sim.schedule_at(t_us + period_us, lambda: fire(t_us + period_us))

        self.sim.schedule_at(start_us, fire)

    # ----- the field -----
    def _physics_frame(self) -> None:
        physics = self.physics
        for robot_id, robot in self.robots.items():
            mirror = physics.robots[(True, robot_id)]
            x, y, heading = robot.pose
            vx, vy, omega = robot.velocity
            mirror.pos_m = np.array([x, y])
            mirror.heading_rad = heading
            mirror.vel_m_s = np.array([vx, vy])
            mirror.omega_rad_s = omega
            mirror.command = RobotCommand(vel_m_s=mirror.vel_m_s, omega_rad_s=omega)
            self._launch_kicks(robot_id, robot)
        self._move_opponents()
        physics.step()
        for robot_id, robot in self.robots.items():
            holds = physics.holds_ball(robot_id, ours=True)
            if holds and not robot.has_ball:
                robot.put_ball()
                if self.outcome.collected_s is None:
                    self.outcome.collected_s, self.outcome.collected_by = self.now_s, robot_id
                    self._event(f"ball collected by robot {robot_id}")
            elif robot.has_ball and not holds:
                robot.take_ball()
        self._check_goal()

    def _launch_kicks(self, robot_id: int, robot: SimRobot) -> None:
        kicks = robot.plant.kicks
        while self.kicks_seen[robot_id] < len(kicks):
            kick = kicks[self.kicks_seen[robot_id]]
            self.kicks_seen[robot_id] += 1
            ball = self.physics.ball
            if kick.ball_speed_m_s <= 0.0 or ball.held_by != (True, robot_id):
                continue
            mirror = self.physics.robots[(True, robot_id)]
            direction = np.array([math.cos(mirror.heading_rad), math.sin(mirror.heading_rad)])
            ball.vel_m_s = mirror.vel_m_s + kick.ball_speed_m_s * direction
            ball.switch_speed_m_s = self.physics.ball_model.switch_speed_m_s(float(np.hypot(*ball.vel_m_s)))
            ball.held_by = None
            ball.no_capture_until_s = self.physics.t_s + self.physics.capture.kick_cooldown_s
            robot.take_ball()
            on_goal = self._aims_at_their_goal(ball.pos_m, ball.vel_m_s)
            if on_goal and self.outcome.shot_s is None:
                self.outcome.shot_s, self.outcome.shot_by = self.now_s, robot_id
                self.outcome.shot_speed_m_s = kick.ball_speed_m_s
            self.outcome.kicks += 1
            self._event(f"robot {robot_id} {'shot' if on_goal else 'kicked'} at {kick.ball_speed_m_s:.2f} m/s")

    def _aims_at_their_goal(self, pos_m: np.ndarray, vel_m_s: np.ndarray) -> bool:
        """The ball's straight line reaches their goal line between the posts."""
        if vel_m_s[0] <= 0.0:
            return False
        y = pos_m[1] + vel_m_s[1] * (self.field.half_length_m - pos_m[0]) / vel_m_s[0]
        return abs(float(y)) < self.field.goal_width_m / 2.0

    def _move_opponents(self) -> None:
        ball = self.physics.ball.pos_m
        half_goal = self.field.goal_width_m / 2.0 - self.field.robot_radius_m
        for robot_id, spot in self.their_spots.items():
            target = spot
            if robot_id == 0:  # their goalie follows the ball along its goal line
                target = np.array([spot[0], max(-half_goal, min(half_goal, float(ball[1]) * 0.5))])
            self.physics.command(robot_id, RobotCommand(target_pos_m=target, target_heading_rad=math.pi), ours=False)

    def _check_goal(self) -> None:
        if self.outcome.goal_s is not None:
            return
        x, y = self.physics.ball.pos_m
        if x > self.field.half_length_m + self.field.ball_radius_m and abs(y) < self.field.goal_width_m / 2.0:
            self.outcome.goal_s = self.now_s
            self._event("GOAL")

    # ----- vision and the AI -----
    def _camera(self) -> None:
        physics = self.physics
        yellow = {i: (r.pos_m.copy(), r.heading_rad) for (ours, i), r in physics.robots.items() if ours}
        blue = {i: (r.pos_m.copy(), r.heading_rad) for (ours, i), r in physics.robots.items() if not ours}
        frame, t_receive = self.vision.frame(self.now_s, physics.ball.pos_m.copy(), yellow, blue)
        self.sim.schedule_at(round(t_receive * 1e6), lambda: self._on_frame(frame))

    def _on_frame(self, frame: VisionFrame) -> None:
        started = time.perf_counter()
        self.tracker.update(frame, self.now_s)
        world = self.tracker.state()
        if not world.ours:
            return
        commands = self.team.step(world)
        radio = self._to_radio(world, commands)
        self.ai_frames += 1
        self.ai_wall_s += time.perf_counter() - started
        due = self.sim.now_us + round(self.config.ai_latency_s * 1e6)
        self.sim.schedule_at(due, lambda: [self.table.set(cmd) for cmd in radio])
        if self.record is not None:
            self._record_frame(commands)

    def _to_radio(self, world: Any, commands: dict[int, RobotCommand]) -> list[Command]:
        planned = self._plan(world, commands)
        out = []
        for robot_id, command in commands.items():
            state = world.ours[robot_id]
            heading = state.heading_rad
            if command.vel_m_s is not None:
                vel = command.vel_m_s
            else:
                vel = planned.get(robot_id, np.zeros(2))
            self.last_cmd_vel[robot_id] = np.asarray(vel, dtype=float)
            if command.omega_rad_s is not None:
                omega = command.omega_rad_s
            elif command.target_heading_rad is not None:
                omega = HEADING_GAIN * wrap_angle(command.target_heading_rad - heading)
            else:
                omega = 0.0
            c, s = math.cos(heading), math.sin(heading)
            out.append(Command(
                robot_id=robot_id,
                vx_m_s=_clamp(c * vel[0] + s * vel[1], 4.0),
                vy_m_s=_clamp(-s * vel[0] + c * vel[1], 4.0),
                omega_rad_s=_clamp(omega, OMEGA_MAX_RAD_S),
                kick_m_s=min(6.5, command.kick_m_s),
                dribbler=DRIBBLER_ON if command.dribbler else 0.0,
                kicker_arm=True,
            ))
        return out

    def _plan(self, world: Any, commands: dict[int, RobotCommand]) -> dict[int, np.ndarray]:
        """World-frame velocity commands from the planner service for every target-point command."""
        wanted = {i: c for i, c in commands.items() if c.target_pos_m is not None}
        if not wanted:
            return {}
        bodies = [(("o", i), s.pos_m) for i, s in world.ours.items()]
        bodies += [(("t", i), s.pos_m) for i, s in world.theirs.items()]
        index = {key: k for k, (key, _) in enumerate(bodies)}
        obstacles = [{"x": float(p[0]), "y": float(p[1]), "r": OBSTACLE_CLEARANCE_M} for _, p in bodies]
        if world.ball is not None:  # only the Active robot may touch it (teammates ran through it)
            index[("ball",)] = len(obstacles)
            obstacles.append({"x": float(world.ball.pos_m[0]), "y": float(world.ball.pos_m[1]), "r": BALL_CLEARANCE_M})
        active = {i for i, role in self.team.roles.items() if role.name == ACTIVE}
        half = np.array([self.field.half_length_m - FIELD_MARGIN_M, self.field.half_width_m - FIELD_MARGIN_M])
        request = []
        for robot_id, command in wanted.items():
            state = world.ours[robot_id]
            request.append({
                "id": robot_id,
                "pos": [float(v) for v in np.clip(state.pos_m, -half, half)],
                # the paper's v_last is the previous command, not the (lagging) measured velocity
                "vel": [float(v) for v in self.last_cmd_vel.get(robot_id, state.vel_m_s)],
                "target": [float(v) for v in np.clip(command.target_pos_m, -half, half)],
                "ignore": [index[("o", robot_id)]] + ([index[("ball",)]] if robot_id in active and ("ball",) in index else []),
                "allow_defense_area": robot_id == self.team.goalie_id,
            })
        started = time.perf_counter()
        field_size = {"length": 2 * self.field.half_length_m, "width": 2 * self.field.half_width_m}
        try:
            replies = self.planner.plan_batch(field_size, obstacles, request, LIMITS, 1.0 / VISION_HZ)
        except PlannerError:
            replies = []  # one robot's bad request fails the batch: plan the others one by one
            for robot in request:
                try:
                    replies += self.planner.plan_batch(field_size, obstacles, [robot], LIMITS, 1.0 / VISION_HZ)
                except PlannerError:
                    self.planner_errors += 1
        plans: dict[int, np.ndarray] = {}
        positions = {robot["id"]: robot["pos"] for robot in request}
        for plan in replies:
            robot_id = plan["id"]
            cmd = np.array(plan["cmd_vel"], dtype=float)
            plans[robot_id] = stoppable(cmd, path_length_m(plan["path"], positions[robot_id]))
            self.last_paths[robot_id] = plan["path"]
        self.plan_latencies_ms.append((time.perf_counter() - started) * 1e3)
        return plans

    def _record_frame(self, commands: dict[int, RobotCommand]) -> None:
        assert self.record is not None
        physics = self.physics
        line = {
            "t": round(self.now_s, 4),
            "ball": [round(float(v), 4) for v in physics.ball.pos_m],
            "ours": {i: [round(float(r.pos_m[0]), 4), round(float(r.pos_m[1]), 4), round(r.heading_rad, 3)]
                     for (ours, i), r in physics.robots.items() if ours},
            "theirs": {i: [round(float(r.pos_m[0]), 4), round(float(r.pos_m[1]), 4)]
                       for (ours, i), r in physics.robots.items() if not ours},
            "roles": {i: role.name for i, role in self.team.roles.items()},
            "paths": {i: path for i, path in self.last_paths.items() if i in commands},
        }
        self.record.write(json.dumps(line) + "\n")

    def _event(self, text: str) -> None:
        self.outcome.events.append(f"{self.now_s:6.2f} s  {text}")

    # ----- running -----
    def run(self, on_progress: Any = None, progress_every_s: float = 0.5) -> dict[str, Any]:
        """Play the scene until a goal (and 0.3 s more) or the duration; returns the summary."""
        self.sim.run_for(ROBOTS_READY_US)  # robots booted and listening before the board starts
        self.scheduler.start()
        self._every(round(1e6 / PHYSICS_HZ), self._physics_frame, self.sim.now_us)
        self._every(round(1e6 / VISION_HZ), self._camera, self.sim.now_us)
        # Everything built so far lives as long as the scene: keep the collector's full passes
        # off it, or one of them lands in a planner round trip now and then (docs/host_ai.md).
        gc.collect()
        gc.freeze()
        wall_started = time.perf_counter()
        end_us = round(self.config.duration_s * 1e6)
        step_us = round(progress_every_s * 1e6)
        try:
            while self.sim.now_us < end_us:
                self.sim.run_until(min(end_us, self.sim.now_us + step_us))
                if on_progress is not None:
                    on_progress(self)
                if self.outcome.goal_s is not None and self.now_s > self.outcome.goal_s + 0.3:
                    break
        finally:
            wall_s = time.perf_counter() - wall_started
            self.close()
        return self.summary(wall_s)

    def close(self) -> None:
        self.planner.close()
        if self.server is not None:
            self.server.stop()
            self.server = None
        if self.record is not None:
            self.record.close()
            self.record = None

    def summary(self, wall_s: float) -> dict[str, Any]:
        snap = self.stats.snapshot()
        lat = sorted(self.plan_latencies_ms)
        return {
            "simulated_s": round(self.now_s, 3),
            "wall_s": round(wall_s, 2),
            "outcome": {
                "ball_collected_s": self.outcome.collected_s,
                "collected_by": self.outcome.collected_by,
                "shot_s": self.outcome.shot_s,
                "shot_by": self.outcome.shot_by,
                "shot_speed_m_s": self.outcome.shot_speed_m_s,
                "kicks": self.outcome.kicks,
                "goal": self.outcome.goal_s is not None,
                "goal_s": self.outcome.goal_s,
                "events": self.outcome.events,
            },
            "radio": {
                "scheme": self.config.scheme,
                "profile": self.config.profile,
                "loss_spec": self.config.loss,
                "cycle_hz": snap["cycle_hz"],
                "loss_pct": snap["loss_pct"],
                "slowest_robot_hz": min(r["rate_hz"] for r in snap["robots"]),
            },
            "planner": {
                "frames": len(lat),
                "batch_ms_p50": percentile(lat, 0.5),
                "batch_ms_p99": percentile(lat, 0.99),
                "errors": self.planner_errors,
            },
            "ai_ms_per_frame": 1e3 * self.ai_wall_s / max(1, self.ai_frames),
            "link": snap,
        }


def loop_get_ball_config() -> GetBallConfig:
    """Get Ball's estimates made with what this loop delivers: the planner's top speed, the
    braking the AI counts on, and the loop latency added to the intercept margin (its defaults,
    3 m/s and 3 m/s^2 with no latency, suit the skill simulator and sent robots to meeting
    points they could not reach in time)."""
    default = GetBallConfig()
    limits = MotionLimits(LIMITS["v_max"], BRAKE_M_S2, default.limits.omega_max_rad_s, default.limits.alpha_max_rad_s2)
    return GetBallConfig(limits=limits, intercept_margin_s=default.intercept_margin_s + LOOP_LATENCY_S)


def path_length_m(path: list[list[float]], start_m: list[float]) -> float:
    """Length of the planner's path from start_m through its points (0 for an empty path)."""
    if not path:
        return 0.0
    points = np.vstack([np.asarray(start_m, dtype=float), np.asarray(path, dtype=float)])
    return float(np.sum(np.hypot(*np.diff(points, axis=0).T)))


def stoppable(vel_m_s: np.ndarray, to_go_m: float, brake_m_s2: float = BRAKE_M_S2,
              latency_s: float = LOOP_LATENCY_S) -> np.ndarray:
    """vel_m_s capped to the speed from which the robot still stops within to_go_m, counting the
    distance it covers during the loop latency before braking starts (v t + v^2 / 2a = d).

    The planner's own phase decision assumes each command acts at once; through vision, radio
    and the firmware's ramp it acts tens of ms later, and robots arrived at their targets at
    full speed (Get Ball ran through its meeting point, positional robots circled their spots).
    """
    a, t = brake_m_s2, latency_s
    # max(0, .): at to_go = 0 rounding can leave the root a hair below a t
    cap = max(0.0, -a * t + math.sqrt((a * t) ** 2 + 2.0 * a * max(0.0, to_go_m)))
    speed = float(np.hypot(*vel_m_s))
    return vel_m_s * (cap / speed) if speed > cap else vel_m_s


def _clamp(value: float, limit: float) -> float:
    return max(-limit, min(limit, float(value)))


def render_summary(summary: dict[str, Any]) -> str:
    o, r, p = summary["outcome"], summary["radio"], summary["planner"]

    def at(value: float | None) -> str:
        return "no" if value is None else f"at {value:.2f} s"

    lines = [
        f"simulated {summary['simulated_s']:.2f} s in {summary['wall_s']:.1f} s of wall time",
        f"ball collected: {at(o['ball_collected_s'])}"
        + (f" by robot {o['collected_by']}" if o["collected_by"] is not None else ""),
        f"shot at the goal: {at(o['shot_s'])}"
        + (f" by robot {o['shot_by']} at {o['shot_speed_m_s']:.2f} m/s" if o["shot_s"] else "")
        + f" ({o['kicks']} kick{'' if o['kicks'] == 1 else 's'} in all)",
        f"goal: {'yes, ' + at(o['goal_s']) if o['goal'] else 'no'}",
        f"radio ({r['scheme']}, {r['profile']}, loss {r['loss_spec']}): cycle {r['cycle_hz']:.1f} Hz, "
        f"slowest robot {r['slowest_robot_hz']:.1f} Hz, loss "
        + ("n/a" if r["loss_pct"] is None else f"{r['loss_pct']:.2f} %"),
        f"planner: {p['frames']} frames, per-frame planning p50 {p['batch_ms_p50'] or 0:.2f} ms, "
        f"p99 {p['batch_ms_p99'] or 0:.2f} ms, {p['errors']} errors; AI {summary['ai_ms_per_frame']:.2f} ms per frame",
    ]
    return "\n".join(lines + ["events:"] + ["  " + e for e in o["events"]])


class _View:
    def __init__(self, plain: bool) -> None:
        self.live: Any = None
        self.last_plain = -1.0
        if not plain and sys.stdout.isatty():
            from rich.live import Live

            self.live = Live(refresh_per_second=8)
            self.live.start()

    def __call__(self, match: Match) -> None:
        snap = match.stats.snapshot()
        title = f"{match.config.scheme} on {match.config.profile}, t = {match.now_s:.1f} s simulated"
        if self.live is not None:
            self.live.update(render_rich(snap, title))
        elif match.now_s - self.last_plain >= PLAIN_TABLE_EVERY_S:
            self.last_plain = match.now_s
            print(f"\n{title}\n\n{render_markdown(snap)}", flush=True)

    def close(self) -> None:
        if self.live is not None:
            self.live.stop()


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="sim.match", description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=11)
    parser.add_argument("--opponents", type=int, default=11)
    parser.add_argument("--scheme", default="fast", choices=[s for s in SCHEMES if s != "broadcast"])
    parser.add_argument("--profile", default="nrf24-2mbps")
    parser.add_argument("--loss", default="none", help="none, bern:P, ge:P or ge:pgb,pbg,lg,lb")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--duration", type=float, default=12.0, help="simulated seconds")
    parser.add_argument("--record", type=Path, help="write a JSONL log for `host-ai replay`")
    parser.add_argument("--json", type=Path, help="write the summary as JSON")
    parser.add_argument("--plain", action="store_true", help="no live table")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except UsageError as exc:
        print(f"sim.match: {exc}", file=sys.stderr)
        return 2
    config = MatchConfig(robots=args.robots, opponents=args.opponents, scheme=args.scheme,
                         profile=args.profile, loss=args.loss, seed=args.seed,
                         duration_s=args.duration, record=args.record)
    try:
        match = Match(config)
    except ValueError as exc:
        print(f"sim.match: {exc}", file=sys.stderr)
        return 2
    view = _View(args.plain)
    try:
        summary = match.run(on_progress=view)
    finally:
        view.close()
    print()
    print(render_markdown(summary["link"]))
    print()
    print(render_summary(summary))
    if args.json:
        args.json.write_text(json.dumps(summary, indent=2, default=str) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
