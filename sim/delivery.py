"""The delivery of AI frames: for each 60 Hz AI frame and each robot, the time from the frame's
commands entering the board's command table to the robot's firmware applying that frame's
command or a newer one (docs/basestation.md, "Delivery of AI frames").

Both ends are observed from outside production code. The frames enter the table through the
board's real serial end (`basestation.board.pc_link.BoardLink`, fed the COMMANDS messages the PC
would send); the meter sits between the scheduler and its statistics as the scheduler's listener
and notes, at each `on_sent(robot, seq)`, which frame was the newest in the table when that
command was stamped (the stamp and `on_sent` happen in one callback); each simulated robot
tells the meter the seq of every command its firmware applies (`SimRobotRadio.observers`). A
seq is 8 bits and wraps, but a command is applied within a millisecond or so of its stamp, long
before its seq comes round again, so the newest (robot, seq) stamp names the frame.

Channel agility (docs/basestation.md, "Channel agility") is watched here too: the meter hears
the scheduler's `on_channel` (each move, its time and the new epoch) and notes the board's epoch
at each stamp, so it counts the stale commands the robots apply: one whose frame is older than a
frame that robot already applied, or one stamped in an earlier channel epoch than the board's at
the moment it is applied. Production never asserts on them; the table reports them.

A frame counts as delivered to a robot the first time the robot applies that frame's command or
a newer frame's (newest command wins: a newer command delivers the older frame, at that time);
"superseded" counts frames whose own command was never applied; "never delivered" counts frames
no command of which, or of a newer frame, was applied before the run ended.

It does not pace to the wall clock, change any scheduler, or judge the figures.
"""

from __future__ import annotations

import bisect
import random
from collections.abc import Iterable
from typing import Any

from basestation.board.pc_link import BoardLink
from basestation.profiles import CHANNEL_BASE_MHZ
from protocol.addresses import DEFAULT_CHANNEL
from protocol.link import Framer
from protocol.messages import Command
from protocol.portable import COMMAND_LEN, encode_command_into
from sim.board import SimSystem
from sim_radio.interference import parse_interferers
from sim_radio.loss import GilbertElliottInTime, parse_loss_spec

AI_FRAME_HZ = 60
WITHIN_US = (5_000, 10_000)  # the table's columns: delivered within 5 ms and within 10 ms
TAIL_S = 0.25  # the run goes on this long after the last measured frame (frames keep coming)
BIN_S = 0.1  # the timeline's bins (by the frame's entry time)
MAX_SECONDS = 1000.0  # the robots' ticks_us wrap at 2**30 us (1073 s): a run stays inside one period
SEQ_COUNT = 256


class _CommandPort:
    """What BoardLink reads and writes: the COMMANDS bytes handed to it; its SET_ACKs counted."""

    def __init__(self) -> None:
        self.pending = b""
        self.acks = 0

    def read(self) -> bytes | None:
        data, self.pending = self.pending, b""
        return data or None

    def write(self, buf: Any) -> None:
        self.acks += 1


