"""Teams on one channel of one air: what another team's base on our channel costs each team, and
whether any robot obeys a base that is not its own.

Each team is a sim.board.SimSystem (the real board scheduler and the robots' real firmware radio
handler, over our driver on register-level chips) with its own team key, all on one Simulator
and one channel. Every team commands each of its robots with its own mark in `vx_m_s` (team i's
is (i + 1) * MARK_STEP_M_S), so a command a robot executes tells whose base it came from; robot
ids are the same in every team (0..N-1), the worst case: with one key, a foreign frame names one
of our robots and passes every check but the address. What it measures is each team's cycle rate
and loss (the board's own LinkStats) and the air's collisions; it does not model other teams'
hardware or protocols (theirs is ours with another key).

sim_radio has no clock drift, so two boards that start a fixed time apart keep that phase for
the whole run, and the loss of a run depends on where the phase fell (one team's commands on the
other's replies, or in its gaps). Each team after the first therefore starts a random time
(0..PHASE_SPAN_US, from the seed) after the one before; figures are averaged over seeds, which
stands for the slow sweep of the phase that two boards' crystals make over a match.

    python -m sim.two_teams [--scheme S] [--robots N] [--seconds S] [--runs N] [--keys K1,K2]

prints each team alone (one run) and the teams together (runs with seeds 0..N-1, averaged).
"""

from __future__ import annotations

import argparse
import random
import statistics
import sys
from dataclasses import dataclass, field
from typing import Any

from basestation.cli_args import (
    OneLineParser,
    UsageError,
    positive_float,
    robot_count,
    team_key_arg,
)
from basestation.timing import SCHEMES
from protocol.messages import Command
from protocol.portable import ROBOT_COUNT_MAX
from sim.board import SimSystem
from sim_radio import Simulator

MARK_STEP_M_S = 0.25  # team i's mark: vx = (i + 1) * this (whole mm/s, exact on the air)
DEFAULT_KEYS = (0x32, 0x33)
PHASE_SPAN_US = 20_000  # longer than any scheme's cycle for 16 robots on nrf24-2mbps


@dataclass
class TeamRun:
    """One team's figures. Whole run: what its robots executed, by whose base, and its board's
    LinkStats snapshot. Measured window (the `seconds` once every team had started, `measuring`
    set): its board's cycles, replies and losses, and its robots' own commands."""

    team_key: int
    snapshot: dict[str, Any] = field(default_factory=dict)
    own: int = 0  # commands its robots executed from their own base
    foreign: int = 0  # ... from another team's base
    unmarked: int = 0  # ... carrying no team's mark (must not happen)
    foreign_by_robot: dict[int, int] = field(default_factory=dict)
    foreign_replies: int = 0  # replies its board counted that echo another team's command
    measuring: bool = False
    own_measured: int = 0
    cycles: int = 0
    received: int = 0
    lost: int = 0

    def loss_pct(self) -> float | None:
        """The board's loss in the measured window (None without replies: the broadcast scheme)."""
        settled = self.received + self.lost
        return 100.0 * self.lost / settled if settled else None


def _mark(index: int) -> float:
    return (index + 1) * MARK_STEP_M_S


def share_channel(scheme: str, robots: int, team_keys: list[int] | tuple[int, ...], seconds: float,
                  profile: str = "nrf24-2mbps", loss: str = "none", seed: int = 0,
                  disjoint_ids: bool = False, agility: bool = False) -> dict[str, Any]:
    """Run `len(team_keys)` teams (one board and `robots` robots each, ids 0..robots-1, or with
    `disjoint_ids` team i's i*robots.., all within 0..ROBOT_ID_MAX) on one channel for `seconds`
    simulated seconds: {"teams": [TeamRun per key], "systems": the SimSystems, "collisions":
    packets that overlapped another on the air while measuring, "robots", "seconds"}. One key is
    a team alone, the baseline. Each team after the first starts 0..PHASE_SPAN_US after the
    previous one (drawn from `seed`). The boards' channel agility is off unless `agility`: with
    it, every board leaves the shared channel, and the run measures agility, not sharing."""
    if not team_keys:
        raise ValueError("at least one team key")
    if disjoint_ids and robots * len(team_keys) > ROBOT_COUNT_MAX:
        raise ValueError(f"{len(team_keys)} teams of {robots} disjoint ids do not fit in {ROBOT_COUNT_MAX}")
    sim = Simulator(profile, seed=seed, loss=loss)
    collisions = [0]
    runs = [TeamRun(key) for key in team_keys]

    def count(event: Any) -> None:
        if event.kind == "collision" and runs[0].measuring:
            collisions[0] += 1

    sim.subscribe(count)
    systems = [SimSystem(scheme, list(range(i * robots, (i + 1) * robots)) if disjoint_ids else robots, profile,
                         sim=sim, name=f"team{i}-", team_key=key, agility=agility)
               for i, key in enumerate(team_keys)]
    marks = {_mark(i): i for i in range(len(systems))}
    for i, system in enumerate(systems):
        for robot_id in system.robots:
            system.set_command(Command(robot_id=robot_id, vx_m_s=_mark(i)))
            _count_sources(system, robot_id, i, marks, runs[i])
        _count_replies(system, i, marks, runs[i])
    phases = random.Random(seed)
    for i, system in enumerate(systems):
        if i:
            sim.run_for(phases.randrange(PHASE_SPAN_US))
        system.start()
    for run in runs:
        run.measuring = True
    sim.run_for(round(seconds * 1e6))
    for run, system in zip(runs, systems, strict=True):
        run.measuring = False
        run.snapshot = system.snapshot()
    return {"teams": runs, "systems": systems, "collisions": collisions[0], "robots": robots, "seconds": seconds}


