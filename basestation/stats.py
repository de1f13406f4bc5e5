"""Lost-packet statistics per robot and overall, as plain data, and pure renderings of them.

`LinkStats` is a scheduler listener (on_sent / on_reply / on_lost / on_cycle, and on_reset from
the PC's link); it keeps exact counters (every command sent is, once its slot has ended, either
received or lost with one cause, never both and never twice), reassembles each robot's local log
from the feedback's telemetry bytes, and keeps a sliding window of recent outcomes. Its time is
the PC's, from an injected clock (see LinkStats), and it notes when the board was lost (no event
for `outage_s`) and when it reset. `snapshot()` returns plain dicts; `render_markdown` and
`render_rich` only read a snapshot. Nothing here talks to a radio.
"""

from __future__ import annotations

import math
import sys
import time
from bisect import bisect_right
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from itertools import accumulate
from typing import Any

from protocol.messages import Feedback
from protocol.telemetry import LogAssembler, LogRecord

# The board's causes (protocol.link.CAUSES), and "outage": a command whose outcome never came,
# because the board reset or the link was gone while its slot ended (settled so pending stays 0 or 1).
LOSS_CAUSES = ("timeout", "crc", "gap", "outage")
OUTAGE_S = 0.5  # no event from the board for this long: the board is lost (it cycles at >= 30 Hz)


def _interpolated(n: int, q: float, value_at: Callable[[int], float]) -> float | None:
    """The q-quantile (0..1) of n sorted values read through value_at(i), linear interpolation."""
    if n == 0:
        return None
    pos = q * (n - 1)
    lo = math.floor(pos)
    hi = min(lo + 1, n - 1)
    low = value_at(lo)
    return low + (value_at(hi) - low) * (pos - lo)


def percentile(sorted_values: list[int] | list[float], q: float) -> float | None:
    """The q-quantile (0..1) of a sorted list by linear interpolation, or None for no values."""
    return _interpolated(len(sorted_values), q, sorted_values.__getitem__)


def counted_percentile(counts: dict[int, int], q: float) -> float | None:
    """The same quantile of a multiset kept as value -> count (the same result as percentile()
    over the expanded sorted list, without keeping or sorting every sample)."""
    values = sorted(counts)
    ends = list(accumulate(counts[v] for v in values))  # ends[j]: samples up to and with values[j]
    return _interpolated(ends[-1] if ends else 0, q, lambda i: values[bisect_right(ends, i)])


@dataclass
class RobotCounters:
    """One robot's totals. `pending` is a command whose slot has not ended yet."""

    robot_id: int
    sent: int = 0
    received: int = 0
    lost: dict[str, int] = field(default_factory=lambda: dict.fromkeys(LOSS_CAUSES, 0))
    pending: int = 0
    burst: int = 0
    burst_max: int = 0
    latency_counts_us: dict[int, int] = field(default_factory=dict)  # latency -> replies
    latency_sum_us: int = 0
    last_feedback: Feedback | None = None
    log: LogAssembler = field(default_factory=LogAssembler)
    last_log: LogRecord | None = None
    recent: deque[tuple[int, bool]] = field(default_factory=deque)  # (outcome us, received)


class BoardPresence:
    """When the board was there, in the PC's seconds from the first event: each event is
    `seen(now_s)`; a gap of more than `outage_s` between two events, or from the last event to
    `now_s`, is an outage (from the last event before it); `resets` lists when the board reset."""

    def __init__(self, outage_s: float) -> None:
        self.outage_s = outage_s
        self.last_seen_s: float | None = None
        self.outages: list[tuple[float, float]] = []  # (lost at, for) of the outages that ended
        self.resets: list[float] = []

    def seen(self, now_s: float) -> bool:
        """Note an event; True when it ends an outage."""
        back = self.last_seen_s is not None and now_s - self.last_seen_s > self.outage_s
        if back:
            self.outages.append((self.last_seen_s, now_s - self.last_seen_s))
        self.last_seen_s = now_s
        return back

    def lost_since(self, now_s: float) -> float | None:
        """Since when the board is lost at `now_s` (None: it is there)."""
        if self.last_seen_s is None or now_s - self.last_seen_s <= self.outage_s:
            return None
        return self.last_seen_s

    def absent_s(self, now_s: float) -> float:
        """Total time lost up to `now_s`, the current outage included."""
        lost_since = self.lost_since(now_s)
        ongoing = 0.0 if lost_since is None else now_s - lost_since
        return sum(duration for _, duration in self.outages) + ongoing

    def snapshot(self, now_s: float) -> dict[str, Any]:
        return {
            "lost_since_s": self.lost_since(now_s),
            "outages": [{"at_s": at, "for_s": duration} for at, duration in self.outages],
            "resets_at_s": list(self.resets),
            "absent_s": self.absent_s(now_s),
        }


