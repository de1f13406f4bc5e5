# portable: the board's channel survey is tested under MicroPython too
"""The channel survey: each channel listened to for settling + dwell, RPD counted per sweep; the
service that waits for the scheduler's cycle to end, surveys and starts it again; the SCAN
request and its SCAN_RESULT frames over the PC link."""

from basestation.board.pc_link import BoardLink
from basestation.board.scan import DWELL_MIN_US, SETTLE_US, ChannelScanner, ScanService
from basestation.board.scheduler import CommandTable, SchedulerConfig, make_scheduler
from protocol.link import (
    MSG_SCAN_RESULT,
    SCAN_BAD_REQUEST,
    SCAN_BUSY,
    SCAN_OK,
    SCAN_UNSUPPORTED,
    Deframer,
    Framer,
    check_message,
    read_scan_result,
)
from protocol.radio import CHANNEL_MAX, TX_DS
from tests.basestation.fakes import Events, FakeClock, FakeRadio, FakeTimer


class ScanRadio(FakeRadio):
    """A FakeRadio whose carrier() is high on `busy` channels (every `every`-th listen there)."""

    def __init__(self, busy=(), every=1):
        super().__init__()
        self.busy = busy
        self.every = every
        self.listens = {}
        self.rx_flushes = 0
        self.listen_log = []  # (channel, time listening started)

    def carrier(self):
        if not self.listening or self.channel not in self.busy:
            return False
        return self.listens[self.channel] % self.every == 0

    def start_listening(self):
        super().start_listening()
        self.listens[self.channel] = self.listens.get(self.channel, 0) + 1

    def flush_rx(self):
        self.rx_flushes += 1


class FakeUart:
    def __init__(self):
        self.incoming = []
        self.written = bytearray()

    def read(self):
        return self.incoming.pop(0) if self.incoming else None

    def write(self, data):
        self.written += data


def _run(timer, clock, until=lambda: False, limit=100000):
    for _ in range(limit):
        if timer.deadline is None or until():
            return
        timer.fire(clock)
    raise AssertionError("the timer never stopped")


def _survey(radio, sweeps=3, dwell_us=128, first=0, last=CHANNEL_MAX):
    clock, timer = FakeClock(), FakeTimer()
    scanner = ChannelScanner(radio, clock, timer, first, last)
    done = []
    scanner.start(sweeps, dwell_us, done.append)
    _run(timer, clock)
    return scanner, done, clock


def test_every_channel_is_listened_to_once_per_sweep():
    radio = ScanRadio()
    scanner, done, _ = _survey(radio, sweeps=4)
    assert done == [scanner]
    assert scanner.sweeps_done == 4
    assert radio.listens == {channel: 4 for channel in range(CHANNEL_MAX + 1)}
    assert not radio.listening


def test_a_busy_channel_counts_every_sweep_that_heard_a_carrier():
    scanner, _, _ = _survey(ScanRadio(busy=(26, 40), every=2), sweeps=10)
    assert scanner.hits[26] == scanner.hits[40] == 5
    assert sum(scanner.hits) == 10


def test_each_listen_lasts_settling_plus_dwell():
    radio = ScanRadio()
    scanner, _, clock = _survey(radio, sweeps=2, dwell_us=200, first=10, last=14)
    assert clock.now == 1000 + 2 * 5 * (SETTLE_US + 200)


def test_a_channel_range_is_surveyed_alone():
    radio = ScanRadio()
    _survey(radio, sweeps=1, first=70, last=72)
    assert sorted(radio.listens) == [70, 71, 72]


def test_a_new_survey_starts_from_zero():
    radio = ScanRadio(busy=(5,))
    clock, timer = FakeClock(), FakeTimer()
    scanner = ChannelScanner(radio, clock, timer, 0, 9)
    scanner.start(3, 128)
    _run(timer, clock)
    scanner.start(2, 128)
    _run(timer, clock)
    assert scanner.hits[5] == 2 and scanner.sweeps_done == 2


def test_bad_surveys_are_refused():
    scanner = ChannelScanner(ScanRadio(), FakeClock(), FakeTimer())
    for sweeps, dwell in ((0, 128), (1, DWELL_MIN_US - 1)):
        try:
            scanner.start(sweeps, dwell)
        except ValueError:
            continue
        raise AssertionError("accepted " + repr((sweeps, dwell)))


def test_stop_abandons_the_survey():
    radio = ScanRadio()
    clock, timer = FakeClock(), FakeTimer()
    scanner = ChannelScanner(radio, clock, timer)
    done = []
    scanner.start(5, 128, done.append)
    timer.fire(clock)
    scanner.stop()
    assert not scanner.running and timer.deadline is None and not radio.listening and done == []


