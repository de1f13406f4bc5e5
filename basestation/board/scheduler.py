# portable: the wireless board's scheduler runs on its microcontroller under MicroPython
"""The wireless board's radio schedulers: broadcast (the old scheme), one-by-one (the paper's),
fast (ours: the feedback rides in the auto-ACK payload) and slotted (ours: one broadcast of all
commands, then a reply slot per robot).

Every scheduler is driven only by the radio's IRQ and a one-shot timer, both passed in with the
clock (docs/radio_interface.md), so the same code runs on the board and on sim_radio. The newest
command for each robot always wins: the PC overwrites a robot's slot in a CommandTable and the
scheduler reads the slot when that robot's turn comes; nothing queues. Per-robot sequence
numbers are the scheduler's own. Spare air time goes to delivery: when a cycle's round is over,
the robots whose exchange in it was lost while their newest command had not been acknowledged
(the table counts each slot's writes) get a second, short round, once, with their newest
commands, unless a newer frame came in the meantime (`config.retry_unacked`). What happened is told to a listener (the statistics on the PC,
or the uplink to it) through four calls:

    on_sent(robot_id, seq, t)              a command went on air (t in ticks)
    on_reply(robot_id, seq, latency_us, fb) its feedback arrived (fb is reused: copy it)
    on_lost(robot_id, seq, cause)           "timeout", "crc" or "gap" (a reply to another command)
    on_cycle(t, polled)                     a cycle over all robots ended
    on_channel(t, channel, epoch)           the team moved (channel agility; optional: a
                                            listener without it is not told)

It does not compute statistics, talk to the PC, or decide timing constants: the reply window
and the other numbers come in a SchedulerConfig (basestation.timing.scheduler_config fills one
from a radio profile). The addresses are the team's (config.team_key, protocol.addresses): a
board listens and sends only on its own team's, and a reply counts only when it decodes and
names the robot (and, one by one, the command) it answers.
"""

from basestation.board.agility import ChannelAgility
from protocol import portable as pp
from protocol.addresses import (
    DEFAULT_CHANNEL,
    DEFAULT_TEAM_KEY,
    base_address,
    broadcast_address,
    robot_address,
)
from protocol.burst import Burst, burst_chunk_into, encode_burst_into
from protocol.compat import const, ticks_add, ticks_diff
from protocol.errors import CrcError, ProtocolError
from protocol.messages import Broadcast, Command, Feedback
from protocol.radio import MAX_RT, RX_DR, TX_DS

OFFLINE_AFTER_MISSES = const(5)  # K: misses in a row that move a robot to the probe slot
PROBE_EVERY_CYCLES = const(4)  # M: an offline robot is polled once every M cycles
NOTICE_DEADLINE_US = const(2_000)  # a move notice's TX_DS comes 130 + 85 us after send_start

_IDLE = const(0)
_SENDING = const(1)
_WAITING = const(2)
_NOTICE = const(3)  # agility's move notice or beacon on air
_PROBING = const(4)  # agility listens on a candidate channel


class SchedulerConfig:
    """Every number a scheduler reads; any keyword overrides the default and an unknown name
    raises TypeError (a misspelt setting must not fall back to a default silently). A scheme's
    own timing has no default (None): its scheduler refuses to be built without it."""

    def __init__(self, **overrides):
        self.channel = DEFAULT_CHANNEL
        self.team_key = DEFAULT_TEAM_KEY  # the address plan's key; the team's robots have the same
        self.offline_after = OFFLINE_AFTER_MISSES
        self.probe_every = PROBE_EVERY_CYCLES
        self.retry_unacked = True  # a second, short round a cycle for the robots just lost
        self.agility = True  # channel agility (basestation.board.agility): leave a jammed channel
        self.move_loss_pct = None  # agility's loss threshold; None: the scheme's MOVE_LOSS_PCT
        self.reply_window_us = None  # one-by-one: from the send call to giving up on the reply
        self.ack_window_us = None  # fast: a safety deadline from the send call
        self.period_us = 0  # broadcast: a cycle starts no sooner than this after the previous one
        # slotted (basestation.timing.slotted_timing): from the IRQ of the frame's last chunk,
        # robot p's send call is at first_slot_us + p * reply_slot_us, its reply on air
        # slot_lead_us later; the board listens slot_guard_us past the last slot.
        self.first_slot_us = None
        self.reply_slot_us = None
        self.slot_lead_us = None
        self.slot_guard_us = None
        for name in overrides:
            if not hasattr(self, name):
                raise TypeError("SchedulerConfig has no setting " + repr(name))
            setattr(self, name, overrides[name])


