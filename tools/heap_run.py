# portable: the image heap runs' device end; this script runs under `micropython -X heapsize=...`
"""A device image in a microcontroller-sized heap, its hardware a pipe to the co-simulation.

    MICROPYPATH=build/heap:build/robot:build/board micropython -X heapsize=128K -m heap_run robot|board SETTINGS.json

tools/heap.py (`make heap`) starts this: it builds the images with mpy-cross, compiles this
script, tools/heap_wire.py and sim/hal.py into build/heap/, writes the settings and runs the
simulation (time, the air, this node's chip and bus, the peers) in CPython. Only the image and
its hardware's stand-ins live here:

- `Wire` is the SPI bus (`write_readinto` sends the MOSI bytes and waits for the MISO bytes),
  the clock (`ticks_us()` is the node's time as the last reply carried it, asked afresh after a
  forwarded write) and the one-shot timer (`call_at`/`cancel` forwarded, its callback run when
  told); `Pin` forwards CE and CSN writes, and the IRQ pin runs the driver's handler when the
  co-simulation says the chip's IRQ fell. One object for three roles keeps the stand-ins small.
- `robot`: firmware.robot.Robot on sim.hal's peripherals, its radio our driver over those
  stand-ins; the co-simulation ticks its control and runs the board that commands it.
- `board`: the board image's scheduler over our driver; the co-simulation runs the robots.

It reads frames (tools.heap_wire) from stdin and writes them to stdout through preallocated
buffers (the frames' bytes are never allocated). Asked for it (`EV_GC`), it answers `gc.mem_alloc()`
after `gc.collect()`. On an exception it prints the traceback on stderr, sends `RQ_ERROR` and
exits 2. It measures nothing itself and keeps no log.
"""

import gc
import json
import sys

from tools.heap_wire import (
    EV_BUILD,
    EV_GC,
    EV_IRQ,
    EV_REPORT,
    EV_START,
    EV_STOP,
    EV_TICK,
    EV_TIMER,
    HEADER_BYTES,
    PIN_CE,
    PIN_CSN,
    REPLY,
    RQ_CALL_AT,
    RQ_CANCEL,
    RQ_DONE,
    RQ_ERROR,
    RQ_IRQ_HANDLER,
    RQ_IRQ_READ,
    RQ_PIN,
    RQ_TIME,
    RQ_XFER,
    TIME_BYTES,
    Counts,
)

_IN_BYTES = 48  # the largest frame in but a report: time + the MISO of a 33-byte transfer
_OUT_BYTES = 128  # queued requests, or one transfer's MOSI (36 bytes with its header)