# ----- the service: waits for the cycle's end, stops and restarts the scheduler -----

def _one_by_one(radio, clock, timer, events, robots=2):
    table = CommandTable(range(robots))
    # no second round for the robots just lost: the cycle ends with its first (these tests step it)
    config = SchedulerConfig(reply_window_us=600, ack_window_us=700, retry_unacked=False)
    return make_scheduler("one-by-one", radio, clock, timer, table, events, config)


def test_the_survey_waits_for_the_cycle_to_end_and_the_scheduler_resumes():
    radio, clock, timer, events = ScanRadio(busy=(30,)), FakeClock(), FakeTimer(), Events()
    scheduler = _one_by_one(radio, clock, timer, events)
    service = ScanService(radio, clock, timer, scheduler)
    scheduler.start()
    done = []
    assert service.request(2, 128, done.append) == SCAN_OK
    assert not service.scanner.running  # robot 0's exchange is still in its window
    radio.fire(TX_DS)
    timer.fire(clock)  # robot 0's window ends: robot 1
    radio.fire(TX_DS)
    timer.fire(clock)  # robot 1's window ends: the cycle ends, the survey begins
    assert service.scanner.running and not scheduler.running
    assert events.kinds() == ["sent", "lost", "sent", "lost", "cycle"]
    _run(timer, clock, until=lambda: bool(done))
    assert done[0].hits[30] == 2
    assert scheduler.running and radio.rx_flushes == 1
    assert radio.channel == scheduler.config.channel
    assert events.kinds()[-1] == "sent"  # the next cycle has begun


def test_a_second_request_while_one_waits_or_runs_is_busy():
    radio, clock, timer, events = ScanRadio(), FakeClock(), FakeTimer(), Events()
    scheduler = _one_by_one(radio, clock, timer, events)
    service = ScanService(radio, clock, timer, scheduler)
    scheduler.start()
    assert service.request(1, 128, None) == SCAN_OK
    assert service.request(1, 128, None) == SCAN_BUSY


def test_without_a_running_scheduler_the_survey_starts_at_once():
    radio, clock, timer = ScanRadio(), FakeClock(), FakeTimer()
    service = ScanService(radio, clock, timer)
    assert service.request(1, 128, None) == SCAN_OK and service.scanner.running
    assert service.request(0, 128, None) == SCAN_BUSY


def test_a_bad_request_is_answered_as_such():
    service = ScanService(ScanRadio(), FakeClock(), FakeTimer())
    assert service.request(0, 128, None) == SCAN_BAD_REQUEST
    assert service.request(3, 10, None) == SCAN_BAD_REQUEST


# ----- over the PC link -----

def _results(uart):
    got = []
    deframer = Deframer(lambda buf, n: got.append(bytes(buf[:n])))
    deframer.feed(uart.written)
    out = []
    for frame in got:
        assert check_message(frame, len(frame)) == MSG_SCAN_RESULT
        out.append(read_scan_result(frame, len(frame)))
    return out


def test_a_scan_request_is_answered_with_every_channels_count():
    radio, clock, timer, uart = ScanRadio(busy=(0, 125), every=3), FakeClock(), FakeTimer(), FakeUart()
    link = BoardLink(uart, CommandTable([0]), ScanService(radio, clock, timer))
    uart.incoming.append(bytes(Framer().scan(6, 128)))
    link.poll()
    _run(timer, clock)
    results = _results(uart)
    assert [(status, sweeps, first, len(hits)) for status, sweeps, first, hits in results] == [
        (SCAN_OK, 6, 0, 63), (SCAN_OK, 6, 63, 63)]
    hits = results[0][3] + results[1][3]
    assert hits[0] == hits[125] == 2 and sum(hits) == 4


def test_a_board_without_a_survey_says_so():
    uart = FakeUart()
    link = BoardLink(uart, CommandTable([0]))
    uart.incoming.append(bytes(Framer().scan(6, 128)))
    link.poll()
    assert _results(uart) == [(SCAN_UNSUPPORTED, 0, 0, [])]
    assert link.bad_frames == 0


def test_a_busy_board_says_so_and_keeps_surveying():
    radio, clock, timer, uart = ScanRadio(), FakeClock(), FakeTimer(), FakeUart()
    link = BoardLink(uart, CommandTable([0]), ScanService(radio, clock, timer))
    uart.incoming.append(bytes(Framer().scan(1, 128)) + bytes(Framer().scan(1, 128)))
    link.poll()
    assert _results(uart) == [(SCAN_BUSY, 0, 0, [])]
    _run(timer, clock)
    assert [r[0] for r in _results(uart)] == [SCAN_BUSY, SCAN_OK, SCAN_OK]
