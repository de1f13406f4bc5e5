# portable: the robot's radio handler runs in the radio IRQ on the microcontroller
"""The robot's side of the air link: addresses, decoding, the three reply modes, bad-frame counts.

Addressing is protocol.addresses (shared with the wireless board), for the team key in the
robot's config (config.team_key): robot N listens on pipe 1 at `robot_address(N, key)`, every
robot on pipe 2 at `broadcast_address(key)`, replies go to `base_address(key)`. A base of another
team (another key) is therefore not heard at all; and a frame that does reach the robot is
applied only if it names this robot (below), so a colliding address alone is not enough either.

Reply modes (firmware.config): ONE_BY_ONE answers each Command with a separate Feedback packet
(NO_ACK) as soon as it is decoded; FAST keeps the newest Feedback loaded as the pipe-1 ACK
payload, so the auto-ACK of the next Command carries it; BROADCAST takes this robot's record out
of a 128-byte frame sent as four 32-byte chunks and does not answer, unless the frame is flagged
`reply_slots`; the slotted scheme's burst (protocol: up to 16 records in up to five 32-byte
chunks, each carrying its index) is always answered. Then the robot answers in its own reply
slot, timed by its `timer` from the IRQ of the frame's last chunk, at
`slot_first_us + position * slot_spacing_us` where position is its record's place among the
frame's records. AUTO follows what it hears: broadcast or burst chunks -> BROADCAST; for unicast it keeps a Feedback loaded as the ACK payload and
watches whether it leaves: TX_DS while listening (the chip sent an ACK payload, so the base
sends with auto-ACK) since the previous Command -> FAST, none -> ONE_BY_ONE (the base sends
NO_ACK and waits for a separate reply; the queued ACK payload is flushed before that reply
and loaded again after it). The first Command of a FAST base is therefore answered once as
ONE_BY_ONE, because no ACK payload can have left before it.

A frame is applied only after it decoded completely and names this robot: bad CRC, wrong
length or type, out-of-range fields and another robot's id are counted by reason and change
nothing. It does not touch motors: `on_command(cmd)` is the robot's business.

Channel agility (docs/firmware.md, "Following the team's channel"): the board's move notice
(protocol.move, on the broadcast pipe) names the team's next channel of its plan
(protocol.addresses.channel_plan) and the time left; `poll()` (the robot's 1 kHz tick calls it)
switches at that instant. A robot that hears no valid frame of its team's board for LOST_US
searches the plan, SEARCH_DWELL_US a channel (longer than a cycle of the slowest scheme, 9.5 ms
at 16 robots one by one): the other channels in plan order from the one after its own, with its
own channel again between any two (the board may not have moved), and stays on the first where
it hears the board (a command, a burst, a broadcast or a beacon); `searching` is True meanwhile, and the
robot's failsafe stops it. No stale command across a move: a switch flushes the RX FIFO (nothing
heard on the old channel is read after it) and a command older than the last one applied
(its seq behind, modulo 256, within SEQ_FRESH_US of that one; any seq after a switch) is counted
and not applied.
"""

from firmware.config import REPLY_AUTO, REPLY_BROADCAST, REPLY_FAST, REPLY_ONE_BY_ONE
from protocol.addresses import (
    PLAN_LENGTH,
    base_address,
    broadcast_address,
    channel_plan,
    robot_address,
)
from protocol.compat import const, ticks_add, ticks_diff
from protocol.errors import CrcError, LengthError, ProtocolError, UnknownTypeError
from protocol.messages import Broadcast, Command, Feedback
from protocol.portable import (
    BROADCAST_CHUNK_LEN,
    BROADCAST_SLOTS,
    COMMAND_LEN,
    FEEDBACK_LEN,
    MOVE_CHANNEL,
    MOVE_EPOCH,
    MOVE_SWITCH_IN_US,
    TYPE_MOVE,
    BroadcastAssembler,
    BurstAssembler,
    decode_broadcast_into,
    decode_burst_record_into,
    decode_command_into,
    decode_move_into,
    encode_feedback_into,
    is_broadcast_start,
    is_burst_chunk,
)
from protocol.radio import MAX_RT, RX_DR, TX_DS

ROBOT_PIPE = const(1)
BROADCAST_PIPE = const(2)
LOST_US = const(100_000)  # no valid board frame this long (the failsafe's timeout too): search the plan
SEARCH_DWELL_US = const(12_000)  # listening on one channel of the plan while searching
SEQ_FRESH_US = const(20_000)  # a command's seq is compared with the last applied within this
_FROM_NONE = const(0)
_FROM_UNICAST = const(1)
_FROM_BURST = const(2)
_FROM_BROADCAST = const(3)


