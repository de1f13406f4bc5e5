# portable: the wireless board's channel agility runs on its microcontroller under MicroPython
"""Channel agility (docs/basestation.md, "Channel agility"): when loss stays high, the board moves
its team to the next clean channel of the team's plan (protocol.addresses.channel_plan), telling
the robots first.

A scheduler (basestation.board.scheduler) that has agility tells it every settled exchange
(`settled(robot_id, lost)`) and asks it, before each exchange, whether the radio is its for a
while (`turn()`). The loss detector keeps the exchanges and losses of windows of WINDOW_US; at
the end of each it looks back: when the last SEVERE_WINDOWS hold at least MIN_EXCHANGES exchanges
of which SEVERE_PCT are lost, or the last WINDOWS at least the scheme's threshold, a move begins:
the next channels of the plan are probed in turn (RPD, as basestation.board.scan listens: settle,
then PROBE_DWELL_US) and the first without a carrier is the target; then for NOTICE_US the board
sends a move notice (protocol.move: the new epoch, the target, the time left) to the broadcast
address before an exchange at most every NOTICE_SPACING_US, and at the first exchange boundary at
or after the announced instant it sets the channel through the same `radio.set_channel` the
scheduler starts with. After a move, until every robot has answered on the new channel (or for
BEACON_US), the notice goes on as a beacon (time left 0) for the robots that missed the move and
search the plan (firmware.radio_link); meanwhile a robot not back yet is no loss of the new
channel's (else a team that all missed the notice would drive the board round the plan faster
than a robot can search it). Each move starts a new channel epoch. While any robot is offline
(polled only in probe slots, basestation.board.scheduler.PollPlan) a beacon goes out every
KEEPALIVE_US, so such a robot, which hears its own commands only every few cycles, does not take
the board for lost (firmware.radio_link.LOST_US) while it is there. Every notice carries a
counter, so no two in a row are alike (a chip drops a packet whose PID and CRC match the last).

It does not measure anything the listener does not also see: the loss it counts is the
scheduler's on_lost against its on_reply; the move is told to the listener as
`on_channel(t, channel, epoch)`.
"""

from basestation.board.scan import SETTLE_US  # Tstby2a: the chip settles 130 us into RX
from protocol.addresses import PLAN_LENGTH, channel_plan
from protocol.compat import const, ticks_add, ticks_diff
from protocol.move import Move, encode_move_into
from protocol.portable import COMMAND_LEN, ROBOT_COUNT_MAX

WINDOW_US = const(10_000)  # a loss window
WINDOWS = const(6)  # sustained loss: the last 6 windows (60 ms) at or over the scheme's threshold
SEVERE_WINDOWS = const(4)  # severe loss: the last 4 windows (40 ms) at or over SEVERE_PCT
SEVERE_PCT = const(85)
MIN_EXCHANGES = const(8)  # fewer settled exchanges in the windows say nothing
NOTICE_US = const(12_000)  # from the decision to the switch: the robots are told meanwhile
NOTICE_SPACING_US = const(1_000)  # a notice (or beacon) at most this often
BEACON_US = const(200_000)  # after a move: beacons until every robot answered, at most this long
KEEPALIVE_US = const(40_000)  # while a robot is offline (polled only in probe slots): a beacon this often
PROBE_DWELL_US = const(1_000)  # listening on a candidate for a carrier (RPD) after settling