class LinkStats:
    """Scheduler listener that accounts for every exchange.

    Time is the PC's: `clock()` (seconds, monotonic; default `time.monotonic`, the simulator's
    clock in simulation) read as each event is handled, counted from the first event. The
    board's own ticks (the `t` of on_sent and on_cycle) are not used for time: a board that
    resets starts them again, and a hostile frame can say anything. `elapsed_s` is the time from
    the first event to now (to `finish()` once called); the rates are over the time the board
    was there (`elapsed_s` without its outages).

    The board is lost when no event came for `outage_s`; an event after that ends the outage.
    `on_reset()` (the link saw the board's clock or counters go back) and the end of an outage
    settle every pending command as lost with cause "outage": the board has forgotten it, or
    its outcome was on a link that was gone, so pending stays 0 or 1 per robot.

    Window rates: over the last `window_s` before now (all of `elapsed_s` while that is
    shorter). A cycle counts in the window when it ended inside it, an outcome when it came
    inside it, so a steady rate reads the same in the window as over the whole run, and a lost
    board's window rates fall to 0.

    Channel agility: `on_channel(t, channel, epoch)` (the board moved the team) changes the
    current channel; the outcomes are also counted per channel they came on (`channel` is the
    one the board starts on, None when unknown), so the loss before and after each move shows.
    """

    def __init__(self, robot_ids: list[int], window_s: float = 1.0, track_feedback: bool = True,
                 clock: Callable[[], float] = time.monotonic, outage_s: float = OUTAGE_S,
                 channel: int | None = None) -> None:
        if not window_s > 0:
            raise ValueError(f"window_s must be positive, got {window_s!r}")
        if not outage_s > 0:
            raise ValueError(f"outage_s must be positive, got {outage_s!r}")
        self.robots = {rid: RobotCounters(rid) for rid in robot_ids}
        self.window_s = window_s
        self._window_us = round(window_s * 1e6)
        self.track_feedback = track_feedback
        self.clock = clock
        self.board = BoardPresence(outage_s)
        self.cycles = 0
        self.unmatched = 0
        self.cycle_times_us: deque[tuple[int, int]] = deque()  # (cycle end us, robots polled)
        self.channel = channel
        self.epoch = 0
        self.moves: list[tuple[float, int]] = []  # (PC time s from the first event, new channel)
        self.per_channel: dict[int | None, list[int]] = {}  # channel -> [received, lost]
        self._first_s: float | None = None
        self._finished_s: float | None = None

    # ----- time -----
    @property
    def elapsed_s(self) -> float:
        """PC time from the first event to now (or to `finish()`)."""
        return 0.0 if self._first_s is None else self._now_s() - self._first_s

    def finish(self) -> None:
        """End the run now: later snapshots are taken as of this moment."""
        if self._finished_s is None:
            self._finished_s = self.clock()

    def _now_s(self) -> float:
        return self.clock() if self._finished_s is None else self._finished_s

    def _event(self) -> int:
        """Note an event now; its time in us from the first event."""
        now = self.clock()
        if self._first_s is None:
            self._first_s = now
        if self.board.seen(now - self._first_s):
            self._settle_pending()
        return round((now - self._first_s) * 1e6)

    def _elapsed_us(self) -> int:
        return round(self.elapsed_s * 1e6)

    def _window_start_us(self) -> int:
        return max(0, self._elapsed_us() - self._window_us)

    def _outcome(self, robot: RobotCounters, received: bool, stamp_us: int) -> bool:
        """False (and counted in `unmatched`) for an outcome with no command outstanding: only
        possible when events were lost on the way (a serial uplink that dropped bytes)."""
        if robot.pending <= 0:
            self.unmatched += 1
            return False
        robot.pending -= 1
        counts = self.per_channel.setdefault(self.channel, [0, 0])
        counts[0 if received else 1] += 1
        robot.recent.append((stamp_us, received))
        _drop_before(robot.recent, stamp_us - self._window_us)
        return True

    def _settle_pending(self) -> None:
        for robot in self.robots.values():
            robot.lost["outage"] += robot.pending
            robot.pending = 0

    def on_reset(self) -> None:
        """The board reset (its clock or counters went back): what it had pending is gone."""
        stamp_s = self._event() / 1e6
        self.board.resets.append(stamp_s)
        self._settle_pending()

    # ----- the listener interface -----
    def on_sent(self, robot_id: int, seq: int, t: int) -> None:
        self._event()
        robot = self.robots.get(robot_id)
        if robot is None:
            self.unmatched += 1
            return
        robot.sent += 1
        robot.pending += 1

    def on_reply(self, robot_id: int, seq: int, latency_us: int, feedback: Feedback) -> None:
        stamp_us = self._event()
        robot = self.robots.get(robot_id)
        if robot is None or not self._outcome(robot, True, stamp_us):
            return
        robot.received += 1
        robot.burst = 0
        robot.latency_counts_us[latency_us] = robot.latency_counts_us.get(latency_us, 0) + 1
        robot.latency_sum_us += latency_us
        if self.track_feedback:
            robot.last_feedback = Feedback().copy_from(feedback)
            record = robot.log.feed(feedback.telemetry_index, feedback.telemetry_byte)
            if record is not None:
                robot.last_log = record

    def on_lost(self, robot_id: int, seq: int, cause: str) -> None:
        stamp_us = self._event()
        robot = self.robots.get(robot_id)
        if robot is None or cause not in robot.lost or not self._outcome(robot, False, stamp_us):
            return
        robot.lost[cause] += 1
        robot.burst += 1
        robot.burst_max = max(robot.burst_max, robot.burst)

    def on_cycle(self, t: int, polled: int) -> None:
        stamp_us = self._event()
        self.cycles += 1
        self.cycle_times_us.append((stamp_us, polled))
        _drop_until(self.cycle_times_us, stamp_us - self._window_us)

    def on_channel(self, t: int, channel: int, epoch: int) -> None:
        """The board moved the team to `channel`, starting channel epoch `epoch`."""
        stamp_s = self._event() / 1e6
        self.channel = channel
        self.epoch = epoch
        self.moves.append((stamp_s, channel))

    # ----- reading -----
    def snapshot(self, broadcast: bool = False) -> dict[str, Any]:
        """Everything as plain data, as of now. With `broadcast`, the board has no replies: loss
        is unknown. Rates are over `present_s`, the time the board was there."""
        elapsed_s = self.elapsed_s
        board = self.board.snapshot(elapsed_s)
        present_s = max(elapsed_s - board["absent_s"], 0.0)
        elapsed = max(present_s, 1e-9)
        window = max(min(self.window_s, elapsed_s), 1e-9)
        start_us = self._window_start_us()
        _drop_until(self.cycle_times_us, start_us)
        rows = []
        for robot in self.robots.values():
            lost = sum(robot.lost.values())
            settled = robot.received + lost
            counts = robot.latency_counts_us
            _drop_before(robot.recent, start_us)
            recent_ok = sum(1 for _, ok in robot.recent if ok)
            fb = robot.last_feedback
            rows.append({
                "robot": robot.robot_id,
                "sent": robot.sent,
                "received": None if broadcast else robot.received,
                "lost": None if broadcast else lost,
                "lost_by_cause": None if broadcast else dict(robot.lost),
                "pending": robot.pending,
                "loss_pct": None if broadcast or not settled else 100.0 * lost / settled,
                "window_loss_pct": None if broadcast or not robot.recent
                else 100.0 * (len(robot.recent) - recent_ok) / len(robot.recent),
                "burst_max": None if broadcast else robot.burst_max,
                "latency_us": {
                    "mean": robot.latency_sum_us / robot.received if robot.received else None,
                    "p50": counted_percentile(counts, 0.50),
                    "p95": counted_percentile(counts, 0.95),
                    "p99": counted_percentile(counts, 0.99),
                },
                "rate_hz": (robot.sent if broadcast else robot.received) / elapsed,
                "window_rate_hz": None if broadcast else recent_ok / window,
                "battery_v": fb.battery_v if fb else None,
                "fault": _fault(fb),
                "log": {
                    "records": robot.log.records,
                    "lost": robot.log.lost,
                    "bad": robot.log.bad_crc + robot.log.broken,
                    "last": repr(robot.last_log) if robot.last_log else None,
                },
            })
        sent = sum(r.sent for r in self.robots.values())
        received = sum(r.received for r in self.robots.values())
        lost = sum(sum(r.lost.values()) for r in self.robots.values())
        return {
            "elapsed_s": elapsed_s,
            "present_s": present_s,
            "board": board,
            "cycles": self.cycles,
            "cycle_hz": self.cycles / elapsed,
            "window_cycle_hz": len(self.cycle_times_us) / window,
            "sent": sent,
            "received": None if broadcast else received,
            "lost": None if broadcast else lost,
            "loss_pct": None if broadcast or not (received + lost) else 100.0 * lost / (received + lost),
            "unmatched_events": self.unmatched,
            "channel": self._channel_snapshot(broadcast),
            "robots": rows,
        }

    def _channel_snapshot(self, broadcast: bool) -> dict[str, Any]:
        per_channel = []
        for channel, (received, lost) in self.per_channel.items():
            settled = received + lost
            per_channel.append({
                "channel": channel, "received": received, "lost": lost,
                "loss_pct": None if broadcast or not settled else 100.0 * lost / settled,
            })
        return {
            "current": self.channel, "epoch": self.epoch, "moves": len(self.moves),
            "last_move_s": self.moves[-1][0] if self.moves else None,
            "moves_at_s": [{"at_s": at, "channel": channel} for at, channel in self.moves],
            "per_channel": per_channel,
        }