class CommandTable:
    """The newest command for each robot the board serves; the PC side overwrites slots. Each
    slot counts its writes (`versions`), so a scheduler can tell whether the newest command of a
    robot has been acknowledged yet."""

    def __init__(self, robot_ids):
        self.robot_ids = list(robot_ids)
        self.commands = {}
        self.versions = {}
        for robot_id in self.robot_ids:
            pp.check_id(robot_id)
            self.commands[robot_id] = Command(robot_id=robot_id)
            self.versions[robot_id] = 0

    def set(self, cmd):
        """Replace robot `cmd.robot_id`'s command (its seq is ignored); False if not served."""
        slot = self.commands.get(cmd.robot_id)
        if slot is None:
            return False
        slot.copy_from(cmd)
        self.versions[cmd.robot_id] = (self.versions[cmd.robot_id] + 1) & 0x3FFFFFFF  # a small int
        return True


class PollPlan:
    """Which robots a cycle polls: every online robot in id order; a robot that missed
    `offline_after` exchanges in a row is offline and polled only every `probe_every` cycles
    (a probe slot), so a dead robot costs one slot in M cycles, not one in every cycle."""

    def __init__(self, robot_ids, offline_after=OFFLINE_AFTER_MISSES, probe_every=PROBE_EVERY_CYCLES):
        self.robot_ids = list(robot_ids)
        self.offline_after = offline_after
        self.probe_every = probe_every
        self.misses = {}
        for robot_id in self.robot_ids:
            self.misses[robot_id] = 0
        self.cycle = 0
        self.order = []

    def online(self, robot_id):
        return self.misses[robot_id] < self.offline_after

    def next_cycle(self):
        """The robots to poll in the coming cycle (a list reused between cycles). When every
        robot is offline the cycles without one are skipped: the next cycle is a probe."""
        order = self.order
        del order[:]
        while not order:
            probing = self.cycle % self.probe_every == 0
            for robot_id in self.robot_ids:
                if probing or self.misses[robot_id] < self.offline_after:
                    order.append(robot_id)
            self.cycle += 1
        return order

    def answered(self, robot_id):
        self.misses[robot_id] = 0

    def missed(self, robot_id):
        self.misses[robot_id] += 1


