"""The game-state layer: the referee's word and the ball turned into what our team may do now.

    RefereeState (host_ai.ssl.referee) + the tracked ball -> GameTracker -> GameState
      -> roles and skills (host_ai.roles.set_plays: who stands where, who takes the ball)
      -> the hub (host_ai.hub: speed caps, forbidden zones for the planner, HALT's stop)

A GameState holds the phase of play, whether it is ours or theirs, and every constraint that
applies in it, in the AI's frame (we attack +x; the referee input and the tracker mirror the
field when we defend the positive half): which of our robots may touch the ball, the distance
the others keep from it, the top speed, the zones no robot of ours may enter (as rectangles and
discs the planner takes as obstacles), the placement target, the goalkeeper's id and how many
robots we may field. A new rule is one change here; nothing downstream knows a referee command.

The phases follow the game controller's state machine: a command is new when its
`command_counter` moves (never by its value); NORMAL_START after PREPARE_KICKOFF is the kickoff,
after PREPARE_PENALTY the penalty; a kickoff, free kick or penalty becomes running play once the
ball has moved BALL_IN_PLAY_M from where it lay when the command came; FORCE_START is running
play at once. `next_command` (what the controller will send after a STOP or a placement) lets
the roles prepare. Break stages (half time and the other breaks) and timeouts park the team by
our touch line. Without a referee the game is running play with no constraint.

It reads no clock and opens nothing: time is the world's (`WorldState.t_s`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from host_ai.field import Field
from host_ai.game.rules import (
    BALL_IN_PLAY_M,
    DEFENSE_AREA_DISTANCE_M,
    FREE_KICK_TIMEOUT_S,
    PENALTY_BEHIND_M,
    STOP_BALL_DISTANCE_M,
    STOP_SPEED_MAX_M_S,
)
from host_ai.geometry import Vec
from host_ai.ssl.referee import RefereeState, split_command
from host_ai.world.state import WorldState

HALT = "halt"
STOP = "stop"
PARK = "park"  # timeouts and break stages: the team stands by our touch line
PREPARE_KICKOFF = "prepare_kickoff"
KICKOFF = "kickoff"  # after NORMAL_START, until the ball is in play
PREPARE_PENALTY = "prepare_penalty"
PENALTY = "penalty"
FREE_KICK = "free_kick"
BALL_PLACEMENT = "ball_placement"
RUNNING = "running"
PHASES = (HALT, STOP, PARK, PREPARE_KICKOFF, KICKOFF, PREPARE_PENALTY, PENALTY, FREE_KICK,
          BALL_PLACEMENT, RUNNING)

ROLLING_M_S = 0.2  # a ball faster than this has its keep-out circle swept along its path
ROLLING_LOOKAHEAD_S = 2.0  # a robot at the STOP speed needs about this long to step out of its way
BREAK_STAGES = frozenset({
    "NORMAL_HALF_TIME", "EXTRA_TIME_BREAK", "EXTRA_HALF_TIME",
    "PENALTY_SHOOTOUT_BREAK", "POST_GAME",
})


@dataclass(frozen=True)
class Margins:
    """What the AI adds to the rules' numbers for its own errors (tracking, braking, latency)."""

    ball_m: float = 0.25
    """Beyond the rules' distance to the ball, centre of the zone to the robot's hull (0.15 m
    left a robot 1.6 cm inside the rule when a ball bouncing among opponents that left its
    circle rolled at it after the grace)."""
    zone_m: float = 0.15
    """Beyond the edge of every other forbidden zone (a robot circling its spot at 1 m/s ran
    0.12 m past a zone's edge into their defense area's margin: 0.10 m was too little)."""
    speed_m_s: float = 0.25
    """Below the rules' top speed in STOP (the firmware's ramp and the tracking overshoot)."""