class DeliveryMeter:
    """The scheduler's listener (forwarding every call to `forward`, the statistics) and every
    robot's observer; `enter(frame, t_us)` before a frame's commands go into the table."""

    def __init__(self, robot_ids: Iterable[int], forward: Any = None) -> None:
        self.robot_ids = list(robot_ids)
        self.forward = forward
        self.entered_us: list[int] = []
        self.newest = -1  # the newest frame in the table (-1: the table's initial commands)
        self.stamped = {r: [-1] * SEQ_COUNT for r in self.robot_ids}  # seq -> frame stamped
        self.applied_upto = {r: -1 for r in self.robot_ids}
        self.delay_us: dict[int, list[int | None]] = {r: [] for r in self.robot_ids}
        self.own_applied: dict[int, list[bool]] = {r: [] for r in self.robot_ids}
        self.epoch = 0  # the board's channel epoch (agility: one more at each move)
        self.stamped_epoch = {r: [0] * SEQ_COUNT for r in self.robot_ids}
        self.moves: list[tuple[int, int, int]] = []  # (t_us, channel, epoch) of each move
        self.stale_older = 0  # applied commands of a frame older than one already applied
        self.stale_epoch = 0  # applied commands stamped in an earlier channel epoch

    # -- the PC's side
    def enter(self, frame: int, t_us: int) -> None:
        if frame != len(self.entered_us):
            raise ValueError(f"frames enter in order: expected {len(self.entered_us)}, got {frame}")
        self.entered_us.append(t_us)
        self.newest = frame
        for robot_id in self.robot_ids:
            self.delay_us[robot_id].append(None)
            self.own_applied[robot_id].append(False)

    # -- the scheduler's listener
    def on_sent(self, robot_id: int, seq: int, t: int) -> None:
        self.stamped[robot_id][seq] = self.newest
        self.stamped_epoch[robot_id][seq] = self.epoch
        self.forward.on_sent(robot_id, seq, t)

    def on_reply(self, robot_id: int, seq: int, latency_us: int, fb: Any) -> None:
        self.forward.on_reply(robot_id, seq, latency_us, fb)

    def on_lost(self, robot_id: int, seq: int, cause: str) -> None:
        self.forward.on_lost(robot_id, seq, cause)

    def on_cycle(self, t: int, polled: int) -> None:
        self.forward.on_cycle(t, polled)

    def on_channel(self, t: int, channel: int, epoch: int) -> None:
        self.moves.append((t, channel, epoch))
        self.epoch = epoch
        self.forward.on_channel(t, channel, epoch)

    # -- the robots
    def applied(self, robot_id: int, seq: int, t_us: int) -> None:
        frame = self.stamped[robot_id][seq]
        if frame < 0:
            return
        if self.stamped_epoch[robot_id][seq] != self.epoch:
            self.stale_epoch += 1
        self.own_applied[robot_id][frame] = True
        upto = self.applied_upto[robot_id]
        if frame < upto:
            self.stale_older += 1
        if frame <= upto:
            return
        delays = self.delay_us[robot_id]
        entered = self.entered_us
        for k in range(upto + 1, frame + 1):
            delays[k] = t_us - entered[k]
        self.applied_upto[robot_id] = frame

    # -- the figures
    def summary(self, frames: int) -> dict[str, Any]:
        """The table's figures over frames 0..frames-1 and every robot."""
        delays = [d for r in self.robot_ids for d in self.delay_us[r][:frames] if d is not None]
        total = frames * len(self.robot_ids)
        superseded = sum(
            1 for r in self.robot_ids for k in range(frames)
            if self.delay_us[r][k] is not None and not self.own_applied[r][k]
        )
        out: dict[str, Any] = {"robot_frames": total, "never_delivered": total - len(delays),
                               "superseded": superseded}
        for limit in WITHIN_US:
            within = sum(1 for d in delays if d <= limit)
            out[f"within_{limit // 1000}ms_pct"] = 100.0 * within / total if total else None
        out["worst_ms"] = max(delays) / 1000.0 if delays else None
        out["stale_applied"] = self.stale_older + self.stale_epoch
        ordered = sorted(delays)
        out["p99_ms"] = ordered[min(len(ordered) - 1, int(0.99 * len(ordered)))] / 1000.0 if ordered else None
        return out

    def timeline(self, frames: int, start_us: int, bin_s: float = BIN_S) -> list[dict[str, float]]:
        """Per bin of frame entry time (seconds from `start_us`): % of robot-frames within 5 ms."""
        bins: dict[int, list[int]] = {}
        for k in range(frames):
            index = int((self.entered_us[k] - start_us) / 1e6 / bin_s)
            counts = bins.setdefault(index, [0, 0])
            for r in self.robot_ids:
                d = self.delay_us[r][k]
                counts[0] += 1
                counts[1] += d is not None and d <= WITHIN_US[0]
        return [{"t_s": index * bin_s, "within_5ms_pct": 100.0 * ok / n} for index, (n, ok) in sorted(bins.items())]