class ChannelAgility:
    """The loss detector and the move of one scheduler; `loss_pct` is the scheme's threshold."""

    def __init__(self, scheduler, loss_pct):
        self.scheduler = scheduler
        self.loss_pct = loss_pct
        self.plan = channel_plan(scheduler.config.team_key)
        self.channel = scheduler.config.channel
        self.epoch = 0
        self.moves = 0
        self.sent = [0] * WINDOWS
        self.lost = [0] * WINDOWS
        self.window = 0
        self.window_start = scheduler.clock.ticks_us()
        self.wanted = False  # the detector fired: probe and announce at the next turn
        self.announcing = False
        self.target = 0
        self.switch_at = 0
        self.beacon_until = 0
        self.beaconing = False
        self.last_notice = 0
        self.noticed = False  # a notice or beacon went out since the move began
        self.probe_step = 0
        self.answered = [False] * ROBOT_COUNT_MAX
        self.waiting = 0  # robots not heard on this channel since the move
        self.notice = Move()
        self.tx = bytearray(COMMAND_LEN)  # a move notice is as long as a command

    # ----- the detector -----

    def settled(self, robot_id, lost):
        now = self.scheduler.clock.ticks_us()
        if ticks_diff(now, self.window_start) >= WINDOW_US:
            self._judge()
            self.window = (self.window + 1) % WINDOWS
            self.sent[self.window] = 0
            self.lost[self.window] = 0
            self.window_start = now
        if self.beaconing and not self.answered[robot_id]:
            if lost:
                return  # not back yet after the move: its loss is not the new channel's
            self.answered[robot_id] = True
            self.waiting -= 1
            if self.waiting <= 0:
                self.beaconing = False
        self.sent[self.window] += 1
        if lost:
            self.lost[self.window] += 1

    def _judge(self):
        """At the end of a window: severe loss over the last SEVERE_WINDOWS, or the scheme's
        threshold over all WINDOWS, starts a move."""
        if self.wanted or self.announcing:
            return
        sent = 0
        lost = 0
        for age in range(WINDOWS):
            i = (self.window - age) % WINDOWS
            sent += self.sent[i]
            lost += self.lost[i]
            if age == SEVERE_WINDOWS - 1 and sent >= MIN_EXCHANGES and lost * 100 >= SEVERE_PCT * sent:
                break
        else:
            if sent < MIN_EXCHANGES or lost * 100 < self.loss_pct * sent:
                return
        self.wanted = True
        self.probe_step = 0

    def _clear(self):
        for i in range(WINDOWS):
            self.sent[i] = 0
            self.lost[i] = 0
        self.window_start = self.scheduler.clock.ticks_us()

    # ----- the scheduler's turn: True when the radio is agility's until it calls _next again -----

    def turn(self):
        now = self.scheduler.clock.ticks_us()
        if self.wanted:
            self.wanted = False
            self._probe_next()
            return True
        if self.announcing:
            if ticks_diff(now, self.switch_at) >= 0:
                self._switch(now)
            else:
                return self._notify(now, ticks_diff(self.switch_at, now))
        if self.beaconing:
            if ticks_diff(now, self.beacon_until) >= 0:
                self.beaconing = False
            else:
                return self._notify(now, 0)
        if ticks_diff(now, self.last_notice) >= KEEPALIVE_US:
            plan = self.scheduler.plan
            for robot_id in plan.robot_ids:
                if not plan.online(robot_id):
                    return self._notify(now, 0)
            self.last_notice = now
        return False

    def _notify(self, now, switch_in_us):
        if self.noticed and ticks_diff(now, self.last_notice) < NOTICE_SPACING_US:
            return False
        self.noticed = True
        self.last_notice = now
        notice = self.notice
        notice.epoch = self.epoch if switch_in_us == 0 else (self.epoch + 1) & 0xFF
        notice.channel = self.target if switch_in_us else self.channel
        notice.switch_in_us = switch_in_us if switch_in_us < 0xFFFF else 0xFFFF
        notice.count = (notice.count + 1) & 0xFF  # no notice is the retransmission of the last
        encode_move_into(self.tx, notice)
        scheduler = self.scheduler
        radio = scheduler.radio
        radio.stop_listening()
        radio.open_tx_pipe(scheduler.broadcast_address)
        scheduler.send_notice(self.tx)
        return True

    # ----- choosing the target: the next channels of the plan, by carrier -----

    def _probe_next(self):
        self.probe_step += 1
        index = (self.plan.index(self.channel) + self.probe_step) % PLAN_LENGTH if self.channel in self.plan \
            else (self.probe_step - 1) % PLAN_LENGTH
        self.target = self.plan[index]
        scheduler = self.scheduler
        radio = scheduler.radio
        radio.stop_listening()
        radio.set_channel(self.target)
        radio.start_listening()
        scheduler.hold()
        scheduler.timer.call_at(ticks_add(scheduler.clock.ticks_us(), SETTLE_US + PROBE_DWELL_US), self._probed)

    def _probed(self):
        scheduler = self.scheduler
        radio = scheduler.radio
        busy = radio.carrier()
        radio.stop_listening()
        if busy and self.probe_step < PLAN_LENGTH - 1:
            self._probe_next()
            return
        if busy:  # every other channel of the plan had a carrier: the next one, as planned
            self.probe_step = 0
            self._pick_next()
        radio.set_channel(self.channel)
        self.announcing = True
        self.noticed = False
        self.switch_at = ticks_add(scheduler.clock.ticks_us(), NOTICE_US)
        scheduler.release()

    def _pick_next(self):
        index = (self.plan.index(self.channel) + 1) % PLAN_LENGTH if self.channel in self.plan else 0
        self.target = self.plan[index]

    # ----- the move -----

    def _switch(self, now):
        scheduler = self.scheduler
        radio = scheduler.radio
        radio.stop_listening()
        radio.flush_tx()
        radio.flush_rx()
        radio.set_channel(self.target)
        self.channel = self.target
        self.epoch = (self.epoch + 1) & 0xFF
        self.moves += 1
        self.announcing = False
        self._clear()
        scheduler.plan_reset()
        answered = self.answered
        for i in range(len(answered)):
            answered[i] = False
        self.waiting = len(scheduler.table.robot_ids)
        self.beaconing = True
        self.beacon_until = ticks_add(now, BEACON_US)
        self.noticed = False
        on_channel = getattr(scheduler.listener, "on_channel", None)
        if on_channel is not None:
            on_channel(now, self.channel, self.epoch)