class _Scheduler:
    """What the schemes share: the injected hardware, sequence numbers, the cycle loop."""

    NEEDS = ()  # the SchedulerConfig settings a scheme has no default for
    MOVE_LOSS_PCT = None  # agility's threshold (% of exchanges lost); None: the scheme has none

    def __init__(self, radio, clock, timer, table, listener, config):
        for name in self.NEEDS:
            if getattr(config, name) is None:
                raise ValueError(type(self).__name__ + " needs config." + name)
        self.radio = radio
        self.clock = clock
        self.timer = timer
        self.table = table
        self.listener = listener
        self.config = config
        # the team's addresses, made once (ValueError for a bad key): nothing allocated per exchange
        self.base_address = base_address(config.team_key)
        self.broadcast_address = broadcast_address(config.team_key)
        self.robot_addresses = {}
        for robot_id in table.robot_ids:
            self.robot_addresses[robot_id] = robot_address(robot_id, config.team_key)
        self.plan = PollPlan(table.robot_ids, config.offline_after, config.probe_every)
        self.seqs = {}
        self.stamped = {}  # the table version of the command last put on air, per robot
        self.acked = {}  # the table version last acknowledged, per robot (-1: none yet)
        for robot_id in table.robot_ids:
            self.seqs[robot_id] = 0
            self.stamped[robot_id] = 0
            self.acked[robot_id] = -1
        self.tx = bytearray(pp.COMMAND_LEN)
        self.feedback = Feedback()
        self.order = []
        self.index = 0
        self.polled = 0  # robots in the cycle's first round
        self.unacked = []  # robots whose exchange in the first round was lost
        self.retry = []  # the second round's robots
        self.retrying = False
        self.state = _IDLE
        self.running = False
        self.cycle_start = 0
        self.cycles = 0
        loss_pct = config.move_loss_pct if config.move_loss_pct is not None else self.MOVE_LOSS_PCT
        self.agility = ChannelAgility(self, loss_pct) if config.agility and loss_pct is not None else None

    @property
    def channel(self):
        """The channel the team is on (config.channel until agility moves it)."""
        return self.config.channel if self.agility is None else self.agility.channel

    def start(self):
        self.radio.irq(self._on_irq)
        self.radio.set_channel(self.channel)
        self._configure()
        self.state = _IDLE
        self.running = True
        self._begin_cycle()

    def stop(self):
        self.running = False
        self.timer.cancel()
        self.radio.irq(None)

    def _configure(self):
        pass

    def _on_irq(self, flags):
        state = self.state
        if state == _NOTICE:
            if flags & (TX_DS | MAX_RT):
                self.timer.cancel()
                self.state = _IDLE
                self._next()
        elif state != _PROBING:
            self._irq(flags)

    # ----- what channel agility asks of its scheduler -----

    def send_notice(self, buf):
        """Put agility's notice on air (its TX pipe is set); the next exchange follows its IRQ,
        or NOTICE_DEADLINE_US, for an IRQ that never comes."""
        self.state = _NOTICE
        self.timer.call_at(ticks_add(self.clock.ticks_us(), NOTICE_DEADLINE_US), self._notice_lost)
        self.radio.send_start(buf, True)

    def _notice_lost(self):
        if self.state == _NOTICE:
            self.radio.flush_tx()
            self.state = _IDLE
            self._next()

    def hold(self):
        """The radio is agility's (a probe) until release()."""
        self.state = _PROBING

    def release(self):
        self.state = _IDLE
        self._next()

    def plan_reset(self):
        """After a move every robot is polled again at once (none is offline yet)."""
        misses = self.plan.misses
        for robot_id in misses:
            misses[robot_id] = 0

    def _begin_cycle(self):
        self.cycle_start = self.clock.ticks_us()
        self.order = self.plan.next_cycle()
        self.polled = len(self.order)
        self.retrying = False
        del self.unacked[:]
        self.index = 0
        self._next()

    def _end_cycle(self):
        self.cycles += 1
        self.listener.on_cycle(self.clock.ticks_us(), self.polled)
        if self.running:
            self._begin_cycle()

    def _next(self):
        if not self.running:
            return
        if self.index >= len(self.order) and not self._retry_round():
            self._end_cycle()
            return
        if self.agility is not None and self.agility.turn():
            return
        robot_id = self.order[self.index]
        self.index += 1
        self._exchange(robot_id)

    def _retry_round(self):
        """The first round is over: once a cycle, the robots whose exchange in it was lost get a
        second round (their newest commands, new seqs), unless a newer frame came meanwhile (the
        next cycle then takes it to every robot at once). True when one begins."""
        if self.retrying or not self.unacked or not self.config.retry_unacked:
            return False
        versions = self.table.versions
        stamped = self.stamped
        for robot_id in self.order:
            if versions[robot_id] != stamped[robot_id]:
                return False  # a newer frame came: the next cycle takes it to every robot
        self.retrying = True
        retry = self.retry
        del retry[:]
        for robot_id in self.unacked:
            retry.append(robot_id)
        self.order = retry
        self.index = 0
        return True

    def _answered(self, robot_id, seq, latency, fb):
        self.plan.answered(robot_id)
        self.acked[robot_id] = self.stamped[robot_id]
        if self.agility is not None:
            self.agility.settled(robot_id, False)
        self.listener.on_reply(robot_id, seq, latency, fb)

    def _lost(self, robot_id, seq, cause, retry=True):
        """Settle an exchange as lost. With `retry`, when the robot's newest command has not been
        acknowledged by any exchange yet, the robot joins the second round (if this is the first
        and the robot is still online). `retry` False: the command arrived (an ACK came)."""
        self.plan.missed(robot_id)
        if self.agility is not None:
            self.agility.settled(robot_id, True)
        self.listener.on_lost(robot_id, seq, cause)
        if not retry:
            self.acked[robot_id] = self.stamped[robot_id]
        elif (not self.retrying and self.plan.online(robot_id)
              and self.acked[robot_id] != self.table.versions[robot_id]):
            self.unacked.append(robot_id)

    def _drain(self):
        """Empty the RX FIFO. While the scheme waits for replies, each packet goes to
        _on_feedback (decoded into self.feedback) or _on_bad_frame (the error); otherwise, and
        once a handler has stopped the wait, packets are dropped."""
        radio = self.radio
        while radio.any():
            data = radio.recv()
            if self.state != _WAITING:
                continue
            try:
                pp.decode_feedback_into(self.feedback, data)
            except ProtocolError as exc:
                self._on_bad_frame(exc)
                continue
            self._on_feedback(self.feedback)

    def _stamp(self, robot_id):
        """Encode robot_id's newest command with its next sequence number into self.tx."""
        seq = (self.seqs[robot_id] + 1) & 0xFF
        self.seqs[robot_id] = seq
        self.stamped[robot_id] = self.table.versions[robot_id]
        cmd = self.table.commands[robot_id]
        cmd.seq = seq
        pp.encode_command_into(self.tx, cmd)
        return seq


