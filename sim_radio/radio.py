"""One simulated nRF24L01+ behind the radio interface (docs/radio_interface.md).

The chip's side of Enhanced ShockBurst lives here: modes and settling, the 3-deep RX FIFO and
ACK-payload FIFO, PID duplicate detection, auto-ACK on the receiving side, auto-retransmit (ARD,
ARC) and the OBSERVE_TX counters on the sending side. The air (collisions, loss, faults) belongs
to the simulator. Calls charge the host's SPI time (profile) to the node's MCU cursor: an action
such as the CE pulse that starts a transmission happens when that SPI traffic would be done.

Not modelled: register-level access, dynamic-payload/feature bits (payloads are always dynamic,
every pipe has auto-ACK, NO_ACK is always allowed), the shared-MSB rule of pipes 2..5, more than
one queued TX payload, power consumption.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from math import ceil
from typing import TYPE_CHECKING

from basestation.profiles import CALL_SPI_TRANSFERS, check_retries, spi_call_us
from protocol.radio import (
    CHANNEL_MAX,
    FIFO_DEPTH,
    MAX_PAYLOAD_BYTES,
    MAX_RT,
    PIPE_COUNT,
    RESET_CHANNEL,
    RX_DR,
    SEND_FAILED,
    SEND_OK,
    TX_DS,
)

if TYPE_CHECKING:
    from sim_radio.engine import Node, Simulator, Transmission

# Radio modes. TX covers TX settling, the packet on air, waiting for the ACK and the ARD wait.
OFF, STANDBY, RX, TX = 0, 1, 2, 3
PLOS_MAX = 15


class SimRadio:
    """The radio object a node's code is given; also the chip state the simulator reads."""

    def __init__(self, sim: Simulator, node: Node) -> None:
        profile = sim.profile
        self._sim = sim
        self._node = node
        self._settling_us = profile.settling_us
        self._power_up_us = profile.power_up_us
        self._address_width = profile.address_width_bytes
        self._ack_timeout_us = profile.ack_timeout_us
        self._irq_latency_us = profile.irq_latency_us
        self._mcu_processing_us = profile.mcu_processing_us
        self._mcu_tx_us = profile.mcu_tx_us
        self._cost = {call: spi_call_us(profile, call) for call in CALL_SPI_TRANSFERS}
        self._us_per_byte = 8e6 / profile.spi_clock_hz
        self._mode = STANDBY
        self._channel = RESET_CHANNEL
        self._tx_address: bytes | None = None
        self._rx_pipes: dict[int, bytes] = {}
        self._rx_since_us = 0  # RX mode hears packets starting at or after this time
        self._rx_epoch = 0  # bumped whenever the radio stops hearing (mode or channel change)
        self._rx_fifo: deque[bytes] = deque()
        self._ack_fifo: deque[tuple[int, bytes]] = deque()
        self._last_rx: dict[int, tuple[int, bytes]] = {}  # pipe -> (pid, payload) for duplicates
        self._last_ack: dict[int, bytes] = {}  # pipe -> ACK payload sent with that last packet
        self._ack_unconfirmed: set[int] = set()  # pipes whose ACK payload awaits a new packet
        self._handler: Callable[[int], None] | None = None
        self._ard_us = profile.ard_us
        self._arc = profile.arc
        self._plos_cnt = 0
        self._arc_cnt = 0
        self._result: int | None = None
        self._pid = 0
        self._payload = b""
        self._no_ack = False
        self._attempt = 0  # identifies the current TX attempt; stale events compare against it
        self._tx_begin_us = 0  # the current attempt goes on air then
        self._tx_end_us = 0
        self._ack_inflight: Transmission | None = None
        self._on_air: Transmission | None = None
        self._cursor_us: float = 0.0  # the node's MCU is busy with radio calls until then
        self._busy_until_us = 0  # the chip is sending an ACK until then
        self._ready_us = 0  # power-up completes then
        self._gen = 0  # bumped when the node is switched off: drops pending IRQs
        self._mode_before_off = STANDBY

    # ----- the radio interface -----

    def set_channel(self, channel: int) -> None:
        if not isinstance(channel, int) or not 0 <= channel <= CHANNEL_MAX:
            raise ValueError(f"channel must be 0..{CHANNEL_MAX}, got {channel!r}")
        t = self._spend(self._cost["set_channel"])
        self._channel = channel
        self._plos_cnt = 0  # writing RF_CH resets PLOS_CNT
        if self._mode == RX:
            self._rx_epoch += 1
            self._rx_since_us = ceil(t) + self._settling_us

    def open_tx_pipe(self, address: bytes) -> None:
        address = self._check_address(address)
        self._spend(self._cost["open_tx_pipe"])
        self._tx_address = address

    def open_rx_pipe(self, pipe: int, address: bytes) -> None:
        if not isinstance(pipe, int) or not 0 <= pipe < PIPE_COUNT:
            raise ValueError(f"pipe must be 0..{PIPE_COUNT - 1}, got {pipe!r}")
        address = self._check_address(address)
        self._spend(self._cost["open_rx_pipe"])
        self._rx_pipes[pipe] = address
        self._last_rx.pop(pipe, None)
        self._sim._pipes_changed(self)

    def set_retries(self, ard_us: int, arc: int) -> None:
        check_retries(ard_us, arc)
        self._spend(self._cost["set_retries"])
        self._ard_us = ard_us
        self._arc = arc

    def start_listening(self) -> None:
        if self._mode == TX:
            raise RuntimeError("start_listening while a transmission is in progress")
        if self._mode == OFF:
            raise RuntimeError("start_listening on a powered-down radio (power_up first)")
        t = self._spend(self._cost["start_listening"])
        if self._mode == RX or not self._node._powered:
            return
        self._mode = RX
        self._rx_epoch += 1
        self._rx_since_us = ceil(max(t, self._busy_until_us, self._ready_us)) + self._settling_us

    def stop_listening(self) -> None:
        self._spend(self._cost["stop_listening"])
        if self._mode == RX:
            self._mode = STANDBY
            self._rx_epoch += 1

    def any(self) -> bool:
        self._spend(self._cost["any"])
        return bool(self._rx_fifo)

    def recv(self) -> bytes:
        if not self._rx_fifo:
            raise RuntimeError("recv on an empty RX FIFO (check any() first)")
        payload = self._rx_fifo.popleft()
        self._spend(
            self._cost["recv"] + len(payload) * self._us_per_byte + self._mcu_processing_us
        )
        return payload

    def send_start(self, buf: bytes, no_ack: bool = False) -> None:
        n = len(buf)
        if not 1 <= n <= MAX_PAYLOAD_BYTES:
            raise ValueError(f"payload must be 1..{MAX_PAYLOAD_BYTES} bytes, got {n}")
        if self._tx_address is None:
            raise RuntimeError("send_start before open_tx_pipe")
        if self._mode == TX:
            raise RuntimeError("send_start while a transmission is in progress")
        if self._mode == OFF:
            raise RuntimeError("send_start on a powered-down radio (power_up first)")
        t = self._spend(self._cost["send_start"] + n * self._us_per_byte + self._mcu_tx_us)
        if not self._node._powered:
            return
        self._mode = TX
        self._rx_epoch += 1
        self._pid = (self._pid + 1) & 3
        self._payload = bytes(buf)
        self._no_ack = bool(no_ack)
        self._arc_cnt = 0
        self._result = None
        self._attempt += 1
        start = ceil(max(t, self._busy_until_us, self._ready_us)) + self._settling_us
        self._tx_begin_us = start
        self._sim._push(start, self._tx_start, self._attempt)

    def send_done(self) -> int | None:
        self._spend(self._cost["send_done"])
        return self._result

    def write_ack_payload(self, pipe: int, buf: bytes) -> bool:
        """Queue `buf` for the next ACK sent on `pipe`; False if the 3-deep TX FIFO is full
        (the chip ignores the write then)."""
        if not isinstance(pipe, int) or not 0 <= pipe < PIPE_COUNT:
            raise ValueError(f"pipe must be 0..{PIPE_COUNT - 1}, got {pipe!r}")
        n = len(buf)
        if n > MAX_PAYLOAD_BYTES:
            raise ValueError(f"ACK payload must be 0..{MAX_PAYLOAD_BYTES} bytes, got {n}")
        self._spend(self._cost["write_ack_payload"] + n * self._us_per_byte)
        if len(self._ack_fifo) >= FIFO_DEPTH:
            return False
        self._ack_fifo.append((pipe, bytes(buf)))
        return True

    def flush_tx(self) -> None:
        """Drop the queued ACK payloads and the payload being sent: pending retransmissions
        stop and the radio returns to standby without TX_DS or MAX_RT (send_done() is None).
        A packet already on air finishes, and no ACK for it is awaited."""
        self._spend(self._cost["flush_tx"])
        self._ack_fifo.clear()
        if self._mode == TX:
            self._attempt += 1
            self._ack_inflight = None
            self._mode = STANDBY
            if self._on_air is not None:
                self._busy_until_us = max(self._busy_until_us, self._on_air.end_us)
                self._on_air = None

    def flush_rx(self) -> None:
        self._spend(self._cost["flush_rx"])
        self._rx_fifo.clear()

    def observe_tx(self) -> tuple[int, int]:
        self._spend(self._cost["observe_tx"])
        return self._plos_cnt, self._arc_cnt

    def irq(self, handler: Callable[[int], None] | None) -> None:
        self._handler = handler

    def power_up(self) -> None:
        t = self._spend(self._cost["power_up"])
        if self._mode == OFF:
            self._mode = STANDBY
            self._ready_us = ceil(t) + self._power_up_us

    def power_down(self) -> None:
        self._spend(self._cost["power_down"])
        self._halt()
        self._mode = OFF

    # ----- introspection (tests, CLI) -----

    @property
    def mode(self) -> str:
        """The chip's state now: 'power-down', 'standby', 'tx_settling', 'tx', 'rx_settling' or
        'rx'. During a send: TX settling, on air, RX settling and listening for the ACK, standby
        while waiting out ARD. A node switched off reads 'power-down'."""
        if not self._node._powered or self._mode == OFF:
            return "power-down"
        now = self._sim._now
        if self._mode == RX:
            return "rx_settling" if now < self._rx_since_us else "rx"
        if self._mode == STANDBY:
            return "standby"
        if self._on_air is not None:
            return "tx"
        if self._tx_begin_us - self._settling_us <= now < self._tx_begin_us:
            return "tx_settling"
        if self._tx_end_us >= self._tx_begin_us:  # this attempt has been on air
            if now < self._tx_end_us + self._settling_us:
                return "rx_settling"
            if now <= self._tx_end_us + self._ack_timeout_us or self._ack_inflight is not None:
                return "rx"
        return "standby"

    @property
    def channel(self) -> int:
        return self._channel

    @property
    def busy_until_us(self) -> float:
        """The node's MCU is busy with radio calls until then (its SPI/MCU cursor)."""
        return self._cursor_us

    # ----- engine side -----

    def _check_address(self, address: bytes) -> bytes:
        if not isinstance(address, (bytes, bytearray, memoryview)):
            raise ValueError(f"address must be bytes, got {type(address).__name__}")
        address = bytes(address)
        if len(address) != self._address_width:
            raise ValueError(
                f"address must be {self._address_width} bytes (profile address width), "
                f"got {len(address)}"
            )
        return address

    def _spend(self, cost_us: float) -> float:
        now = self._sim._now
        t = self._cursor_us
        if t < now:
            t = now
        t += cost_us
        self._cursor_us = t
        return t

    def _raise_irq(self, t_us: int, flags: int) -> None:
        self._sim._push(t_us + self._irq_latency_us, self._irq, flags | (self._gen << 8))

    def _irq(self, arg: int) -> None:
        if arg >> 8 != self._gen:
            return
        handler = self._handler
        if handler is not None:
            handler(arg & 0xFF)

    def _halt(self) -> None:
        """Stop whatever the chip does: TX attempts, listening, an ACK on air."""
        self._attempt += 1
        self._rx_epoch += 1
        self._ack_inflight = None
        if self._on_air is not None:
            self._on_air.aborted = True
            self._on_air = None
        if self._mode == TX:
            self._mode = STANDBY

    def _switch_off(self) -> None:
        self._mode_before_off = STANDBY if self._mode == TX else self._mode
        self._halt()
        self._gen += 1
        self._rx_fifo.clear()
        self._ack_fifo.clear()
        self._last_rx.clear()
        self._last_ack.clear()
        self._ack_unconfirmed.clear()
        self._result = None
        self._plos_cnt = self._arc_cnt = 0

    def _switch_on(self) -> None:
        now = self._sim._now
        self._mode = self._mode_before_off
        self._cursor_us = now
        self._ready_us = now + self._power_up_us
        self._busy_until_us = 0
        if self._mode == RX:
            self._rx_since_us = self._ready_us + self._settling_us

    def _tx_start(self, attempt: int) -> None:
        if attempt != self._attempt:
            return
        self._ack_inflight = None
        self._on_air = self._sim._start_transmission(
            self, self._payload, self._tx_address, self._no_ack, None
        )

    def _tx_finished(self, tx: Transmission) -> None:
        """Our packet left the air: done (NO_ACK) or wait for the ACK."""
        now = self._sim._now
        if tx.no_ack:
            self._finish(SEND_OK, TX_DS)
            return
        self._tx_end_us = now
        self._sim._push(now + self._ack_timeout_us, self._ack_timeout, self._attempt)

    def _ack_timeout(self, attempt: int) -> None:
        if attempt == self._attempt and self._ack_inflight is None and self._result is None:
            self._attempt_failed()

    def _attempt_failed(self) -> None:
        if self._arc_cnt < self._arc:
            self._arc_cnt += 1
            self._attempt += 1
            self._ack_inflight = None
            restart = self._tx_end_us + self._ard_us
            now = self._sim._now
            if restart < now:
                restart = now
            self._sim._note("retransmit", self)
            self._tx_begin_us = restart + self._settling_us
            self._sim._push(self._tx_begin_us, self._tx_start, self._attempt)
        else:
            if self._plos_cnt < PLOS_MAX:
                self._plos_cnt += 1
            self._sim._note("max_rt", self)
            self._finish(SEND_FAILED, MAX_RT)

    def _ack_received(self, payload: bytes) -> None:
        flags = TX_DS
        if payload:
            if len(self._rx_fifo) < FIFO_DEPTH:
                self._rx_fifo.append(payload)
                flags |= RX_DR
            else:
                self._sim._dropped_at(self, payload, "rx_fifo_full")
        self._finish(SEND_OK, flags)

    def _finish(self, result: int, flags: int) -> None:
        self._result = result
        self._mode = STANDBY
        self._attempt += 1
        self._ack_inflight = None
        self._raise_irq(self._sim._now, flags)

    def _accept(self, pipe: int, tx: Transmission, payload: bytes) -> str | None:
        """A packet reached this PRX intact: the chip's duplicate check, FIFO and auto-ACK.
        Returns None when delivered, else the cause it was not."""
        last = self._last_rx.get(pipe)
        duplicate = last is not None and last[0] == tx.pid and last[1] == payload
        if duplicate:
            if not tx.no_ack:
                self._send_ack(tx, self._last_ack.get(pipe, b""))
            return "duplicate"
        if len(self._rx_fifo) >= FIFO_DEPTH:
            return "rx_fifo_full"
        self._rx_fifo.append(payload)
        self._last_rx[pipe] = (tx.pid, payload)
        flags = RX_DR
        if pipe in self._ack_unconfirmed:
            self._ack_unconfirmed.discard(pipe)
            flags |= TX_DS  # a new packet confirms the previous ACK payload arrived
        self._raise_irq(self._sim._now, flags)
        if not tx.no_ack:
            ack_payload = b""
            for i, (ack_pipe, queued) in enumerate(self._ack_fifo):
                if ack_pipe == pipe:
                    del self._ack_fifo[i]
                    ack_payload = queued
                    self._ack_unconfirmed.add(pipe)
                    break
            self._last_ack[pipe] = ack_payload
            self._send_ack(tx, ack_payload)
        return None

    def _send_ack(self, tx: Transmission, payload: bytes) -> None:
        start = self._sim._now + self._settling_us
        ack_end = start + self._sim._air_us[len(payload)]
        if ack_end > self._busy_until_us:
            self._busy_until_us = ack_end
        if self._mode == RX:
            self._rx_epoch += 1
            self._rx_since_us = ack_end + self._settling_us
        self._sim._push(start, self._ack_start, (tx.src, tx.src._attempt, tx.address, payload,
                                                  self._gen))

    def _ack_start(self, arg: tuple[SimRadio, int, bytes, bytes, int]) -> None:
        ptx, attempt, address, payload, gen = arg
        if gen != self._gen or not self._node._powered:
            return
        tx = self._sim._start_transmission(self, payload, address, True, ptx)
        tx.ack_attempt = attempt
        self._on_air = tx
        if ptx._attempt == attempt and ptx._result is None:
            ptx._ack_inflight = tx
