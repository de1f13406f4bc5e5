"""The fault soak (`make soak`, `python -m sim.soak [--seconds S] [--seed N]`): the simulated match
(sim.match) played for a long time under burst loss while faults are injected through the
interfaces a field has, and the properties a team relies on checked from observation.

Injected, in a cycle of CYCLE_S simulated seconds repeated for the whole run (which robot and which
bytes drawn from the seed): a robot switched off and on again (SimTeam.set_powered: its chip and
firmware boot afresh); one robot's radio link blacked out (Simulator.set_manipulator, the fault hook: every packet
between it and the board dropped)
on top of the run's Gilbert-Elliott burst loss; bytes of garbage into the serial line both ways
(EventSerialLink.pc_wrote / board_wrote); the serial port vanishing and coming back
(EventSerialLink.unplug / plug: BoardClient loses the port and reopens it); the board reset
(Match.power_board: off, then its image boots with an empty table and fresh counters); the
planner process killed (SIGKILL) and restarted by a supervisor (SupervisedPlanner).

Checked, from what the soak itself observes rather than from the counters under test:
- accounting: per robot, at the board (a listener wrapped round each scheduler's) sent = replies +
  lost + abandoned by a reset + in flight (0 or 1), and at the PC (LinkStats) sent = received +
  lost + pending; the PC's command sets sent = acknowledged + dropped + outstanding;
- no stale command: every command a robot executes (its radio handler's on_command, wrapped) is,
  byte for byte, the newest transmission the board made to it, and that transmission carried
  the board's CommandTable entry at the instant it went on air;
- the failsafe: whenever a powered robot has executed nothing for failsafe_timeout_us, its
  firmware is in failsafe, tripped in the first control tick at or after that timeout (each
  firmware's control_tick wrapped: the time since the last executed command read as the tick
  reads its clock, the failsafe flag before and after), and it never trips sooner;
- memory: every process's VmRSS (/proc/PID/status) sampled over the run does not grow between
  the first and the second half beyond RSS_GROWTH_ALLOWED;
- nothing left running: no child process, no extra thread, no file descriptor more than at the
  start, the sim:// name gone.

It does not replace the unit tests of each part; it looks for what only a long run with many
faults shows (a counter that drifts, a stale command after a reset, a leak).
"""

from __future__ import annotations

import json
import os
import signal
import sys
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from basestation.cli_args import OneLineParser, UsageError, output_path, positive_float
from host_ai.field import Field
from host_ai.planning.client import PlannerClient, PlannerError, RunningServer, spawn_subprocess
from protocol.compat import TICKS_PERIOD, ticks_diff
from protocol.messages import Command
from protocol.portable import COMMAND_LEN, encode_command_into
from sim import serial_link
from sim.board import radios_ready_us
from sim.match import Match, MatchConfig, ball_start
from sim_radio.faults import Delivery, Packet

CYCLE_S = 8.0
"""One round of every fault, in simulated seconds; a run is a whole number of rounds."""
ROBOT_OFF_AT_S, ROBOT_OFF_FOR_S = 0.8, 1.2
BLACKOUT_AT_S, BLACKOUT_FOR_S = 2.4, 0.4
GARBAGE_AT_S, GARBAGE_BYTES_MAX = 3.2, 64
UNPLUG_AT_S, UNPLUG_FOR_S = 4.0, 0.5
BOARD_OFF_AT_S, BOARD_OFF_FOR_S = 5.2, 0.3
PLANNER_KILL_AT_S, PLANNER_RESTART_AFTER_S = 6.4, 0.3
SAMPLE_EVERY_S = 0.5  # accounting and memory samples, simulated seconds
RSS_GROWTH_ALLOWED = (0.05, 4 << 20)
"""A process's peak RSS in the second half may exceed its first half's by 5 % or 4 MiB,
whichever is larger (allocator and interpreter noise), not more."""
ROBOT_PREFIX = ""  # the match's robots are nodes robotN on the air
BOARD_NODE = "board"
EXAMPLES_KEPT = 5