class AiFrames:
    """Sends frame after frame at `hz` into `system`'s table through a BoardLink, as COMMANDS
    messages (every robot's command in each), telling `meter` first."""

    def __init__(self, system: SimSystem, meter: DeliveryMeter, hz: float = AI_FRAME_HZ) -> None:
        self.system = system
        self.meter = meter
        self.period_us = 1e6 / hz
        self.port = _CommandPort()
        self.link = BoardLink(self.port, system.table)
        self.framer = Framer()
        self.buffers = [bytearray(COMMAND_LEN) for _ in system.table.robot_ids]
        self.command = Command()
        self.start_us = 0
        self.sent = 0

    def start(self) -> None:
        self.start_us = self.system.sim.now_us
        self.system.sim.schedule_at(self.start_us, self._send)

    def _send(self) -> None:
        frame = self.sent
        command = self.command
        for buf, robot_id in zip(self.buffers, self.system.table.robot_ids, strict=True):
            command.robot_id = robot_id
            command.vx_m_s = ((frame + robot_id) % 2000 - 1000) / 1000.0  # changes every frame
            encode_command_into(buf, command)
        self.port.pending = bytes(self.framer.commands(frame, self.buffers))
        self.meter.enter(frame, self.system.sim.now_us)
        self.link.poll()
        self.sent += 1
        self.system.sim.schedule_at(self.start_us + round(self.sent * self.period_us), self._send)


def parse_condition(text: str) -> tuple[str, list[Any]]:
    """A row's channel: a loss spec (sim_radio.loss), optionally "+" interferer specs joined by
    ";" (sim_radio.interference), e.g. "none+wifi:mhz=2500,duty=0.5,on=20"; ValueError if bad."""
    loss, plus, interferers = text.partition("+")
    parse_loss_spec(loss)
    found = parse_interferers(interferers) if plus else []
    if plus and not found:
        raise ValueError(f"no interferer after '+' in {text!r}")
    return loss, found


def run_delivery(
    scheme: str, robots: int, loss: str = "none", seconds: float = 60.0, seed: int = 0,
    profile: str = "nrf24-2mbps", setup: Any = None, bin_s: float = BIN_S, **config: Any,
) -> dict[str, Any]:
    """One row: `seconds` of 60 Hz AI frames into a simulated board running `scheme` for `robots`
    robots under `loss` (a condition: parse_condition), plus TAIL_S more; the delivery figures, the board's accounting and the
    timeline. `setup(system, start_us)`, if given, is called before the run (to add interferers);
    `config` overrides scheduler settings (SchedulerConfig, e.g. retry_unacked=False)."""
    if not 0 < seconds <= MAX_SECONDS:
        raise ValueError(f"a delivery run lasts at most {MAX_SECONDS:g} simulated s, got {seconds:g}")
    robot_ids = list(range(robots))
    meter = DeliveryMeter(robot_ids)
    channel_loss, interferers = parse_condition(loss)
    system = SimSystem(scheme, robot_ids, profile, channel_loss, seed, listener=meter, **config)
    for interferer in interferers:
        system.sim.add_interferer(interferer)
    meter.forward = system.stats
    for robot in system.robots.values():
        robot.observers.append(meter.applied)
    system.start()
    frames = AiFrames(system, meter)
    frames.start()
    if setup is not None:
        setup(system, frames.start_us)
    measured = round(seconds * AI_FRAME_HZ)
    system.sim.run_until(frames.start_us + round((seconds + TAIL_S) * 1e6))
    snap = system.snapshot()
    pending = sum(r["pending"] for r in snap["robots"])
    agility = system.scheduler.agility is not None
    row = {"scheme": scheme, "robots": robots, "loss": loss, "seconds": seconds, "frames": measured,
           "agility": agility}
    row.update(meter.summary(measured))
    links = [robot.link.stats for robot in system.robots.values()]
    row.update({
        "moves": [{"at_s": (t - frames.start_us) / 1e6, "channel": channel} for t, channel, _ in meter.moves],
        "stale_refused": sum(s.stale for s in links),  # the robots' own guard
        "searches": sum(s.searches for s in links),
    })
    row.update({
        "cycle_hz": snap["cycle_hz"], "sent": snap["sent"], "received": snap["received"],
        "lost": snap["lost"], "pending": pending,
        "exact": snap["sent"] == snap["received"] + snap["lost"] + pending,
        "timeline": meter.timeline(measured, frames.start_us, bin_s), "bin_s": bin_s,
    })
    return row


