# portable: the robot-local log and its pager run on the robot
"""A ring buffer of robot-local records, sent page by page in Feedback's telemetry slot.

The page format (and the base's LogAssembler) is protocol.telemetry. The pager sends every page
`repeats` times (a lost feedback costs a copy, not the record). The log does not timestamp with
wall time and never blocks: when the ring is full the oldest unsent record is overwritten
(counted in `overwritten`).
"""

from protocol.telemetry import PAGE_LEN, RECORD_LEN, pack_record_into, seal_page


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
        pack_record_into(self.ring, self.head * RECORD_LEN, time_ms, battery_dv, cap_v, flags, peak_current_da)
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
            seal_page(page)
            self._has_page = True
            self._sent = 0
            self.pages_sent += 1
        elif not self._has_page:
            # Nothing logged yet: the idle page (seq 0, zeros, valid CRC) carries no record.
            seal_page(page)