@dataclass
class SoakConfig:
    seconds: float = 80.0
    """Simulated seconds, rounded up to whole fault cycles (CYCLE_S)."""
    seed: int = 1
    robots: int = 11
    opponents: int = 11
    scheme: str = "fast"
    loss: str = "ge:0.05"


def rss_bytes(pid: int) -> int | None:
    """A process's resident set (VmRSS of /proc/PID/status), None once it is gone."""
    try:
        with open(f"/proc/{pid}/status", encoding="ascii") as status:
            for line in status:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) * 1024
    except (FileNotFoundError, ProcessLookupError):
        return None
    return None


def child_pids(pid: int) -> list[int]:
    """Live processes whose parent is `pid` (zombies included: a child not reaped is left too)."""
    children = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat", encoding="ascii", errors="replace") as stat:
                fields = stat.read().rsplit(")", 1)[1].split()
        except (FileNotFoundError, ProcessLookupError, IndexError):
            continue
        if int(fields[1]) == pid:
            children.append(int(entry))
    return children


def open_fds() -> int:
    return len(os.listdir("/proc/self/fd"))


def command_bytes(cmd: Command) -> bytes:
    buf = bytearray(COMMAND_LEN)
    encode_command_into(buf, cmd)
    return bytes(buf)


@dataclass
class BoardTruth:
    """One robot's exchanges as the board's scheduler reported them."""

    sent: int = 0
    replies: int = 0
    lost: int = 0
    abandoned: int = 0  # in flight when the board was switched off
    in_flight: int = 0
    orphan_outcomes: int = 0  # an outcome with nothing in flight: the scheduler's bookkeeping broke


class BoardObserver:
    """Wraps a scheduler's listener: counts every exchange per robot and notes, for each command
    that goes on air, the bytes the board sent (its table's entry with the scheduler's seq)."""

    def __init__(self, match: Match, truth: dict[int, BoardTruth]) -> None:
        self.match = match
        self.truth = truth
        self.inner = match.scheduler.listener
        self.table = match.table
        self.last_sent: dict[int, bytes] = {}
        match.scheduler.listener = self

    def on_sent(self, robot_id: int, seq: int, t: int) -> None:
        row = self.truth[robot_id]
        row.sent += 1
        row.in_flight += 1
        on_air = Command().copy_from(self.table.commands[robot_id])
        on_air.seq = seq
        self.last_sent[robot_id] = command_bytes(on_air)
        self.inner.on_sent(robot_id, seq, t)

    def _outcome(self, robot_id: int) -> BoardTruth:
        row = self.truth[robot_id]
        if row.in_flight <= 0:
            row.orphan_outcomes += 1
        else:
            row.in_flight -= 1
        return row

    def on_reply(self, robot_id: int, seq: int, latency_us: int, feedback: Any) -> None:
        self._outcome(robot_id).replies += 1
        self.inner.on_reply(robot_id, seq, latency_us, feedback)

    def on_lost(self, robot_id: int, seq: int, cause: str) -> None:
        self._outcome(robot_id).lost += 1
        self.inner.on_lost(robot_id, seq, cause)

    def on_cycle(self, t: int, polled: int) -> None:
        self.inner.on_cycle(t, polled)

    def board_off(self) -> None:
        for row in self.truth.values():
            row.abandoned += row.in_flight
            row.in_flight = 0


@dataclass
class RobotTruth:
    """What one robot executed, and its failsafe as its control ticks showed it."""

    executed: int = 0
    stale: int = 0
    last_exec_us: int | None = None
    outage_open: bool = False
    outages: int = 0
    trips_in_time: int = 0
    trips_early: int = 0
    trips_missed: int = 0
    trip_after_ms_min: float | None = None
    trip_after_ms_max: float | None = None


