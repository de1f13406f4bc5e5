# portable: the nRF24L01+ driver of the robot image and the board image
"""The project's nRF24L01+ driver: the radio interface of docs/radio_interface.md over a real chip.

Hardware comes in through the constructor (micropython-lib style): a `machine.SPI` bus (mode 0,
up to 10 MHz; the caller sets its clock), and `machine.Pin` objects for CSN and CE (outputs) and
IRQ (input, active low). The driver is IRQ-driven: the chip's IRQ line calls `_on_irq`, which
reads and clears STATUS in one transaction, ends a transmission (CE low) and hands the flags to
the handler given to `irq()`. Nothing in it sleeps or busy-waits; without an IRQ pin,
`send_done()` polls STATUS instead. Buffers are preallocated; `recv_into` reads a payload
without allocating (`recv` returns a copy).

Policy, as the schedulers want it: every pipe uses dynamic payloads and may carry ACK payloads,
NO_ACK is allowed per packet; a packet the chip gave up on (MAX_RT) is flushed, so the next
send is the newest command, never a stale one; pipe 0 is opened for ACKs only while a
transmission that wants one is pending. Power-up takes the chip's Tpd2stby (1.5 ms with a
crystal): the caller waits that long after construction or `power_up()` before relying on
the radio (CE is level-sensitive, so a transmission or listening asked for earlier starts then).

Not here: the carrier-wave test modes, RF output power (left at the reset value, 0 dBm),
static payload lengths, the non-plus part's ACTIVATE.
"""

from protocol.compat import const
from protocol.radio import (
    CHANNEL_MAX,
    DATA_RATES_BPS,
    IRQ_MASK,
    MAX_PAYLOAD_BYTES,
    MAX_RT,
    PIPE_COUNT,
    RESET_CHANNEL,
    SEND_FAILED,
    SEND_OK,
    TX_DS,
)

_CONFIG = const(0x00)
_EN_AA = const(0x01)
_EN_RXADDR = const(0x02)
_SETUP_AW = const(0x03)
_SETUP_RETR = const(0x04)
_RF_CH = const(0x05)
_RF_SETUP = const(0x06)
_STATUS = const(0x07)
_OBSERVE_TX = const(0x08)
_RPD = const(0x09)
_RX_ADDR_P0 = const(0x0A)
_TX_ADDR = const(0x10)
_DYNPD = const(0x1C)
_FEATURE = const(0x1D)

_W_REGISTER = const(0x20)
_R_RX_PL_WID = const(0x60)
_R_RX_PAYLOAD = const(0x61)
_W_TX_PAYLOAD = const(0xA0)
_W_ACK_PAYLOAD = const(0xA8)
_W_TX_PAYLOAD_NOACK = const(0xB0)
_FLUSH_TX = const(0xE1)
_FLUSH_RX = const(0xE2)
_NOP = const(0xFF)

_PWR_UP = const(0x02)
_PRIM_RX = const(0x01)
_EN_CRC = const(0x08)
_CRCO = const(0x04)
_FEATURES = const(0x07)  # EN_DPL | EN_ACK_PAY | EN_DYN_ACK
_ALL_PIPES = const(0x3F)
_RX_EMPTY = const(7)  # STATUS.RX_P_NO when the RX FIFO is empty
_TX_FULL = const(0x01)
_RF_PWR_0DBM = const(0x06)


