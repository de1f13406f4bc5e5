"""The wireless board and a team of robots on sim_radio: the harness behind the bench, the
tests, the emulator and the CLI's simulator mode.

The board runs the real portable scheduler; each robot runs the firmware's real radio handler
(firmware.radio_link.RadioLink) on its own simulated nRF24L01+, answering with its feedback.
Robots here have no plant (the radio timing does not depend on it); the end-to-end demo puts
whole simulated robots behind the same radios. Nothing here paces to wall-clock time.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from basestation.board.scheduler import CommandTable, make_scheduler
from basestation.profiles import Profile, get_profile
from basestation.stats import LinkStats
from basestation.timing import SCHEMES, robot_radio_settings, scheduler_config
from firmware.config import RobotConfig
from firmware.radio_link import RadioLink
from firmware.telemetry_log import LocalLog, LogPager
from protocol.addresses import DEFAULT_CHANNEL, DEFAULT_TEAM_KEY, check_team_key
from protocol.messages import Command, Feedback
from protocol.portable import ROBOT_COUNT_MAX
from sim_radio import Simulator

ROBOT_TICK_US = 1_000  # the robot's control tick (firmware.robot: 1 kHz), which polls the radio link
LOG_EVERY_COMMANDS = 50  # each robot logs a record (time, battery) every this many commands


def radios_ready_us(profile: Profile) -> int:
    """How long after switching on the board waits before its scheduler starts: the chips'
    start-up (Tpd2stby, the profile's power_up_us) and the robots settled into RX, with margin."""
    return profile.power_up_us + 1_000



@dataclass
class SimRobotRadio:
    """One robot's radio side: its node, its firmware radio handler, what it last obeyed."""

    robot_id: int
    node: Any
    link: RadioLink = field(init=False)
    commands: list[Command] = field(default_factory=list)
    battery_v: float = 16.4
    log: LocalLog = field(default_factory=lambda: LocalLog(16))
    pager: LogPager = field(init=False)
    obeyed: int = 0
    # called as observer(robot_id, seq, t_us) each time the firmware applies a command (sim.delivery)
    observers: list[Any] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.pager = LogPager(self.log)

    def on_command(self, cmd: Command) -> None:
        self.commands.append(Command().copy_from(cmd))
        if len(self.commands) > 64:
            del self.commands[:32]
        self.obeyed += 1
        for observer in self.observers:
            observer(self.robot_id, cmd.seq, self.node.clock.ticks_us())
        if self.obeyed % LOG_EVERY_COMMANDS == 0:
            self.log.append(self.node.clock.ticks_us() // 1000, round(self.battery_v * 10), 0, 0, 0)

    def tick(self) -> None:
        if self.node.powered:
            self.link.poll()

    def fill_feedback(self, fb: Feedback) -> None:
        last = self.link.command
        fb.battery_v = self.battery_v
        fb.vx_m_s = last.vx_m_s
        fb.vy_m_s = last.vy_m_s
        fb.telemetry_index, fb.telemetry_byte = self.pager.next_byte()


def robot_radio_config(scheme: str, profile: Profile, config: RobotConfig | None = None) -> RobotConfig:
    """A robot configuration whose radio settings match a board running `scheme` on `profile`."""
    config = config if config is not None else RobotConfig()
    for name, value in robot_radio_settings(scheme, profile).items():
        setattr(config, name, value)
    return config


class SimSystem:
    """A board running `scheme` for `robots` robots on one simulated channel. The scheduler's
    events go to `listener` (default: this system's own LinkStats, `self.stats`). The board and
    its robots take `team_key`'s addresses (protocol.addresses) and `channel`. With `sim`, they
    join that simulator's air instead of a new one (a second team beside the first: `name`
    prefixes its nodes' names; the air's loss and seed are that simulator's, so `loss`, `seed`
    and `trace_path` must be left unset)."""

    def __init__(
        self,
        scheme: str,
        robots: int | list[int],
        profile: str | Profile = "nrf24-2mbps",
        loss: str | None = "none",
        seed: int = 0,
        window_s: float = 1.0,
        trace_path: str | None = None,
        listener: Any = None,
        team_key: int = DEFAULT_TEAM_KEY,
        channel: int = DEFAULT_CHANNEL,
        sim: Simulator | None = None,
        name: str = "",
        **config: Any,
    ) -> None:
        if scheme not in SCHEMES:
            raise ValueError(f"unknown scheme {scheme!r}; have {', '.join(SCHEMES)}")
        robot_ids = list(range(robots)) if isinstance(robots, int) else list(robots)
        if not robot_ids or len(robot_ids) > ROBOT_COUNT_MAX:
            raise ValueError(f"between 1 and {ROBOT_COUNT_MAX} robots")
        check_team_key(team_key)
        self.scheme = scheme
        self.profile = get_profile(profile)
        self.team_key = team_key
        self.channel = channel
        self.name = name
        if sim is None:
            self.sim = Simulator(self.profile, seed=seed, trace_path=trace_path, loss=loss)
        elif (loss, seed, trace_path) != ("none", 0, None):
            raise ValueError("loss, seed and trace_path are the shared simulator's; leave them unset with sim")
        else:
            self.sim = sim
        self.board = self.sim.add_node(f"{name}base")
        self.table = CommandTable(robot_ids)
        self.stats = LinkStats(robot_ids, window_s=window_s, clock=lambda: self.sim.now_us / 1e6, channel=channel)
        self.listener = self.stats if listener is None else listener
        self.robots: dict[int, SimRobotRadio] = {}
        for robot_id in robot_ids:
            self.robots[robot_id] = self._add_robot(robot_id)
        self.scheduler = make_scheduler(
            scheme, self.board.radio, self.board.clock, self.board.timer, self.table, self.listener,
            scheduler_config(scheme, self.profile, team_key=team_key, channel=channel, **config),
        )
        self.started = False

    def _add_robot(self, robot_id: int) -> SimRobotRadio:
        node = self.sim.add_node(f"{self.name}robot{robot_id}")
        robot = SimRobotRadio(robot_id, node)
        self._boot(robot)
        # the robot's 1 kHz tick, as far as the radio is concerned (firmware.robot calls poll there)
        self.sim.every(ROBOT_TICK_US, robot.tick, self.sim.now_us + ROBOT_TICK_US)
        return robot

    def _boot(self, robot: SimRobotRadio) -> None:
        """Start the robot's firmware radio handler afresh (power-on), on its node's radio."""
        node = robot.node
        config = robot_radio_config(self.scheme, self.profile)
        config.team_key = self.team_key
        config.channel = self.channel
        robot.link = RadioLink(
            robot.robot_id, node.radio, node.clock, config, robot.on_command, robot.fill_feedback, node.timer,
        )
        robot.link.start()

    def start(self) -> None:
        if not self.started:
            self.sim.run_for(radios_ready_us(self.profile))
            self.scheduler.start()
            self.started = True

    def run_for(self, seconds: float) -> dict[str, Any]:
        """Advance the simulation and return the statistics snapshot."""
        self.start()
        self.sim.run_for(round(seconds * 1e6))
        return self.snapshot()

    def snapshot(self) -> dict[str, Any]:
        return self.stats.snapshot(broadcast=self.scheme == "broadcast")

    def set_powered(self, robot_id: int, on: bool) -> None:
        """Switch a robot off (its radio goes silent) or on (it boots: a fresh radio handler)."""
        robot = self.robots[robot_id]
        was_on = robot.node.powered
        robot.node.powered = on
        if on and not was_on:
            self._boot(robot)

    def set_command(self, cmd: Command) -> bool:
        return self.table.set(cmd)