@dataclass(frozen=True)
class Zones:
    """Where our robots' centres must not go, in the AI's frame: axis-aligned rectangles
    [xmin, ymin, xmax, ymax], discs (x, y, r) and capsules (ax, ay, bx, by, r: every point
    within r of the segment a-b, a placement's line or a rolling ball's path); each with the
    robots allowed in it. The planner takes rectangles as zones and discs as obstacles, a
    capsule as the discs that cover it (`planner_discs`); everything else reads the exact
    shapes (`edges`)."""

    rects: tuple[tuple[float, float, float, float], ...] = ()
    discs: tuple[tuple[float, float, float], ...] = ()
    rect_exempt: tuple[frozenset[int], ...] = ()
    disc_exempt: tuple[frozenset[int], ...] = ()
    capsules: tuple[tuple[float, float, float, float, float], ...] = ()
    capsule_exempt: tuple[frozenset[int], ...] = ()

    def add_rect(self, rect: tuple[float, float, float, float], exempt: frozenset[int] = frozenset()) -> Zones:
        return replace(self, rects=self.rects + (tuple(float(v) for v in rect),),
                       rect_exempt=self.rect_exempt + (exempt,))

    def add_disc(self, disc: tuple[float, float, float], exempt: frozenset[int] = frozenset()) -> Zones:
        return replace(self, discs=self.discs + (tuple(float(v) for v in disc),),
                       disc_exempt=self.disc_exempt + (exempt,))

    def add_capsule(self, a: Vec, b: Vec, radius_m: float, exempt: frozenset[int] = frozenset()) -> Zones:
        capsule = (float(a[0]), float(a[1]), float(b[0]), float(b[1]), float(radius_m))
        return replace(self, capsules=self.capsules + (capsule,), capsule_exempt=self.capsule_exempt + (exempt,))

    def planner_discs(self) -> list[tuple[tuple[float, float, float], frozenset[int]]]:
        """Every disc and the discs covering every capsule, each with its exempt robots."""
        out = list(zip(self.discs, self.disc_exempt, strict=True))
        for (ax, ay, bx, by, r), exempt in zip(self.capsules, self.capsule_exempt, strict=True):
            out += [(disc, exempt) for disc in corridor_discs((ax, ay), (bx, by), r)]
        return out

    def edges(self, p: Vec, robot_id: int | None = None, rects: bool = True,
              rounds: bool = True) -> list[tuple[float, np.ndarray]]:
        """For each zone that applies to robot_id (every zone when None; the rectangles only if
        `rects`, the discs and capsules only if `rounds`): the distance from p to its edge
        (negative inside) and the unit normal out of it at the nearest edge point."""
        x, y = float(p[0]), float(p[1])
        out = []
        for (x0, y0, x1, y1), exempt in zip(self.rects, self.rect_exempt, strict=True):
            if robot_id in exempt or not rects:
                continue
            if x0 <= x <= x1 and y0 <= y <= y1:  # inside or on it: out through the nearest side
                out.append(min((x0 - x, (-1.0, 0.0)), (x - x1, (1.0, 0.0)), (y0 - y, (0.0, -1.0)),
                               (y - y1, (0.0, 1.0)), key=lambda e: -e[0]))
            else:
                out.append(_away((x, y), (min(max(x, x0), x1), min(max(y, y0), y1)), 0.0))
        for (cx, cy, r), exempt in zip(self.discs, self.disc_exempt, strict=True):
            if robot_id not in exempt and rounds:
                out.append(_away((x, y), (cx, cy), r))
        for (ax, ay, bx, by, r), exempt in zip(self.capsules, self.capsule_exempt, strict=True):
            if robot_id not in exempt and rounds:
                dx, dy = bx - ax, by - ay
                length2 = dx * dx + dy * dy
                t = 0.0 if length2 == 0.0 else min(1.0, max(0.0, ((x - ax) * dx + (y - ay) * dy) / length2))
                side = (-dy, dx) if length2 > 0.0 else (1.0, 0.0)
                out.append(_away((x, y), (ax + t * dx, ay + t * dy), r, side))
        return [(d, np.asarray(n, dtype=float)) for d, n in out]

    def contains(self, p: Vec, robot_id: int | None = None) -> bool:
        """Whether p lies in a zone that applies to robot_id (every zone when None)."""
        return any(d < 0.0 for d, _ in self.edges(p, robot_id))


