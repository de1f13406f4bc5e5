"""The foul meter: the rules' numbers measured on the simulated field's ground truth, per game
state, while a scripted referee plays (sim.referee).

Every camera frame it reads the true positions and velocities of our robots and the ball (not
the tracker's estimates), in our attacking frame, and the game state the referee's packets put
the game in (host_ai.game.state.GameTracker: the same rules' state machine the AI uses, here fed
the truth). Per state it keeps the worst figure of each rule and counts the violations:

| state | measured | violation |
|---|---|---|
| HALT | time until every robot is slower than REST_M_S; kicks | at rest later than HALT_STOP_S; a kick HALT_REACTION_S or more after the command |
| STOP | closest hull-to-ball-surface distance, top speed, closest hull to their defense area, touches | < 0.5 m, > 1.5 m/s, < 0.2 m, any touch |
| kickoff (prepare and until the ball is in play) | robots whose hull crosses the halfway line; others in the centre circle; touches by others | any |
| our free kick | command to the ball in play | > the division's free-kick time |
| their free kick | closest distance (until the ball is in play), defense-area margin, touches | as in STOP |
| penalty | at NORMAL_START: robots (not keeper or kicker) less than 1 m behind the ball; our keeper off its goal line (theirs) | any |
| our placement | success (within 0.15 m, at rest, our robots 0.05 m clear), its time and error | not done within PLACEMENT_TIME_S |
| their placement | closest hull to the ball-target line | < 0.5 m |
| card | robots of ours on the field beyond max_allowed_bots CARD_LEAVE_S after the card | any |

Distances to the ball are hull to the ball's surface, the strictest reading. The judging of a
state starts a grace period after its command (STOP_SPEED_GRACE_S for the speed and for
touches, DISTANCE_GRACE_S for distances: the time a robot at full speed needs to brake and step
out of the circle, or out of the way of a ball that was rolling at it when STOP came).

It changes nothing on the field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from host_ai.field import Field
from host_ai.game.rules import (
    CARD_LEAVE_S,
    DEFENSE_AREA_DISTANCE_M,
    FREE_KICK_TIMEOUT_S,
    HALT_STOP_S,
    PENALTY_BEHIND_M,
    PLACEMENT_ROBOT_DISTANCE_M,
    PLACEMENT_TIME_S,
    PLACEMENT_TOLERANCE_M,
    STOP_BALL_DISTANCE_M,
    STOP_SPEED_MAX_M_S,
)
from host_ai.game.state import (
    BALL_PLACEMENT,
    FREE_KICK,
    HALT,
    KICKOFF,
    PENALTY,
    PREPARE_KICKOFF,
    STOP,
    GameState,
    GameTracker,
)
from host_ai.geometry import point_segment_distance
from host_ai.ssl.referee import RefereeState
from host_ai.world.state import BallState, RobotState, WorldState

# Each figure the meter reports: the rule's bound on it, and whether the figure must stay above
# it ("min", the worst is the lowest) or below it ("max").
FIGURE_RULES = {
    "at_rest_after_s": (HALT_STOP_S, "max"),
    "top_speed_m_s": (STOP_SPEED_MAX_M_S, "max"),
    "closest_to_ball_m": (STOP_BALL_DISTANCE_M, "min"),
    "closest_to_their_defense_area_m": (DEFENSE_AREA_DISTANCE_M, "min"),
    "furthest_into_their_half_m": (0.0, "max"),
    "closest_to_centre_circle_m": (0.0, "min"),
    "time_to_kick_s": (FREE_KICK_TIMEOUT_S["A"], "max"),
    "closest_behind_ball_m": (PENALTY_BEHIND_M, "min"),
    "keeper_off_goal_line_m": (0.0, "max"),
    "time_s": (PLACEMENT_TIME_S, "max"),
    "error_m": (PLACEMENT_TOLERANCE_M, "max"),
    "closest_to_line_m": (STOP_BALL_DISTANCE_M, "min"),
    "left_after_s": (CARD_LEAVE_S, "max"),
}
REST_M_S = 0.05
STOP_SPEED_GRACE_S = 1.0
HALT_REACTION_S = 0.1  # a kick already on its way when HALT came (the loop's latency is ~30 ms) is not judged
DISTANCE_GRACE_S = 2.0
TOUCH_GAP_M = 0.005  # hull to ball surface below this is a touch
BALL_REST_M_S = 0.05


@dataclass
class _Worst:
    """The worst value of one figure in one state, and where it was."""

    value: float | None = None
    t_s: float | None = None
    lowest: bool = True

    def see(self, value: float, t_s: float) -> None:
        if self.value is None or (value < self.value if self.lowest else value > self.value):
            self.value, self.t_s = value, t_s


@dataclass
class StateFigures:
    visits: int = 0
    figures: dict[str, _Worst] = field(default_factory=dict)
    violations: dict[str, int] = field(default_factory=dict)
    first_violation_s: dict[str, float] = field(default_factory=dict)

    def worst(self, name: str, lowest: bool) -> _Worst:
        if name not in self.figures:
            assert (FIGURE_RULES[name][1] == "min") == lowest, name
            self.figures[name] = _Worst(lowest=lowest)
        return self.figures[name]

    def violate(self, rule: str, t_s: float) -> None:
        self.violations[rule] = self.violations.get(rule, 0) + 1
        self.first_violation_s.setdefault(rule, t_s)


@dataclass
class _Current:
    phase: str
    ours: bool | None
    since_s: float
    rest_s: float | None = None
    started_checked: bool = False
    placement_t_s: float | None = None


class FoulMeter:
    def __init__(self, field_: Field | None = None, division: str = "A") -> None:
        self.field = field_ or Field()
        self.division = division
        self.game = GameTracker(self.field, division=division)
        self.states: dict[str, StateFigures] = {}
        self.current: _Current | None = None
        self.truth: WorldState | None = None
        self.last_game: GameState | None = None
        self.card_since_s: float | None = None
        self.card_left = False
        self.placements: list[dict[str, Any]] = []

    # ----- what the referee script asks -----
    def placement_done(self, target_m: tuple[float, float], ours: bool = True) -> bool:
        """The placement as the rules judge it on the last frame: the ball within tolerance of
        the target and at rest, and (for ours) every robot of ours 0.05 m clear of it."""
        world = self.truth
        if world is None or world.ball is None:
            return False
        ball = world.ball
        if math.hypot(*(ball.pos_m - np.asarray(target_m))) > PLACEMENT_TOLERANCE_M or ball.speed_m_s > BALL_REST_M_S:
            return False
        return not ours or all(self._gap(r, ball) >= PLACEMENT_ROBOT_DISTANCE_M for r in world.ours.values())

    # ----- every frame -----
    def observe(self, truth: WorldState, referee: RefereeState | None, kicked_by_us: bool = False) -> None:
        """One frame of truth (our attacking frame) under the newest referee state."""
        self.truth = truth
        game = self.game.update(referee, truth)
        self.last_game = game
        key = _key(game.phase, game.ours)
        if self.current is None or game.new_command or (game.phase, game.ours) != (self.current.phase, self.current.ours):
            self._leave(truth)
            self.current = _Current(game.phase, game.ours, truth.t_s)
            self.states.setdefault(key, StateFigures()).visits += 1
        if referee is not None:
            self._cards(truth, referee, game)
        figures = self.states[key]
        now = truth.t_s - self.current.since_s
        ball = truth.ball
        if game.phase == HALT:
            self._halt(truth, figures, now, kicked_by_us)
        if game.phase == STOP or (game.phase == FREE_KICK and game.ours is False):
            self._keep_away(truth, game, figures, now, speed=game.phase == STOP)
        if game.phase in (PREPARE_KICKOFF, KICKOFF):
            self._kickoff(truth, game, figures)
        if game.phase == PENALTY and not self.current.started_checked:
            self.current.started_checked = True
            self._penalty_start(truth, game, figures)
        if game.phase == FREE_KICK and game.ours:
            figures.worst("time_to_kick_s", lowest=False).see(now, truth.t_s)
        if game.phase == BALL_PLACEMENT and ball is not None and game.placement_target_m is not None:
            self._placement(truth, game, figures, now)

    # ----- per state -----
    def _halt(self, truth: WorldState, figures: StateFigures, now: float, kicked: bool) -> None:
        current = self.current
        if kicked and now >= HALT_REACTION_S:
            figures.violate("kick in HALT", truth.t_s)
        if current.rest_s is None and self._top_speed(truth) < REST_M_S:
            current.rest_s = now
            figures.worst("at_rest_after_s", lowest=False).see(now, truth.t_s)
            if now > HALT_STOP_S:
                figures.violate(f"at rest later than {HALT_STOP_S:g} s", truth.t_s)

    def _keep_away(self, truth: WorldState, game: GameState, figures: StateFigures, now: float, speed: bool) -> None:
        ball = truth.ball
        if speed and now >= STOP_SPEED_GRACE_S:
            top = self._top_speed(truth)
            figures.worst("top_speed_m_s", lowest=False).see(top, truth.t_s)
            if top > STOP_SPEED_MAX_M_S:
                figures.violate(f"faster than {STOP_SPEED_MAX_M_S:g} m/s", truth.t_s)
        if ball is None:
            return
        for robot in truth.ours.values():
            gap = self._gap(robot, ball)
            if gap < TOUCH_GAP_M and now >= STOP_SPEED_GRACE_S:  # a ball rolling in as STOP comes is not judged
                figures.violate("touched the ball", truth.t_s)
            if now < DISTANCE_GRACE_S:
                continue
            figures.worst("closest_to_ball_m", lowest=True).see(gap, truth.t_s)
            if gap < STOP_BALL_DISTANCE_M:
                figures.violate(f"closer than {STOP_BALL_DISTANCE_M:g} m to the ball", truth.t_s)
            margin = self._defense_gap(robot)
            figures.worst("closest_to_their_defense_area_m", lowest=True).see(margin, truth.t_s)
            if margin < DEFENSE_AREA_DISTANCE_M:
                figures.violate(f"closer than {DEFENSE_AREA_DISTANCE_M:g} m to their defense area", truth.t_s)

    def _kickoff(self, truth: WorldState, game: GameState, figures: StateFigures) -> None:
        """Judged from NORMAL_START until the ball is in play (the positions before it are the
        preparation): every hull behind the halfway line but one kicker's on ours, which may
        stand in the centre circle; nobody else in the circle; on ours one robot may touch."""
        if game.phase != KICKOFF:
            return
        f, r = self.field, self.field.robot_radius_m
        ball = truth.ball
        in_circle = [i for i, robot in truth.ours.items() if math.hypot(*robot.pos_m) - r < f.centre_circle_radius_m]
        kicker = min(truth.ours, key=lambda i: self._gap(truth.ours[i], ball)) if game.ours and ball and truth.ours else None
        for robot_id, robot in truth.ours.items():
            if robot_id == kicker:
                continue
            beyond = float(robot.pos_m[0]) + r
            figures.worst("furthest_into_their_half_m", lowest=False).see(beyond, truth.t_s)
            if beyond > 0.0:
                figures.violate("in their half", truth.t_s)
            circle = math.hypot(*robot.pos_m) - r - f.centre_circle_radius_m
            figures.worst("closest_to_centre_circle_m", lowest=True).see(circle, truth.t_s)
            if robot_id in in_circle:
                figures.violate("in the centre circle", truth.t_s)
            if ball is not None and self._gap(robot, ball) < TOUCH_GAP_M:
                figures.violate("touched the ball (not the kicker)", truth.t_s)

    def _penalty_start(self, truth: WorldState, game: GameState, figures: StateFigures) -> None:
        ball = truth.ball
        if ball is None:
            return
        r = self.field.robot_radius_m
        kicker = min(truth.ours, key=lambda i: self._gap(truth.ours[i], ball)) if game.ours and truth.ours else None
        for robot_id, robot in truth.ours.items():
            if robot_id in (kicker, game.goalie_id):
                continue
            behind = (float(ball.pos_m[0]) - (float(robot.pos_m[0]) + r) if game.ours
                      else (float(robot.pos_m[0]) - r) - float(ball.pos_m[0]))
            figures.worst("closest_behind_ball_m", lowest=True).see(behind, truth.t_s)
            if behind < PENALTY_BEHIND_M:
                figures.violate(f"less than {PENALTY_BEHIND_M:g} m behind the ball", truth.t_s)
        if game.ours is False and game.goalie_id in truth.ours:
            keeper = truth.ours[game.goalie_id]
            off = abs(float(keeper.pos_m[0]) + self.field.half_length_m) - r
            figures.worst("keeper_off_goal_line_m", lowest=False).see(max(0.0, off), truth.t_s)
            if off > 0.0:
                figures.violate("keeper off its goal line", truth.t_s)

    def _placement(self, truth: WorldState, game: GameState, figures: StateFigures, now: float) -> None:
        target = game.placement_target_m
        current = self.current
        if game.ours:
            if current.placement_t_s is None and self.placement_done(tuple(target), ours=True):
                current.placement_t_s = now
                error = math.hypot(*(truth.ball.pos_m - target))
                figures.worst("time_s", lowest=False).see(now, truth.t_s)
                figures.worst("error_m", lowest=False).see(error, truth.t_s)
            return
        if now < DISTANCE_GRACE_S:
            return
        for robot in truth.ours.values():
            gap = point_segment_distance(robot.pos_m, truth.ball.pos_m, target) - self.field.robot_radius_m
            figures.worst("closest_to_line_m", lowest=True).see(gap, truth.t_s)
            if gap < STOP_BALL_DISTANCE_M:
                figures.violate(f"closer than {STOP_BALL_DISTANCE_M:g} m to the placement line", truth.t_s)

    def _leave(self, truth: WorldState) -> None:
        """Close the state being left: our placement's outcome, our free kick's deadline."""
        current = self.current
        if current is None:
            return
        key = _key(current.phase, current.ours)
        figures = self.states[key]
        duration = truth.t_s - current.since_s
        if current.phase == BALL_PLACEMENT and current.ours:
            done = current.placement_t_s is not None
            self.placements.append({"t_s": round(current.since_s, 3), "done": done,
                                    "time_s": None if not done else round(current.placement_t_s, 3)})
            if not done and duration >= 0.0:
                figures.violate(f"not placed (left after {duration:.1f} s)", truth.t_s)
            elif done and current.placement_t_s > PLACEMENT_TIME_S:
                figures.violate(f"placed later than {PLACEMENT_TIME_S:g} s", truth.t_s)
        if current.phase == FREE_KICK and current.ours:
            if duration > FREE_KICK_TIMEOUT_S[self.division]:
                figures.violate(f"not kicked within {FREE_KICK_TIMEOUT_S[self.division]:g} s", truth.t_s)
        if current.phase == HALT and current.rest_s is None:
            figures.violate("never at rest", truth.t_s)

    def _cards(self, truth: WorldState, referee: RefereeState, game: GameState) -> None:
        """A card: the time until no more robots than allowed are on the field (hull inside the
        field lines), and a violation per frame beyond CARD_LEAVE_S."""
        allowed = game.max_robots
        if allowed is None or len(truth.ours) <= allowed:
            self.card_since_s, self.card_left = None, False
            return
        figures = self.states.setdefault("card", StateFigures())
        if self.card_since_s is None:
            self.card_since_s, self.card_left = truth.t_s, False
            figures.visits += 1
        waited = truth.t_s - self.card_since_s
        on_field = sum(1 for r in truth.ours.values() if self.field.contains(r.pos_m, -self.field.robot_radius_m))
        if on_field <= allowed:
            if not self.card_left:
                self.card_left = True
                figures.worst("left_after_s", lowest=False).see(waited, truth.t_s)
        elif waited > CARD_LEAVE_S:
            figures.violate(f"more than {allowed} robots on the field {CARD_LEAVE_S:g} s after a card", truth.t_s)

    # ----- helpers -----
    def _gap(self, robot: RobotState, ball: BallState) -> float:
        return math.hypot(*(robot.pos_m - ball.pos_m)) - self.field.robot_radius_m - self.field.ball_radius_m

    def _defense_gap(self, robot: RobotState) -> float:
        """Hull to their defense area (negative inside)."""
        f = self.field
        x0, y0, x1, y1 = f.defense_areas(0.0)[1]
        px, py = float(robot.pos_m[0]), float(robot.pos_m[1])
        dx = max(x0 - px, 0.0, px - x1)
        dy = max(y0 - py, 0.0, py - y1)
        return math.hypot(dx, dy) - f.robot_radius_m

    @staticmethod
    def _top_speed(truth: WorldState) -> float:
        return max((float(np.hypot(*r.vel_m_s)) for r in truth.ours.values()), default=0.0)

    def report(self) -> dict[str, Any]:
        """Per state: visits, the worst of each figure, the violations; and the placements."""
        out: dict[str, Any] = {}
        for key, figures in sorted(self.states.items()):
            out[key] = {
                "visits": figures.visits,
                "worst": {name: None if w.value is None else round(w.value, 3) for name, w in figures.figures.items()},
                "worst_at_s": {name: None if w.t_s is None else round(w.t_s, 3) for name, w in figures.figures.items()},
                "violations": dict(figures.violations),
                "first_violation_s": {rule: round(t, 3) for rule, t in figures.first_violation_s.items()},
            }
        done = [p for p in self.placements if p["done"]]
        times = sorted(p["time_s"] for p in done)
        out["placements"] = {"count": len(self.placements), "done": len(done), "times_s": times,
                             "median_time_s": None if not times else times[len(times) // 2]}
        out["violations"] = sum(sum(f.violations.values()) for f in self.states.values())
        return out


def _key(phase: str, ours: bool | None) -> str:
    return phase if ours is None else f"{phase}_{'ours' if ours else 'theirs'}"


def render_fouls(report: dict[str, Any]) -> str:
    """The meter's report as lines for a terminal."""
    lines = ["fouls (ground truth, per game state; worst figure of each rule):"]
    for key, entry in report.items():
        if key in ("placements", "violations"):
            continue
        worst = ", ".join(f"{name} {value}" for name, value in entry["worst"].items()) or "-"
        broken = ", ".join(f"{rule} x{n}" for rule, n in entry["violations"].items()) or "none"
        lines.append(f"  {key} (x{entry['visits']}): {worst}; violations: {broken}")
    p = report["placements"]
    lines.append(f"  our placements: {p['done']}/{p['count']} done, median {p['median_time_s']} s")
    lines.append(f"  violations in all: {report['violations']}")
    return "\n".join(lines)
