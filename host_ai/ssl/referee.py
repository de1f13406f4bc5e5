"""The game controller's referee in: `Referee` packets (multicast 224.5.23.1:10003) decoded into a
RefereeState in our terms.

A new command is detected by `command_counter` changing, never by the command's value (STOP
after STOP is a new command; the same packet repeated ten times a second is not). Commands that
name a team (PREPARE_KICKOFF_YELLOW, BALL_PLACEMENT_BLUE, ...) are split into the action and
whether it is ours or theirs. `blue_team_on_positive_half` decides our side: the AI's frame
always has us attacking +x, so when we defend the positive half everything from the field
(vision through the tracker, the designated position) is mirrored; `RefereeInput` tells the
tracker when the side changes. The designated position arrives in mm in the vision's frame and
leaves in metres, in both frames. Game events are kept by type name.

Malformed packets and packets missing a required field are counted and skipped. Playing by the
commands is not here (it is the roles' and skills' job).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from google.protobuf.message import DecodeError

from host_ai.ssl.proto.state.ssl_gc_game_event_pb2 import GameEvent
from host_ai.ssl.proto.state.ssl_gc_referee_message_pb2 import Referee
from host_ai.ssl.udp import UdpUrl, open_receiver, read_all
from host_ai.world.tracker import MM_PER_M, Tracker

REFEREE_GROUP = "224.5.23.1"
REFEREE_PORT = 10003
COLORS = ("yellow", "blue")


@dataclass(frozen=True)
class TeamState:
    name: str
    score: int
    goalkeeper_id: int
    red_cards: int
    yellow_cards: int
    timeouts_left: int
    timeout_time_left_s: float
    max_allowed_bots: int | None
    """How many robots the team may have on the field (one fewer per yellow card), if sent."""
    can_place_ball: bool | None

    @classmethod
    def from_message(cls, info: Any) -> TeamState:
        return cls(
            info.name, info.score, info.goalkeeper, info.red_cards, info.yellow_cards, info.timeouts,
            info.timeout_time / 1e6,
            info.max_allowed_bots if info.HasField("max_allowed_bots") else None,
            info.can_place_ball if info.HasField("can_place_ball") else None,
        )

    def as_dict(self) -> dict[str, Any]:
        return dict(vars(self))


@dataclass(frozen=True)
class RefereeState:
    our_color: str
    stage: str
    command: str
    """The command's name as the game controller sends it (e.g. PREPARE_KICKOFF_BLUE)."""
    action: str
    """The command without its team (PREPARE_KICKOFF, BALL_PLACEMENT, HALT, ...)."""
    for_team: str | None
    """'ours' or 'theirs' for a command that names a team, else None."""
    command_counter: int
    new_command: bool
    """This packet brought a command the previous ones had not (its counter moved)."""
    command_t_s: float
    """When the command was issued: seconds of the game controller's UNIX time."""
    packet_t_s: float
    next_command: str | None
    designated_position_m: tuple[float, float] | None
    """The ball placement target, metres, in the vision's frame."""
    designated_position_ai_m: tuple[float, float] | None
    """The same in the AI's frame (we attack +x)."""
    blue_on_positive_half: bool | None
    attack_positive_x: bool
    """Whether the vision's +x is the direction we attack (False: the tracker mirrors)."""
    stage_time_left_s: float | None
    action_time_left_s: float | None
    ours: TeamState
    theirs: TeamState
    game_events: tuple[str, ...]

    def as_dict(self) -> dict[str, Any]:
        out = dict(vars(self))
        out["ours"], out["theirs"] = self.ours.as_dict(), self.theirs.as_dict()
        out["game_events"] = list(self.game_events)
        return out


@dataclass
class RefereeCounters:
    packets: int = 0
    malformed: int = 0
    missing_fields: int = 0
    new_commands: int = 0


def split_command(command: str, our_color: str) -> tuple[str, str | None]:
    """('PREPARE_KICKOFF', 'ours') for PREPARE_KICKOFF_YELLOW when we are yellow."""
    for color in COLORS:
        suffix = "_" + color.upper()
        if command.endswith(suffix):
            return command[: -len(suffix)], "ours" if color == our_color else "theirs"
    return command, None


def attack_positive_x(our_color: str, blue_on_positive_half: bool | None, default: bool = True) -> bool:
    """We attack +x when our own half is the negative one; without the flag, `default`."""
    if blue_on_positive_half is None:
        return default
    we_are_on_positive_half = blue_on_positive_half == (our_color == "blue")
    return not we_are_on_positive_half


