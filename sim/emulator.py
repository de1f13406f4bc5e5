"""A simulated wireless board paced to the wall clock: the real scheduler and pc_link, sim_radio
and simulated robots, behind a real pseudo-terminal (`Emulator`) or behind the in-process port
`sim://?...` (`PacedBoard` on a sim.serial_link.PcEnd), so the PC side is exercised exactly as
with the hardware.

The emulator owns the pty's master end and publishes the slave end under a stable path (a
symlink), which is what the PC opens. `vanish()` closes the pty and removes the path (a board
unplugged); `come_back()` makes a new pty at the same path. It never destroys a file: an existing
path that is not its own link (nor a dangling link to a pty, left by an emulator that was killed)
is refused with FileExistsError, and a failed publish leaves no temporary link behind. This module
does not parse arguments; the `mrl-sim emulate` command wraps it.
"""

from __future__ import annotations

import os
import threading
import time
import tty
from pathlib import Path
from typing import Any

from basestation.board.pc_link import BoardLink, UplinkListener
from basestation.board.scan import ScanService
from protocol.addresses import DEFAULT_TEAM_KEY
from sim.board import SimSystem
from sim_radio.interference import parse_interferers


def _link_target(path: Path) -> str | None:
    try:
        return os.readlink(path)
    except OSError:  # not there, or not a link
        return None


def _check_publishable(path: Path, ours: str | None) -> None:
    """Refuse to replace `path` unless it is absent, the link this emulator made (`ours`), or a
    dangling link to a pty (what a killed emulator leaves)."""
    if not path.is_symlink() and not path.exists():
        if not path.parent.is_dir():
            raise FileNotFoundError(f"{path}: no directory {path.parent}")
        return
    target = _link_target(path)
    if target is not None and (target == ours or (target.startswith("/dev/pts/") and not path.exists())):
        return
    raise FileExistsError(f"{path} exists and is not this emulator's link; not replacing it")


class PtyPort:
    """The master end of a pty as a board UART: non-blocking read(); write() queues what the
    pty cannot take yet (up to `max_backlog` bytes, beyond which bytes are dropped and counted
    in `dropped_bytes`), as the board's UART TX buffer would."""

    def __init__(self, max_backlog: int = 1 << 20) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        tty.setraw(self.master)
        os.set_blocking(self.master, False)
        self.slave_name = os.ttyname(self.slave)
        self.backlog = bytearray()
        self.max_backlog = max_backlog
        self.dropped_bytes = 0
        self.closed = False

    def read(self) -> bytes | None:
        if self.closed:
            return None
        try:
            return os.read(self.master, 4096)
        except OSError:
            return None

    def write(self, data: Any) -> None:
        if self.closed or len(self.backlog) + len(data) > self.max_backlog:
            self.dropped_bytes += len(data)
            return
        self.backlog += data
        self.flush()

    def flush(self) -> None:
        while self.backlog and not self.closed:
            try:
                written = os.write(self.master, self.backlog)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                self.dropped_bytes += len(self.backlog)
                self.backlog.clear()
                return
            del self.backlog[:written]

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self.dropped_bytes += len(self.backlog)
            self.backlog.clear()
            os.close(self.master)
            os.close(self.slave)


class _SwitchablePort:
    """What the board code holds: forwards to the current pty (or to nothing while vanished)."""

    def __init__(self) -> None:
        self.port: PtyPort | None = None
        self.dropped_bytes = 0

    def read(self) -> bytes | None:
        return self.port.read() if self.port is not None else None

    def write(self, data: Any) -> None:
        if self.port is None:
            self.dropped_bytes += len(data)
        else:
            self.port.write(data)

    def flush(self) -> None:
        if self.port is not None:
            self.port.flush()


class PacedBoard:
    """A SimSystem and its board's pc_link on `uart`, advanced in step with the wall clock (times
    `speed`) by `run()` or a thread (`start()` / `stop()`, or `with`). The board and its robots
    use `team_key`'s addresses (protocol.addresses); `interferers` (sim_radio.interference specs)
    share their air. The board surveys the channels when the PC asks (a ScanService)."""

    def __init__(self, uart: Any, scheme: str = "one-by-one", robots: int = 11,
                 profile: str = "nrf24-2mbps", loss: str | None = "none", seed: int = 0,
                 speed: float = 1.0, team_key: int = DEFAULT_TEAM_KEY, interferers: str | None = None) -> None:
        self.speed = speed
        self.uart = uart
        self.system = SimSystem(scheme, robots, profile, loss, seed, listener=UplinkListener(uart),
                                team_key=team_key)
        for interferer in parse_interferers(interferers):
            self.system.sim.add_interferer(interferer)
        node = self.system.board
        self.scan = ScanService(node.radio, node.clock, node.timer, self.system.scheduler)
        self.board = BoardLink(uart, self.system.table, self.scan)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()

    def step(self, sim_us: int) -> None:
        """Take the PC's bytes, then advance the simulation by `sim_us`."""
        with self._lock:
            while self.board.poll():
                pass
            self.system.sim.run_for(sim_us)
            flush = getattr(self.uart, "flush", None)
            if flush is not None:
                flush()

    def run(self, duration_s: float | None = None, tick_s: float = 0.002) -> None:
        """Run paced to wall-clock time (times `speed`) until stopped or `duration_s` passed."""
        self.system.start()
        started = time.monotonic()
        simulated_us = 0
        last_report = started
        while not self._stop.is_set():
            now = time.monotonic()
            if duration_s is not None and now - started >= duration_s:
                break
            target_us = int((now - started) * 1e6 * self.speed)
            self.step(max(0, target_us - simulated_us))
            simulated_us = max(simulated_us, target_us)
            if now - last_report >= 0.5:
                with self._lock:
                    self.board.report()
                last_report = now
            time.sleep(tick_s)

    def start(self) -> PacedBoard:
        self._thread = threading.Thread(target=self.run, name="board-emulator", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
            self._thread = None

    def __enter__(self) -> PacedBoard:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


class Emulator(PacedBoard):
    """A simulated wireless board with its robots, reachable at `path` as a serial port."""

    def __init__(self, path: str | Path, scheme: str = "one-by-one", robots: int = 11,
                 profile: str = "nrf24-2mbps", loss: str | None = "none", seed: int = 0,
                 speed: float = 1.0, team_key: int = DEFAULT_TEAM_KEY, interferers: str | None = None) -> None:
        self.path = Path(path)
        self._published: str | None = None  # the pty the path links to, while it is ours
        _check_publishable(self.path, None)
        super().__init__(_SwitchablePort(), scheme, robots, profile, loss, seed, speed, team_key, interferers)
        self.come_back()

    # ----- the port -----
    def come_back(self) -> None:
        """(Re)create the pty and publish it at `path`."""
        with self._lock:
            _check_publishable(self.path, self._published)
            port = PtyPort()
            tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.new")
            try:
                tmp.symlink_to(port.slave_name)
                os.replace(tmp, self.path)
            except BaseException:
                if tmp.is_symlink():
                    tmp.unlink()
                port.close()
                raise
            self._published = port.slave_name
            self.uart.port = port

    def vanish(self) -> None:
        """Unplug: close the pty and remove the path."""
        with self._lock:
            port, self.uart.port = self.uart.port, None
            if self._published is not None and _link_target(self.path) == self._published:
                self.path.unlink()  # ours still: remove it (a path someone replaced is theirs)
            self._published = None
            if port is not None:
                self.uart.dropped_bytes += port.dropped_bytes
                port.close()

    def stop(self) -> None:
        super().stop()
        self.vanish()

    def __enter__(self) -> Emulator:
        self.start()
        return self
