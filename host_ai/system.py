"""The main job's live loop over the league's protocols: SSL-Vision (and the referee) in, a
simulator or a real field's commands out, the same AI in between.

    VisionReceiver -> VisionInput -> Tracker -> Hub.decide (TeamAI, the planner service) ->
      Hub.send -> SslSimClient (simulation protocol) or GrSimClient (grSim's legacy packet)
    RefereeReceiver -> RefereeInput -> the referee state (and the tracker's side)
      -> GameTracker (host_ai.game.state) -> the game state Hub.decide plays by
    the simulator's answers (ball contact) -> the tracker

Time is the host's monotonic clock: every datagram is stamped as it is read, and the AI decides
once per vision frame (at most `decide_hz` times a second), sending at once. Without a referee
stream the game is running play; with one, every command is played through the game-state
layer (docs/host_ai.md, "Playing by the referee").

`python -m sim match --vision URL --simulator ssl-sim://HOST[:BASE]` (`make run ARGS=...`) runs
this; with the default `--simulator internal` the embedded simulated match runs instead.
"""

from __future__ import annotations

import math
import select
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from basestation.stats import percentile
from host_ai.field import Field
from host_ai.game.state import GameTracker
from host_ai.hub import Hub, HubConfig
from host_ai.planning.client import PlannerClient, RunningServer, spawn_subprocess
from host_ai.roles.active import ActiveConfig, ActiveRole
from host_ai.roles.team import TeamAI
from host_ai.skills.get_ball import GetBall
from host_ai.ssl.referee import (
    REFEREE_GROUP,
    REFEREE_PORT,
    RefereeInput,
    RefereeReceiver,
    attack_positive_x,
)
from host_ai.ssl.simulator import GrSimClient, SslSimClient, parse_simulator_url
from host_ai.ssl.udp import UrlError, parse_udp_url
from host_ai.ssl.vision import SIMULATED_VISION_PORT, VISION_GROUP, VisionInput, VisionReceiver
from host_ai.world.tracker import Tracker, TrackerConfig

PASS_DISCOUNT = 0.5
"""No attacker here runs to meet a pass, so passes must be clearly better than a shot."""
DEFAULT_VISION = f"udp://{VISION_GROUP}:{SIMULATED_VISION_PORT}"
DEFAULT_REFEREE = f"udp://{REFEREE_GROUP}:{REFEREE_PORT}"
END_AFTER_GOAL_S = 0.3
"""A run ends this long after vision shows the ball in their goal (the embedded match's rule)."""


@dataclass
class LiveConfig:
    vision: str = DEFAULT_VISION
    referee: str | None = None
    simulator: str = "ssl-sim://127.0.0.1"
    team: str = "yellow"
    duration_s: float = 12.0
    cameras: tuple[int, ...] | None = None
    command_latency_s: float = 0.03
    """Processing, the simulator's (or the radio's) delay and one frame's hold: how far ahead the
    tracker predicts."""
    decide_hz: float = 70.0
    blue_on_positive_half: bool = True
    """The sides until a referee packet says otherwise (our server's: yellow defends -x)."""
    stop_after_shot_s: float | None = None
    """End this long after the first kick commanded while holding the ball (None: run on)."""


@dataclass
class LiveOutcome:
    """What the AI saw and did (the simulator's own record is the ground truth)."""

    first_frame_s: float | None = None
    ball_held_s: float | None = None
    ball_held_by: int | None = None
    kick_commanded_s: float | None = None
    kick_by: int | None = None
    kick_m_s: float | None = None
    goal_s: float | None = None
    """When the tracked ball was first inside their goal (vision's word, not a referee's)."""
    events: list[str] = field(default_factory=list)


