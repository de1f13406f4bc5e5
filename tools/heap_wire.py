# portable: what both ends of the image heap runs' pipe share (CPython and MicroPython)
"""The framing between the co-simulation (tools/heap.py, CPython) and the image (tools/heap_run.py,
under `micropython -X heapsize=...`) over the child's stdin and stdout.

A frame is a 2-byte little-endian length (of what follows), a kind byte and a payload. Times and
tick values are 8-byte little-endian unsigned integers. The co-simulation sends events (each
carrying the node's time: the simulator's time plus the MCU time the node has spent in this
callback, unwrapped) and replies; the image sends requests, and `DONE` when it has handled an
event. Only the requests marked "reply" wait for an answer: the image may queue the rest and
write them with the next one that waits; they are executed in order, and an image reads its
clock afresh (`RQ_TIME`) after one that costs the node time (a pin write).

It holds the numbers, and `Counts`, the scheduler's counting listener either end runs; each end
packs and unpacks frames itself (the image into preallocated buffers, allocating nothing per
frame).
"""

# Plain integers, not const(): MicroPython folds a const only inside its own module, and this
# module imports nothing, so the device end loads its image before anything of protocol's.

HEADER_BYTES = 3  # length (2) + kind (1)
TIME_BYTES = 8
PAYLOAD_MAX = 4000  # a frame's payload (text reports); a pipe writes up to 4,096 bytes at once

# events, co-simulation -> image: payload = the node's time, then the event's data
EV_BUILD = 0x42  # construct the run (driver, image objects); DONE carries the shares text
EV_START = 0x53  # start the image's radio user (the board's scheduler)
EV_IRQ = 0x49  # the chip pulled IRQ low (after the node's IRQ latency): run the handler
EV_TIMER = 0x54  # the one-shot timer's deadline: run its callback
EV_TICK = 0x4B  # the robot's control tick (its control rate)
EV_GC = 0x47  # gc.collect(); DONE carries gc.mem_alloc() (8 bytes)
EV_REPORT = 0x52  # DONE carries the image's counters as text "key=value ..."
EV_STOP = 0x51  # exit (no DONE)

# replies, co-simulation -> image: payload = the node's time, then the data asked for
REPLY = 0x72

# requests, image -> co-simulation
RQ_XFER = 0x78  # SPI write_readinto: the MOSI bytes; reply: time + the MISO bytes
RQ_PIN = 0x70  # a pin write: line (PIN_CE, PIN_CSN), level
RQ_IRQ_READ = 0x76  # read the IRQ line; reply: time + level
RQ_TIME = 0x74  # reply: time
RQ_CALL_AT = 0x61  # the timer's call_at: the deadline's ticks
RQ_CANCEL = 0x63  # the timer's cancel()
RQ_IRQ_HANDLER = 0x69  # the IRQ pin got a handler (1) or lost it (0)
RQ_DONE = 0x64  # the event is handled: its result
RQ_ERROR = 0x65  # the image raised (the traceback is on its stderr); it exits

PIN_CE = 0
PIN_CSN = 1


class Counts:
    """A scheduler's listener that only counts (a log would grow)."""

    def __init__(self):
        self.sent = 0
        self.replies = 0
        self.lost = 0
        self.cycles = 0

    def on_sent(self, robot_id, seq, t):
        self.sent += 1

    def on_reply(self, robot_id, seq, latency_us, fb):
        self.replies += 1

    def on_lost(self, robot_id, seq, cause):
        self.lost += 1

    def on_cycle(self, t, polled):
        self.cycles += 1

    def as_dict(self):
        return {"sent": self.sent, "replies": self.replies, "lost": self.lost, "cycles": self.cycles}
