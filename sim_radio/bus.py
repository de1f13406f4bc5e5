# portable: the node's wiring also runs under MicroPython (the image heap runs)
"""The wires between a node's MCU and its simulated nRF24L01+: the SPI bus and the CE, CSN and
IRQ pins, in the two shapes drivers are written for: MicroPython's `machine.SPI`/`machine.Pin`
and CircuitPython's `busio.SPI`/`digitalio.DigitalInOut` (Blinka on a PC).

Every call costs the node's MCU time, at its SPI clock: a byte is 8 / f_SCK, a CSN-framed
transaction adds the node's `spi_transaction_us` (CS toggling and the driver's call), a pin
write adds `gpio_write_us`, and the MCU's own work around a payload (`mcu_rx_us` after an
R_RX_PAYLOAD, `mcu_tx_us` after a W_TX_PAYLOAD) is charged when that transaction ends. The chip
sees each action at the node's clock after its cost (`node.spend`). A node run by a blocking
driver in a thread (sim_radio.host) first waits there for the simulator to catch up.

The node object provides `chip`, `spend(cost_us) -> t_us`, `us_per_byte`, `spi_transaction_us`,
`gpio_write_us`, `mcu_rx_us`, `mcu_tx_us`, `irq_latency_us`, `_air`, `_gen`, `_powered` and
`_sync` (None, or a callable(t_us) that waits for the simulator).
"""

from math import ceil

from protocol.compat import const

_R_RX_PAYLOAD = const(0x61)
_W_TX_PAYLOAD = const(0xA0)
_W_TX_PAYLOAD_NOACK = const(0xB0)
SPI_CLOCK_MAX_HZ = const(10_000_000)  # the chip's SPI limit


def _at(node, cost_us):
    """Spend `cost_us` of the node's MCU time; the instant (whole us) the action happens.
    (node.spend, inlined: this runs for every SPI transfer and pin write.)"""
    t = node.cursor_us
    now = node._air._now
    if t < now:
        t = now
    t += cost_us
    node.cursor_us = t
    t = ceil(t)
    if node._sync is not None:
        node._sync(t)
    return t


class SpiBus:
    """One SPI bus with the node's chip on it; CSN is the node's `csn` pin."""

    def __init__(self, node):
        self._node = node
        self._locked = False

    # machine.SPI
    def init(self, *args, **kwargs):
        baudrate = kwargs.get("baudrate")
        if baudrate is None and args and args[0] > 1:
            baudrate = args[0]
        if baudrate is not None:
            self._set_clock(baudrate)

    def deinit(self):
        self._locked = False

    def write(self, buf, start=0, end=None):
        end = len(buf) if end is None else end
        self._clock(memoryview(buf)[start:end], None, end - start)

    def read(self, nbytes, write=0):
        buf = bytearray(nbytes)
        self.readinto(buf, write)
        return bytes(buf)

    def readinto(self, buf, write=0, start=0, end=None, write_value=None):
        if write_value is not None:
            write = write_value
        end = len(buf) if end is None else end
        n = end - start
        out = bytearray(n)
        for i in range(n):
            out[i] = write
        self._clock(out, memoryview(buf)[start:end], n)

    def write_readinto(self, out_buf, in_buf, out_start=0, out_end=None, in_start=0, in_end=None):
        if out_start or in_start or out_end is not None or in_end is not None:
            out_end = len(out_buf) if out_end is None else out_end
            in_end = len(in_buf) if in_end is None else in_end
            out_buf = memoryview(out_buf)[out_start:out_end]
            in_buf = memoryview(in_buf)[in_start:in_end]
        n = len(out_buf)
        if n != len(in_buf):
            raise ValueError("write_readinto needs buffers of equal length")
        self._clock(out_buf, in_buf, n)

    # busio.SPI
    def try_lock(self):
        if self._locked:
            return False
        self._locked = True
        return True

    def unlock(self):
        self._locked = False

    def configure(self, baudrate=100000, polarity=0, phase=0, bits=8):
        if polarity or phase or bits != 8:
            raise ValueError("the nRF24L01+ needs SPI mode 0 with 8-bit words")
        self._set_clock(baudrate)

    @property
    def frequency(self):
        return round(8_000_000 / self._node.us_per_byte)

    def _set_clock(self, baudrate):
        if baudrate <= 0:
            raise ValueError("SPI baudrate must be positive")
        self._node.us_per_byte = 8_000_000 / min(baudrate, SPI_CLOCK_MAX_HZ)

    def _clock(self, mosi, miso, n):
        node = self._node
        if not node._powered:
            return
        t = _at(node, n * node.us_per_byte)
        node.chip.spi_transfer(mosi, miso, n, t)