class OneByOneScheduler(_Scheduler):
    """The paper's scheme: a 12-byte command to one robot (NO_ACK), then listen for its 12-byte
    reply until a calculated window ends, then the next robot. As on MRL's board the slot is the
    window, reply or not ("after a calculated time ... the other robot's data will be sent"),
    so a cycle's length does not depend on loss. config: reply_window_us (from the send call)."""

    NEEDS = ("reply_window_us",)
    MOVE_LOSS_PCT = 50  # a jammed channel loses 60-70 % of exchanges; Bernoulli 10 %, 19 %

    def _configure(self):
        self.radio.open_rx_pipe(1, self.base_address)
        self.window_us = self.config.reply_window_us
        self.robot_id = -1
        self.seq = 0
        self.sent_at = 0
        self.crc_seen = False
        self.stale_seen = False

    def _exchange(self, robot_id):
        self.robot_id = robot_id
        self.seq = self._stamp(robot_id)
        self.crc_seen = False
        self.stale_seen = False
        radio = self.radio
        self.sent_at = self.clock.ticks_us()  # the slot starts before its first SPI call
        radio.stop_listening()
        radio.open_tx_pipe(self.robot_addresses[robot_id])
        self.state = _SENDING
        radio.send_start(self.tx, True)
        self.timer.call_at(ticks_add(self.sent_at, self.window_us), self._on_window_end)
        self.listener.on_sent(robot_id, self.seq, self.sent_at)

    def _irq(self, flags):
        if flags & TX_DS and self.state == _SENDING:
            self.state = _WAITING
            self.radio.start_listening()
        if flags & RX_DR:
            self._drain()

    def _on_bad_frame(self, exc):
        if isinstance(exc, CrcError):
            self.crc_seen = True
        else:
            self.stale_seen = True

    def _on_feedback(self, fb):
        if fb.robot_id != self.robot_id or fb.seq != self.seq:
            self.stale_seen = True
            return
        self.state = _IDLE  # the slot still lasts until its window ends
        self._answered(self.robot_id, self.seq, ticks_diff(self.clock.ticks_us(), self.sent_at), fb)

    def _on_window_end(self):
        if self.state == _IDLE:
            self._next()
            return
        self.state = _IDLE
        cause = "crc" if self.crc_seen else ("gap" if self.stale_seen else "timeout")
        self._lost(self.robot_id, self.seq, cause)
        self._next()