DEFAULT_SCHEMES = ("one-by-one", "fast", "slotted")
DEFAULT_ROBOTS = (11, 16)


def wifi_row(on_s: float) -> str:
    """A Wi-Fi station at 50 % duty over our channel (DEFAULT_CHANNEL, 2500 MHz) from `on_s`."""
    return f"none+wifi:mhz={CHANNEL_BASE_MHZ + DEFAULT_CHANNEL},duty=0.5,on={on_s:g}"


OTHER_BASE_ROW = f"none+base:ch={DEFAULT_CHANNEL}"  # another team's base on our channel
# clean; Bernoulli 10 %; Gilbert-Elliott in time, 10 % mean, 2 ms bad periods; Wi-Fi from 20 s;
# another team's base
DEFAULT_CONDITIONS = ("none", "bern:0.1", "ge-t:0.10,2", wifi_row(20.0), OTHER_BASE_ROW)


AGILITY_MODES = {"on": (True,), "off": (False,), "both": (True, False)}


def delivery_rows(
    schemes: Iterable[str] = DEFAULT_SCHEMES, robots: Iterable[int] = DEFAULT_ROBOTS,
    conditions: Iterable[str] = DEFAULT_CONDITIONS, seconds: float = 60.0, seed: int = 0,
    profile: str = "nrf24-2mbps", agility: Iterable[bool] = (True,), bin_s: float = BIN_S,
) -> list[dict[str, Any]]:
    """The delivery table: one run per (condition, scheme, robot count, agility on or off)."""
    return [
        run_delivery(scheme, n, condition, seconds, seed, profile, bin_s=bin_s, agility=on)
        for condition in conditions for scheme in schemes for n in robots for on in agility
    ]


def delivery_markdown(rows: list[dict[str, Any]]) -> str:
    lines = [
        "| condition | scheme | robots | agility | within 5 ms % | within 10 ms % | worst ms | never delivered "
        "| superseded | stale applied | moves (first at s) | cycle Hz | sent = received + lost + pending |",
        "|---|---|---:|---|---:|---:|---:|---:|---:|---:|---|---:|---|",
    ]
    for r in rows:
        worst = "-" if r["worst_ms"] is None else f"{r['worst_ms']:.1f}"
        moves = f"{len(r['moves'])}" + (f" ({r['moves'][0]['at_s']:.3f})" if r["moves"] else "")
        lines.append(
            f"| {r['loss']} | {r['scheme']} | {r['robots']} | {'on' if r['agility'] else 'off'} | "
            f"{r['within_5ms_pct']:.2f} | {r['within_10ms_pct']:.2f} | {worst} | {r['never_delivered']} | "
            f"{r['superseded']} | {r['stale_applied']} | {moves} | "
            f"{r['cycle_hz']:.1f} | {r['sent']} = {r['received']} + {r['lost']} + {r['pending']}"
            f"{'' if r['exact'] else ' (NOT EXACT)'} |"
        )
    return "\n".join(lines)


