"""The PC's end of the serial link to the wireless board (pyserial, opened only through
`serial_for_url`, so a device path, `socket://host:port`, `spy://...` and `loop://` all work).

`BoardClient` sends command sets and feeds every event the board sends up to a scheduler
listener (normally basestation.stats.LinkStats), so statistics are computed the same way for a
real board, the emulator and the in-process simulator. Each command set is either acknowledged
by the board (delivered) or counted as dropped: superseded by a later acknowledged set, timed
out, or outstanding when the port went away. A reader thread reconnects when the port
disappears and comes back (the counters, `bad_frames` included, run on across reconnects); without the thread (`open(reader=False)`), whoever owns the clock
calls `poll()` when bytes may wait (the simulated match does, on simulated time). The ACK
timeout is measured on the injected `clock` (seconds; default `time.monotonic`).

A board reset shows as its CYCLE clock or its BOARD counters going back (whichever comes first;
the other one's baseline starts again from the new board): the client counts it
(`board_resets`), drops the command sets the board had not acknowledged (it forgot them) and calls
the listener's `on_reset()`. A command set is checked before it is counted: more commands than
one board serves (protocol.portable.ROBOT_COUNT_MAX) is a ValueError and nothing is sent.

URL schemes beyond pyserial's own come from installed plugins: every entry point in the group
`mrl_ssl_stack.serial_urls` names a package of pyserial URL handlers (`protocol_<scheme>.py`
modules), added to `serial.protocol_handler_packages` before the first port opens. This package
knows no plugin by name; the simulator registers `sim://` that way.
It does not schedule radio traffic.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from importlib.metadata import entry_points
from typing import Any

import serial

from basestation.board.scan import SETTLE_US
from protocol import decode
from protocol.compat import ticks_diff
from protocol.errors import ProtocolError
from protocol.link import (
    CAUSES,
    MSG_BOARD,
    MSG_CHANNEL,
    MSG_CYCLE,
    MSG_LOST,
    MSG_REPLY,
    MSG_SCAN_RESULT,
    MSG_SENT,
    MSG_SET_ACK,
    SCAN_OK,
    SCAN_STATUSES,
    Deframer,
    Framer,
    check_message,
    read_scan_result,
)
from protocol.messages import Command
from protocol.portable import COMMAND_LEN, ROBOT_COUNT_MAX, encode_command_into
from protocol.radio import CHANNEL_MAX

ACK_TIMEOUT_S = 0.5
SCAN_CHANNEL_OVERHEAD_US = 100  # a survey's SPI and timer work per channel, beyond settling and dwell (generous)
SCAN_WAIT_S = 2.0  # beyond the survey's own length: the board's cycle to end, the line, the PC
URL_HANDLER_GROUP = "mrl_ssl_stack.serial_urls"


def register_url_handlers() -> list[str]:
    """Add every installed plugin's URL-handler package to pyserial's search list (idempotent)."""
    packages = [ep.value for ep in entry_points(group=URL_HANDLER_GROUP)]
    for package in packages:
        if package not in serial.protocol_handler_packages:
            serial.protocol_handler_packages.append(package)
    return packages


class LinkError(Exception):
    """The port could not be opened (names the URL)."""


@dataclass
class LinkCounters:
    sets_sent: int = 0
    sets_delivered: int = 0
    sets_dropped: int = 0
    frames_in: int = 0  # link frames from the board with a good CRC
    bytes_in: int = 0
    bytes_out: int = 0
    bad_frames: int = 0
    bad_messages: int = 0
    reconnects: int = 0
    board_bad_frames: int = 0
    board_commands: int = 0
    board_resets: int = 0  # the board's clock or counters went back


class BoardClient:
    """The PC side of the link. `listener` gets on_sent / on_reply / on_lost / on_cycle and
    on_reset."""

    def __init__(self, url: str, listener: Any, baudrate: int = 2_000_000, reconnect_s: float = 0.1,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.url = url
        self.clock = clock
        self.listener = listener
        self.baudrate = baudrate
        self.reconnect_s = reconnect_s
        self.counters = LinkCounters()
        self._lock = threading.Lock()
        self._write_lock = threading.Lock()
        self.events_lock = threading.Lock()
        """Held while the reader thread calls the listener: hold it to read the listener's state."""
        self._framer = Framer()
        self._deframer = Deframer(self._on_frame)
        self._outstanding: dict[int, float] = {}
        self._set_seq = 0
        self._port: serial.SerialBase | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._frame = bytearray(COMMAND_LEN)
        self._bad_frames_before = 0  # bad frames of the deframers of earlier connections
        self._last_cycle_t: int | None = None
        self._last_board: tuple[int, int] | None = None
        self._scan_hits: list[int | None] | None = None  # the survey asked for, as its frames come
        self._scan_status: int | None = None
        self._scan_sweeps = 0
        self._scan_ready = threading.Event()

    # ----- lifecycle -----
    def open(self, reader: bool = True) -> BoardClient:
        """Open the port (LinkError names it when it cannot be opened) and, with `reader`, start
        the reader thread; without it the caller calls `poll()`."""
        try:
            self._port = self._open_port()
        except (serial.SerialException, OSError, ValueError) as exc:
            raise LinkError(f"cannot open {self.url}: {exc}") from None
        if reader:
            self._thread = threading.Thread(target=self._read_loop, name="board-link", daemon=True)
            self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2)
        self._close_port()
        with self._lock:
            self._drop_outstanding()

    def __enter__(self) -> BoardClient:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def connected(self) -> bool:
        return self._port is not None

    def _open_port(self) -> serial.SerialBase:
        register_url_handlers()
        return serial.serial_for_url(self.url, baudrate=self.baudrate, timeout=0.02, write_timeout=0.5)

    def _close_port(self) -> None:
        port, self._port = self._port, None
        if port is not None:
            try:
                port.close()
            except (serial.SerialException, OSError):
                pass

    # ----- sending -----
    def send_commands(self, commands: list[Command]) -> int | None:
        """Send one command set; returns its set number, or None (counted dropped) when the
        port is gone right now. A set of more than ROBOT_COUNT_MAX commands (one board's robots,
        what a COMMANDS frame holds) is a ValueError, raised before anything is counted."""
        if len(commands) > ROBOT_COUNT_MAX:
            raise ValueError(f"a command set holds at most {ROBOT_COUNT_MAX} commands, got {len(commands)}")
        frames = []
        for cmd in commands:
            encode_command_into(self._frame, cmd)
            frames.append(bytes(self._frame))
        with self._lock:
            self._set_seq = (self._set_seq + 1) & 0xFFFF
            set_seq = self._set_seq
            self.counters.sets_sent += 1
            wire = bytes(self._framer.commands(set_seq, frames))
            port = self._port
            if port is None:
                self.counters.sets_dropped += 1
                return None
            self._outstanding[set_seq] = self.clock()
        try:
            with self._write_lock:
                port.write(wire)
            self.counters.bytes_out += len(wire)
        except (serial.SerialException, OSError):
            self._lost_port()
        return set_seq

    def expire(self) -> None:
        """Count sets that waited longer than ACK_TIMEOUT_S for their acknowledgement as dropped."""
        now = self.clock()
        with self._lock:
            for set_seq, sent_at in list(self._outstanding.items()):
                if now - sent_at > ACK_TIMEOUT_S:
                    del self._outstanding[set_seq]
                    self.counters.sets_dropped += 1

    def outstanding(self) -> int:
        with self._lock:
            return len(self._outstanding)

    def _drop_outstanding(self) -> None:
        self.counters.sets_dropped += len(self._outstanding)
        self._outstanding.clear()

    def scan(self, sweeps: int, dwell_us: int, timeout_s: float | None = None) -> tuple[int, list[int]]:
        """Ask the board for a channel survey (basestation.board.scan) and wait for its counts:
        (sweeps, hits per channel 0..CHANNEL_MAX). LinkError when the port is gone, the board
        refuses (its status), or the counts are not all there within `timeout_s` (default: twice
        the survey's own length plus SCAN_WAIT_S). Bad sweeps or dwell: ValueError."""
        if timeout_s is None:
            per_channel_us = SETTLE_US + dwell_us + SCAN_CHANNEL_OVERHEAD_US
            timeout_s = SCAN_WAIT_S + 2 * sweeps * (CHANNEL_MAX + 1) * per_channel_us / 1e6
        with self._lock:
            wire = bytes(self._framer.scan(sweeps, dwell_us))
            self._scan_hits = [None] * (CHANNEL_MAX + 1)
            self._scan_status = None
            self._scan_ready.clear()
            port = self._port
        if port is None:
            raise LinkError(f"{self.url}: the port is gone")
        try:
            with self._write_lock:
                port.write(wire)
            self.counters.bytes_out += len(wire)
        except (serial.SerialException, OSError):
            self._lost_port()
            raise LinkError(f"{self.url}: the port went away while asking for a survey") from None
        if not self._scan_ready.wait(timeout_s):
            raise LinkError(f"{self.url}: no complete survey within {timeout_s:.1f} s")
        with self._lock:
            status, hits, self._scan_hits = self._scan_status, self._scan_hits, None
        if status != SCAN_OK:
            raise LinkError(f"{self.url}: the board refused the survey ({SCAN_STATUSES[status]})")
        return self._scan_sweeps, [h or 0 for h in hits]

    # ----- receiving -----
    def _lost_port(self) -> None:
        self._close_port()
        with self._lock:
            self._drop_outstanding()

    def _read_loop(self) -> None:
        while not self._stop.is_set():
            self._read_once(block=True)

    def poll(self) -> int:
        """Without the reader thread: take every byte waiting now (never blocks), hand the events
        to the listener, expire overdue sets; reopens a lost port. Returns the bytes taken."""
        return self._read_once(block=False)

    def _read_once(self, block: bool) -> int:
        port = self._port
        if port is None:
            try:
                self._port = self._open_port()
                self._bad_frames_before += self._deframer.bad_frames
                self._deframer = Deframer(self._on_frame)
                self.counters.reconnects += 1
            except (serial.SerialException, OSError, ValueError):
                if block:
                    self._stop.wait(self.reconnect_s)
            return 0
        try:
            waiting = port.in_waiting
            data = port.read(max(1, waiting)) if block else (port.read(waiting) if waiting else b"")
        except (serial.SerialException, OSError, TypeError, AttributeError):
            self._lost_port()
            return 0
        if data:
            self.counters.bytes_in += len(data)
            with self.events_lock:
                self._deframer.feed(data)
            self.counters.bad_frames = self._bad_frames_before + self._deframer.bad_frames
        self.expire()
        return len(data)

    def _on_frame(self, buf: bytearray, n: int) -> None:
        self.counters.frames_in += 1
        try:
            kind = check_message(buf, n)
        except ProtocolError:
            self.counters.bad_messages += 1
            return
        body = bytes(buf[1:n])
        if kind == MSG_SENT:
            self.listener.on_sent(body[0], body[1], int.from_bytes(body[2:6], "little"))
        elif kind == MSG_REPLY:
            try:
                feedback = decode(body[6:18])
            except ProtocolError:
                self.counters.bad_messages += 1
                return
            self.listener.on_reply(body[0], body[1], int.from_bytes(body[2:6], "little"), feedback)
        elif kind == MSG_LOST:
            if not 1 <= body[2] <= len(CAUSES):
                self.counters.bad_messages += 1
                return
            self.listener.on_lost(body[0], body[1], CAUSES[body[2] - 1])
        elif kind == MSG_CYCLE:
            t = int.from_bytes(body[0:4], "little")
            went_back = self._last_cycle_t is not None and ticks_diff(t, self._last_cycle_t) < 0
            self._last_cycle_t = t
            if went_back:
                self._last_board = None  # the new board's counters are the baseline
                self._board_reset()
            self.listener.on_cycle(t, body[4])
        elif kind == MSG_CHANNEL:
            on_channel = getattr(self.listener, "on_channel", None)
            if on_channel is not None:
                on_channel(int.from_bytes(body[0:4], "little"), body[4], body[5])
        elif kind == MSG_SET_ACK:
            self._acknowledged(int.from_bytes(body[0:2], "little"))
        elif kind == MSG_SCAN_RESULT:
            self._scan_frame(buf, n)
        elif kind == MSG_BOARD:
            board = (int.from_bytes(body[0:4], "little"), int.from_bytes(body[4:8], "little"))
            went_back = self._last_board is not None and (
                board[0] < self._last_board[0] or board[1] < self._last_board[1])
            self._last_board = board
            self.counters.board_bad_frames, self.counters.board_commands = board
            if went_back:
                self._last_cycle_t = None  # the new board's clock is the baseline
                self._board_reset()
        else:
            self.counters.bad_messages += 1

    def _scan_frame(self, buf: bytearray, n: int) -> None:
        """Part of the survey's counts, or the board's refusal; unasked for, a bad message."""
        status, sweeps, first, hits = read_scan_result(buf, n)
        with self._lock:
            if self._scan_hits is None:
                self.counters.bad_messages += 1
                return
            if status != SCAN_OK:
                self._scan_status = status
                self._scan_ready.set()
                return
            self._scan_hits[first : first + len(hits)] = hits
            self._scan_sweeps = sweeps
            if None not in self._scan_hits:
                self._scan_status = SCAN_OK
                self._scan_ready.set()

    def _board_reset(self) -> None:
        """The board started again: it forgot the sets it had not acknowledged."""
        self.counters.board_resets += 1
        with self._lock:
            self._drop_outstanding()
        self.listener.on_reset()

    def _acknowledged(self, set_seq: int) -> None:
        with self._lock:
            if self._outstanding.pop(set_seq, None) is None:
                return
            self.counters.sets_delivered += 1
            for older in [s for s in self._outstanding if (set_seq - s) & 0xFFFF < 0x8000]:
                del self._outstanding[older]
                self.counters.sets_dropped += 1