class LiveSystem:
    """The AI on live streams. Build it, then `run()`; it closes what it opened."""

    def __init__(self, config: LiveConfig, planner_port: int | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        if config.team not in ("yellow", "blue"):
            raise ValueError(f"team must be yellow or blue, not {config.team!r}")
        if not (math.isfinite(config.duration_s) and config.duration_s > 0):
            raise ValueError(f"duration must be > 0, got {config.duration_s}")
        vision_url = parse_udp_url(config.vision, SIMULATED_VISION_PORT)
        referee_url = parse_udp_url(config.referee, REFEREE_PORT) if config.referee else None
        simulator_url = parse_simulator_url(config.simulator)
        if simulator_url.kind == "internal":
            raise UrlError("the live loop drives an external simulator: ssl-sim://HOST[:BASE] or grsim://HOST:PORT")
        self.config = config
        self.clock = clock
        self.field = Field()
        self.outcome = LiveOutcome()
        attack = attack_positive_x(config.team, config.blue_on_positive_half)
        self.tracker = Tracker(TrackerConfig(our_color=config.team, attack_positive_x=attack,
                                             command_latency_s=config.command_latency_s))
        self.vision = VisionInput(self.tracker, cameras=config.cameras, on_geometry=self._on_geometry)
        self.referee = RefereeInput(config.team, self.tracker, default_attack_positive_x=attack)
        self.game = GameTracker(self.field)
        self.hub_config = HubConfig(frame_period_s=1.0 / 60.0)
        self.team = TeamAI(goalie_id=0, active=ActiveRole(
            ActiveConfig(pass_discount=PASS_DISCOUNT), GetBall(self.hub_config.get_ball_config())))
        self.decisions = 0
        self.server: RunningServer | None = None
        self.planner: PlannerClient | None = None
        self.vision_rx: VisionReceiver | None = None
        self.referee_rx: RefereeReceiver | None = None
        self.sink: SslSimClient | GrSimClient | None = None
        try:
            self.vision_rx = VisionReceiver(vision_url, self.vision, clock)
            if referee_url is not None:
                self.referee_rx = RefereeReceiver(referee_url, self.referee, clock)
            if simulator_url.kind == "ssl-sim":
                bind = "127.0.0.1" if simulator_url.host.startswith("127.") else "0.0.0.0"
                self.sink = SslSimClient(simulator_url, config.team, self._ball_contact, bind_host=bind)
            else:
                self.sink = GrSimClient(simulator_url, config.team, clock)
            if planner_port is None:
                self.server = spawn_subprocess()
                planner_port = self.server.port
            self.planner = PlannerClient("127.0.0.1", planner_port)
        except BaseException:
            self.close()
            raise
        self.hub = Hub(self.field, self.team, self.planner, self.sink, self.hub_config)

    def _on_geometry(self, field: Field, _ball_model: object) -> None:
        """The vision's field becomes the one the AI plans on (the tracker already has it)."""
        self.field = field
        self.hub.field = field
        self.game.field = field

    def _ball_contact(self, robot_id: int, contact: bool) -> None:
        now = self.clock()
        self.tracker.update_ball_contact(robot_id, contact, now)
        if contact and self.outcome.ball_held_s is None and robot_id in self.tracker.ours:
            self.outcome.ball_held_s, self.outcome.ball_held_by = self._since_start(now), robot_id
            self._event(now, f"ball held by robot {robot_id} (the simulator's contact)")

    def _since_start(self, t_s: float) -> float:
        return round(t_s - self.started_s, 3)

    def _event(self, t_s: float, text: str) -> None:
        self.outcome.events.append(f"{self._since_start(t_s):6.2f} s  {text}")

    def step(self, timeout_s: float) -> None:
        """Wait up to timeout_s for datagrams, take them all, and decide if a frame came."""
        sources = [s for s in (self.vision_rx, self.referee_rx, self.sink) if s is not None and hasattr(s, "fileno")]
        ready = select.select(sources, [], [], timeout_s)[0]
        frames = self.vision_rx.read() if self.vision_rx in ready else []
        if self.referee_rx is not None and self.referee_rx in ready:
            self.referee_rx.read()
        if self.sink in ready:
            self.sink.poll()
        now = self.clock()
        if frames and self.outcome.first_frame_s is None:
            self.outcome.first_frame_s = self._since_start(now)
        if frames and now - self._last_decision_s >= 1.0 / self.config.decide_hz:
            self._last_decision_s = now
            self._decide(now)

    def _decide(self, now: float) -> None:
        world = self.tracker.state()
        if self.outcome.goal_s is None and world.ball is not None:
            x, y = world.ball.pos_m
            if x > self.field.half_length_m + self.field.ball_radius_m and abs(y) < self.field.goal_width_m / 2.0:
                self.outcome.goal_s = self._since_start(now)
                self._event(now, "GOAL (the tracked ball is in their goal)")
        commands = self.hub.decide(world, self.game.update(self.referee.state, world))
        if not commands:
            return
        self.decisions += 1
        self.hub.send(commands)
        for command in commands:
            holds = command.robot_id in world.ours and world.ours[command.robot_id].has_ball
            if command.kick_m_s > 0 and holds and self.outcome.kick_commanded_s is None:
                self.outcome.kick_commanded_s, self.outcome.kick_by = self._since_start(now), command.robot_id
                self.outcome.kick_m_s = command.kick_m_s
                self._event(now, f"robot {command.robot_id} kicks at {command.kick_m_s:.2f} m/s")

    def run(self) -> dict[str, Any]:
        """Run for the configured duration, or until END_AFTER_GOAL_S after a goal (or
        `stop_after_shot_s` after the first kick); the summary."""
        self.started_s = self.clock()
        self._last_decision_s = -math.inf
        end = self.started_s + self.config.duration_s
        try:
            while True:
                now = self.clock()
                if now >= end:
                    break
                kicked, goal = self.outcome.kick_commanded_s, self.outcome.goal_s
                if (kicked is not None and self.config.stop_after_shot_s is not None
                        and now - self.started_s > kicked + self.config.stop_after_shot_s):
                    break
                if goal is not None and now - self.started_s > goal + END_AFTER_GOAL_S:
                    break
                self.step(min(0.01, end - now))
        finally:
            self.close()
        return self.summary()

    def summary(self) -> dict[str, Any]:
        lat = sorted(self.hub.plan_latencies_ms)
        world = self.tracker.state()
        return {
            "outcome": vars(self.outcome),
            "decisions": self.decisions,
            "planner": {"frames": len(lat), "batch_ms_p50": percentile(lat, 0.5),
                        "batch_ms_p99": percentile(lat, 0.99), "errors": self.hub.planner_errors},
            "vision": {"counters": vars(self.vision.counters),
                       "cameras": [c.as_dict() for c in self.vision.camera.values()]},
            "referee": None if self.referee.state is None else self.referee.state.as_dict(),
            "game": {"phase": self.game.phase, "transitions": len(self.game.transitions)},
            "simulator": vars(self.sink.counters) if self.sink is not None else None,
            "robots": {"ours": sorted(world.ours), "theirs": sorted(world.theirs)},
        }

    def close(self) -> None:
        for part in (self.vision_rx, self.referee_rx, self.sink, self.planner):
            if part is not None:
                part.close()
        self.vision_rx = self.referee_rx = None
        if self.server is not None:
            self.server.stop()
            self.server = None


def render_live_summary(summary: dict[str, Any]) -> str:
    o, p = summary["outcome"], summary["planner"]

    def at(value: float | None) -> str:
        return "no" if value is None else f"at {value:.2f} s"

    lines = [
        f"ball held (simulator's contact): {at(o['ball_held_s'])}"
        + (f" by robot {o['ball_held_by']}" if o["ball_held_by"] is not None else ""),
        f"kick commanded while holding: {at(o['kick_commanded_s'])}"
        + (f" by robot {o['kick_by']} at {o['kick_m_s']:.2f} m/s" if o["kick_by"] is not None else ""),
        f"goal (tracked ball in their goal): {at(o['goal_s'])}",
        f"AI decisions {summary['decisions']}; planner p50 {p['batch_ms_p50'] or 0:.2f} ms, "
        f"p99 {p['batch_ms_p99'] or 0:.2f} ms, {p['errors']} errors",
        "vision: " + ", ".join(f"camera {c['camera_id']} {c['rate_hz'] or 0:.1f} Hz, latency {c['latency_ms'] or 0:.1f} ms"
                               for c in summary["vision"]["cameras"]) + f"; {summary['vision']['counters']}",
    ]
    return "\n".join(lines + ["events:"] + ["  " + e for e in o["events"]])