def recovery(row: dict[str, Any], on_s: float, level_pct: float = 99.0) -> dict[str, float | None]:
    """After an interferer switched on at `on_s` (s from the first frame): when the first move
    came, and from when on every bin of the row's timeline is at `level_pct` within 5 ms or
    better (both in s after `on_s`; None when never)."""
    moves = [m["at_s"] - on_s for m in row["moves"] if m["at_s"] >= on_s]
    back = None
    for point in row["timeline"]:
        if point["t_s"] + 1e-9 < on_s:
            continue
        if point["within_5ms_pct"] < level_pct:
            back = None
        elif back is None:
            back = point["t_s"] - on_s
    return {"first_move_s": moves[0] if moves else None, "back_s": back}


def delivery_plot(rows: list[dict[str, Any]], path: Any, window_s: tuple[float, float] | None = None) -> None:
    """Delivery within 5 ms against time, one panel per condition, one line per scheme, count
    and agility; `window_s` (start, end) limits the time axis (a close look at a move)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    conditions = list(dict.fromkeys(r["loss"] for r in rows))
    fig, axes = plt.subplots(len(conditions), 1, figsize=(7.5, 2.6 * len(conditions)), squeeze=False,
                             sharex=True)
    for ax, condition in zip(axes[:, 0], conditions, strict=True):
        for r in rows:
            if r["loss"] == condition:
                points = [p for p in r["timeline"]
                          if window_s is None or window_s[0] <= p["t_s"] <= window_s[1]]
                ax.plot([p["t_s"] for p in points], [p["within_5ms_pct"] for p in points], linewidth=0.9,
                        marker="." if window_s else None,
                        label=f"{r['scheme']} {r['robots']}{'' if r['agility'] else ' (no agility)'}")
                for move in r["moves"]:
                    if window_s is not None and window_s[0] <= move["at_s"] <= window_s[1]:
                        ax.axvline(move["at_s"], color=ax.lines[-1].get_color(), linestyle=":", linewidth=0.8)
        ax.set_title(f"{condition}", fontsize=9)
        ax.set_ylabel("within 5 ms (%)")
        ax.set_ylim(0, 101)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, ncol=3, loc="lower left")
    bin_s = rows[0]["bin_s"] if rows else BIN_S
    axes[-1, 0].set_xlabel(f"frame entry time (s), {bin_s:g} s bins" + (", dotted: a move" if window_s else ""))
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def ideal_delivery(spec: str, need_us: float, frames: int = 100_000, seed: int = 0) -> dict[str, float]:
    """The bound any scheme sits under on a time-based Gilbert-Elliott channel (`ge-t` with no
    loss in the good state and all lost in the bad): a scheduler that knew the channel's state
    would deliver a frame entering at a random instant `need_us` after the first moment from
    which the channel stays good for `need_us` (the air time its commands need). Periods are
    drawn as sim_radio.loss draws them (exponential, means good_us and bad_us)."""
    model = parse_loss_spec(spec)
    if not isinstance(model, GilbertElliottInTime) or (model.loss_good, model.loss_bad) != (0.0, 1.0):
        raise ValueError(f"ideal_delivery needs a ge-t channel with loss 0 when good and 1 when bad, got {spec!r}")
    rng = random.Random(seed)
    starts: list[float] = []
    ends: list[float] = []
    bads: list[bool] = []
    t, bad = 0.0, rng.random() < model.bad_fraction
    horizon = frames * 1_000.0 + 100 * (model.good_us + model.bad_us)
    while t < horizon:
        length = rng.expovariate(1.0 / (model.bad_us if bad else model.good_us))
        starts.append(t)
        ends.append(t + length)
        bads.append(bad)
        t += length
        bad = not bad
    delays = []
    for _ in range(frames):
        entry = rng.uniform(0.0, frames * 1_000.0)
        i = bisect.bisect_right(starts, entry) - 1
        begin = entry
        while bads[i] or ends[i] - max(begin, starts[i]) < need_us:
            begin = ends[i]
            i += 1
        delays.append(max(begin, starts[i]) - entry + need_us)
    return {f"within_{limit // 1000}ms_pct": 100.0 * sum(d <= limit for d in delays) / frames for limit in WITHIN_US}