class Wire:
    """The pipe, and the node as the image sees it: `write_readinto` (machine.SPI's, the one
    call the driver makes), `ticks_us()` (the clock: the node's time from the last reply, asked
    afresh after a forwarded write), `call_at`/`cancel`/`pending` (the one-shot timer).

    Frames go out of `_out`: a request that waits for nothing is queued there and written with
    the next one that waits (or DONE), so a transaction's CSN writes and its transfer are one
    write; frames come into `_in`."""

    def __init__(self, stdin, stdout, ticks_mask):
        self._ticks_mask = ticks_mask  # ticks wrap like the MCU's (the unix port's period is 2**62)
        self._readinto = stdin.readinto
        self._write = stdout.write
        self._out = bytearray(_OUT_BYTES)
        self._queued = 0  # bytes of `_out` holding queued frames
        self._header = bytearray(HEADER_BYTES)
        self._in = bytearray(_IN_BYTES)
        self.kind = 0
        self.time_us = 0
        self._stale = False  # a forwarded write may have cost time since
        self._callback = None

    def _frame(self, kind, n):
        """Room for a frame of `n` payload bytes; the index of its payload in `_out`."""
        at = self._queued
        if at + HEADER_BYTES + n > _OUT_BYTES:
            self.flush()
            at = 0
        out = self._out
        out[at] = (n + 1) & 0xFF
        out[at + 1] = (n + 1) >> 8
        out[at + 2] = kind
        self._queued = at + HEADER_BYTES + n
        return at + HEADER_BYTES

    def _put_u64(self, at, value):
        out = self._out
        for i in range(TIME_BYTES):
            out[at + i] = value & 0xFF
            value >>= 8

    def flush(self):
        if self._queued:
            self._write(self._out, self._queued)
            self._queued = 0

    def send(self, kind, n=0, value=0):
        """A frame of `n` bytes: the u64 `value` (n == TIME_BYTES) or one byte `value` (n == 1)."""
        at = self._frame(kind, n)
        if n == TIME_BYTES:
            self._put_u64(at, value)
        elif n == 1:
            self._out[at] = value
        return at

    def send_text(self, kind, text):
        """A frame of text (reports; allocates, so never per packet)."""
        self.flush()
        data = text.encode()
        n = len(data) + 1
        self._write(bytes((n & 0xFF, n >> 8, kind)) + data)

    def _fill(self, buf, n):
        got = self._readinto(buf, n)
        if not got:
            raise OSError("the co-simulation closed the pipe")
        if got < n:  # a frame split by the pipe: rare, so the view may allocate
            view = memoryview(buf)
            while got < n:
                more = self._readinto(view[got:n])
                if not more:
                    raise OSError("the co-simulation closed the pipe")
                got += more

    def receive(self):
        """Read one frame: `kind`, its payload in `_in`, and `time_us` from its first 8 bytes."""
        self.flush()
        header = self._header
        self._fill(header, HEADER_BYTES)
        n = (header[0] | header[1] << 8) - 1
        if not TIME_BYTES <= n <= _IN_BYTES:
            raise ValueError("frame of " + str(n) + " bytes")
        self.kind = header[2]
        buf = self._in
        self._fill(buf, n)
        t = 0
        for i in range(TIME_BYTES - 1, -1, -1):
            t = (t << 8) | buf[i]
        self.time_us = t
        self._stale = False

    def request(self, kind):
        """Send a request without a payload and wait for its reply."""
        self._frame(kind, 0)
        self.reply()

    def reply(self):
        """Wait for the reply to the request just framed (its data after the time in `_in`)."""
        self.receive()
        if self.kind != REPLY:
            raise ValueError("expected a reply, got frame kind " + str(self.kind))

    def write_readinto(self, out_buf, in_buf):
        n = len(out_buf)
        if n != len(in_buf) or n > _IN_BYTES - TIME_BYTES:
            raise ValueError("write_readinto needs equal buffers of at most 33 bytes")
        at = self._frame(RQ_XFER, n)
        out = self._out
        for i in range(n):
            out[at + i] = out_buf[i]
        self.reply()
        data = self._in
        for i in range(n):
            in_buf[i] = data[TIME_BYTES + i]

    def ticks_us(self):
        if self._stale:
            self.request(RQ_TIME)
        return self.time_us & self._ticks_mask

    def call_at(self, ticks, callback):
        self._callback = callback
        self.send(RQ_CALL_AT, TIME_BYTES, ticks)

    def cancel(self):
        self._callback = None
        self.send(RQ_CANCEL)

    @property
    def pending(self):
        return self._callback is not None

    def fire(self):
        callback = self._callback
        self._callback = None
        if callback is not None:
            callback()


class Pin:
    """A machine.Pin on the wire: CE or CSN (an output: its level here, each write forwarded), or
    IRQ (`line` None: read over the wire; its handler runs on EV_IRQ)."""

    IN = 0
    OUT = 1
    IRQ_FALLING = 2

    def __init__(self, wire, line, level=0):
        self._wire = wire
        self._line = line
        self._level = level
        self._handler = None

    def init(self, mode=-1, pull=-1, value=None):
        if value is not None:
            self.value(value)

    def value(self, level=None):
        wire = self._wire
        if self._line is None:
            wire.request(RQ_IRQ_READ)
            return wire._in[TIME_BYTES]
        if level is None:
            return self._level
        self._level = 1 if level else 0
        at = wire.send(RQ_PIN, 2)
        wire._out[at] = self._line
        wire._out[at + 1] = self._level
        wire._stale = True
        return None

    def irq(self, handler=None, trigger=IRQ_FALLING):
        self._handler = handler
        self._wire.send(RQ_IRQ_HANDLER, 1, 0 if handler is None else 1)


def _heap():
    gc.collect()
    return gc.mem_alloc()


def _text(values):
    return " ".join(str(key) + "=" + str(values[key]) for key in values)