def _count_sources(system: SimSystem, robot_id: int, index: int, marks: dict[float, int], run: TeamRun) -> None:
    """Wrap the robot's command handler so each executed command is counted by its mark."""
    link = system.robots[robot_id].link
    obey = link.on_command

    def on_command(cmd: Command) -> None:
        source = marks.get(cmd.vx_m_s)
        if source == index:
            run.own += 1
            run.own_measured += run.measuring
        elif source is None:
            run.unmarked += 1
        else:
            run.foreign += 1
            run.foreign_by_robot[robot_id] = run.foreign_by_robot.get(robot_id, 0) + 1
        obey(cmd)

    link.on_command = on_command


class _BoardWatch:
    """The board's listener, passed through, counting the measured window's cycles, replies and
    losses, and noting replies whose feedback echoes (vx_m_s, see
    sim.board.SimRobotRadio.fill_feedback) a command another team sent."""

    def __init__(self, inner: Any, index: int, marks: dict[float, int], run: TeamRun) -> None:
        self.inner = inner
        self.index = index
        self.marks = marks
        self.run = run

    def on_sent(self, robot_id: int, seq: int, t: int) -> None:
        self.inner.on_sent(robot_id, seq, t)

    def on_reply(self, robot_id: int, seq: int, latency_us: int, fb: Any) -> None:
        if self.marks.get(fb.vx_m_s, self.index) != self.index:
            self.run.foreign_replies += 1
        self.run.received += self.run.measuring
        self.inner.on_reply(robot_id, seq, latency_us, fb)

    def on_lost(self, robot_id: int, seq: int, cause: str) -> None:
        self.run.lost += self.run.measuring
        self.inner.on_lost(robot_id, seq, cause)

    def on_cycle(self, t: int, polled: int) -> None:
        self.run.cycles += self.run.measuring
        self.inner.on_cycle(t, polled)


def _count_replies(system: SimSystem, index: int, marks: dict[float, int], run: TeamRun) -> None:
    system.scheduler.listener = _BoardWatch(system.scheduler.listener, index, marks, run)


def summarise(results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per team over runs, in the measured windows: mean cycle rate, mean / min / max loss, the
    commands each robot executed from its own base per second (the update rate that reaches the
    robots, for every scheme), mean collisions per run; over the whole runs: commands and
    replies taken from another team."""
    rows = []
    for i, run in enumerate(results[0]["teams"]):
        runs = [result["teams"][i] for result in results]
        losses = [r.loss_pct() for r in runs if r.loss_pct() is not None]
        rows.append({
            "team_key": run.team_key,
            "runs": len(runs),
            "cycle_hz": sum(r.cycles for r in runs) / sum(res["seconds"] for res in results),
            "loss_pct": statistics.fmean(losses) if losses else None,
            "loss_min_pct": min(losses) if losses else None,
            "loss_max_pct": max(losses) if losses else None,
            "own": sum(r.own for r in runs),
            "obeyed_hz": sum(r.own_measured for r in runs) / sum(res["robots"] * res["seconds"] for res in results),
            "foreign": sum(r.foreign for r in runs),
            "foreign_replies": sum(r.foreign_replies for r in runs),
            "collisions": statistics.fmean(result["collisions"] for result in results),
        })
    return rows


def _pct(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.1f}"


def render(label: str, rows: list[dict[str, Any]]) -> str:
    return "\n".join(
        f"| {label} | 0x{r['team_key']:02x} | {r['runs']} | {r['cycle_hz']:.1f} | {_pct(r['loss_pct'])} | "
        f"{_pct(r['loss_min_pct'])}..{_pct(r['loss_max_pct'])} | {r['obeyed_hz']:.1f} | {r['foreign']} | "
        f"{r['foreign_replies']} | {r['collisions']:.0f} |"
        for r in rows)


def key_list(text: str) -> list[int]:
    keys = [team_key_arg(part) for part in text.split(",")]
    if len(keys) < 2:
        raise argparse.ArgumentTypeError("--keys needs two or more team keys, comma-separated")
    return keys


def run_count(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"--runs must be 1 or more, got {value}")
    return value


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(prog="python -m sim.two_teams", description="teams on one channel")
    parser.add_argument("--scheme", choices=SCHEMES, default="one-by-one")
    parser.add_argument("--robots", type=robot_count, default=6, help="per team")
    parser.add_argument("--seconds", type=positive_float, default=0.5, help="simulated seconds per run")
    parser.add_argument("--runs", type=run_count, default=10, help="runs (seeds 0..N-1) together")
    parser.add_argument("--keys", type=key_list, default=list(DEFAULT_KEYS))
    try:
        args = parser.parse_args(argv)
    except UsageError as exc:
        print(f"two_teams: {exc}", file=sys.stderr)
        return 2
    print(f"{args.scheme}, {args.robots} robots per team, {args.seconds} s simulated per run, one channel")
    print("| run | team key | runs | cycle Hz | loss % (mean) | loss % (min..max) | own commands per robot, Hz | "
          "foreign commands | foreign replies | collisions per run |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for key in args.keys:
        alone = [share_channel(args.scheme, args.robots, [key], args.seconds)]
        print(render("alone", summarise(alone)))
    together = [share_channel(args.scheme, args.robots, args.keys, args.seconds, seed=seed)
                for seed in range(args.runs)]
    print(render("together", summarise(together)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
