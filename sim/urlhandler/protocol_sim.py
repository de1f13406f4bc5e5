"""`sim://NAME` and `sim://?robots=...`: a pyserial port onto a simulated wireless board.

`sim://NAME` attaches to an EventSerialLink registered under NAME (sim.serial_link.register);
`sim://` with only a query starts a wall-clock-paced board for this port (sim.emulator.PacedBoard)
with the query's settings and stops it on close: robots (default 11), scheme (one-by-one),
profile (nrf24-2mbps), loss (none), seed (0), team (the team key of its address plan, decimal or
0x hex; default protocol.addresses.DEFAULT_TEAM_KEY), interferers (none; sim_radio.interference's
specs joined by ";", e.g. wifi:ch=6,duty=0.5). Unknown or malformed settings are a
SerialException naming them, as for any port that cannot be opened.
"""

from __future__ import annotations

import time
import urllib.parse
from typing import Any

import serial
from serial.serialutil import PortNotOpenError, SerialBase, SerialException

from protocol.addresses import DEFAULT_TEAM_KEY, parse_team_key
from sim import serial_link

QUERY_DEFAULTS = {"robots": "11", "scheme": "one-by-one", "profile": "nrf24-2mbps", "loss": "none", "seed": "0",
                  "team": str(DEFAULT_TEAM_KEY), "interferers": "none"}


class Serial(SerialBase):
    """The port. Writes never block; reads wait up to `timeout` for the first byte."""

    def open(self) -> None:
        if self._port is None:
            raise SerialException("Port must be configured before it can be used.")
        if self.is_open:
            raise SerialException("Port is already open.")
        self._paced: Any = None
        self._link: Any = None
        name, settings = self._parse(self.portstr)
        if name:
            try:
                self._link = serial_link.lookup(name)
                self._pc = self._link.attach()
            except LookupError as exc:
                raise SerialException(str(exc)) from None
            self._to_board = self._link.pc_wrote
        else:
            self._start_paced(settings)
        self.is_open = True

    def _start_paced(self, settings: dict[str, str]) -> None:
        from sim.emulator import PacedBoard

        self._pc = serial_link.PcEnd()
        end = serial_link.BoardUart(self._pc.put)
        try:
            board = PacedBoard(end, settings["scheme"], int(settings["robots"]), settings["profile"],
                               settings["loss"], int(settings["seed"]),
                               team_key=parse_team_key(settings["team"]), interferers=settings["interferers"])
        except ValueError as exc:
            raise SerialException(f"{self.portstr}: {exc}") from None
        self._paced = board.start()
        self._to_board = end.feed

    @staticmethod
    def _parse(url: str) -> tuple[str, dict[str, str]]:
        parts = urllib.parse.urlsplit(url)
        if parts.scheme != "sim":
            raise SerialException(f"expected a sim:// URL, got {url!r}")
        settings = dict(QUERY_DEFAULTS)
        for key, values in urllib.parse.parse_qs(parts.query, keep_blank_values=True).items():
            if key not in QUERY_DEFAULTS:
                raise SerialException(f"{url}: unknown setting {key!r} (have {', '.join(QUERY_DEFAULTS)})")
            settings[key] = values[-1]
        return parts.netloc + parts.path, settings

    def close(self) -> None:
        if not self.is_open:
            return
        self.is_open = False
        if self._paced is not None:
            self._paced.stop()
            self._paced = None
        self._pc.close()

    def _reconfigure_port(self) -> None:
        pass

    def from_url(self, url: str) -> str:
        return url

    def _check_present(self) -> None:
        """An open port whose line was unplugged (EventSerialLink.unplug) fails as a vanished
        device does."""
        if self._link is not None and self._pc.closed:
            raise SerialException(f"{self.portstr}: the port went away")

    @property
    def in_waiting(self) -> int:
        if not self.is_open:
            raise PortNotOpenError()
        self._check_present()
        return self._pc.waiting()

    def read(self, size: int = 1) -> bytes:
        if not self.is_open:
            raise PortNotOpenError()
        self._check_present()
        deadline = None if self._timeout is None else time.monotonic() + self._timeout
        data = bytearray()
        while len(data) < size and self.is_open and not self._pc.closed:
            remaining = None if deadline is None else deadline - time.monotonic()
            chunk = self._pc.take(size - len(data), None if remaining is None else max(0.0, remaining))
            data += chunk
            if not chunk and remaining is not None and remaining <= 0:
                break
        return bytes(data)

    def write(self, data: Any) -> int:
        if not self.is_open:
            raise PortNotOpenError()
        self._check_present()
        payload = bytes(serial.serialutil.to_bytes(data))
        self._to_board(payload)
        return len(payload)

    def reset_input_buffer(self) -> None:
        if not self.is_open:
            raise PortNotOpenError()
        self._pc.take(self._pc.waiting(), 0)

    def reset_output_buffer(self) -> None:
        if not self.is_open:
            raise PortNotOpenError()