class NRF24L01:
    """One nRF24L01+ on `spi` with `csn`, `ce` and (optionally) `irq` pins."""

    def __init__(self, spi, csn, ce, irq=None, data_rate_bps=2_000_000, address_width=5,
                 crc_bytes=2, ard_us=250, arc=3, channel=RESET_CHANNEL):
        if data_rate_bps not in DATA_RATES_BPS:
            raise ValueError("data rate must be 250000, 1000000 or 2000000 bit/s")
        if not 3 <= address_width <= 5:
            raise ValueError("address width must be 3..5 bytes")
        if crc_bytes not in (1, 2):
            raise ValueError("CRC must be 1 or 2 bytes (auto-ACK needs a CRC)")
        self._xfer = spi.write_readinto
        self._csn = csn.value  # bound methods: one lookup at construction, not per call
        self._ce = ce.value
        self._irq_pin = irq
        self._out = bytearray(1 + MAX_PAYLOAD_BYTES)
        self._in = bytearray(1 + MAX_PAYLOAD_BYTES)
        self._out_mv = memoryview(self._out)
        self._in_mv = memoryview(self._in)
        self._address_width = address_width
        self._handler = None
        self._sending = False
        self._result = None
        self._listening = False
        self._pipes = 0  # EN_RXADDR shadow (pipe 0 is managed by the driver)
        self._p0_for_rx = False
        self._p1 = None  # pipe 1's address: pipes 2-5 share its upper bytes
        csn.init(csn.OUT, value=1)
        ce.init(ce.OUT, value=0)
        self._config = _EN_CRC | (_CRCO if crc_bytes == 2 else 0) | _PWR_UP
        rate = 0x20 if data_rate_bps == 250_000 else 0x08 if data_rate_bps == 2_000_000 else 0
        self._write_reg(_SETUP_AW, address_width - 2)
        self._write_reg(_RF_SETUP, rate | _RF_PWR_0DBM)
        self._write_reg(_FEATURE, _FEATURES)
        self._write_reg(_DYNPD, _ALL_PIPES)
        self._write_reg(_EN_AA, _ALL_PIPES)
        self._write_reg(_EN_RXADDR, 0)
        self.set_retries(ard_us, arc)
        self.set_channel(channel)
        self._command(_FLUSH_RX)
        self._command(_FLUSH_TX)
        self._write_reg(_STATUS, IRQ_MASK)
        self._write_reg(_CONFIG, self._config)
        if irq is not None:
            irq.init(irq.IN)
            irq.irq(handler=self._on_irq, trigger=irq.IRQ_FALLING)

    # ----- SPI -----

    def _transfer(self, n):
        """One CSN-framed transaction of `n` bytes from `_out`; STATUS is `_in[0]` after."""
        self._csn(0)
        self._xfer(self._out_mv[:n], self._in_mv[:n])
        self._csn(1)
        return self._in[0]

    def _command(self, command):
        self._out[0] = command
        return self._transfer(1)

    def _write_reg(self, reg, value):
        self._out[0] = _W_REGISTER | reg
        self._out[1] = value
        return self._transfer(2)

    def _read_reg(self, reg):
        self._out[0] = reg
        self._out[1] = _NOP
        self._transfer(2)
        return self._in[1]

    def _write_bytes(self, command, data):
        n = len(data)
        self._out[0] = command
        self._out_mv[1 : 1 + n] = data
        return self._transfer(1 + n)

    def _check_address(self, address):
        if len(address) != self._address_width:
            raise ValueError(f"address must be {self._address_width} bytes")

    # ----- the radio interface -----

    def set_channel(self, channel):
        if not 0 <= channel <= CHANNEL_MAX:
            raise ValueError("channel must be 0..125")
        self._write_reg(_RF_CH, channel)

    def open_tx_pipe(self, address):
        """Send to `address`; pipe 0 takes the same address, for the ACKs."""
        self._check_address(address)
        self._write_bytes(_W_REGISTER | _TX_ADDR, address)
        self._write_bytes(_W_REGISTER | _RX_ADDR_P0, address)
        self._p0_for_rx = False

    def open_rx_pipe(self, pipe, address):
        """Listen on `pipe` (0..5) at `address`; pipes 2-5 must share pipe 1's upper bytes."""
        if not 0 <= pipe < PIPE_COUNT:
            raise ValueError("pipe must be 0..5")
        self._check_address(address)
        if pipe >= 2:
            if self._p1 is None or bytes(address[1:]) != self._p1[1:]:
                raise ValueError("pipes 2-5 share pipe 1's upper address bytes: open pipe 1 first")
            self._write_reg(_RX_ADDR_P0 + pipe, address[0])
        else:
            self._write_bytes(_W_REGISTER | (_RX_ADDR_P0 + pipe), address)
            if pipe == 1:
                self._p1 = bytes(address)
            else:
                self._p0_for_rx = True
        self._pipes |= 1 << pipe
        self._write_reg(_EN_RXADDR, self._pipes)

    def set_retries(self, ard_us, arc):
        if not 250 <= ard_us <= 4000 or ard_us % 250:
            raise ValueError("ARD must be 250..4000 us in 250 us steps")
        if not 0 <= arc <= 15:
            raise ValueError("ARC must be 0..15")
        self._write_reg(_SETUP_RETR, ((ard_us // 250 - 1) << 4) | arc)

    def start_listening(self):
        if self._sending:
            raise RuntimeError("start_listening while a transmission is in progress")
        if not self._config & _PWR_UP:
            raise RuntimeError("start_listening on a powered-down radio (power_up first)")
        if self._pipes & 1 and not self._p0_for_rx:
            self._pipes &= ~1
            self._write_reg(_EN_RXADDR, self._pipes)
        self._config |= _PRIM_RX
        self._write_reg(_CONFIG, self._config)
        self._ce(1)
        self._listening = True

    def stop_listening(self):
        self._ce(0)
        self._listening = False
        if self._config & _PRIM_RX:
            self._config &= ~_PRIM_RX
            self._write_reg(_CONFIG, self._config)

    def any(self):
        """The RX FIFO holds a packet."""
        return (self._command(_NOP) >> 1) & 7 != _RX_EMPTY

    def recv_into(self, buf):
        """Pop the oldest packet into `buf`; its length. RuntimeError on an empty FIFO."""
        self._out[0] = _R_RX_PL_WID
        self._out[1] = _NOP
        status = self._transfer(2)
        if (status >> 1) & 7 == _RX_EMPTY:
            raise RuntimeError("recv on an empty RX FIFO (check any() first)")
        n = self._in[1]
        if n > MAX_PAYLOAD_BYTES:
            self._command(_FLUSH_RX)  # a corrupted length: the datasheet says flush
            raise RuntimeError(f"the chip reported a payload of {n} bytes; RX FIFO flushed")
        self._out[0] = _R_RX_PAYLOAD
        for i in range(1, 1 + n):
            self._out[i] = _NOP
        self._transfer(1 + n)
        buf[:n] = self._in_mv[1 : 1 + n]
        return n

    def recv(self):
        buf = bytearray(MAX_PAYLOAD_BYTES)
        n = self.recv_into(buf)
        return bytes(buf[:n])

    def send_start(self, buf, no_ack=False):
        """Begin sending `buf` (1..32 B); TX_DS or MAX_RT ends it (130 us settling first)."""
        n = len(buf)
        if not 1 <= n <= MAX_PAYLOAD_BYTES:
            raise ValueError("payload must be 1..32 bytes")
        if self._sending:
            raise RuntimeError("send_start while a transmission is in progress")
        if not self._config & _PWR_UP:
            raise RuntimeError("send_start on a powered-down radio (power_up first)")
        if self._listening:
            self.stop_listening()
        if not no_ack and not self._pipes & 1:
            self._pipes |= 1
            self._write_reg(_EN_RXADDR, self._pipes)
        self._sending = True
        self._result = None
        self._write_bytes(_W_TX_PAYLOAD_NOACK if no_ack else _W_TX_PAYLOAD, buf)
        self._ce(1)

    def send_done(self):
        """None while sending; SEND_OK or SEND_FAILED once it ended (or None if never sent)."""
        if self._sending and self._irq_pin is None and self._command(_NOP) & (TX_DS | MAX_RT):
            self._ce(0)  # before MAX_RT is cleared (see _on_irq)
            self._service(self._write_reg(_STATUS, IRQ_MASK))
        return self._result

    def write_ack_payload(self, pipe, buf):
        """Queue `buf` for the next ACK on `pipe`; False if the 3-deep TX FIFO was full."""
        if not 0 <= pipe < PIPE_COUNT:
            raise ValueError("pipe must be 0..5")
        if len(buf) > MAX_PAYLOAD_BYTES:
            raise ValueError("ACK payload must be 0..32 bytes")
        return not self._write_bytes(_W_ACK_PAYLOAD | pipe, buf) & _TX_FULL

    def flush_tx(self):
        """Drop the TX FIFO: a pending transmission ends with no TX_DS or MAX_RT."""
        self._command(_FLUSH_TX)
        if self._sending:
            self._sending = False
            self._ce(0)

    def flush_rx(self):
        self._command(_FLUSH_RX)

    def observe_tx(self):
        """(PLOS_CNT, ARC_CNT) from OBSERVE_TX."""
        value = self._read_reg(_OBSERVE_TX)
        return value >> 4, value & 0x0F

    def carrier(self):
        """RPD: a carrier above -64 dBm was heard on the channel while listening."""
        return self._read_reg(_RPD) & 1 == 1

    def irq(self, handler):
        """`handler(flags)` with the STATUS bits (RX_DR, TX_DS, MAX_RT) on each interrupt."""
        self._handler = handler

    def power_up(self):
        if not self._config & _PWR_UP:
            self._config |= _PWR_UP
            self._write_reg(_CONFIG, self._config)

    def power_down(self):
        self._ce(0)
        self._sending = False
        self._listening = False
        self._config &= ~(_PWR_UP | _PRIM_RX)
        self._write_reg(_CONFIG, self._config)

    # ----- interrupts -----

    def _on_irq(self, pin):
        if self._sending:
            # The interrupt ends the transmission (TX_DS or MAX_RT; with PRIM_RX off, RX_DR comes
            # only with an ACK payload). CE goes low before MAX_RT is cleared: with CE high the
            # chip would send the failed payload again at once, ARC_CNT restarted.
            self._ce(0)
        self._service(self._write_reg(_STATUS, IRQ_MASK))

    def _service(self, status):
        """STATUS was read (and its flags cleared) by the same transaction: act on it."""
        flags = status & IRQ_MASK
        if not flags:
            return
        if self._sending and flags & (TX_DS | MAX_RT) and not self._config & _PRIM_RX:
            self._sending = False
            if flags & MAX_RT:
                self._command(_FLUSH_TX)  # newest wins: never resend a stale payload later
                self._result = SEND_FAILED
            else:
                self._result = SEND_OK
        handler = self._handler
        if handler is not None:
            handler(flags)
