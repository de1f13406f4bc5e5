# portable: the wireless board's serial side runs on its microcontroller
"""The wireless board's end of the PC link: command sets in (into the CommandTable, newest wins,
each acknowledged), scheduler events out (the scheduler's listener, forwarded as link frames),
and channel surveys on request (SCAN in, SCAN_RESULT out, through a
basestation.board.scan.ScanService; a board without one answers SCAN_UNSUPPORTED).

`uart` is anything with `read()` (bytes or None when nothing waits) and `write(buf)`: a
machine.UART on the board, a pseudo-terminal in the emulator. Nothing here blocks or retries.
"""

from protocol.errors import ProtocolError
from protocol.link import (
    MSG_COMMANDS,
    MSG_SCAN,
    SCAN_CHUNK,
    SCAN_OK,
    SCAN_UNSUPPORTED,
    Deframer,
    Framer,
    check_message,
    read_scan,
)
from protocol.messages import Command
from protocol.portable import COMMAND_LEN, FEEDBACK_LEN, decode_command_into, encode_feedback_into


class UplinkListener:
    """A scheduler listener that sends every event up the serial link."""

    def __init__(self, uart):
        self.uart = uart
        self.framer = Framer()
        self.feedback_frame = bytearray(FEEDBACK_LEN)

    def on_sent(self, robot_id, seq, t):
        self.uart.write(self.framer.sent(robot_id, seq, t))

    def on_reply(self, robot_id, seq, latency_us, feedback):
        encode_feedback_into(self.feedback_frame, feedback)
        self.uart.write(self.framer.reply(robot_id, seq, latency_us, self.feedback_frame))

    def on_lost(self, robot_id, seq, cause):
        self.uart.write(self.framer.lost(robot_id, seq, cause))

    def on_cycle(self, t, polled):
        self.uart.write(self.framer.cycle(t, polled))

    def on_channel(self, t, channel, epoch):
        self.uart.write(self.framer.channel(t, channel, epoch))


class BoardLink:
    """Reads command sets from `uart` into `table` and acknowledges each one; hands survey
    requests to `scan` (a ScanService, or None) and sends the results up."""

    def __init__(self, uart, table, scan=None):
        self.uart = uart
        self.table = table
        self.scan = scan
        self.deframer = Deframer(self._on_frame)
        self.framer = Framer()
        self.command = Command()
        self.command_sets = 0
        self.commands = 0
        self.bad_messages = 0

    def poll(self):
        """Take whatever bytes wait on the UART; returns how many there were."""
        data = self.uart.read()
        if not data:
            return 0
        self.deframer.feed(data)
        return len(data)

    @property
    def bad_frames(self):
        return self.deframer.bad_frames + self.bad_messages

    def _on_frame(self, buf, n):
        try:
            kind = check_message(buf, n)
        except ProtocolError:
            self.bad_messages += 1
            return
        if kind == MSG_SCAN:
            self._scan_request(buf, n)
            return
        if kind != MSG_COMMANDS:
            self.bad_messages += 1
            return
        set_seq = buf[1] | buf[2] << 8
        accepted = 0
        view = memoryview(buf)
        for i in range(buf[3]):
            start = 4 + i * COMMAND_LEN
            try:
                decode_command_into(self.command, view[start : start + COMMAND_LEN])
            except ProtocolError:
                continue
            if self.table.set(self.command):
                accepted += 1
        self.command_sets += 1
        self.commands += accepted
        self.uart.write(self.framer.set_ack(set_seq, accepted))

    def _scan_request(self, buf, n):
        sweeps, dwell_us = read_scan(buf, n)
        status = SCAN_UNSUPPORTED if self.scan is None else self.scan.request(sweeps, dwell_us, self._scan_done)
        if status != SCAN_OK:
            self.uart.write(self.framer.scan_result(status, 0, 0, None, 0))

    def _scan_done(self, scanner):
        """Every channel's count, SCAN_CHUNK channels a frame."""
        hits = scanner.hits
        first = 0
        while first < len(hits):
            count = min(SCAN_CHUNK, len(hits) - first)
            self.uart.write(self.framer.scan_result(SCAN_OK, scanner.sweeps, first, hits, count))
            first += count

    def report(self):
        """Send the board's own link counters (BOARD message)."""
        self.uart.write(self.framer.board(self.bad_frames, self.commands))


