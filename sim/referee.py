"""A scripted game controller for the simulated match: a file of referee commands with times or
triggers, played as real `Referee` packets through the production receiver.

A script is one step per line (`#` starts a comment):

    WAIT COMMAND [key=value ...]

WAIT is `+S` (S seconds after the previous step was sent) or `EVENT[+S]` (S seconds after
EVENT, or at the latest `timeout=` seconds after the previous step, default 30): `moved` (the
ball moved 0.05 m since the previous step, host_ai.game.rules.BALL_IN_PLAY_M), `placed` (the
ball placement is done as the rules judge it: sim.fouls.FoulMeter.placement_done) or `rest`
(every robot of ours slower than 0.1 m/s). COMMAND is a `Referee.Command` name; OURS and THEIRS
in it stand for our colour and theirs (PREPARE_KICKOFF_OURS). Keys:

    pos=X,Y        the designated position (ball placement), metres
    ball=X,Y       the ball put there at rest first (a person's hand, not a command)
    next=COMMAND   next_command
    stage=STAGE    a `Referee.Stage` name (it stays until changed)
    our_bots=N     max_allowed_bots for us (a yellow card takes one); their_bots=N for them
    goalie=ID      our goalkeeper's id

Coordinates are in our attacking frame (we attack +x), the frame the AI sees; the runner mirrors
them into the vision frame when we defend the positive half. Packets go out at 10 Hz and at
every new command, each with the counter the controller would give it. `DEFAULT_SCRIPT` visits
every game state the AI plays (docs/host_ai.md, "Playing by the referee"), with positions drawn
per seed (`default_script`).

It judges nothing itself (sim.fouls does) and moves no robot.
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

from host_ai.field import Field
from host_ai.game.rules import (
    BALL_IN_PLAY_M,
    PLACEMENT_NEEDED_M,
    PLACEMENT_TARGET_DEFENSE_DISTANCE_M,
)
from host_ai.ssl.proto.state.ssl_gc_referee_message_pb2 import Referee
from host_ai.ssl.referee import COLORS

PACKET_PERIOD_S = 0.1
DEFAULT_TIMEOUT_S = 30.0
EVENTS = ("moved", "placed", "rest")
KEYS = ("pos", "ball", "next", "stage", "our_bots", "their_bots", "goalie", "timeout")
UNIX_EPOCH_OFFSET_US = 1_765_000_000_000_000  # the scripted controller's clock at simulated time 0

DEFAULT_SCRIPT = """\
# Every game state, in the order a match could bring them (docs/host_ai.md). The positions are
# positions drawn per seed (default_script); seed 1 has the ones written in DEFAULT_POSITIONS.
+0.0 HALT stage=NORMAL_FIRST_HALF_PRE
+0.6 STOP ball=0,0
+1.5 PREPARE_KICKOFF_OURS
rest+0.5 NORMAL_START timeout=10 stage=NORMAL_FIRST_HALF
moved+1.5 STOP timeout=10 ball={place1_from}
+2.5 BALL_PLACEMENT_OURS pos={place1} next=DIRECT_FREE_OURS
placed+0.3 DIRECT_FREE_OURS timeout=30
moved+1.5 HALT timeout=10
+1.2 STOP ball={free_theirs}
+2.5 DIRECT_FREE_THEIRS
moved+1.5 STOP timeout=10
+2.5 BALL_PLACEMENT_THEIRS pos={place_theirs} next=DIRECT_FREE_THEIRS
placed+0.3 DIRECT_FREE_THEIRS timeout=30
moved+1.5 STOP timeout=10 ball=0,0
+2.5 PREPARE_KICKOFF_THEIRS
rest+0.5 NORMAL_START timeout=10
moved+1.5 STOP timeout=10 ball={penalty_ours}
+2.5 PREPARE_PENALTY_OURS
rest+0.5 NORMAL_START timeout=10
moved+1.5 STOP timeout=10 ball={penalty_theirs}
+2.5 PREPARE_PENALTY_THEIRS
rest+0.5 NORMAL_START timeout=10
moved+1.5 STOP timeout=10 ball={place2_from}
+2.5 BALL_PLACEMENT_OURS pos={place2} next=FORCE_START
placed+0.3 FORCE_START timeout=30
+3.0 STOP our_bots=10
+6.0 TIMEOUT_OURS
+4.5 STOP stage=NORMAL_HALF_TIME our_bots=11
+3.0 STOP stage=NORMAL_SECOND_HALF_PRE
+1.0 HALT
"""
DEFAULT_POSITIONS = {
    "place1_from": (2.5, 0.5), "place1": (-1.5, 2.0), "free_theirs": (1.0, -1.0), "place_theirs": (-2.0, -2.5),
    "penalty_ours": (2.0, 0.0), "penalty_theirs": (-2.0, 0.0), "place2_from": (0.5, 1.0), "place2": (2.5, -1.5),
}


def default_script(seed: int = 1) -> str:
    """DEFAULT_SCRIPT with its positions for a seed: seed 1 has DEFAULT_POSITIONS; any other
    draws them, deterministically, where the rules put them (placement targets at least
    PLACEMENT_TARGET_DEFENSE_DISTANCE_M from a defense area and 1 m inside the field lines, the
    ball at least PLACEMENT_NEEDED_M from each target, penalties 2-3 m from the goal line)."""
    positions = dict(DEFAULT_POSITIONS)
    if seed != 1:
        rng = random.Random(seed * 7919 + 13)
        field = Field()
        free_area = field.defense_areas(PLACEMENT_TARGET_DEFENSE_DISTANCE_M)

        def spot(avoid: tuple[float, float] | None = None) -> tuple[float, float]:
            while True:
                x = rng.uniform(-field.half_length_m + 1.0, field.half_length_m - 1.0)
                y = rng.uniform(-field.half_width_m + 1.0, field.half_width_m - 1.0)
                in_area = any(a[0] < x < a[2] and a[1] < y < a[3] for a in free_area)
                if not in_area and (avoid is None or math.hypot(x - avoid[0], y - avoid[1]) >= PLACEMENT_NEEDED_M + 0.5):
                    return round(x, 2), round(y, 2)

        positions["place1_from"] = spot()
        positions["place1"] = spot(positions["place1_from"])
        positions["free_theirs"] = spot()
        positions["place_theirs"] = spot(positions["free_theirs"])
        positions["penalty_ours"] = (round(field.half_length_m - rng.uniform(2.0, 3.0), 2), round(rng.uniform(-0.5, 0.5), 2))
        positions["penalty_theirs"] = (-round(field.half_length_m - rng.uniform(2.0, 3.0), 2), round(rng.uniform(-0.5, 0.5), 2))
        positions["place2_from"] = spot()
        positions["place2"] = spot(positions["place2_from"])
    return DEFAULT_SCRIPT.format(**{k: f"{x:g},{y:g}" for k, (x, y) in positions.items()})


class ScriptError(ValueError):
    """A script line that cannot be played; the message names the line."""


@dataclass(frozen=True)
class Step:
    line: int
    wait: str | None
    """None (a delay only) or one of EVENTS."""
    delay_s: float
    timeout_s: float
    command: str
    """The command with OURS/THEIRS still in it."""
    designated_m: tuple[float, float] | None = None
    ball_m: tuple[float, float] | None = None
    next_command: str | None = None
    stage: str | None = None
    our_bots: int | None = None
    their_bots: int | None = None
    goalie: int | None = None

    def resolve(self, text: str, our_color: str) -> str:
        theirs = next(c for c in COLORS if c != our_color)
        return text.replace("OURS", our_color.upper()).replace("THEIRS", theirs.upper())


def _number(text: str, where: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ScriptError(f"{where}: {text!r} is not a number") from None
    if value != value or value in (float("inf"), float("-inf")):
        raise ScriptError(f"{where}: {text!r} is not a finite number")
    return value


def _point(text: str, where: str) -> tuple[float, float]:
    parts = text.split(",")
    if len(parts) != 2:
        raise ScriptError(f"{where}: expected X,Y in metres, got {text!r}")
    x, y = (_number(p, where) for p in parts)
    if abs(x) > 10.0 or abs(y) > 10.0:
        raise ScriptError(f"{where}: {text!r} is off any field")
    return x, y


def _command(text: str, where: str) -> str:
    for color in ("YELLOW", "BLUE"):
        if text.endswith("_" + color):
            raise ScriptError(f"{where}: write {text[: -len(color)]}OURS or ...THEIRS, not a colour")
    probe = text.replace("OURS", "YELLOW").replace("THEIRS", "BLUE")
    if probe not in Referee.Command.keys():
        raise ScriptError(f"{where}: unknown command {text!r}")
    return text


def parse_script(text: str) -> list[Step]:
    """Every step of a script; ScriptError names the first bad line."""
    steps = []
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        where = f"line {number}"
        words = line.split()
        if len(words) < 2:
            raise ScriptError(f"{where}: expected WAIT COMMAND [key=value ...]")
        wait_text, command = words[0], _command(words[1], where)
        event, _, delay_text = wait_text.partition("+")
        if event and event not in EVENTS:
            raise ScriptError(f"{where}: unknown wait {wait_text!r} (+S, or {', '.join(EVENTS)} with +S)")
        delay = _number(delay_text, where) if delay_text else 0.0
        if delay < 0.0:
            raise ScriptError(f"{where}: a delay cannot be negative")
        if not event and not delay_text:
            raise ScriptError(f"{where}: a delay is written +S")
        values: dict = {}
        timeout = DEFAULT_TIMEOUT_S
        for word in words[2:]:
            key, eq, value = word.partition("=")
            if not eq or key not in KEYS:
                raise ScriptError(f"{where}: unknown setting {word!r} (have {', '.join(KEYS)})")
            if key in ("pos", "ball"):
                values["designated_m" if key == "pos" else "ball_m"] = _point(value, where)
            elif key == "next":
                values["next_command"] = _command(value, where)
            elif key == "stage":
                if value not in Referee.Stage.keys():
                    raise ScriptError(f"{where}: unknown stage {value!r}")
                values["stage"] = value
            elif key == "timeout":
                timeout = _number(value, where)
                if timeout <= 0.0:
                    raise ScriptError(f"{where}: a timeout must be positive")
            else:
                count = _number(value, where)
                if count != int(count) or not 0 <= count <= 15:
                    raise ScriptError(f"{where}: {key} must be an integer 0..15")
                values[key] = int(count)
        steps.append(Step(number, event or None, delay, timeout, command, **values))
    if not steps:
        raise ScriptError("the script has no steps")
    return steps


def load_script(name: str, seed: int = 1) -> list[Step]:
    """`default` (its positions for `seed`, see default_script) or a path to a script file."""
    if name == "default":
        return parse_script(default_script(seed))
    try:
        text = Path(name).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScriptError(f"cannot read the referee script {name}: {exc}") from None
    return parse_script(text)


class Truth(Protocol):
    """What the script's triggers read from the simulated field (the ground truth)."""

    def ball_ai_m(self) -> tuple[float, float]: ...

    def our_top_speed_m_s(self) -> float: ...

    def placement_done(self, target_ai_m: tuple[float, float], ours: bool) -> bool: ...

    def place_ball_ai(self, pos_ai_m: tuple[float, float]) -> None: ...