class RadioCounters:
    """What the radio handler has seen, by outcome (the robot's own counts; the PC's per-robot loss
    statistics are basestation.stats.LinkStats)."""

    def __init__(self):
        self.commands = 0
        self.broadcasts = 0
        self.replies = 0
        self.reply_failures = 0
        self.ack_payloads = 0  # ACK payloads confirmed sent (TX_DS while listening)
        self.ack_payload_refused = 0  # write_ack_payload found the FIFO full
        self.bad_crc = 0
        self.bad_length = 0
        self.bad_type = 0
        self.bad_field = 0
        self.other_robot = 0
        self.not_in_broadcast = 0
        self.slot_replies_missed = 0  # a slotted frame named us but no timer was given
        self.moves = 0  # channel switches at a board's move notice
        self.searches = 0  # searches of the plan begun (the board was lost)
        self.rejoins = 0  # searches ended on a channel where the board was heard
        self.stale = 0  # commands older than the last applied one, not applied

    @property
    def bad_frames(self):
        return self.bad_crc + self.bad_length + self.bad_type + self.bad_field + self.other_robot


class RadioLink:
    """Receives through `radio`'s IRQ, hands valid commands to `on_command`, answers."""

    def __init__(self, robot_id, radio, clock, config, on_command, fill_feedback, timer=None):
        self.robot_id = robot_id
        self.timer = timer  # only the slotted scheme needs it
        self.address = robot_address(robot_id, config.team_key)  # ValueError for a bad key
        self.broadcast_address = broadcast_address(config.team_key)
        self.base_address = base_address(config.team_key)
        self.radio = radio
        self.clock = clock
        self.config = config
        self.on_command = on_command
        self.fill_feedback = fill_feedback
        self.reply_mode = config.reply_mode
        self.mode = REPLY_ONE_BY_ONE if config.reply_mode == REPLY_AUTO else config.reply_mode
        self.stats = RadioCounters()
        self._scratch = Command()
        self.command = Command()  # the last valid command for this robot
        self.feedback = Feedback(robot_id=robot_id)
        self._fb_buf = bytearray(FEEDBACK_LEN)
        self._assembler = BroadcastAssembler()
        self._burst_assembler = BurstAssembler()
        self._pool = [Command() for _ in range(BROADCAST_SLOTS)]
        self._pool_next = 0
        self._broadcast = Broadcast(records=[None] * BROADCAST_SLOTS)
        self._sending = False
        self._ack_seen = False  # an ACK payload left since the previous unicast Command
        self.last_valid_us = None
        self._rx_irq_us = 0  # when the IRQ being handled came (the slotted replies' time origin)
        self.accepted = 0  # valid commands applied (unicast or from a broadcast)
        # FLUSH_TX where the driver has it: the ACK payload must be the newest feedback, not one
        # left queued from before (the radio interface itself does not promise flush_tx).
        self._flush_tx = getattr(radio, "flush_tx", None)
        self._flush_rx = getattr(radio, "flush_rx", None)
        # channel agility: the team's plan, the channel and epoch followed, a pending move
        self.plan = channel_plan(config.team_key)
        self.channel = config.channel
        self.epoch = -1  # the channel epoch of the last move notice heard (-1: none yet)
        self._move = [0, 0, 0]  # a notice's epoch, channel, switch_in_us (portable.decode_move_into)
        self._move_channel = -1  # a move's target until it is made (-1: none pending)
        self._move_epoch = 0
        self._move_at = 0
        self.searching = False
        self._search_home = 0  # the channel a search began on
        self._search_step = 0
        self._dwell_start = 0
        self._board_heard_us = 0
        self._seq_source = _FROM_NONE  # what the last applied seq came in (a reference for the next)

    def start(self):
        radio = self.radio
        self._board_heard_us = self.clock.ticks_us()  # from power-on, LOST_US before a search
        radio.set_channel(self.channel)
        radio.open_tx_pipe(self.base_address)
        radio.open_rx_pipe(ROBOT_PIPE, self.address)
        radio.open_rx_pipe(BROADCAST_PIPE, self.broadcast_address)
        radio.irq(self._irq)
        radio.start_listening()
        if self._preloads():
            self._load_ack_payload()

    def _preloads(self):
        return self.reply_mode == REPLY_AUTO or self.mode == REPLY_FAST

    def set_reply_mode(self, mode):
        """Switch reply mode at run time (REPLY_AUTO re-enables inference)."""
        self.reply_mode = mode
        self.mode = REPLY_ONE_BY_ONE if mode == REPLY_AUTO else mode
        if self._preloads() and not self._sending:
            self._load_ack_payload()

    def us_since_valid(self):
        """Microseconds since the last valid command, or None before the first."""
        if self.last_valid_us is None:
            return None
        return ticks_diff(self.clock.ticks_us(), self.last_valid_us)

    # -- IRQ -------------------------------------------------------------------------------
    def _irq(self, flags):
        if flags & (TX_DS | MAX_RT):
            if self._sending:
                self._sending = False
                if flags & TX_DS:
                    self.stats.replies += 1
                else:
                    self.stats.reply_failures += 1
                radio = self.radio
                radio.start_listening()
                if self.reply_mode == REPLY_AUTO:
                    self._write_ack_payload(self._fb_buf)
            elif flags & TX_DS:
                # On the receiving side TX_DS means an ACK payload went out with an auto-ACK.
                self.stats.ack_payloads += 1
                self._ack_seen = True
        if flags & RX_DR:
            self._rx_irq_us = self.clock.ticks_us()
            answer = False
            radio = self.radio
            while radio.any():
                if self.handle_frame(radio.recv()):
                    answer = True
            if answer:
                self._answer()

    def handle_frame(self, frame):
        """Decode one received packet; True when it was a valid Command for this robot."""
        n = len(frame)
        stats = self.stats
        try:
            if n == BROADCAST_CHUNK_LEN:
                self._feed_chunk(frame)
                return False
            if n != COMMAND_LEN:
                raise LengthError("packet of " + str(n) + " bytes")
            if frame[0] >> 4 == TYPE_MOVE:
                self._take_move(decode_move_into(self._move, frame))
                return False
            cmd = decode_command_into(self._scratch, frame)
        except CrcError:
            stats.bad_crc += 1
            return False
        except LengthError:
            stats.bad_length += 1
            return False
        except UnknownTypeError:
            stats.bad_type += 1
            return False
        except ProtocolError:
            stats.bad_field += 1
            return False
        if cmd.robot_id != self.robot_id:
            stats.other_robot += 1
            return False
        stats.commands += 1
        self._heard_board()
        if self.reply_mode == REPLY_AUTO:
            self.mode = REPLY_FAST if self._ack_seen else REPLY_ONE_BY_ONE
            self._ack_seen = False
        if not self._accept(cmd, _FROM_UNICAST):
            return False
        self._scratch, self.command = self.command, cmd
        return True

    def _feed_chunk(self, chunk):
        # A burst's chunk, unless it could only continue a broadcast being assembled.
        if is_burst_chunk(chunk[0]) and (chunk[0] & 0x0F == 0 or self._assembler.chunks == 0):
            self._feed_burst_chunk(chunk)
            return
        assembler = self._assembler
        if assembler.chunks == 0 and not is_broadcast_start(chunk[0]):
            self.stats.bad_type += 1  # 32 bytes that neither start nor continue a broadcast
            return
        failed = assembler.bad_frames
        if assembler.feed(chunk):
            self._take_broadcast()
        elif assembler.bad_frames != failed:
            self.stats.bad_crc += 1  # four chunks whose CRC-16 failed

    def _feed_burst_chunk(self, chunk):
        assembler = self._burst_assembler
        dropped = assembler.dropped
        if assembler.feed(chunk):
            self._take_burst()
        elif assembler.dropped != dropped:
            self.stats.bad_type += 1  # a chunk that continues no burst (one before it was lost)

    def _take_burst(self):
        """Only this robot's record is decoded (into the scratch Command: the frame is checked
        whole first), then applied, and the reply armed for its place."""
        cmd = self._scratch
        try:
            position = decode_burst_record_into(cmd, self._burst_assembler.frame, self.robot_id)
        except CrcError:
            self.stats.bad_crc += 1  # a whole burst whose CRC-16 failed
            return
        except ProtocolError:
            self.stats.bad_field += 1
            return
        self.stats.broadcasts += 1
        self._heard_board()
        if self.reply_mode == REPLY_AUTO:
            self.mode = REPLY_BROADCAST
        if position < 0:
            self.stats.not_in_broadcast += 1
            return
        if not self._accept(cmd, _FROM_BURST):
            return
        self._scratch, self.command = self.command, cmd
        self._arm_slot_reply(position)

    def _take_broadcast(self):
        self._pool_next = 0
        try:
            decode_broadcast_into(self._broadcast, self._assembler.frame, self._next_command)
        except ProtocolError:
            self.stats.bad_field += 1
            return
        self.stats.broadcasts += 1
        self._heard_board()
        if self.reply_mode == REPLY_AUTO:
            self.mode = REPLY_BROADCAST
        pool = self._pool
        for i in range(self._pool_next):
            record = pool[i]
            if record.robot_id == self.robot_id:
                if not self._accept(record, _FROM_BROADCAST):
                    return
                pool[i], self.command = self.command, record
                if self._broadcast.reply_slots:
                    self._arm_slot_reply(i)
                return
        self.stats.not_in_broadcast += 1

    def _arm_slot_reply(self, position):
        if self.timer is None:
            self.stats.slot_replies_missed += 1
            return
        config = self.config
        due = ticks_add(self._rx_irq_us, config.slot_first_us + position * config.slot_spacing_us)
        self.timer.call_at(due, self._send_slot_reply)

    def _send_slot_reply(self):
        buf = self._build_feedback()
        radio = self.radio
        radio.stop_listening()
        if self._flush_tx is not None:
            self._flush_tx()
        self._sending = True
        radio.send_start(buf, no_ack=True)

    def _next_command(self):
        cmd = self._pool[self._pool_next]
        self._pool_next += 1
        return cmd

    def _accept(self, cmd, source):
        """Apply `cmd` unless it is older than the last command applied (the same kind of frame:
        unicast, burst and broadcast seqs are counted apart); True when applied."""
        now = self.clock.ticks_us()
        if self._seq_source == source and ticks_diff(now, self.last_valid_us) < SEQ_FRESH_US \
                and (self.command.seq - cmd.seq) & 0xFF < 0x80 and cmd.seq != self.command.seq:
            self.stats.stale += 1
            return False
        self._seq_source = source
        self.last_valid_us = now
        self.accepted += 1
        self.on_command(cmd)
        return True

    # -- channel agility -------------------------------------------------------------------
    def _heard_board(self):
        self._board_heard_us = self.clock.ticks_us()
        if self.searching:
            self.searching = False
            self.stats.rejoins += 1

    def _take_move(self, move):
        self._heard_board()
        if move[MOVE_SWITCH_IN_US] == 0:  # a beacon: the team is on this channel, in this epoch
            self.epoch = move[MOVE_EPOCH]
            return
        if move[MOVE_CHANNEL] == self.channel:
            return
        self._move_channel = move[MOVE_CHANNEL]
        self._move_epoch = move[MOVE_EPOCH]
        self._move_at = ticks_add(self._rx_irq_us, move[MOVE_SWITCH_IN_US])

    def poll(self):
        """The robot's tick: a move falling due, the board lost, a search's next channel."""
        now = self.clock.ticks_us()
        if self._move_channel >= 0:
            if ticks_diff(now, self._move_at) >= 0:
                self.epoch = self._move_epoch
                self.stats.moves += 1
                self._switch(self._move_channel, now)
                self._move_channel = -1
                self._board_heard_us = now
            return
        if self.searching:
            if ticks_diff(now, self._dwell_start) >= SEARCH_DWELL_US:
                self._search_next(now)
        elif ticks_diff(now, self._board_heard_us) >= LOST_US:
            self.searching = True
            self.stats.searches += 1
            self._search_home = self.channel
            self._search_step = 0
            self._search_next(now)

    def _search_next(self, now):
        """Odd steps go round the plan from the channel after the one the search began on (a
        move's likeliest target first), even steps back to that one (the board may still be
        there: a robot out of reach for a while, not a move)."""
        step = self._search_step + 1
        self._search_step = step
        home = self._search_home
        if step & 1:
            plan = self.plan
            if home in plan:  # the other seven in turn, from the one after home
                self._switch(plan[(plan.index(home) + (step >> 1) % (PLAN_LENGTH - 1) + 1) % PLAN_LENGTH], now)
            else:
                self._switch(plan[(step >> 1) % PLAN_LENGTH], now)
        else:
            self._switch(home, now)

    def _switch(self, channel, now):
        """Set the channel through the driver (RF_CH; the chip settles into RX again) and drop
        whatever was heard on the old one."""
        radio = self.radio
        radio.set_channel(channel)
        if self._flush_rx is not None:
            self._flush_rx()
        self.channel = channel
        self._dwell_start = now
        self._seq_source = _FROM_NONE

    # -- replies ---------------------------------------------------------------------------
    def _build_feedback(self):
        fb = self.feedback
        fb.seq = self.command.seq
        self.fill_feedback(fb)
        return encode_feedback_into(self._fb_buf, fb)

    def _answer(self):
        mode = self.mode
        if mode == REPLY_ONE_BY_ONE:
            buf = self._build_feedback()
            radio = self.radio
            radio.stop_listening()
            if self.reply_mode == REPLY_AUTO and self._flush_tx is not None:
                self._flush_tx()  # the queued ACK payload must not go out instead of the reply
            self._sending = True
            radio.send_start(buf, no_ack=True)
        elif mode == REPLY_FAST:
            self._load_ack_payload()

    def _load_ack_payload(self):
        self._write_ack_payload(self._build_feedback())

    def _write_ack_payload(self, buf):
        if self._flush_tx is not None:
            self._flush_tx()
        if self.radio.write_ack_payload(ROBOT_PIPE, buf) is False:
            self.stats.ack_payload_refused += 1