class FastScheduler(_Scheduler):
    """Ours: each robot keeps its newest feedback loaded as the ACK payload, so one auto-ACKed
    command is the whole exchange (no robot MCU time on the critical path). On the ACK the next
    robot's command goes out first and the ACK payload is read and decoded while that packet is
    in TX settling, so SPI reads and decoding leave the critical path too. No retransmits
    (ARC 0): a lost command is replaced by a newer one next cycle. The ACK carries the feedback
    the robot prepared after its previous command (its seq echoes that one); a reply counts when
    it decodes and comes from the addressed robot. config: ack_window_us (a safety deadline from
    the send call, for an IRQ that never comes)."""

    NEEDS = ("ack_window_us",)
    MOVE_LOSS_PCT = 50

    def _configure(self):
        radio = self.radio
        radio.stop_listening()
        radio.set_retries(250, 0)
        self.window_us = self.config.ack_window_us
        self.robot_id = -1
        self.seq = 0
        self.sent_at = 0

    def _exchange(self, robot_id):
        self.robot_id = robot_id
        self.seq = self._stamp(robot_id)
        radio = self.radio
        self.sent_at = self.clock.ticks_us()
        radio.open_tx_pipe(self.robot_addresses[robot_id])
        self.state = _SENDING
        radio.send_start(self.tx)
        self.timer.call_at(ticks_add(self.sent_at, self.window_us), self._on_window_end)
        self.listener.on_sent(robot_id, self.seq, self.sent_at)

    def _irq(self, flags):
        if self.state != _SENDING or not flags & (TX_DS | MAX_RT):
            return
        robot_id = self.robot_id
        seq = self.seq
        latency = ticks_diff(self.clock.ticks_us(), self.sent_at)
        self.state = _IDLE
        self.timer.cancel()
        if flags & MAX_RT:
            self.radio.flush_tx()
            self._settle(robot_id, seq, latency, "timeout")
            return
        self._next()
        self._settle(robot_id, seq, latency, self._read_ack_payload(robot_id))

    def _read_ack_payload(self, robot_id):
        """None when the ACK carried robot_id's feedback (now in self.feedback), else the cause."""
        radio = self.radio
        cause = "gap"  # an ACK without a payload: the command arrived, no feedback came back
        while radio.any():
            data = radio.recv()
            try:
                pp.decode_feedback_into(self.feedback, data)
            except ProtocolError as exc:
                cause = "crc" if isinstance(exc, CrcError) else "gap"
                continue
            if self.feedback.robot_id == robot_id:
                cause = None
        return cause

    def _settle(self, robot_id, seq, latency, cause):
        if cause is None:
            self._answered(robot_id, seq, latency, self.feedback)
        else:
            # an ACK (gap, crc) says the command arrived: only an unacknowledged one is sent again
            self._lost(robot_id, seq, cause, cause == "timeout")
            if self.state == _IDLE:
                self._next()

    def _on_window_end(self):
        if self.state != _SENDING:
            return
        self.state = _IDLE
        self.radio.flush_tx()
        self._settle(self.robot_id, self.seq, self.window_us, "timeout")


