# portable: the board's channel agility, driven by hand through fake hardware (CPython and MicroPython)
"""The loss detector, the target's carrier probe, the move notices, the switch and the beacons."""

from basestation.board.agility import NOTICE_US, PROBE_DWELL_US, WINDOW_US
from basestation.board.scan import SETTLE_US
from basestation.board.scheduler import TX_DS, CommandTable, SchedulerConfig, make_scheduler
from protocol.addresses import BROADCAST_ADDRESS, channel_plan
from protocol.move import Move, decode_move_into
from protocol.portable import TYPE_MOVE
from tests.basestation.fakes import Events, FakeClock, FakeRadio, FakeTimer

PLAN = channel_plan()
WINDOW_MS = 600  # one-by-one's reply window in these tests


class AgileRadio(FakeRadio):
    """FakeRadio with the carrier detect and RX flush agility uses; `busy` channels have a carrier."""

    def __init__(self, busy=()):
        super().__init__()
        self.busy = busy
        self.rx_flushes = 0

    def carrier(self):
        return self.channel in self.busy

    def flush_rx(self):
        self.rx_flushes += 1


class ChannelEvents(Events):
    def on_channel(self, t, channel, epoch):
        self.calls.append(("channel", channel, epoch))


def _setup(busy=(), **config):
    radio, clock, timer, events = AgileRadio(busy), FakeClock(), FakeTimer(), ChannelEvents()
    timer.clock = clock
    table = CommandTable(range(2))
    scheduler = make_scheduler("one-by-one", radio, clock, timer, table, events,
                               SchedulerConfig(reply_window_us=WINDOW_MS, **config))
    scheduler.start()
    return scheduler, radio, clock, timer, events


def _is_notice(sent):
    return sent[1][0] >> 4 == TYPE_MOVE


def _step(radio, clock, timer):
    """Let the exchange or notice in progress end: a notice by its TX_DS, an exchange by its
    window with no reply (a jammed channel); a probe by its timer."""
    if radio.sent and _is_notice(radio.sent[-1]) and timer.callback is not None and not radio.listening:
        clock.now_us += 250
        radio.fire(TX_DS)
        return
    if not radio.listening and timer.callback is not None and radio.sent:
        radio.fire(TX_DS)
    timer.fire(clock)


def _run(scheduler, radio, clock, timer, until_us):
    while clock.now_us < until_us:
        _step(radio, clock, timer)


def test_a_channel_that_loses_everything_is_left_for_the_next_of_the_plan():
    scheduler, radio, clock, timer, events = _setup()
    _run(scheduler, radio, clock, timer, 1000 + 8 * WINDOW_US)
    assert ("channel", PLAN[1], 1) in events.calls
    assert scheduler.channel == PLAN[1] and radio.channel == PLAN[1] and radio.rx_flushes >= 1


def test_the_robots_are_told_first_with_the_time_left():
    scheduler, radio, clock, timer, events = _setup()
    _run(scheduler, radio, clock, timer, 1000 + 8 * WINDOW_US)
    notices = [decode_move_into(Move(), sent[1]) for sent in radio.sent if _is_notice(sent)]
    announced = [n for n in notices if n.switch_in_us > 0]
    assert len(announced) >= 3
    assert all(n.channel == PLAN[1] and n.epoch == 1 for n in announced)
    assert announced[0].switch_in_us <= NOTICE_US
    assert [n.switch_in_us for n in announced] == sorted((n.switch_in_us for n in announced), reverse=True)
    assert all(sent[0] == BROADCAST_ADDRESS and sent[2] for sent in radio.sent if _is_notice(sent))


def test_after_the_move_beacons_name_the_new_channel():
    scheduler, radio, clock, timer, events = _setup()
    _run(scheduler, radio, clock, timer, 1000 + 8 * WINDOW_US)
    beacons = [decode_move_into(Move(), sent[1]) for sent in radio.sent if _is_notice(sent)]
    beacons = [n for n in beacons if n.switch_in_us == 0]
    assert beacons and all(n.channel == PLAN[1] and n.epoch == 1 for n in beacons)


def test_a_candidate_with_a_carrier_is_passed_over():
    scheduler, radio, clock, timer, events = _setup(busy=(PLAN[1],))
    _run(scheduler, radio, clock, timer, 1000 + 8 * WINDOW_US)
    assert ("channel", PLAN[2], 1) in events.calls


def test_the_probe_listens_on_the_candidate_for_settling_and_dwell():
    scheduler, radio, clock, timer, events = _setup()
    while radio.channel == PLAN[0]:
        _step(radio, clock, timer)
    assert radio.channel == PLAN[1] and radio.listening
    assert timer.deadline - clock.now_us == SETTLE_US + PROBE_DWELL_US


def test_with_agility_off_the_board_stays():
    scheduler, radio, clock, timer, events = _setup(agility=False)
    _run(scheduler, radio, clock, timer, 1000 + 8 * WINDOW_US)
    assert radio.channel == PLAN[0] and all(call[0] != "channel" for call in events.calls)
    assert not any(_is_notice(sent) for sent in radio.sent)


def test_no_two_successive_notices_are_alike():
    scheduler, radio, clock, timer, events = _setup()
    _run(scheduler, radio, clock, timer, 1000 + 8 * WINDOW_US)
    frames = [sent[1] for sent in radio.sent if _is_notice(sent)]
    assert len(frames) >= 4 and all(frames[i] != frames[i + 1] for i in range(len(frames) - 1))