def _drop_before(stamped: deque[tuple[int, Any]], start_us: int) -> None:
    """Forget entries stamped before start_us (outcomes, stamped at their slot's start)."""
    while stamped and stamped[0][0] < start_us:
        stamped.popleft()


def _drop_until(stamped: deque[tuple[int, Any]], start_us: int) -> None:
    """Forget entries stamped at or before start_us (cycles, stamped at their end)."""
    while stamped and stamped[0][0] <= start_us:
        stamped.popleft()


def _fault(fb: Feedback | None) -> str:
    if fb is None:
        return "-"
    names = [name for name, on in (
        ("wheel", fb.wheel_fault), ("dribbler", fb.dribbler_fault),
        ("battery", fb.low_battery), ("kicker", fb.kicker_fault),
    ) if on]
    return ",".join(names) if names else "ok"


def _fmt(value: float | None, spec: str) -> str:
    return "n/a" if value is None else format(value, spec)


TABLE_COLUMNS = ("robot", "loss %", "loss % (1 s)", "Hz", "p95 latency us", "burst", "battery V", "fault")


def table_rows(snapshot: dict[str, Any]) -> list[list[str]]:
    """The live table's cells, one list per robot (shared by every rendering)."""
    return [[
        str(r["robot"]),
        _fmt(r["loss_pct"], ".1f"),
        _fmt(r["window_loss_pct"], ".1f"),
        _fmt(r["window_rate_hz"] if r["window_rate_hz"] is not None else r["rate_hz"], ".1f"),
        _fmt(r["latency_us"]["p95"], ".0f"),
        _fmt(r["burst_max"], "d"),
        _fmt(r["battery_v"], ".1f"),
        r["fault"],
    ] for r in snapshot["robots"]]