class SupervisedPlanner:
    """The hub's planner: the service's client, restarted when its process dies. A request that
    finds the connection broken, or comes while the service is down, is a PlannerError
    ("unavailable"), which the hub counts as a planner error (its robots get no plan for that
    frame); the supervisor reaps the dead process and starts a new one `restart_after_s`
    simulated seconds later."""

    def __init__(self, match: Match, restart_after_s: float) -> None:
        assert match.server is not None and match.planner is not None
        self.match = match
        self.restart_after_s = restart_after_s
        self.server: RunningServer | None = match.server
        self.client: PlannerClient | None = match.planner
        self.pids = [match.server.process.pid] if match.server.process else []
        self.restarts = 0
        self.errors_seen = 0
        self.kills = 0
        match.planner = match.hub.planner = self  # type: ignore[assignment]

    def plan_batch(self, field: Field, obstacles: list[dict], robots: list[dict], limits: dict,
                   dt: float, zones: list[dict] | None = None) -> list[dict]:
        if self.client is None:
            raise PlannerError("unavailable", "the planner service is restarting")
        try:
            return self.client.plan_batch(field, obstacles, robots, limits, dt, zones)
        except (OSError, ValueError) as exc:  # ConnectionError, a reset, a half line of JSON
            self.errors_seen += 1
            self._lost()
            raise PlannerError("unavailable", str(exc)) from None

    def kill(self) -> None:
        """The fault: SIGKILL to the service's process, which nobody here is told of."""
        if self.server is not None and self.server.process is not None:
            os.kill(self.server.process.pid, signal.SIGKILL)
            self.kills += 1

    def _lost(self) -> None:
        if self.client is not None:
            self.client.close()
            self.client = None
        if self.server is not None:
            self.server.stop()  # reaps the dead child
            self.server = None
        sim = self.match.sim
        sim.schedule_at(sim.now_us + round(self.restart_after_s * 1e6), self._restart)

    def _restart(self) -> None:
        server = self.server = self.match.server = spawn_subprocess()
        if server.process is not None:
            self.pids.append(server.process.pid)
        self.client = PlannerClient(server.host, server.port)
        self.restarts += 1

    @property
    def pid(self) -> int | None:
        if self.server is None or self.server.process is None:
            return None
        return self.server.process.pid

    def close(self) -> None:
        if self.client is not None:
            self.client.close()
            self.client = None


@dataclass
class MemorySeries:
    """One process's VmRSS samples: (simulated s, bytes)."""

    label: str
    pid: int
    samples: list[tuple[float, int]] = field(default_factory=list)

    @property
    def peak(self) -> int:
        return max((b for _, b in self.samples), default=0)


def rss_bounded(samples: list[tuple[float, int]]) -> tuple[bool, int, int]:
    """(bounded, first half's peak, second half's peak) of a series sampled over a run."""
    half = len(samples) // 2
    first = max((b for _, b in samples[:half]), default=0)
    second = max((b for _, b in samples[half:]), default=0)
    allowed = max(first * RSS_GROWTH_ALLOWED[0], RSS_GROWTH_ALLOWED[1])
    return second <= first + allowed, first, second


