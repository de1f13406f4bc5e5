# portable: the register-level chip also runs under MicroPython (the image heap runs)
"""One nRF24L01+ at register level: SPI framed by CSN, the register file, CE and IRQ pins, the
TX/RX FIFOs and the Enhanced ShockBurst state machine, as the Nordic nRF24L01+ Product
Specification v1.0 describes them (sections 6-9).

A chip sits on an air: the discrete-event simulator (sim_radio.engine.Simulator) or the small
portable air of the image heap runs. The air owns time (`_now`, `_push`) and the channel (who
hears a packet, collisions, loss, faults); the chip owns everything on its side of the antenna.
A driver reaches it only through the node's SPI bus and pins (sim_radio.bus), which charge the
node's MCU time; every command takes effect at the instant its transaction ends, CE edges at the
instant of the pin write.

Not modelled: RF power and LNA (RF_PWR, LNA_HCURR are stored and ignored), the carrier-wave test
modes (CONT_WAVE, PLL_LOCK), the non-plus part (ACTIVATE is ignored, as on the + part), power
consumption, register writes outside standby being undefined (they take effect at once here),
SPI bit errors. A receiver hears a packet only if its data rate, address width and CRC length
equal the sender's (otherwise the packet is noise to it: it sets RPD, nothing else).
"""

from protocol.compat import const
from protocol.radio import (
    FIFO_DEPTH,
    IRQ_MASK,
    MAX_PAYLOAD_BYTES,
    MAX_RT,
    PIPE_COUNT,
    RX_DR,
    TX_DS,
    air_bits,
    air_time_us,
)

# Registers (section 9.1).
CONFIG = const(0x00)
EN_AA = const(0x01)
EN_RXADDR = const(0x02)
SETUP_AW = const(0x03)
SETUP_RETR = const(0x04)
RF_CH = const(0x05)
RF_SETUP = const(0x06)
STATUS = const(0x07)
OBSERVE_TX = const(0x08)
RPD = const(0x09)
RX_ADDR_P0 = const(0x0A)
RX_ADDR_P1 = const(0x0B)
TX_ADDR = const(0x10)
RX_PW_P0 = const(0x11)
FIFO_STATUS = const(0x17)
DYNPD = const(0x1C)
FEATURE = const(0x1D)
REGISTER_COUNT = const(0x1E)

# CONFIG bits.
EN_CRC = const(0x08)
CRCO = const(0x04)
PWR_UP = const(0x02)
PRIM_RX = const(0x01)
# FEATURE bits.
EN_DPL = const(0x04)
EN_ACK_PAY = const(0x02)
EN_DYN_ACK = const(0x01)

# Commands (section 8.3.1).
R_REGISTER = const(0x00)
W_REGISTER = const(0x20)
R_RX_PL_WID = const(0x60)
R_RX_PAYLOAD = const(0x61)
W_TX_PAYLOAD = const(0xA0)
W_ACK_PAYLOAD = const(0xA8)
W_TX_PAYLOAD_NOACK = const(0xB0)
FLUSH_TX = const(0xE1)
FLUSH_RX = const(0xE2)
REUSE_TX_PL = const(0xE3)
ACTIVATE = const(0x50)
NOP = const(0xFF)

# Datasheet reset values of the one-byte registers 0x00-0x1D (0 where reserved).
_RESET = (
    0x08, 0x3F, 0x03, 0x03, 0x03, 0x02, 0x0E, 0x0E, 0x00, 0x00, 0, 0, 0xC3, 0xC4, 0xC5, 0xC6,
    0, 0, 0, 0, 0, 0, 0, 0x11, 0, 0, 0, 0, 0x00, 0x00,
)
_WRITABLE = (
    0x7F, 0x3F, 0x3F, 0x03, 0xFF, 0x7F, 0xBF, 0x70, 0, 0, 0, 0, 0xFF, 0xFF, 0xFF, 0xFF,
    0, 0x3F, 0x3F, 0x3F, 0x3F, 0x3F, 0x3F, 0, 0, 0, 0, 0, 0x3F, 0x07,
)
_ZEROS = bytes(64)
_FLOATING = b"\xff" * 64
SETTLING_US = const(130)  # Tstby2a: standby -> TX or RX, and every RX <-> TX turn
CE_PULSE_MIN_US = const(10)  # Thce: a shorter CE pulse starts no transmission
RPD_VALID_US = const(40)  # AGC time after RX settling before RPD is valid
PLOS_MAX = const(15)