def _away(p: tuple[float, float], q: tuple[float, float], radius_m: float,
          default: tuple[float, float] = (1.0, 0.0)) -> tuple[float, tuple[float, float]]:
    """Distance from p to the circle of radius_m round q, and the unit normal from q through p
    (`default`, normalised, when p is q)."""
    dx, dy = p[0] - q[0], p[1] - q[1]
    distance = math.hypot(dx, dy)
    if distance < 1e-9:
        norm_ = math.hypot(*default) or 1.0
        return -radius_m, (default[0] / norm_, default[1] / norm_)
    return distance - radius_m, (dx / distance, dy / distance)


@dataclass(frozen=True)
class GameState:
    """What the team may do now (see the module's docstring); the AI's frame, SI units."""

    phase: str = RUNNING
    ours: bool | None = None
    """True when the phase belongs to us (our kickoff, free kick, ...), False for theirs."""
    command: str | None = None
    """The referee command it came from, as the controller named it."""
    new_command: bool = False
    """This frame brought the command (it is seen once, on the frame its counter moved)."""
    since_s: float = 0.0
    """World time at which the phase began."""
    next_phase: str | None = None
    next_ours: bool | None = None
    """The phase `next_command` announces (prepared for in STOP and placement)."""
    ball_robot: int | None = None
    """The robot of ours that may touch the ball (kicker, placer); None: nobody or everybody
    (see `touch_allowed`)."""
    touch_allowed: bool = True
    """Whether any robot of ours may touch the ball (False: only `ball_robot`, if any)."""
    kick_allowed: bool = True
    """Whether the ball robot (or, in running play, anyone) may kick now."""
    ball_distance_m: float | None = None
    """Robots other than the ball robot keep their hull this far from the ball (rule + margin)."""
    speed_max_m_s: float | None = None
    """Top speed of every robot of ours (rule - margin), None: the robots' own."""
    zones: Zones = field(default_factory=Zones)
    placement_target_m: Vec | None = None
    goalie_id: int | None = None
    max_robots: int | None = None
    """How many robots we may field (one fewer per yellow card); None: no limit sent."""
    kick_deadline_s: float | None = None
    """World time by which our kicker must have kicked (free kicks)."""
    division: str = "A"

    @property
    def stopped(self) -> bool:
        return self.phase == HALT

    def may_touch(self, robot_id: int) -> bool:
        return self.touch_allowed or robot_id == self.ball_robot


@dataclass
class _Phase:
    name: str
    ours: bool | None
    since_s: float
    ball_at_m: Vec | None  # where the ball lay when the phase began (for "in play")