class Pin:
    """A `machine.Pin` wired to the chip: `ce` and `csn` are outputs, `irq` the chip's IRQ."""

    IN = const(0)
    OUT = const(1)
    IRQ_RISING = const(1)
    IRQ_FALLING = const(2)

    def __init__(self, node, line):
        if line not in ("ce", "csn", "irq"):
            raise ValueError("line must be 'ce', 'csn' or 'irq'")
        self._node = node
        self._line = line
        self._level = 1 if line == "csn" else 0
        self._handler = None
        # one `value` per line (an instance attribute), so the hot path has no branch on it
        self.value = self._ce_value if line == "ce" else (
            self._csn_value if line == "csn" else self._irq_value)

    def init(self, mode=-1, pull=-1, value=None, **kwargs):
        if value is not None:
            self.value(value)

    def _ce_value(self, level=None):
        if level is None:
            return self._level
        level = 1 if level else 0
        node = self._node
        if not node._powered:
            self._level = level
        elif level != self._level:
            self._level = level
            node.chip.set_ce(level, _at(node, node.gpio_write_us))
        else:
            _at(node, node.gpio_write_us)  # the chip sees no edge; the write costs the MCU
        return None

    def _csn_value(self, level=None):
        if level is None:
            return self._level
        level = 1 if level else 0
        if level == self._level:
            return None
        self._level = level
        node = self._node
        if not node._powered:
            return None
        chip = node.chip
        if level == 0:
            _at(node, node.spi_transaction_us)
            chip.spi_select()
            return None
        cmd = chip._cmd
        chip.spi_deselect(_at(node, 0))
        if cmd == _R_RX_PAYLOAD:
            node.spend(node.mcu_rx_us)
        elif cmd == _W_TX_PAYLOAD or cmd == _W_TX_PAYLOAD_NOACK:
            node.spend(node.mcu_tx_us)
        return None

    def _irq_value(self, level=None):
        """Read the IRQ line: a pin access like a write (so a driver polling the line, not
        STATUS, lets simulated time pass)."""
        if level is not None:
            raise ValueError("the IRQ line is the chip's output")
        node = self._node
        _at(node, node.gpio_write_us)
        return node.chip.irq_level if node._powered else 0

    def __call__(self, level=None):
        return self.value(level)

    def on(self):
        self.value(1)

    def off(self):
        self.value(0)

    def irq(self, handler=None, trigger=IRQ_FALLING, **kwargs):
        """`handler(pin)` runs `irq_latency_us` after the chip pulls IRQ low (falling edge)."""
        if self._line != "irq":
            raise ValueError("only the IRQ line raises interrupts here")
        self._handler = handler
        self._node.chip.irq_listener = self._fell if handler is not None else None

    def _fell(self, t_us):
        node = self._node
        node._air._push(t_us + node.irq_latency_us, self._dispatch, node._gen)

    def _dispatch(self, gen):
        node = self._node
        handler = self._handler
        if handler is not None and gen == node._gen and node._powered:
            handler(self)


class DigitalInOut:
    """`digitalio.DigitalInOut` over one of the node's pins (the Blinka/CircuitPython shape)."""

    def __init__(self, pin):
        self._pin = pin
        self.direction = None

    def switch_to_output(self, value=False, drive_mode=None):
        self.direction = "output"
        self._pin.value(value)

    def switch_to_input(self, pull=None):
        self.direction = "input"

    @property
    def value(self):
        return bool(self._pin.value())

    @value.setter
    def value(self, level):
        self._pin.value(level)

    def deinit(self):
        pass