def summary_line(snapshot: dict[str, Any]) -> str:
    line = (f"{snapshot['elapsed_s']:.2f} s, {snapshot['cycles']} cycles, cycle rate "
            f"{snapshot['cycle_hz']:.1f} Hz, sent {snapshot['sent']}, loss "
            f"{_fmt(snapshot['loss_pct'], '.2f')} %")
    channel = channel_line(snapshot)
    if channel:
        line = f"{line}; {channel}"
    board = board_line(snapshot)
    return f"{line}; {board}" if board else line


def channel_line(snapshot: dict[str, Any]) -> str:
    """The team's channel, its moves and the loss on each channel it used ("" when unknown)."""
    channel = snapshot.get("channel")
    if not channel or channel["current"] is None:
        return ""  # a board whose channel is not known and that has not moved
    line = f"channel {channel['current']}"
    if channel["moves"]:
        line += (f" ({channel['moves']} move{'s' if channel['moves'] > 1 else ''}, last at "
                 f"{channel['last_move_s']:.2f} s; loss "
                 + ", ".join(f"{_fmt(c['loss_pct'], '.1f')} % on "
                             f"{'the first' if c['channel'] is None else c['channel']}" for c in channel["per_channel"])
                 + ")")
    return line


MAX_LISTED = 3  # outages and resets named one by one in the summary; the rest are counted