# States (section 6.1.1). TX covers settling, the packet on air, the ACK wait and ARD.
POWER_DOWN = const(0)
START_UP = const(1)
STANDBY_I = const(2)
STANDBY_II = const(3)
RX = const(4)
TX = const(5)
STATE_NAMES = ("power-down", "start-up", "standby-I", "standby-II", "rx", "tx")


def _ceil_us(bits, rate_bps):
    return (bits * 1_000_000 + rate_bps - 1) // rate_bps


class Nrf24Chip:
    """The chip. `spi_*`, `ce` and `irq_listener` are the node's wiring (sim_radio.bus); the
    `_`-methods the air calls are its side of the antenna."""

    def __init__(self, air, node, power_up_us=1500):
        self._sim = air
        self._node = node
        self._power_up_us = power_up_us
        self.irq_listener = None  # called with the time the IRQ pin falls
        self.trace = None  # optional callback(kind, t_us): "ce_rise", "irq" (tests, timing)
        self._por()

    def _por(self):
        """Power-on reset: datasheet register values, empty FIFOs, power-down."""
        self._regs = bytearray(_RESET)
        self._p0 = bytearray(b"\xe7\xe7\xe7\xe7\xe7")
        self._p1 = bytearray(b"\xc2\xc2\xc2\xc2\xc2")
        self._tx_addr = bytearray(b"\xe7\xe7\xe7\xe7\xe7")
        self._flags = 0
        self._rx_fifo = []  # [pipe, payload]
        self._tx_fifo = []  # [payload, no_ack, ack_pipe (-1: a TX payload)]
        self._reuse = False
        self._plos_cnt = 0
        self._arc_cnt = 0
        self._state = POWER_DOWN
        self._ready_us = 0
        self._ce = 0
        self._ce_rise_us = 0
        self._ce_gen = 0
        self._irq_low = False
        # SPI transaction in progress
        self._selected = False
        self._cmd = -1
        self._pos = 0
        self._wbuf = bytearray(MAX_PAYLOAD_BYTES)
        self._wlen = 0
        # Air-side state
        self._channel = 2
        self._rx_since_us = 0
        self._rx_epoch = 0
        self._rpd_from_us = 0
        self._attempt = 0
        self._pid = 0
        self._entry = None
        self._payload = b""
        self._no_ack = False
        self._tx_begin_us = 0
        self._tx_end_us = -1
        self._ack_inflight = None
        self._on_air = None
        self._busy_until_us = 0
        self._last_rx = [None] * PIPE_COUNT  # (pid, payload) per pipe, for duplicates
        self._last_ack = [b""] * PIPE_COUNT
        self._ack_unconfirmed = 0  # pipes whose ACK payload awaits a new packet (bitmask)
        self._air_key = 0
        self._air = None
        self._rx_addresses = None
        self._tx_address = None
        self._settings_changed()

    # ----- SPI, framed by CSN -----

    def spi_select(self):
        self._selected = True
        self._cmd = -1
        self._pos = 0
        self._wlen = 0

    def spi_transfer(self, mosi, miso, n, t_us):
        """Clock `n` bytes: `mosi[i]` in, `miso[i]` out (either may be None)."""
        if not self._selected:
            if miso is not None:
                miso[0:n] = _FLOATING[:n]  # MISO floats high with CSN high
            return
        if self._cmd < 0:
            cmd = 0xFF if mosi is None else mosi[0]
            self._cmd = cmd
            if miso is not None:
                miso[0] = self._status()
            if n == 1:
                self._pos = 1
                return
            i = 1
            index = 0
        else:
            cmd = self._cmd
            i = 0
            index = self._pos - 1  # data byte index of the first byte here
        count = n - i
        self._pos = index + 1 + count
        if cmd >= W_REGISTER and cmd != R_RX_PAYLOAD and cmd != R_RX_PL_WID:
            wlen = self._wlen
            m = MAX_PAYLOAD_BYTES - wlen
            if count < m:
                m = count
            if m > 0 and mosi is not None:
                self._wbuf[wlen : wlen + m] = mosi[i : i + m]
                self._wlen = wlen + m
            if miso is not None:
                miso[i:n] = _ZEROS[:count]
            return
        if miso is None:
            return
        if cmd < W_REGISTER:  # R_REGISTER
            reg = cmd & 0x1F
            for k in range(count):
                miso[i + k] = self._read_byte(reg, index + k)
            return
        data = b""
        if self._rx_fifo:
            payload = self._rx_fifo[0][1]
            if cmd == R_RX_PAYLOAD:
                data = payload[index : index + count]
            elif index == 0:
                data = bytes((len(payload),))
        m = len(data)
        miso[i : i + m] = data
        if i + m < n:
            miso[i + m : n] = _ZEROS[: n - i - m]

    def spi_deselect(self, t_us):
        if not self._selected:
            return
        self._selected = False
        if self._cmd >= 0:
            self._execute(self._cmd, t_us)

    def _read_byte(self, reg, index):
        if reg == RX_ADDR_P0:
            return self._p0[index] if index < 5 else 0
        if reg == RX_ADDR_P1:
            return self._p1[index] if index < 5 else 0
        if reg == TX_ADDR:
            return self._tx_addr[index] if index < 5 else 0
        if index:
            return 0
        if reg >= REGISTER_COUNT:
            return 0
        if reg == STATUS:
            return self._status()
        if reg == OBSERVE_TX:
            return (self._plos_cnt << 4) | self._arc_cnt
        if reg == RPD:
            return 1 if self._rpd_now() else 0
        if reg == FIFO_STATUS:
            return self._fifo_status()
        return self._regs[reg]

    def _execute(self, cmd, t):
        n = self._wlen
        if 0x20 <= cmd < 0x40:
            if n:
                self._write_register(cmd & 0x1F, n, t)
        elif cmd == R_RX_PAYLOAD:
            if self._rx_fifo and self._pos - 1 >= len(self._rx_fifo[0][1]):
                self._rx_fifo.pop(0)  # popped only once fully read
        elif cmd == W_TX_PAYLOAD or cmd == W_TX_PAYLOAD_NOACK:
            no_ack = cmd == W_TX_PAYLOAD_NOACK
            if n and (not no_ack or self._regs[FEATURE] & EN_DYN_ACK):
                self._push_tx(bytes(self._wbuf[:n]), no_ack, -1, t)
        elif W_ACK_PAYLOAD <= cmd <= W_ACK_PAYLOAD + 5:
            if self._regs[FEATURE] & EN_ACK_PAY:
                self._push_tx(bytes(self._wbuf[:n]), False, cmd - W_ACK_PAYLOAD, t)
        elif cmd == FLUSH_TX:
            self._flush_tx()
        elif cmd == FLUSH_RX:
            self._rx_fifo = []
        elif cmd == REUSE_TX_PL:
            if self._tx_fifo:
                self._reuse = True
        # ACTIVATE (0x50 + 0x73), NOP, R_RX_PL_WID and reserved commands change nothing.

    def _write_register(self, reg, n, t):
        buf = self._wbuf
        if reg == RX_ADDR_P0 or reg == RX_ADDR_P1 or reg == TX_ADDR:
            target = self._p0 if reg == RX_ADDR_P0 else self._p1 if reg == RX_ADDR_P1 else self._tx_addr
            for i in range(min(n, 5)):
                target[i] = buf[i]
            if reg != TX_ADDR:
                self._settings_changed()
            return
        if reg >= REGISTER_COUNT or not _WRITABLE[reg]:
            return
        value = buf[0] & _WRITABLE[reg]
        if reg == STATUS:
            self._set_flags(self._flags & ~value & IRQ_MASK, t)
            if value & MAX_RT:
                self._update(t)  # a cleared MAX_RT lets a held-high CE go on
            return
        old = self._regs[reg]
        self._regs[reg] = value
        if reg == CONFIG:
            self._config_changed(old, value, t)
        elif reg == RF_CH:
            self._plos_cnt = 0  # writing RF_CH resets PLOS_CNT
            self._settings_changed()
            if self._state == RX:
                self._enter_rx(t)  # a new channel: settle again
        elif reg == RF_SETUP or reg == SETUP_AW or reg == EN_RXADDR or reg == EN_AA:
            self._settings_changed()
        # CONFIG's IRQ masks change the pin level at once
        self._drive_irq(t)

    def _config_changed(self, old, value, t):
        if value & PWR_UP and not old & PWR_UP:
            self._state = START_UP
            self._ready_us = t + self._power_up_us
            self._sim._push(self._ready_us, self._started, self._ready_us)
        elif old & PWR_UP and not value & PWR_UP:
            self._halt()
            self._state = POWER_DOWN
        elif (old ^ value) & PRIM_RX and self._state != POWER_DOWN and self._state != START_UP:
            self._halt()
            self._state = STANDBY_I
            self._update(t)
        if (old ^ value) & (EN_CRC | CRCO):
            self._settings_changed()

    def _started(self, ready_us):
        if self._state == START_UP and ready_us == self._ready_us:
            self._state = STANDBY_I
            self._update(self._sim._now)

    # ----- status -----

    def _status(self):
        pipe = self._rx_fifo[0][0] if self._rx_fifo else 7
        full = 1 if len(self._tx_fifo) >= FIFO_DEPTH else 0
        return self._flags | (pipe << 1) | full

    def _fifo_status(self):
        tx = len(self._tx_fifo)
        rx = len(self._rx_fifo)
        return (
            (0x40 if self._reuse else 0)
            | (0x20 if tx >= FIFO_DEPTH else 0)
            | (0x10 if tx == 0 else 0)
            | (0x02 if rx >= FIFO_DEPTH else 0)
            | (0x01 if rx == 0 else 0)
        )

    def _rpd_now(self):
        """RPD: since RX settled, someone else's carrier was on our channel (every node hears
        every other above the -64 dBm threshold); valid from 40 us after settling."""
        if self._state != RX:
            return False
        now = self._sim._now
        if now < self._rpd_from_us:
            return False
        return self._sim._carrier(self._channel, self._rx_since_us, now, self)

    def _set_flags(self, flags, t):
        self._flags = flags
        self._drive_irq(t)

    def _drive_irq(self, t):
        low = bool(self._flags & ~self._regs[CONFIG] & IRQ_MASK)
        if low and not self._irq_low:
            self._irq_low = True
            if self.trace is not None:
                self.trace("irq", t)
            if self.irq_listener is not None:
                self.irq_listener(t)
        elif not low:
            self._irq_low = False

    @property
    def irq_level(self):
        """The IRQ pin: 0 (asserted) while an unmasked flag is set, else 1."""
        return 0 if self._irq_low else 1

    @property
    def state(self):
        return STATE_NAMES[self._state]

    # ----- pins -----

    def set_ce(self, level, t):
        level = 1 if level else 0
        if level == self._ce:
            return
        self._ce = level
        self._ce_gen += 1
        if level:
            self._ce_rise_us = t
            if self.trace is not None:
                self.trace("ce_rise", t)
            self._update(t)
        else:
            if self._state == RX:
                self._leave_rx()
                self._state = STANDBY_I
            elif self._state == STANDBY_II:
                self._state = STANDBY_I
            elif self._state == TX and t - self._ce_rise_us < CE_PULSE_MIN_US and self._on_air is None:
                self._halt()  # the pulse was too short: nothing goes on air
                self._state = STANDBY_I

    # ----- the state machine -----

    def _update(self, t):
        """From standby, go where CE, PRIM_RX and the TX FIFO lead (section 6.1.1); `t` is the
        instant that made the move possible (CE's rise, a payload written, start-up done)."""
        state = self._state
        if state != STANDBY_I and state != STANDBY_II:
            return
        if not self._ce:
            self._state = STANDBY_I
        elif self._regs[CONFIG] & PRIM_RX:
            self._state = RX
            self._enter_rx(t)
        elif self._flags & MAX_RT or self._next_tx_entry() is None:
            self._state = STANDBY_II
        else:
            self._begin_tx(t)

    def _next_tx_entry(self):
        for entry in self._tx_fifo:
            if entry[2] < 0:
                return entry
        return None

    def _begin_tx(self, t):
        entry = self._next_tx_entry()
        start = t if t > self._busy_until_us else self._busy_until_us
        self._state = TX  # from standby: nothing was being heard
        if entry is not self._entry or not self._reuse:
            self._pid = (self._pid + 1) & 3
        self._entry = entry
        self._payload = entry[0]
        self._no_ack = entry[1] or not self._regs[EN_AA] & 1
        self._tx_address = bytes(self._tx_addr[: self._aw])
        self._arc_cnt = 0
        self._attempt += 1
        self._tx_begin_us = int(start) + SETTLING_US
        self._sim._push(self._tx_begin_us, self._tx_start, self._attempt)

    def _enter_rx(self, t):
        start = t if t > self._busy_until_us else self._busy_until_us
        self._rx_epoch += 1
        self._rx_since_us = int(start) + SETTLING_US
        self._rpd_from_us = self._rx_since_us + RPD_VALID_US

    def _leave_rx(self):
        if self._state == RX:  # before the caller moves the state on
            self._rx_epoch += 1

    def _halt(self):
        """Stop whatever the chip does: TX attempts, listening, an ACK on air."""
        self._attempt += 1
        self._leave_rx()
        self._ack_inflight = None
        if self._on_air is not None:
            self._on_air.aborted = True
            self._on_air = None

    def _after_tx(self, t):
        """A packet is done (sent, acknowledged or given up): back to standby, and on."""
        self._state = STANDBY_II if self._ce else STANDBY_I
        self._update(t)

    def _push_tx(self, payload, no_ack, ack_pipe, t):
        if len(self._tx_fifo) >= FIFO_DEPTH:
            return  # the chip ignores a write to a full TX FIFO
        if ack_pipe < 0:
            self._reuse = False
        self._tx_fifo.append([payload, no_ack, ack_pipe])
        if self._state == STANDBY_II and ack_pipe < 0:
            self._update(t)

    def _flush_tx(self):
        self._tx_fifo = []
        self._reuse = False
        if self._state == TX:
            # pending retransmissions stop; a packet already on air finishes unacknowledged
            self._attempt += 1
            self._ack_inflight = None
            if self._on_air is not None:
                self._busy_until_us = max(self._busy_until_us, self._on_air.end_us)
                self._on_air = None
            self._state = STANDBY_II if self._ce else STANDBY_I

    def _pop_sent(self):
        """The current TX payload left the FIFO (unless REUSE_TX_PL keeps it)."""
        if self._reuse:
            return
        for i in range(len(self._tx_fifo)):
            if self._tx_fifo[i] is self._entry:
                del self._tx_fifo[i]
                return

    def _settings_changed(self):
        regs = self._regs
        aw = regs[SETUP_AW] & 3
        self._aw = aw + 2 if aw else 2  # '00' is illegal; the chip then uses 2 bytes
        setup = regs[RF_SETUP]
        self._rate_bps = 250_000 if setup & 0x20 else 2_000_000 if setup & 0x08 else 1_000_000
        config = regs[CONFIG]
        if config & EN_CRC or regs[EN_AA]:
            self._crc = 2 if config & CRCO else 1
        else:
            self._crc = 0
        self._channel = regs[RF_CH]
        key = (self._rate_bps, self._aw, self._crc)
        if key != self._air_key:
            self._air_key = key
            self._air = [air_time_us(self._aw, n, self._crc, self._rate_bps) for n in range(33)]
        self._ack_timeout_us = 500 if self._rate_bps == 250_000 else 250
        addresses = self.rx_addresses()
        if addresses != self._rx_addresses:
            self._rx_addresses = addresses
            self._sim._pipes_changed(self)

    def rx_addresses(self):
        """(pipe, address) of every enabled pipe, as the air matches them."""
        enabled = self._regs[EN_RXADDR]
        aw = self._aw
        found = []
        for pipe in range(PIPE_COUNT):
            if not enabled & (1 << pipe):
                continue
            if pipe == 0:
                address = bytes(self._p0[:aw])
            elif pipe == 1:
                address = bytes(self._p1[:aw])
            else:
                address = bytes((self._regs[RX_ADDR_P0 + pipe],)) + bytes(self._p1[1:aw])
            found.append((pipe, address))
        return found

    def _pipe_format_ok(self, pipe, tx):
        """The packet's length field is read the way this pipe expects (DPL or RX_PW_Pn)."""
        regs = self._regs
        dynamic = bool(regs[FEATURE] & EN_DPL and regs[DYNPD] & (1 << pipe))
        if dynamic != tx.dpl:
            return False
        return dynamic or len(tx.payload) == regs[RX_PW_P0 + pipe]

    def _sends_dpl(self):
        regs = self._regs
        return bool(regs[FEATURE] & EN_DPL and regs[DYNPD] & 1)

    def _hears_ack(self, address):
        return bool(self._regs[EN_RXADDR] & 1) and bytes(self._p0[: self._aw]) == address

    # ----- the air's side (called by the air at event times) -----

    def _tx_start(self, attempt):
        if attempt != self._attempt or self._state != TX:
            return
        self._ack_inflight = None
        self._on_air = self._sim._start_transmission(
            self, self._payload, self._tx_address, self._no_ack, None
        )

    def _tx_finished(self, tx):
        now = self._sim._now
        self._tx_end_us = now
        if tx.no_ack:
            self._pop_sent()
            self._finish(TX_DS)
            return
        self._sim._push(now + self._ack_timeout_us, self._ack_timeout, self._attempt)

    def _ack_timeout(self, attempt):
        if attempt == self._attempt and self._ack_inflight is None and self._state == TX:
            self._attempt_failed()

    def _attempt_failed(self):
        if self._arc_cnt < self._regs[SETUP_RETR] & 0x0F:
            self._arc_cnt += 1
            self._attempt += 1
            self._ack_inflight = None
            ard_us = ((self._regs[SETUP_RETR] >> 4) + 1) * 250
            restart = self._tx_end_us + ard_us
            now = self._sim._now
            if restart < now:
                restart = now
            self._sim._note("retransmit", self)
            self._tx_begin_us = restart + SETTLING_US
            self._sim._push(self._tx_begin_us, self._tx_start, self._attempt)
        else:
            if self._plos_cnt < PLOS_MAX:
                self._plos_cnt += 1
            self._sim._note("max_rt", self)
            self._finish(MAX_RT)  # the payload stays in the TX FIFO

    def _ack_received(self, payload):
        flags = TX_DS
        if payload:
            if len(self._rx_fifo) < FIFO_DEPTH:
                self._rx_fifo.append([0, payload])
                flags |= RX_DR
            else:
                self._sim._dropped_at(self, payload, "rx_fifo_full")
        self._pop_sent()
        self._finish(flags)

    def _finish(self, flags):
        now = self._sim._now
        self._attempt += 1
        self._ack_inflight = None
        self._set_flags(self._flags | flags, now)
        self._after_tx(now)

    def _accept(self, pipe, tx, payload):
        """A packet reached this PRX intact: the format, duplicate check, FIFO and auto-ACK.
        Returns None when delivered, else the cause it was not."""
        if not self._pipe_format_ok(pipe, tx):
            return "format"
        auto_ack = not tx.no_ack and self._regs[EN_AA] & (1 << pipe)
        last = self._last_rx[pipe]
        if last is not None and last[0] == tx.pid and last[1] == payload:
            if auto_ack:
                self._send_ack(tx, self._last_ack[pipe])
            return "duplicate"
        if len(self._rx_fifo) >= FIFO_DEPTH:
            return "rx_fifo_full"  # and no ACK: the PTX tries again
        self._rx_fifo.append([pipe, payload])
        self._last_rx[pipe] = (tx.pid, payload)
        now = self._sim._now
        flags = RX_DR
        bit = 1 << pipe
        if self._ack_unconfirmed & bit:
            self._ack_unconfirmed &= ~bit
            flags |= TX_DS  # a new packet confirms the previous ACK payload arrived
        self._set_flags(self._flags | flags, now)
        if auto_ack:
            ack_payload = b""
            for i in range(len(self._tx_fifo)):
                if self._tx_fifo[i][2] == pipe:
                    ack_payload = self._tx_fifo.pop(i)[0]
                    self._ack_unconfirmed |= bit
                    break
            self._last_ack[pipe] = ack_payload
            self._send_ack(tx, ack_payload)
        return None

    def _send_ack(self, tx, payload):
        start = self._sim._now + SETTLING_US
        air_us = self._ack_air_us(len(tx.payload), len(payload))
        ack_end = start + air_us
        if ack_end > self._busy_until_us:
            self._busy_until_us = ack_end
        if self._state == RX:
            self._rx_epoch += 1
            self._rx_since_us = ack_end + SETTLING_US
        self._sim._push(start, self._ack_start, (tx.src, tx.src._attempt, tx.address, payload,
                                                  self._node._gen, air_us))

    def _ack_air_us(self, data_len, ack_len):
        """Whole microseconds the ACK is on air: it ends at the exact end of packet + turnaround
        + ACK, rounded up once (at 2 Mbit/s every packet is a half microsecond over a whole one;
        the packet's own rounding up is not counted a second time)."""
        rate = self._rate_bps
        data_bits = air_bits(self._aw, data_len, self._crc)
        both_bits = data_bits + air_bits(self._aw, ack_len, self._crc)
        return _ceil_us(both_bits, rate) - _ceil_us(data_bits, rate)

    def _ack_start(self, arg):
        ptx, attempt, address, payload, gen, air_us = arg
        if gen != self._node._gen or not self._node._powered:
            return
        tx = self._sim._start_transmission(self, payload, address, True, ptx, air_us)
        tx.ack_attempt = attempt
        self._on_air = tx
        if ptx._attempt == attempt and ptx._state == TX and ptx._hears_ack(address):
            ptx._ack_inflight = tx

    def _deliver_late(self, pipe, payload):
        """A delayed copy (fault injection) arrives; None when taken, else the cause."""
        if self._state != RX or self._rx_since_us > self._sim._now:
            return "not_listening"
        if len(self._rx_fifo) >= FIFO_DEPTH:
            return "rx_fifo_full"
        self._rx_fifo.append([pipe, payload])
        self._set_flags(self._flags | RX_DR, self._sim._now)
        return None

    def _supply_lost(self):
        """The node's supply went or came back (`node._powered` says which). Off: the chip stops
        dead and what it held is lost, but the air still knows whose address it had, so a packet
        meant for it is dropped as "powered_off". On: a power-on reset (registers at their reset
        values, power-down)."""
        self._halt()
        if self._node._powered:
            self._por()
        else:
            self._state = POWER_DOWN