class Soak:
    """One soak run: `run()` plays it and returns the figures and the properties' verdicts."""

    def __init__(self, config: SoakConfig) -> None:
        self.config = config
        self.cycles = max(1, int(np.ceil(config.seconds / CYCLE_S - 1e-9)))
        self.seconds = self.cycles * CYCLE_S
        self.rng = np.random.default_rng([config.seed, 0x50AC])
        self.threads_before = threading.active_count()
        self.fds_before = open_fds()
        self.match = Match(MatchConfig(robots=config.robots, opponents=config.opponents, scheme=config.scheme,
                                       loss=config.loss, seed=config.seed, duration_s=self.seconds))
        m = self.match
        self.team = m.world.teams[m.our_color]
        robot_config = next(iter(m.robots.values())).config
        self.failsafe_us = robot_config.failsafe_timeout_us
        self.tick_us = robot_config.control_period_us
        self.board_truth = {i: BoardTruth() for i in m.robots}
        self.robot_truth = {i: RobotTruth() for i in m.robots}
        self.board = BoardObserver(m, self.board_truth)
        try:
            self.planner = SupervisedPlanner(m, PLANNER_RESTART_AFTER_S)
        except BaseException:
            m.close()
            raise
        for robot_id in m.robots:
            self._watch_robot(robot_id)
        self.faults: dict[str, int] = dict.fromkeys(
            ("robot_power_cycles", "radio_blackouts", "garbage_bursts", "garbage_bytes", "port_vanished",
             "board_resets", "planner_kills"), 0)
        self.board_down = False  # from the board's switch-off until its new scheduler starts
        self.dark: set[int] = set()  # robots whose link is blacked out
        self.outage_causes = dict.fromkeys(("board reset", "radio blackout", "burst loss"), 0)
        """What was going on when each outage reached the failsafe's timeout."""
        self.stale_examples: list[str] = []
        self.failsafe_examples: list[str] = []
        self.accounting_examples: list[str] = []
        self.accounting_samples = 0
        self.pending_pc_max = 0
        self.goals = 0
        self.memory = {"soak": MemorySeries("soak process (simulation and PC side)", os.getpid())}
        self.planner_memory: list[MemorySeries] = []
        self.wall_s = 0.0
        self._started = time.perf_counter()
        self.finished = False

    # ----- observation -----
    def _now_abs_us(self, node: Any) -> int:
        """The node's MCU time now (its clock's ticks, which include the radio calls' cost so far
        in this callback), unwrapped onto the simulator's microseconds."""
        now = self.match.sim.now_us
        return now + ticks_diff(node.clock.ticks_us(), now & (TICKS_PERIOD - 1))

    def _watch_robot(self, robot_id: int) -> None:
        """Wrap the (current) firmware's radio handler's on_command (every command it executes)
        and its control tick."""
        link = self.match.robots[robot_id].robot.link
        inner = link.on_command
        node = self.team.nodes[robot_id]
        truth = self.robot_truth[robot_id]

        def executed(cmd: Command) -> None:
            truth.executed += 1
            truth.last_exec_us = self._now_abs_us(node)
            truth.outage_open = False
            if command_bytes(cmd) != self.board.last_sent.get(robot_id):
                truth.stale += 1
                if len(self.stale_examples) < EXAMPLES_KEPT:
                    self.stale_examples.append(f"robot {robot_id} at {self.match.now_s:.4f} s executed seq "
                                               f"{cmd.seq} that is not the board's newest transmission")
            inner(cmd)

        link.on_command = executed
        self._watch_ticks(robot_id)

    def _watch_ticks(self, robot_id: int) -> None:
        """Wrap the (current) firmware's control_tick: its failsafe flag before and after the tick
        against the time since the last command it executed, on the clock the tick reads."""
        firmware = self.match.robots[robot_id].robot
        inner = firmware.control_tick
        node = self.team.nodes[robot_id]
        truth = self.robot_truth[robot_id]

        def control_tick() -> None:
            since = None if truth.last_exec_us is None else self._now_abs_us(node) - truth.last_exec_us
            was = firmware.failsafe
            inner()
            self._judge_failsafe(robot_id, truth, since, was, firmware.failsafe)

        firmware.control_tick = control_tick

    def _judge_failsafe(self, robot_id: int, truth: RobotTruth, since: int | None, was: bool, now: bool) -> None:
        tripped = now and not was
        if tripped:
            if since is None or since < self.failsafe_us:
                truth.trips_early += 1
                self._failsafe_example(f"robot {robot_id} at {self.match.now_s:.4f} s tripped "
                                       f"{'before any command' if since is None else f'{since / 1e3:.3f} ms'} "
                                       "after its last command")
            elif since < self.failsafe_us + self.tick_us:
                after_ms = since / 1e3
                truth.trips_in_time += 1
                truth.trip_after_ms_min = min(after_ms, truth.trip_after_ms_min or after_ms)
                truth.trip_after_ms_max = max(after_ms, truth.trip_after_ms_max or after_ms)
        if since is not None and since >= self.failsafe_us and not truth.outage_open:
            truth.outage_open = True  # the first tick at the timeout: the failsafe must trip in it
            truth.outages += 1
            cause = ("board reset" if self.board_down else "radio blackout" if robot_id in self.dark
                     else "burst loss")
            self.outage_causes[cause] += 1
            if not tripped:
                truth.trips_missed += 1
                self._failsafe_example(f"robot {robot_id} at {self.match.now_s:.4f} s: {since / 1e3:.3f} ms "
                                       f"without a command and the failsafe {'was already on' if was else 'off'}")

    def _failsafe_example(self, text: str) -> None:
        if len(self.failsafe_examples) < EXAMPLES_KEPT:
            self.failsafe_examples.append(text)

    def _check_accounting(self) -> None:
        m = self.match
        self.accounting_samples += 1
        bad = []
        for robot_id, row in self.board_truth.items():
            if row.sent != row.replies + row.lost + row.abandoned + row.in_flight or row.in_flight > 1 \
                    or row.orphan_outcomes:
                bad.append(f"board, robot {robot_id}: {asdict(row)}")
        for robot in m.stats.robots.values():
            lost = sum(robot.lost.values())
            self.pending_pc_max = max(self.pending_pc_max, robot.pending)
            if robot.sent != robot.received + lost + robot.pending or robot.pending < 0:
                bad.append(f"PC, robot {robot.robot_id}: sent {robot.sent} received {robot.received} "
                           f"lost {lost} pending {robot.pending}")
        c = m.client.counters if m.client is not None else None
        if c is not None and c.sets_sent != c.sets_delivered + c.sets_dropped + m.client.outstanding():
            bad.append(f"command sets: sent {c.sets_sent} delivered {c.sets_delivered} dropped {c.sets_dropped} "
                       f"outstanding {m.client.outstanding()}")
        for line in bad:
            if len(self.accounting_examples) < EXAMPLES_KEPT:
                self.accounting_examples.append(f"{m.now_s:.3f} s: {line}")

    def _sample_memory(self) -> None:
        t = self.match.now_s
        for series in self.memory.values():
            rss = rss_bytes(series.pid)
            if rss is not None:
                series.samples.append((t, rss))
        pid = self.planner.pid
        if pid is not None:
            if not self.planner_memory or self.planner_memory[-1].pid != pid:
                self.planner_memory.append(MemorySeries(f"planner #{len(self.planner_memory) + 1}", pid))
            rss = rss_bytes(pid)
            if rss is not None:
                self.planner_memory[-1].samples.append((t, rss))

    def _sample(self) -> None:
        self._check_accounting()
        self._sample_memory()

    def _referee(self) -> None:
        """After a goal, the ball is put back in play (the next seed's start), so the scene runs on."""
        m = self.match
        if m.outcome.goal_s is not None and m.now_s > m.outcome.goal_s + 0.3:
            self.goals += 1
            m.outcome.goal_s = None
            m.world.place_ball(*ball_start(self.config.seed + self.goals))

    # ----- the faults -----
    def _at(self, t_s: float, action: Any) -> None:
        self.match.sim.schedule_at(round(t_s * 1e6), action)

    def _plan_faults(self) -> None:
        ids = list(self.match.robots)
        for k in range(self.cycles):
            t0 = k * CYCLE_S + 0.5  # after the first half second of play
            off_id = int(self.rng.choice(ids))
            self._at(t0 + ROBOT_OFF_AT_S, lambda r=off_id: self._robot_power(r, False))
            self._at(t0 + ROBOT_OFF_AT_S + ROBOT_OFF_FOR_S, lambda r=off_id: self._robot_power(r, True))
            dark_id = int(self.rng.choice(ids))
            self._at(t0 + BLACKOUT_AT_S, lambda r=dark_id: self._blackout(r, True))
            self._at(t0 + BLACKOUT_AT_S + BLACKOUT_FOR_S, lambda r=dark_id: self._blackout(r, False))
            down = self.rng.integers(0, 256, int(self.rng.integers(1, GARBAGE_BYTES_MAX + 1)), dtype=np.uint8)
            up = self.rng.integers(0, 256, int(self.rng.integers(1, GARBAGE_BYTES_MAX + 1)), dtype=np.uint8)
            self._at(t0 + GARBAGE_AT_S, lambda d=bytes(down), u=bytes(up): self._garbage(d, u))
            self._at(t0 + UNPLUG_AT_S, self._unplug)
            self._at(t0 + UNPLUG_AT_S + UNPLUG_FOR_S, self.match.serial.plug)
            self._at(t0 + BOARD_OFF_AT_S, self._board_off)
            self._at(t0 + BOARD_OFF_AT_S + BOARD_OFF_FOR_S, self._board_on)
            self._at(t0 + PLANNER_KILL_AT_S, self._kill_planner)

    def _robot_power(self, robot_id: int, on: bool) -> None:
        self.team.set_powered(robot_id, on)
        truth = self.robot_truth[robot_id]
        if on:
            self._watch_robot(robot_id)  # a fresh firmware, a fresh radio handler
            truth.last_exec_us, truth.outage_open = None, False
            self.faults["robot_power_cycles"] += 1

    def _blackout(self, robot_id: int, dark: bool) -> None:
        (self.dark.add if dark else self.dark.discard)(robot_id)
        self.match.sim.set_manipulator(self._drop_dark if self.dark else None)
        if dark:
            self.faults["radio_blackouts"] += 1

    def _drop_dark(self, packet: Packet) -> list[Delivery] | None:
        """The fault hook while a blackout lasts: every packet between the board and a dark robot
        is dropped, the rest go their way (None: delivered as the loss model decides)."""
        for robot_id in self.dark:
            if {packet.src, packet.dst} == {BOARD_NODE, f"{ROBOT_PREFIX}robot{robot_id}"}:
                return []
        return None

    def _garbage(self, down: bytes, up: bytes) -> None:
        self.match.serial.pc_wrote(down)
        self.match.serial.board_wrote(up)
        self.faults["garbage_bursts"] += 2
        self.faults["garbage_bytes"] += len(down) + len(up)

    def _unplug(self) -> None:
        self.match.serial.unplug()
        self.faults["port_vanished"] += 1

    def _board_off(self) -> None:
        self.board_down = True
        self.match.power_board(False)
        self.board.board_off()

    def _board_on(self) -> None:
        truth = self.board_truth
        self.match.power_board(True)
        self.board = BoardObserver(self.match, truth)
        self.faults["board_resets"] += 1
        sim = self.match.sim
        sim.schedule_at(sim.now_us + radios_ready_us(self.match.profile), self._board_up)

    def _board_up(self) -> None:
        self.board_down = False

    def _kill_planner(self) -> None:
        self.planner.kill()
        self.faults["planner_kills"] += 1

    # ----- running -----
    def start(self, faults: bool = True) -> None:
        """The scene started with its observers (and, with `faults`, the fault plan scheduled)."""
        m = self.match
        self._started = time.perf_counter()
        try:
            m.start()
            sim = m.sim
            sim.every(round(SAMPLE_EVERY_S * 1e6), self._sample)
            sim.every(100_000, self._referee)
            if faults:
                self._plan_faults()
        except BaseException:
            self.finish()
            raise

    def advance(self, seconds: float) -> None:
        """Play on for `seconds` of simulated time."""
        sim = self.match.sim
        end_us = sim.now_us + round(seconds * 1e6)
        try:
            while sim.now_us < end_us:
                sim.run_until(min(end_us, sim.now_us + 500_000))
        except BaseException:
            self.finish()
            raise

    def finish(self) -> dict[str, Any]:
        """The last samples, everything released (the match, its planner), and the report."""
        if not self.finished:
            self.finished = True
            self._sample()
            self.wall_s = time.perf_counter() - self._started
            self.match.close()
            self.planner.close()
        return self.report()

    def run(self) -> dict[str, Any]:
        """The whole soak: every fault cycle, then the report."""
        self.start()
        self.advance(self.seconds)
        return self.finish()

    def report(self) -> dict[str, Any]:
        m = self.match
        snap = m.stats.snapshot()
        pc = {"sent": snap["sent"], "received": snap["received"], "lost": snap["lost"],
              "pending": sum(r["pending"] for r in snap["robots"]), "unmatched": m.stats.unmatched,
              "lost_by_cause": {cause: sum(r["lost_by_cause"][cause] for r in snap["robots"])
                                for cause in snap["robots"][0]["lost_by_cause"]}}
        board = {name: sum(getattr(row, name) for row in self.board_truth.values())
                 for name in ("sent", "replies", "lost", "abandoned", "in_flight", "orphan_outcomes")}
        robots = self.robot_truth.values()
        trips = [t for r in robots for t in (r.trip_after_ms_min, r.trip_after_ms_max) if t is not None]
        failsafe = {
            "outages": sum(r.outages for r in robots),
            "outages_by_cause": dict(self.outage_causes),
            "tripped_in_time": sum(r.trips_in_time for r in robots),
            "tripped_early": sum(r.trips_early for r in robots),
            "missed": sum(r.trips_missed for r in robots),
            "trip_after_last_command_ms": [min(trips), max(trips)] if trips else None,
            "timeout_ms": self.failsafe_us / 1e3,
            "examples": self.failsafe_examples,
        }
        memory = {}
        for series in [self.memory["soak"], *self.planner_memory]:
            memory[series.label] = {"pid": series.pid, "samples": len(series.samples), "peak_mib": series.peak / 2**20}
        soak_ok, soak_first, soak_second = rss_bounded(self.memory["soak"].samples)
        planner_samples = [s for series in self.planner_memory for s in series.samples]
        planner_ok, planner_first, planner_second = rss_bounded(planner_samples)
        children = child_pids(os.getpid())
        left = {
            "children": children,
            "planner_pids_alive": [pid for pid in self.planner.pids if rss_bytes(pid) is not None],
            "extra_threads": threading.active_count() - self.threads_before,
            "extra_fds": open_fds() - self.fds_before,
            "sim_link_registered": _registered(m.link_name),
        }
        stale = sum(r.stale for r in robots)
        properties = {
            "accounting exact": not self.accounting_examples,
            "no stale command": stale == 0,
            "failsafe within the timeout of every outage": failsafe["missed"] == 0 and failsafe["tripped_early"] == 0
            and failsafe["outages"] > 0,
            "memory bounded": soak_ok and planner_ok,
            "nothing left running": not children and not left["planner_pids_alive"] and left["extra_threads"] <= 0
            and left["extra_fds"] <= 0 and not left["sim_link_registered"],
        }
        return {
            "config": asdict(self.config),
            "simulated_s": round(m.now_s, 3),
            "wall_s": round(self.wall_s, 1),
            "cycles": self.cycles,
            "faults": {**self.faults, "planner_restarts": self.planner.restarts,
                       "pc_reconnects": m.client.counters.reconnects if m.client else None,
                       "pc_board_resets_seen": m.client.counters.board_resets if m.client else None},
            "accounting": {"samples": self.accounting_samples, "pc": pc, "board": board,
                           "pc_pending_max": self.pending_pc_max,
                           "command_sets": {k: getattr(m.client.counters, k) for k in
                                            ("sets_sent", "sets_delivered", "sets_dropped", "bad_frames")}
                           if m.client else None,
                           "board_bad_frames_last_board": m.board_link.bad_frames,
                           "serial_bytes_dropped_unplugged": m.serial.bytes_dropped,
                           "examples": self.accounting_examples},
            "commands": {"executed": sum(r.executed for r in robots), "stale": stale,
                         "examples": self.stale_examples},
            "failsafe": failsafe,
            "memory": {"processes": memory,
                       "soak_halves_mib": [soak_first / 2**20, soak_second / 2**20],
                       "planner_halves_mib": [planner_first / 2**20, planner_second / 2**20]},
            "left_running": left,
            "planner_errors": m.hub.planner_errors,
            "goals": self.goals,
            "properties": properties,
            "ok": all(properties.values()),
        }