@dataclass
class _TeamInfo:
    name: str
    goalkeeper: int
    max_bots: int
    score: int = 0
    yellow_cards: int = 0


@dataclass
class Played:
    """One step as it was played: when it was sent and how its wait ended."""

    line: int
    command: str
    sent_s: float
    waited: str  # "delay", the event's name, or "timeout"


@dataclass
class ScriptedReferee:
    steps: list[Step]
    our_color: str
    send: Callable[[bytes], None]
    truth: Truth
    robots: int = 11
    opponents: int = 11
    attack_positive_x: bool = True
    played: list[Played] = field(default_factory=list)

    def __post_init__(self) -> None:
        if self.our_color not in COLORS:
            raise ValueError(f"our colour must be yellow or blue, not {self.our_color!r}")
        self.index = 0
        self.counter = -1
        self.command = "HALT"
        self.stage = "NORMAL_FIRST_HALF_PRE"
        self.designated_m: tuple[float, float] | None = None
        self.next_command: str | None = None
        self.command_t_s = 0.0
        self.last_sent_s = -1.0
        self.step_started_s = 0.0
        self.event_seen_s: float | None = None
        self.ball_at_step: tuple[float, float] | None = None
        self.ours = _TeamInfo("MRL", 0, self.robots)
        self.theirs = _TeamInfo("Opponents", 0, self.opponents)

    @property
    def finished(self) -> bool:
        return self.index >= len(self.steps)

    def tick(self, now_s: float) -> None:
        """Send the steps that are due, and the periodic packet."""
        while not self.finished and self._due(now_s):
            self._play(self.steps[self.index], now_s)
        if now_s - self.last_sent_s >= PACKET_PERIOD_S - 1e-9 and self.counter >= 0:
            self._send(now_s)

    def _due(self, now_s: float) -> bool:
        step = self.steps[self.index]
        if step.wait is None:
            return now_s >= self.step_started_s + step.delay_s - 1e-9
        if self.event_seen_s is None:
            if self._event(step.wait):
                self.event_seen_s = now_s
            elif now_s >= self.step_started_s + step.timeout_s:
                self.event_seen_s = -1.0  # timed out: go on at once
                return True
            else:
                return False
        return self.event_seen_s < 0 or now_s >= self.event_seen_s + step.delay_s - 1e-9

    def _event(self, name: str) -> bool:
        if name == "moved":
            if self.ball_at_step is None:
                return False
            x, y = self.truth.ball_ai_m()
            bx, by = self.ball_at_step
            return ((x - bx) ** 2 + (y - by) ** 2) ** 0.5 >= BALL_IN_PLAY_M
        if name == "placed":
            ours = self.command.endswith("_" + self.our_color.upper())
            return self.designated_m is not None and self.truth.placement_done(self.designated_m, ours)
        return self.truth.our_top_speed_m_s() < 0.1

    def _play(self, step: Step, now_s: float) -> None:
        waited = "delay" if step.wait is None else ("timeout" if self.event_seen_s == -1.0 else step.wait)
        if step.ball_m is not None:
            self.truth.place_ball_ai(step.ball_m)
        self.command = step.resolve(step.command, self.our_color)
        self.counter += 1
        self.command_t_s = now_s
        if step.stage is not None:
            self.stage = step.stage
        if step.designated_m is not None:
            self.designated_m = step.designated_m
        elif not self.command.startswith("BALL_PLACEMENT"):
            self.designated_m = None
        self.next_command = None if step.next_command is None else step.resolve(step.next_command, self.our_color)
        if step.our_bots is not None:
            if step.our_bots < self.ours.max_bots:
                self.ours.yellow_cards += 1
            self.ours.max_bots = step.our_bots
        if step.their_bots is not None:
            self.theirs.max_bots = step.their_bots
        if step.goalie is not None:
            self.ours.goalkeeper = step.goalie
        self.played.append(Played(step.line, self.command, now_s, waited))
        self.index += 1
        self.step_started_s = now_s
        self.event_seen_s = None
        self.ball_at_step = self.truth.ball_ai_m()
        self._send(now_s)

    def packet(self, now_s: float) -> bytes:
        """The controller's packet now, as bytes."""
        m = Referee(
            packet_timestamp=UNIX_EPOCH_OFFSET_US + round(now_s * 1e6),
            command_timestamp=UNIX_EPOCH_OFFSET_US + round(self.command_t_s * 1e6),
            stage=Referee.Stage.Value(self.stage),
            command=Referee.Command.Value(self.command),
            command_counter=self.counter,
        )
        yellow, blue = (self.ours, self.theirs) if self.our_color == "yellow" else (self.theirs, self.ours)
        for message, info in ((m.yellow, yellow), (m.blue, blue)):
            message.name, message.score, message.red_cards = info.name, info.score, 0
            message.yellow_cards, message.timeouts, message.timeout_time = info.yellow_cards, 4, 300_000_000
            message.goalkeeper, message.max_allowed_bots = info.goalkeeper, info.max_bots
            message.can_place_ball = True
        # our half is the negative one when we attack +x
        we_are_positive = not self.attack_positive_x
        m.blue_team_on_positive_half = we_are_positive == (self.our_color == "blue")
        if self.designated_m is not None:
            sign = 1.0 if self.attack_positive_x else -1.0
            m.designated_position.x = sign * self.designated_m[0] * 1000.0
            m.designated_position.y = sign * self.designated_m[1] * 1000.0
        if self.next_command is not None:
            m.next_command = Referee.Command.Value(self.next_command)
        return m.SerializeToString()

    def _send(self, now_s: float) -> None:
        self.send(self.packet(now_s))
        self.last_sent_s = now_s