def board_line(snapshot: dict[str, Any]) -> str:
    """The board's outages and resets in words ("" when it was there all along); rates above
    are over the time it was there."""
    board = snapshot.get("board")
    if not board:
        return ""
    events = [(o["at_s"], f"board lost at {o['at_s']:.1f} s for {o['for_s']:.1f} s")
              for o in board["outages"]]
    events += [(at, f"board reset at {at:.1f} s") for at in board["resets_at_s"]]
    if board["lost_since_s"] is not None:
        at = board["lost_since_s"]
        events.append((at, f"board lost at {at:.1f} s, not back"))
    if not events:
        return ""
    parts = [text for _, text in sorted(events)]
    listed = parts[:MAX_LISTED] + ([f"{len(parts) - MAX_LISTED} more"] if len(parts) > MAX_LISTED else [])
    return ", ".join(listed) + f" (rates over the {snapshot['present_s']:.2f} s it was there)"


def render_markdown(snapshot: dict[str, Any]) -> str:
    """The per-robot table and an overall line, as Markdown."""
    lines = ["| " + " | ".join(TABLE_COLUMNS) + " |", "|" + "---|" * len(TABLE_COLUMNS)]
    lines += ["| " + " | ".join(row) + " |" for row in table_rows(snapshot)]
    lines.append("")
    lines.append(summary_line(snapshot))
    return "\n".join(lines)


def render_rich(snapshot: dict[str, Any], title: str = "basestation") -> Any:
    """The same table as a rich Table (for the live view)."""
    from rich.table import Table

    table = Table(title=title, caption=summary_line(snapshot))
    for name in TABLE_COLUMNS:
        table.add_column(name, justify="right")
    for row in table_rows(snapshot):
        style = "red" if row[2] not in ("n/a", "0.0") and float(row[2]) >= 50 else None
        table.add_row(*row, style=style)
    return table


class LiveTable:
    """The per-robot table while a run goes on: a rich live view on a terminal; otherwise, with
    `plain_every_s`, a Markdown snapshot that often (in the caller's time), else nothing."""

    def __init__(self, plain: bool, plain_every_s: float | None = None) -> None:
        self.plain_every_s = plain_every_s
        self.last_plain_s: float | None = None
        self.live: Any = None
        if not plain and sys.stdout.isatty():
            from rich.live import Live

            self.live = Live(refresh_per_second=8, transient=False)
            self.live.start()

    def show(self, snapshot: dict[str, Any], title: str, now_s: float = 0.0) -> None:
        if self.live is not None:
            self.live.update(render_rich(snapshot, title))
        elif self.plain_every_s is not None and (
                self.last_plain_s is None or now_s - self.last_plain_s >= self.plain_every_s):
            self.last_plain_s = now_s
            print(f"\n{title}\n\n{render_markdown(snapshot)}", flush=True)

    def close(self) -> None:
        if self.live is not None:
            self.live.stop()
            self.live = None

