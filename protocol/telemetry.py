# portable: the local log's page format, written on the robot and read at the base
"""The wire format of the robot's local log, carried one byte per Feedback in its telemetry slot.

Each Feedback carries one byte (`telemetry_byte`) at a position (`telemetry_index`, 0..7), so a
page is 8 bytes: [page_seq, 6 record bytes, CRC-8 of the first 7]. One record is one page:

| byte | field |
|---|---|
| 0-1 | time in ms since start, u16 little-endian (wraps every 65.5 s) |
| 2 | battery voltage, 0.1 V |
| 3 | capacitor voltage, 2 V per count |
| 4 | flags: ball, wheel fault, dribbler fault, low battery, failsafe, kicked, cutoff, estop |
| 5 | peak wheel current since the last record, 0.1 A |

Page seq runs 1..255; seq 0 is the idle page sent before anything has been logged. The robot's
side (ring buffer and pager) is firmware.telemetry_log; `LogAssembler` is the base's side: it
rebuilds pages from in-order bytes, drops duplicates by page_seq, checks the CRC and counts
what it lost.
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


def _byte(value):
    return 0 if value < 0 else (255 if value > 255 else value)


def pack_record_into(buf, offset, time_ms, battery_dv, cap_v, flags, peak_current_da):
    """One record's 6 bytes at buf[offset]; out-of-range values saturate (a log, not a command)."""
    pack_into(
        _RECORD_FMT, buf, offset, time_ms & 0xFFFF, _byte(battery_dv), _byte(cap_v >> 1),
        flags & 0xFF, _byte(peak_current_da),
    )


def seal_page(page):
    """Write the page's CRC-8 (byte 7) over bytes 0..6."""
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