class RefereeInput:
    """Referee packets (bytes) in; RefereeState out. With a tracker, a change of side is told to
    it (`Tracker.set_attack_positive_x`), so the whole world model mirrors with the field."""

    def __init__(self, our_color: str, tracker: Tracker | None = None, default_attack_positive_x: bool = True) -> None:
        if our_color not in COLORS:
            raise ValueError(f"our colour must be 'yellow' or 'blue', not {our_color!r}")
        self.our_color = our_color
        self.tracker = tracker
        self.default_attack_positive_x = default_attack_positive_x
        self.counters = RefereeCounters()
        self.state: RefereeState | None = None
        self.commands: list[tuple[int, str]] = []
        """Every new command as (counter, name), in the order they came."""
        self.last_receive_s: float | None = None
        """When the last packet the input took arrived (the caller's clock)."""

    def feed(self, data: bytes, t_receive_s: float | None = None) -> RefereeState | None:
        """One datagram; the new state, or None when the packet was skipped."""
        self.counters.packets += 1
        message = Referee()
        try:
            message.MergeFromString(data)
        except (DecodeError, ValueError):
            self.counters.malformed += 1
            return None
        if not message.IsInitialized():
            self.counters.missing_fields += 1
            return None
        state = self._state(message)
        if state.new_command:
            self.counters.new_commands += 1
            self.commands.append((state.command_counter, state.command))
        if self.tracker is not None and self.tracker.config.attack_positive_x != state.attack_positive_x:
            self.tracker.set_attack_positive_x(state.attack_positive_x)
        self.state = state
        self.last_receive_s = t_receive_s
        return state

    def _state(self, m: Any) -> RefereeState:
        previous = self.state
        command = Referee.Command.Name(m.command)
        action, for_team = split_command(command, self.our_color)
        blue_positive = m.blue_team_on_positive_half if m.HasField("blue_team_on_positive_half") else None
        attack = attack_positive_x(self.our_color, blue_positive,
                                   previous.attack_positive_x if previous else self.default_attack_positive_x)
        position = position_ai = None
        if m.HasField("designated_position"):
            position = (m.designated_position.x / MM_PER_M, m.designated_position.y / MM_PER_M)
            sign = 1.0 if attack else -1.0
            position_ai = (sign * position[0], sign * position[1])
        yellow, blue = TeamState.from_message(m.yellow), TeamState.from_message(m.blue)
        ours, theirs = (yellow, blue) if self.our_color == "yellow" else (blue, yellow)
        return RefereeState(
            our_color=self.our_color,
            stage=Referee.Stage.Name(m.stage),
            command=command,
            action=action,
            for_team=for_team,
            command_counter=m.command_counter,
            new_command=previous is None or previous.command_counter != m.command_counter,
            command_t_s=m.command_timestamp / 1e6,
            packet_t_s=m.packet_timestamp / 1e6,
            next_command=Referee.Command.Name(m.next_command) if m.HasField("next_command") else None,
            designated_position_m=position,
            designated_position_ai_m=position_ai,
            blue_on_positive_half=blue_positive,
            attack_positive_x=attack,
            stage_time_left_s=m.stage_time_left / 1e6 if m.HasField("stage_time_left") else None,
            action_time_left_s=(m.current_action_time_remaining / 1e6
                                if m.HasField("current_action_time_remaining") else None),
            ours=ours,
            theirs=theirs,
            game_events=tuple(_event_name(e) for e in m.game_events),
        )


def _event_name(event: Any) -> str:
    try:
        return GameEvent.Type.Name(event.type)
    except ValueError:
        return f"GAME_EVENT_{event.type}"


class RefereeReceiver:
    """The referee stream's socket feeding a RefereeInput (`read()` takes what has arrived)."""

    def __init__(self, url: UdpUrl, referee: RefereeInput, clock: Callable[[], float] = time.monotonic) -> None:
        self.url = url
        self.referee = referee
        self.clock = clock
        self.sock = open_receiver(url)

    def fileno(self) -> int:
        return self.sock.fileno()

    def read(self) -> list[RefereeState]:
        states = []
        for data in read_all(self.sock):
            state = self.referee.feed(data, self.clock())
            if state is not None:
                states.append(state)
        return states

    def close(self) -> None:
        self.sock.close()

    def __enter__(self) -> RefereeReceiver:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