class BroadcastScheduler(_Scheduler):
    """The old scheme: the 128-byte frame with every robot's record, sent as four 32-byte NO_ACK
    chunks to the broadcast address. Inferred from the paper's Table 1 (docs/basestation.md): a
    cycle sends the frame once per robot, in that robot's slot the frame that holds its record,
    and a cycle starts no sooner than `period_us` after the previous one. No replies: the board
    learns nothing of loss (on_sent only). config: period_us, channel."""

    def _configure(self):
        radio = self.radio
        radio.stop_listening()
        radio.open_tx_pipe(self.broadcast_address)
        self.period_us = self.config.period_us
        count = (len(self.table.robot_ids) + pp.BROADCAST_SLOTS - 1) // pp.BROADCAST_SLOTS
        self.frames = []
        self.frame_msgs = []
        for index in range(count):
            self.frames.append(bytearray(pp.BROADCAST_LEN))
            self.frame_msgs.append(Broadcast(0, index, count))
        self.frame_seq = 0
        self.chunk = 0
        self.current = None
        self.robot_id = -1

    def _begin_cycle(self):
        self.frame_seq = (self.frame_seq + 1) & 0xFF
        robot_ids = self.table.robot_ids
        for index in range(len(self.frames)):
            msg = self.frame_msgs[index]
            msg.seq = self.frame_seq
            for slot in range(pp.BROADCAST_SLOTS):
                n = index * pp.BROADCAST_SLOTS + slot
                msg.records[slot] = self.table.commands[robot_ids[n]] if n < len(robot_ids) else None
            pp.encode_broadcast_into(self.frames[index], msg)
        self.cycle_start = self.clock.ticks_us()
        self.order = robot_ids
        self.index = 0
        self._next()

    def _end_cycle(self):
        self.cycles += 1
        self.listener.on_cycle(self.clock.ticks_us(), len(self.order))
        if not self.running:
            return
        due = ticks_add(self.cycle_start, self.period_us)
        if ticks_diff(due, self.clock.ticks_us()) > 0:
            self.timer.call_at(due, self._begin_cycle)
        else:
            self._begin_cycle()

    def _exchange(self, robot_id):
        self.robot_id = robot_id
        self.current = self.frames[(self.index - 1) // pp.BROADCAST_SLOTS]
        self.chunk = 0
        self.seqs[robot_id] = self.frame_seq
        self.listener.on_sent(robot_id, self.frame_seq, self.clock.ticks_us())
        self._send_chunk()

    def _send_chunk(self):
        start = self.chunk * pp.BROADCAST_CHUNK_LEN
        self.chunk += 1
        self.state = _SENDING
        self.radio.send_start(memoryview(self.current)[start : start + pp.BROADCAST_CHUNK_LEN], True)

    def _irq(self, flags):
        if not flags & (TX_DS | MAX_RT) or self.state != _SENDING:
            return
        self.state = _IDLE
        if self.chunk < pp.BROADCAST_CHUNKS:
            self._send_chunk()
        else:
            self._next()


class SlottedScheduler(_Scheduler):
    """Beyond the per-exchange floor: every command of the cycle's robots (up to 16) goes out in
    one burst (protocol: 9 bytes a robot, in 32-byte chunks); each robot then answers in its own
    reply slot, in the order of its record (increasing id), while the board stays in RX. Robots
    time their slot from the IRQ of the burst's last chunk (the board from that chunk's TX_DS,
    which the same air event raises), so one TX settling and one RX turnaround at the board serve
    the whole group. A reply counts when it carries the burst's seq from a robot of the group; a
    corrupted one is charged, by its arrival time, to the slot it fell in. config: first_slot_us,
    reply_slot_us, slot_lead_us (a robot's send call to its reply on air), slot_guard_us."""

    NEEDS = ("first_slot_us", "reply_slot_us", "slot_lead_us", "slot_guard_us")
    MOVE_LOSS_PCT = 75  # a lost chunk loses a robot's burst: Bernoulli 10 % already loses 40 %

    def _configure(self):
        radio = self.radio
        radio.open_rx_pipe(1, self.base_address)
        radio.stop_listening()
        config = self.config
        self.first_slot_us = config.first_slot_us
        self.reply_slot_us = config.reply_slot_us
        self.slot_lead_us = config.slot_lead_us
        self.slot_guard_us = config.slot_guard_us
        # the burst's records go in increasing robot id, so the cycle polls in that order
        self.plan = PollPlan(sorted(self.table.robot_ids), config.offline_after, config.probe_every)
        self.frame = bytearray(pp.BURST_BUFFER_LEN)
        self.chunk_buf = bytearray(pp.BROADCAST_CHUNK_LEN)
        self.message = Burst()
        self.chunks = 0
        self.group = []
        self.answered = []
        self.crc_slots = []
        self.group_start = 0
        self.frame_seq = 0
        self.chunk = 0
        self.slot_origin = 0

    def _next(self):
        """The next group: the cycle's robots (up to 16: one burst), then its second round."""
        if not self.running:
            return
        if self.index >= len(self.order) and not self._retry_round():
            self._end_cycle()
            return
        if self.agility is not None and self.agility.turn():
            return
        group = self.group
        del group[:]
        while self.index < len(self.order) and len(group) < pp.ROBOT_COUNT_MAX:
            group.append(self.order[self.index])
            self.index += 1
        self.frame_seq = (self.frame_seq + 1) & 0xFF
        msg = self.message
        msg.seq = self.frame_seq
        for slot in range(len(group)):
            msg.records[slot] = self.table.commands[group[slot]]
        msg.count = len(group)
        self.chunks = pp.burst_chunks(encode_burst_into(self.frame, msg))
        self.answered = [False] * len(group)
        self.crc_slots = [False] * len(group)
        self.group_start = self.clock.ticks_us()
        self.radio.stop_listening()
        self.radio.open_tx_pipe(self.broadcast_address)
        versions = self.table.versions
        for robot_id in group:
            self.seqs[robot_id] = self.frame_seq
            self.stamped[robot_id] = versions[robot_id]
            self.listener.on_sent(robot_id, self.frame_seq, self.group_start)
        self.chunk = 0
        self._send_chunk()

    def _send_chunk(self):
        burst_chunk_into(self.chunk_buf, self.frame, self.chunk)
        self.chunk += 1
        self.state = _SENDING
        self.radio.send_start(self.chunk_buf, True)

    def _irq(self, flags):
        if flags & (TX_DS | MAX_RT) and self.state == _SENDING:
            if self.chunk < self.chunks:
                self._send_chunk()
                return
            self.slot_origin = self.clock.ticks_us()
            self.state = _WAITING
            self.radio.start_listening()
            listen_us = (
                self.first_slot_us + self.slot_lead_us + len(self.group) * self.reply_slot_us
                + self.slot_guard_us
            )
            self.timer.call_at(ticks_add(self.slot_origin, listen_us), self._end_group)
        if flags & RX_DR:
            self._drain()

    def _on_feedback(self, fb):
        if fb.seq != self.frame_seq:
            return
        for position in range(len(self.group)):
            if self.group[position] == fb.robot_id and not self.answered[position]:
                self.answered[position] = True
                self._answered(fb.robot_id, fb.seq, ticks_diff(self.clock.ticks_us(), self.group_start), fb)
                return

    def _on_bad_frame(self, exc):
        if not isinstance(exc, CrcError):
            return
        # A corrupted reply is charged to the slot it arrived in: reply p is on air from
        # origin + first + lead + p * slot.
        offset = ticks_diff(self.clock.ticks_us(), self.slot_origin) - self.first_slot_us - self.slot_lead_us
        position = offset // self.reply_slot_us
        if 0 <= position < len(self.crc_slots):
            self.crc_slots[position] = True

    def _end_group(self):
        if self.state != _WAITING:
            return
        self.state = _IDLE
        for position in range(len(self.group)):
            if not self.answered[position]:
                self._lost(self.group[position], self.frame_seq, "crc" if self.crc_slots[position] else "timeout")
        self._next()


SCHEDULERS = {
    "broadcast": BroadcastScheduler,
    "one-by-one": OneByOneScheduler,
    "fast": FastScheduler,
    "slotted": SlottedScheduler,
}


def make_scheduler(scheme, radio, clock, timer, table, listener, config):
    """The scheduler for `scheme` ("broadcast", "one-by-one", "fast" or "slotted"), reading its
    numbers from `config` (a SchedulerConfig)."""
    cls = SCHEDULERS.get(scheme)
    if cls is None:
        raise ValueError("unknown scheme " + repr(scheme) + "; have broadcast, one-by-one, fast, slotted")
    if not isinstance(config, SchedulerConfig):
        raise TypeError("config must be a SchedulerConfig, got " + type(config).__name__)
    return cls(radio, clock, timer, table, listener, config)
