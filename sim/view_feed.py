"""The simulated match as the live view's states (view.state): what `mrl-sim match --view` streams.

`MatchFeed.offer(match)` is called after each AI frame; it builds a state only when the server
wants one (someone watching, a sample period gone), so with nobody connected it costs one check.
The field is the ground truth (the physics' robots and ball, in the AI's frame, as the record
holds it); the AI's intent is the hub's: the roles, the last planned paths and the commands'
targets, the Active robot's chosen action; the radio panel is the statistics the live table shows.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from host_ai.roles.assignment import ACTIVE
from view import state as vs
from view.server import DEFAULT_RATE_HZ, LiveSource, ViewServer

if TYPE_CHECKING:
    from sim.match import Match

RADIO_EVERY_S = 0.25
"""The radio panel's figures are taken this often (wall time): the live table's snapshot walks
every robot's latency histogram, too much for every sample."""


def match_hello(match: Match, rate_hz: float) -> dict[str, Any]:
    return vs.hello("live", f"mrl-sim match: {match.config.robots} v {match.config.opponents}, "
                    f"{match.config.scheme}, loss {match.config.loss}, seed {match.config.seed}",
                    match.field, match.our_color, rate_hz)


class MatchFeed:
    """The match's observer: samples the scene into a ViewServer, never waits for it."""

    def __init__(self, server: ViewServer, clock: Callable[[], float] = time.perf_counter) -> None:
        self.server = server
        self.clock = clock
        self._started: tuple[float, float] | None = None  # (wall s, simulated s) of the first offer
        self._radio: dict[str, Any] | None = None
        self._radio_at_s = -RADIO_EVERY_S

    def offer(self, match: Match) -> None:
        now = self.clock()
        if self._started is None:
            self._started = (now, match.now_s)
        if self.server.wants_sample():
            self.server.publish(self.state(match, now))

    def state(self, match: Match, now: float) -> dict[str, Any]:
        assert self._started is not None
        if now - self._radio_at_s >= RADIO_EVERY_S:
            self._radio, self._radio_at_s = vs.radio_panel(match.stats.snapshot()), now
        hub = match.hub
        commands, paths = hub.last_commands, hub.last_paths
        ours = []
        for robot_id, (pos, heading) in sorted(match.world.robots_of(match.our_color).items()):
            role = match.team.roles.get(robot_id)
            command = commands.get(robot_id)
            ours.append(vs.robot(robot_id, pos, heading, None if role is None else role.name,
                                 paths.get(robot_id) if command is not None else None,
                                 None if command is None else command.target_pos_m))
        theirs = [vs.robot(robot_id, pos, heading)
                  for robot_id, (pos, heading) in sorted(match.world.robots_of(match.their_color).items())]
        wall_s = now - self._started[0]
        ai = {"frame_ms": vs.num(1e3 * match.ai_wall_s / max(1, match.ai_frames), 3), "frames": match.ai_frames,
              "last_ms": vs.num(match.ai_frame_ms[-1], 3) if match.ai_frame_ms else None,
              "late": None if match.deadlines is None else match.deadlines.late,
              "sim_speed": vs.num((match.now_s - self._started[1]) / wall_s, 3) if wall_s > 0 else None}
        return vs.state(match.now_s, ours, theirs, match.physics.ball.pos_m, match.physics.ball.vel_m_s,
                        radio=self._radio, ai=ai, **intent_panels(match))


def intent_panels(match: Match) -> dict[str, Any]:
    """The Active robot's action, the game state's phase, the referee's stage, command and score,
    the foul meter's violations (with a referee script): view.state's panels of those names."""
    action = match.team.active.action
    active_id = next((i for i, role in match.team.roles.items() if role.name == ACTIVE), None)
    referee = match.referee.state
    return {
        "active": None if action is None else {"id": active_id, "kind": action.kind,
                                               "target": vs.point(action.target_m, 3)},
        "game": match.game.phase,
        "referee": None if referee is None else {"stage": referee.stage, "command": referee.command,
                                                 "score": [referee.ours.score, referee.theirs.score]},
        "fouls": None if match.script is None else match.fouls.report()["violations"],
    }


class RecordPanels:
    """The panels a record's frame keeps (`mrl-sim match --record`, key "panels"), for the replay:
    the intent panels every frame, the radio panel every RADIO_EVERY_S of simulated time (the
    replay carries it forward to the frames between)."""

    def __init__(self) -> None:
        self._radio_at_s = -RADIO_EVERY_S

    def take(self, match: Match) -> dict[str, Any]:
        panels = intent_panels(match)
        if match.now_s - self._radio_at_s >= RADIO_EVERY_S:
            panels["radio"], self._radio_at_s = vs.radio_panel(match.stats.snapshot()), match.now_s
        return panels


def serve_match(match: Match, host: str, port: int, rate_hz: float = DEFAULT_RATE_HZ) -> ViewServer:
    """Start a live view of the match (OSError if the address cannot be bound) and attach its feed."""
    server = ViewServer(LiveSource(match_hello(match, rate_hz)), host, port, rate_hz).start()
    match.view = MatchFeed(server)
    return server