class GameTracker:
    """Referee states in, one GameState per frame out (`update`). It keeps the phase across
    packets: the command seen once, the kickoff or free kick turning into running play when the
    ball moves, and the ball robot chosen at the phase's start kept to its end."""

    def __init__(self, field_: Field | None = None, margins: Margins | None = None, division: str = "A") -> None:
        if division not in FREE_KICK_TIMEOUT_S:
            raise ValueError(f"division must be one of {', '.join(FREE_KICK_TIMEOUT_S)}, not {division!r}")
        self.field = field_ or Field()
        self.margins = margins or Margins()
        self.division = division
        self._phase = _Phase(RUNNING, None, 0.0, None)
        self._counter: int | None = None
        self.ball_robot: int | None = None
        self.transitions: list[tuple[float, str, bool | None]] = []
        """Every phase the tracker entered, as (world time, phase, ours)."""

    @property
    def phase(self) -> str:
        return self._phase.name

    def update(self, referee: RefereeState | None, world: WorldState) -> GameState:
        """This frame's game state; `referee` is the newest referee state (None: no referee)."""
        if referee is None:
            return GameState(goalie_id=None, division=self.division)
        new = referee.command_counter != self._counter
        if new:
            self._counter = referee.command_counter
            self._enter(self._phase_of(referee), world)
        self._ball_in_play(world)
        return self._state(referee, world, new)

    # ----- phases -----
    def _phase_of(self, referee: RefereeState) -> tuple[str, bool | None]:
        action, ours = referee.action, _ours(referee.for_team)
        if action == "HALT":
            return HALT, None
        if action == "TIMEOUT":
            return PARK, ours
        if referee.stage in BREAK_STAGES:
            return PARK, None
        if action in ("STOP", "GOAL"):
            return STOP, None
        if action == "FORCE_START":
            return RUNNING, None
        if action == "NORMAL_START":
            if self._phase.name == PREPARE_KICKOFF:
                return KICKOFF, self._phase.ours
            if self._phase.name == PREPARE_PENALTY:
                return PENALTY, self._phase.ours
            return RUNNING, None
        if action == "PREPARE_KICKOFF":
            return PREPARE_KICKOFF, ours
        if action == "PREPARE_PENALTY":
            return PREPARE_PENALTY, ours
        if action in ("DIRECT_FREE", "INDIRECT_FREE"):
            return FREE_KICK, ours
        if action == "BALL_PLACEMENT":
            return BALL_PLACEMENT, ours
        return STOP, None  # a command this version does not know: the safe state

    def _enter(self, phase: tuple[str, bool | None], world: WorldState) -> None:
        name, ours = phase
        ball = None if world.ball is None else world.ball.pos_m.copy()
        if (name, ours) != (self._phase.name, self._phase.ours) or name in (FREE_KICK, KICKOFF, PENALTY):
            self.ball_robot = None
        self._phase = _Phase(name, ours, world.t_s, ball)
        self.transitions.append((world.t_s, name, ours))

    def _ball_in_play(self, world: WorldState) -> None:
        """A kickoff, free kick or penalty is running play once the ball moved BALL_IN_PLAY_M."""
        phase = self._phase
        if phase.name not in (KICKOFF, FREE_KICK, PENALTY) or world.ball is None:
            return
        if phase.ball_at_m is None:
            phase.ball_at_m = world.ball.pos_m.copy()
            return
        if float(np.hypot(*(world.ball.pos_m - phase.ball_at_m))) >= BALL_IN_PLAY_M:
            self._enter((RUNNING, None), world)

    # ----- constraints -----
    def _state(self, referee: RefereeState, world: WorldState, new: bool) -> GameState:
        phase, m, f = self._phase, self.margins, self.field
        r = f.robot_radius_m
        ball = None if world.ball is None else world.ball.pos_m
        keep_ball = STOP_BALL_DISTANCE_M + m.ball_m
        zones = Zones()
        next_phase = next_ours = None
        if referee.next_command is not None:
            next_action, next_team = split_command(referee.next_command, referee.our_color)
            next_phase = {"PREPARE_KICKOFF": PREPARE_KICKOFF, "PREPARE_PENALTY": PREPARE_PENALTY,
                          "DIRECT_FREE": FREE_KICK, "INDIRECT_FREE": FREE_KICK,
                          "FORCE_START": RUNNING, "NORMAL_START": RUNNING}.get(next_action)
            next_ours = _ours(next_team)
        kw: dict = {}
        name, ours = phase.name, phase.ours
        goalie = referee.ours.goalkeeper_id
        their_area = f.defense_areas(DEFENSE_AREA_DISTANCE_M + r + m.zone_m)[1]
        if name == HALT:
            kw = dict(touch_allowed=False, kick_allowed=False, speed_max_m_s=0.0)
        elif name in (STOP, PARK):
            kw = dict(touch_allowed=False, kick_allowed=False, ball_distance_m=keep_ball,
                      speed_max_m_s=STOP_SPEED_MAX_M_S - m.speed_m_s)
            zones = zones.add_rect(their_area)
        elif name in (PREPARE_KICKOFF, KICKOFF):
            kicker = self._ball_robot(world, goalie) if ours else None
            kw = dict(touch_allowed=False, ball_robot=kicker, kick_allowed=name == KICKOFF and bool(ours),
                      ball_distance_m=keep_ball)
            exempt = frozenset() if kicker is None else frozenset({kicker})
            # every robot in our half: the hull behind the halfway line (our kicker waits there,
            # and after NORMAL_START goes to the ball)
            zones = zones.add_rect((-r - m.zone_m, -f.half_width_m - f.boundary_m,
                                    f.half_length_m + f.boundary_m, f.half_width_m + f.boundary_m),
                                   exempt if name == KICKOFF else frozenset())
            zones = zones.add_disc((0.0, 0.0, f.centre_circle_radius_m + r + m.zone_m), exempt)
        elif name in (PREPARE_PENALTY, PENALTY):
            kicker = self._ball_robot(world, goalie) if ours else None
            kw = dict(touch_allowed=False, ball_robot=kicker, kick_allowed=name == PENALTY and bool(ours))
            exempt = frozenset(i for i in (kicker, goalie) if i is not None)
            if ball is not None:
                if ours:  # behind the ball: on our side of it
                    line = float(ball[0]) - PENALTY_BEHIND_M - r - m.zone_m
                    rect = (line, -f.half_width_m - f.boundary_m, f.half_length_m + f.boundary_m,
                            f.half_width_m + f.boundary_m)
                else:
                    line = float(ball[0]) + PENALTY_BEHIND_M + r + m.zone_m
                    rect = (-f.half_length_m - f.boundary_m, -f.half_width_m - f.boundary_m, line,
                            f.half_width_m + f.boundary_m)
                zones = zones.add_rect(rect, exempt)
        elif name == FREE_KICK:
            if ours:
                kicker = self._ball_robot(world, goalie)
                kw = dict(touch_allowed=False, ball_robot=kicker,
                          kick_deadline_s=phase.since_s + FREE_KICK_TIMEOUT_S[self.division])
            else:
                kw = dict(touch_allowed=False, kick_allowed=False, ball_distance_m=keep_ball)
            zones = zones.add_rect(their_area)
        elif name == BALL_PLACEMENT:
            target = referee.designated_position_ai_m
            target = None if target is None else np.array(target, dtype=float)
            if ours:
                placer = self._ball_robot(world, goalie)
                kw = dict(touch_allowed=False, ball_robot=placer, kick_allowed=False, ball_distance_m=keep_ball,
                          placement_target_m=target)
            else:
                # no speed rule here, but the STOP speed: a robot at 2.4 m/s whose spot flipped
                # under it ran 0.36 m into the line's margin before it could brake
                kw = dict(touch_allowed=False, kick_allowed=False, ball_distance_m=keep_ball,
                          placement_target_m=target, speed_max_m_s=STOP_SPEED_MAX_M_S - m.speed_m_s)
                if ball is not None and target is not None:
                    zones = zones.add_capsule(ball, target, keep_ball + r + m.zone_m)
        if kw.get("ball_distance_m") is not None and world.ball is not None and world.ball.speed_m_s > ROLLING_M_S:
            # a rolling ball's circle moves: keep out of where it rolls over the next seconds too
            ahead, _ = world.ball.predict(ROLLING_LOOKAHEAD_S)
            exempt = frozenset() if kw.get("ball_robot") is None else frozenset({kw["ball_robot"]})
            zones = zones.add_capsule(world.ball.pos_m, ahead, keep_ball + r, exempt)
        return GameState(
            phase=name, ours=ours, command=referee.command, new_command=new, since_s=phase.since_s,
            next_phase=next_phase, next_ours=next_ours, zones=zones, goalie_id=goalie,
            max_robots=referee.ours.max_allowed_bots, division=self.division, **kw,
        )

    def _ball_robot(self, world: WorldState, goalie: int | None) -> int | None:
        """The robot that takes the ball in this phase: chosen once (the nearest to the ball,
        the goalkeeper last), kept while it is on the field."""
        if self.ball_robot in world.ours:
            return self.ball_robot
        if world.ball is None or not world.ours:
            return None
        ball = world.ball.pos_m
        candidates = [i for i in world.ours if i != goalie] or list(world.ours)
        self.ball_robot = min(candidates, key=lambda i: (float(np.hypot(*(world.ours[i].pos_m - ball))), i))
        return self.ball_robot


def corridor_discs(a: Vec, b: Vec, radius_m: float) -> list[tuple[float, float, float]]:
    """Discs along the segment a -> b whose union covers every point within radius_m of it (the
    planner takes discs; a placement's line is a capsule): spaced radius_m / 2 apart, each of
    radius sqrt(radius_m^2 + (spacing / 2)^2)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    spacing = radius_m / 2.0
    disc_r = float(np.hypot(radius_m, spacing / 2.0))
    count = max(1, int(np.ceil(float(np.hypot(*(b - a))) / spacing))) + 1
    return [(float(x), float(y), disc_r) for x, y in np.linspace(a, b, count)]


def _ours(for_team: str | None) -> bool | None:
    return None if for_team is None else for_team == "ours"
