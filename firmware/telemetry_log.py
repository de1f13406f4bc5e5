# portable: the robot-local log and its pager run on the robot; the assembler runs at the base
"""A ring buffer of robot-local records, sent page by page in Feedback's telemetry slot.

Each Feedback carries one byte (`telemetry_byte`) at a position (`telemetry_index`, 0..7), so a
page is 8 bytes: [page_seq, 6 record bytes, CRC-8 of the first 7]. One record is one page:

| byte | field |
|---|---|
| 0-1 | time in ms since start, u16 little-endian (wraps every 65.5 s) |
| 2 | battery voltage, 0.1 V |
| 3 | capacitor voltage, 2 V per count |
| 4 | flags: ball, wheel fault, dribbler fault, low battery, failsafe, kicked, cutoff, estop |
| 5 | peak wheel current since the last record, 0.1 A |

The pager sends every page `repeats` times (a lost feedback costs a copy, not the record); the
assembler at the base rebuilds pages from in-order bytes, drops duplicates by `page_seq`, checks
the CRC and counts what it lost. Page seq runs 1..255; seq 0 is the idle page sent before
anything has been logged. The log does not timestamp with wall time and never blocks:
when the ring is full the oldest unsent record is overwritten (counted in `overwritten`).
"""

from struct import pack_into, unpack_from

from protocol.compat import const
from protocol.portable import crc8

RECORD_LEN = const(6)
PAGE_LEN = const(8)

LOG_BALL = const(0x01)
LOG_WHEEL_FAULT = const(0x02)
LOG_DRIBBLER_FAULT = const(0x04)
LOG_LOW_BATTERY = const(0x08)
LOG_FAILSAFE = const(0x10)
LOG_KICKED = const(0x20)
LOG_CUTOFF = const(0x40)
LOG_ESTOP = const(0x80)
FLAG_NAMES = ("ball", "wheel_fault", "dribbler_fault", "low_battery", "failsafe", "kicked", "cutoff", "estop")

_RECORD_FMT = "<HBBBB"


class LocalLog:
    """A fixed ring of `capacity` records; `append` never allocates."""

    def __init__(self, capacity):
        if capacity < 1:
            raise ValueError("log capacity must be at least 1")
        self.capacity = capacity
        self.ring = bytearray(capacity * RECORD_LEN)
        self.head = 0  # next slot to write
        self.count = 0  # unsent records
        self.written = 0
        self.overwritten = 0

    def append(self, time_ms, battery_dv, cap_v, flags, peak_current_da):
        pack_into(
            _RECORD_FMT, self.ring, self.head * RECORD_LEN, time_ms & 0xFFFF,
            _byte(battery_dv), _byte(cap_v >> 1), flags & 0xFF, _byte(peak_current_da),
        )
        self.head = (self.head + 1) % self.capacity
        self.written += 1
        if self.count == self.capacity:
            self.overwritten += 1
        else:
            self.count += 1

    def pop_into(self, buf, offset):
        """Copy the oldest unsent record into buf[offset:offset+6]; False when none is left."""
        if self.count == 0:
            return False
        start = ((self.head - self.count) % self.capacity) * RECORD_LEN
        ring = self.ring
        for i in range(RECORD_LEN):
            buf[offset + i] = ring[start + i]
        self.count -= 1
        return True


def _byte(value):
    return 0 if value < 0 else (255 if value > 255 else value)


class LogPager:
    """Hands out the log one (index, byte) pair per Feedback."""

    def __init__(self, log, repeats=2):
        self.log = log
        self.repeats = repeats
        self.page = bytearray(PAGE_LEN)
        self.page_seq = 0
        self.index = PAGE_LEN  # forces a fresh page on the first call
        self._sent = repeats
        self.pages_sent = 0
        self._has_page = False

    def next_byte(self):
        """The next telemetry (index, byte); with nothing new to send the last page repeats."""
        if self.index >= PAGE_LEN:
            self.index = 0
            self._sent += 1
            if self._sent >= self.repeats or not self._has_page:
                self._load_page()
        index = self.index
        self.index += 1
        return index, self.page[index]

    def _load_page(self):
        page = self.page
        if self.log.pop_into(page, 1):
            self.page_seq = self.page_seq % 255 + 1  # 1..255; 0 marks the idle page
            page[0] = self.page_seq
            page[7] = crc8(page, 7)
            self._has_page = True
            self._sent = 0
            self.pages_sent += 1
        elif not self._has_page:
            # Nothing logged yet: the idle page (seq 0, zeros, valid CRC) carries no record.
            page[7] = crc8(page, 7)


class LogRecord:
    """One decoded log record in SI units."""

    def __init__(self, time_ms, battery_v, cap_v, flags, peak_current_a):
        self.time_ms = time_ms
        self.battery_v = battery_v
        self.cap_v = cap_v
        self.flags = flags
        self.peak_current_a = peak_current_a

    def flag_names(self):
        return [FLAG_NAMES[i] for i in range(8) if self.flags & (1 << i)]

    def __repr__(self):
        return (
            "LogRecord(time_ms=" + str(self.time_ms) + ", battery_v=" + str(self.battery_v)
            + ", cap_v=" + str(self.cap_v) + ", flags=" + str(self.flag_names())
            + ", peak_current_a=" + str(self.peak_current_a) + ")"
        )


def decode_record(buf, offset=0):
    time_ms, battery, cap, flags, peak = unpack_from(_RECORD_FMT, buf, offset)
    return LogRecord(time_ms, battery / 10, cap * 2, flags, peak / 10)


class LogAssembler:
    """Base-station side: feed every Feedback's (telemetry_index, telemetry_byte), get records."""

    def __init__(self):
        self.page = bytearray(PAGE_LEN)
        self.expect = 0
        self.last_seq = -1
        self.records = 0
        self.duplicates = 0
        self.bad_crc = 0
        self.broken = 0  # pages abandoned because a byte was missing
        self.lost = 0  # records skipped (page_seq gaps)
        self.idle = 0  # idle pages (nothing logged yet)

    def feed(self, index, value):
        """Returns a LogRecord when this byte completes a new, intact page, else None."""
        if index != self.expect:
            if self.expect != 0:
                self.broken += 1
            self.expect = 0
            if index != 0:
                return None
        self.page[index] = value
        self.expect = index + 1
        if self.expect < PAGE_LEN:
            return None
        self.expect = 0
        page = self.page
        if crc8(page, 7) != page[7]:
            self.bad_crc += 1
            return None
        seq = page[0]
        if seq == 0:
            self.idle += 1
            return None
        if seq == self.last_seq:
            self.duplicates += 1
            return None
        if self.last_seq >= 0:
            self.lost += (seq - self.last_seq - 1) % 255
        self.last_seq = seq
        self.records += 1
        return decode_record(page, 1)