def _registered(name: str) -> bool:
    try:
        serial_link.lookup(name)
    except LookupError:
        return False
    return True


def render_report(r: dict[str, Any]) -> str:
    f, a, c, fs, mem = r["faults"], r["accounting"], r["commands"], r["failsafe"], r["memory"]
    pc, board = a["pc"], a["board"]
    trip = fs["trip_after_last_command_ms"]
    lines = [
        f"soak: {r['simulated_s']:.1f} simulated s ({r['cycles']} fault cycles) in {r['wall_s']:.1f} s of wall time, "
        f"{r['config']['robots']} robots, {r['config']['scheme']}, loss {r['config']['loss']}, seed {r['config']['seed']}",
        f"faults: {f['robot_power_cycles']} robot power cycles, {f['radio_blackouts']} radio blackouts, "
        f"{f['garbage_bursts']} garbage bursts ({f['garbage_bytes']} bytes), {f['port_vanished']} port vanished "
        f"({f['pc_reconnects']} reconnects), {f['board_resets']} board resets ({f['pc_board_resets_seen']} seen by the PC), "
        f"{f['planner_kills']} planner kills ({f['planner_restarts']} restarts, {r['planner_errors']} planner errors)",
        f"board: sent {board['sent']} = replies {board['replies']} + lost {board['lost']} + abandoned by reset "
        f"{board['abandoned']} + in flight {board['in_flight']}",
        f"PC: sent {pc['sent']} = received {pc['received']} + lost {pc['lost']} + pending {pc['pending']} "
        f"(max pending per robot {a['pc_pending_max']}; unmatched outcomes {pc['unmatched']}); "
        f"lost by cause {pc['lost_by_cause']}",
        f"command sets: {a['command_sets']}",
        f"commands executed {c['executed']}, stale {c['stale']}",
        f"failsafe: {fs['outages']} outages ({fs['outages_by_cause']}), {fs['tripped_in_time']} tripped "
        + (f"{trip[0]:.3f}..{trip[1]:.3f} ms after the last command" if trip else "")
        + f" (timeout {fs['timeout_ms']:.0f} ms), {fs['tripped_early']} early, {fs['missed']} missed",
        "memory peak: " + ", ".join(f"{label} {m['peak_mib']:.1f} MiB" for label, m in mem["processes"].items())
        + f"; soak halves {mem['soak_halves_mib'][0]:.1f} / {mem['soak_halves_mib'][1]:.1f} MiB, planner halves "
        f"{mem['planner_halves_mib'][0]:.1f} / {mem['planner_halves_mib'][1]:.1f} MiB",
        f"left running: {r['left_running']}",
    ]
    lines += [f"{'PASS' if ok else 'FAIL'}  {name}" for name, ok in r["properties"].items()]
    for key in ("examples",):
        for section in (a, c, fs):
            lines += ["  " + e for e in section[key]]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """`python -m sim.soak`: exit 0 when every property held, 1 when one failed, 2 on bad usage."""
    parser = OneLineParser(prog="python -m sim.soak", description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=positive_float, default=SoakConfig.seconds,
                        help=f"simulated seconds, rounded up to whole {CYCLE_S:g} s fault cycles")
    parser.add_argument("--seed", type=int, default=SoakConfig.seed)
    parser.add_argument("--robots", type=int, default=SoakConfig.robots)
    parser.add_argument("--opponents", type=int, default=SoakConfig.opponents)
    parser.add_argument("--loss", default=SoakConfig.loss)
    parser.add_argument("--json", type=output_path, help="write the report as JSON")
    try:
        args = parser.parse_args(argv)
        soak = Soak(SoakConfig(seconds=args.seconds, seed=args.seed, robots=args.robots,
                               opponents=args.opponents, loss=args.loss))
    except (UsageError, ValueError) as exc:
        print(f"python -m sim.soak: {exc}", file=sys.stderr)
        return 2
    report = soak.run()
    print(render_report(report))
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
    return 0 if report["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