def load(run):
    """Import the run's image modules (first, into a heap nothing has fragmented yet) and sim.hal
    for the robot; (what the run builds from, the bytes each part's code took: `runner_code` is
    everything before, the interpreter's own and this script's)."""
    first = _heap()
    from drivers.nrf24l01 import NRF24L01

    if run == "robot":
        from firmware.config import RobotConfig
        from firmware.robot import Robot

        code = (NRF24L01, RobotConfig, Robot)
    else:
        from basestation.board.scheduler import CommandTable, SchedulerConfig, make_scheduler

        code = (NRF24L01, CommandTable, SchedulerConfig, make_scheduler)
    image = _heap()
    proxy = image
    if run == "robot":
        from sim.hal import make_sim_hal

        code += (make_sim_hal,)
        proxy = _heap()
    return code, {"runner_code": first, "image_code": image - first, "proxy_code": proxy - image}


def build(settings, code, wire, irq_pin, shares):
    """The run's image objects on the wire; (tick or None, start or None, report)."""
    last = _heap()

    def share(part, last):
        used = _heap()
        shares[part] = shares.get(part, 0) + used - last
        return used

    NRF24L01 = code[0]
    radio = NRF24L01(wire, Pin(wire, PIN_CSN, 1), Pin(wire, PIN_CE), irq_pin, **settings["radio"])
    if settings["run"] != "robot":
        CommandTable, SchedulerConfig, make_scheduler = code[1:]
        counts = Counts()
        scheduler = make_scheduler(settings["scheme"], radio, wire, wire, CommandTable(list(range(settings["robots"]))),
                                   counts, SchedulerConfig(**settings["scheduler"]))
        share("image_objects", last)
        return None, scheduler.start, counts.as_dict
    RobotConfig, Robot, make_sim_hal = code[1:]
    last = share("image_objects", last)
    hal = make_sim_hal(radio, wire, wire)
    last = share("proxy_objects", last)
    robot = Robot(settings["robot_id"], hal, RobotConfig(**settings["robot_config"]))
    robot.start()
    share("image_objects", last)

    def report():
        link = robot.link
        return {"ticks": robot.ticks, "accepted": link.accepted, "bad_frames": link.stats.bad_frames,
                "failsafe_trips": robot.failsafe_trips, "failsafe": robot.failsafe}

    return robot.control_tick, None, report


def serve(wire, irq_pin, tick, start, report):
    """Handle events until EV_STOP."""
    while True:
        wire.receive()
        kind = wire.kind
        if kind == EV_IRQ:
            if irq_pin._handler is not None:
                irq_pin._handler(irq_pin)
        elif kind == EV_TIMER:
            wire.fire()
        elif kind == EV_TICK:
            tick()
        elif kind == EV_GC:
            wire.send(RQ_DONE, TIME_BYTES, _heap())
            continue
        elif kind == EV_START:
            start()
        elif kind == EV_REPORT:
            wire.send_text(RQ_DONE, _text(report()))
            continue
        elif kind == EV_STOP:
            return
        else:
            raise ValueError("unknown event " + str(kind))
        wire.send(RQ_DONE)


def setup(wire, irq_pin, code, shares):
    """Wait for EV_BUILD and build the run; (tick, start, report)."""
    wire.receive()
    if wire.kind != EV_BUILD:
        raise ValueError("expected EV_BUILD, got event " + str(wire.kind))
    with open(sys.argv[2]) as handle:
        settings = json.load(handle)
    run = build(settings, code, wire, irq_pin, shares)
    wire.send_text(RQ_DONE, _text(shares))
    return run


def main():
    """Load the image first (into a heap nothing has fragmented yet), then the stand-ins, build
    and serve. The setup code (`load`, `setup`, `build`) is dropped once it has run: on a device
    it would sit in flash."""
    wire = None
    try:
        code, shares = load(sys.argv[1])
        from protocol.compat import ticks_add  # the image's: loaded with it

        wire = Wire(sys.stdin.buffer, sys.stdout.buffer, ticks_add(0, -1))
        irq_pin = Pin(wire, None)
        tick, start, report = setup(wire, irq_pin, code, shares)
        code = None
        names = globals()
        for name in ("setup", "load", "build"):
            del names[name]
        serve(wire, irq_pin, tick, start, report)
    except Exception as exc:  # printed here: under -m an uncaught one is only "uncaught NLR"
        sys.print_exception(exc, sys.stderr)
        if wire is not None:
            wire._queued = 0
            wire.send(RQ_ERROR)
            wire.flush()
        sys.exit(2)


main()
