"""The PC <-> board serial link in simulation: the pyserial port `sim://` whose far end is a
simulated wireless board, so the PC side (basestation.link.BoardClient) runs unchanged on it.

Two kinds of far end:

- `EventSerialLink`: a board inside a discrete-event simulation (the simulated match). Bytes
  take their UART time (10 bits a byte at `baudrate`, one byte after the other in each
  direction) on the simulator's clock; the board's end is a UART object for
  basestation.board.pc_link, polled when bytes arrive; `on_pc_data` is called when bytes
  reach the PC, so the PC side can `poll()` at that simulated instant. Registered under a
  name, it is opened as `sim://NAME`.
- `sim://?robots=11&scheme=fast&profile=...&loss=...&seed=...` with no name: a board with its
  robots (sim.board.SimSystem) started for this port and paced to the wall clock in a thread
  (sim.emulator.PacedBoard), stopped when the port closes. This is what `basestation run` uses
  without hardware.

The handler module is sim.urlhandler.protocol_sim; the package's entry point in the group
`mrl_ssl_stack.serial_urls` makes basestation find it without importing sim.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

from sim_radio import Simulator

UART_BITS_PER_BYTE = 10  # 8N1: start bit, 8 data bits, stop bit

_LINKS: dict[str, Any] = {}
_LINKS_LOCK = threading.Lock()


def register(name: str, link: Any) -> None:
    """Make `link` reachable as `sim://name` (ValueError if the name is taken)."""
    with _LINKS_LOCK:
        if name in _LINKS:
            raise ValueError(f"sim://{name} is already registered")
        _LINKS[name] = link


def unregister(name: str) -> None:
    with _LINKS_LOCK:
        _LINKS.pop(name, None)


def lookup(name: str) -> Any:
    with _LINKS_LOCK:
        link = _LINKS.get(name)
    if link is None:
        raise LookupError(f"no simulated board is registered as sim://{name}")
    return link


class PcEnd:
    """Bytes that reached the PC, waiting for the port's read(); thread-safe, with a blocking
    read for a reader thread."""

    def __init__(self) -> None:
        self._buffer = bytearray()
        self._ready = threading.Condition()
        self.closed = False

    def put(self, data: bytes) -> None:
        with self._ready:
            self._buffer += data
            self._ready.notify_all()

    def waiting(self) -> int:
        with self._ready:
            return len(self._buffer)

    def take(self, size: int, timeout_s: float | None) -> bytes:
        """Up to `size` bytes; waits up to `timeout_s` (None: until data or close) while empty."""
        with self._ready:
            if timeout_s is None or timeout_s > 0:
                self._ready.wait_for(lambda: self._buffer or self.closed, timeout_s)
            data = bytes(self._buffer[:size])
            del self._buffer[:size]
            return data

    def close(self) -> None:
        with self._ready:
            self.closed = True
            self._ready.notify_all()


class BoardUart:
    """A board's UART in simulation, what basestation.board.pc_link reads and writes: bytes from
    the PC (`feed`, from any thread) wait until read(); what the board writes goes to `on_write`."""

    def __init__(self, on_write: Callable[[bytes], None]) -> None:
        self.on_write = on_write
        self._rx = bytearray()
        self._lock = threading.Lock()

    def feed(self, data: bytes) -> None:
        with self._lock:
            self._rx += data

    def read(self) -> bytes | None:
        with self._lock:
            if not self._rx:
                return None
            data = bytes(self._rx)
            self._rx.clear()
        return data

    def write(self, data: Any) -> None:
        self.on_write(bytes(data))


class EventSerialLink:
    """A serial line between the PC and a board inside `simulator`, on simulated time.

    `board_link` (basestation.board.pc_link.BoardLink) is set after construction, since the board
    link is built on `self.board_uart`; it is polled whenever bytes reach the board.
    """

    def __init__(self, simulator: Simulator, baudrate: int = 2_000_000,
                 on_pc_data: Callable[[], None] | None = None) -> None:
        if baudrate <= 0:
            raise ValueError(f"baudrate must be > 0, got {baudrate}")
        self.sim = simulator
        self.byte_us = UART_BITS_PER_BYTE * 1e6 / baudrate
        self.on_pc_data = on_pc_data
        self.board_uart = BoardUart(self.board_wrote)
        self.board_link: Any = None
        self.pc = PcEnd()
        self._down_free_us = 0.0
        self._up_free_us = 0.0
        self.bytes_down = 0
        self.bytes_up = 0
        self.plugged = True
        self.bytes_dropped = 0  # bytes that met an unplugged line

    def _arrival_us(self, free_us: float, n: int) -> tuple[int, float]:
        start = max(float(self.sim.now_us), free_us)
        done = start + n * self.byte_us
        return max(self.sim.now_us, round(done)), done

    def pc_wrote(self, data: bytes) -> None:
        """The PC's bytes, at the board's UART once they have crossed the line."""
        if not self.plugged:
            self.bytes_dropped += len(data)
            return
        self.bytes_down += len(data)
        at_us, self._down_free_us = self._arrival_us(self._down_free_us, len(data))
        self.sim.schedule_at(at_us, lambda: self._to_board(data))

    def _to_board(self, data: bytes) -> None:
        if not self.plugged:  # unplugged while on the line
            self.bytes_dropped += len(data)
            return
        self.board_uart.feed(data)
        if self.board_link is not None:
            while self.board_link.poll():
                pass

    def board_wrote(self, data: bytes) -> None:
        self.bytes_up += len(data)
        at_us, self._up_free_us = self._arrival_us(self._up_free_us, len(data))
        self.sim.schedule_at(at_us, lambda: self._to_pc(data))

    def _to_pc(self, data: bytes) -> None:
        if not self.plugged:
            self.bytes_dropped += len(data)
            return
        self.pc.put(data)
        if self.on_pc_data is not None:
            self.on_pc_data()

    def attach(self) -> PcEnd:
        """The PC's end, for the sim:// port that opens this link (LookupError while unplugged,
        as a device path that is gone cannot be opened)."""
        if not self.plugged:
            raise LookupError("the simulated board's serial line is unplugged")
        if self.pc.closed:  # the previous port closed it: what waited there went with it
            self.pc = PcEnd()
        return self.pc

    def unplug(self) -> None:
        """The cable pulled (a USB port vanishing): the open port fails on its next read or write
        (SerialException), it cannot be opened again until `plug()`, and bytes in either direction,
        those already on the line included, are dropped (counted in `bytes_dropped`)."""
        if self.plugged:
            self.plugged = False
            self.pc.close()

    def plug(self) -> None:
        """The cable back: the next open attaches to a fresh PC end."""
        self.plugged = True
