# portable: the wireless board's channel survey runs on its microcontroller under MicroPython
"""The channel survey a team runs at a venue: for each nRF24 channel, listen briefly and read the
chip's carrier detect (RPD: a signal above -64 dBm since RX settled), sweep after sweep; per
channel the number of sweeps that heard a carrier. It is what the well-known nRF24 scanner
programs do (set RF_CH, CE high, wait, read RPD, CE low), driven by the radio's one-shot timer,
so it runs on the board and on sim_radio unchanged.

`ChannelScanner` is the survey over channels first..last; `ScanService` is the board's side of a
survey asked for over the PC link (basestation.board.pc_link): it stops the scheduler (the
radio is the scheduler's, and the robots get no commands while the board listens), runs the
survey, starts the scheduler again and hands the counts back. It does not judge the channels:
the PC turns counts into fractions and recommends (basestation.scan).
"""

from protocol.compat import const, ticks_add
from protocol.link import SCAN_BAD_REQUEST, SCAN_BUSY, SCAN_OK
from protocol.radio import CHANNEL_MAX

SETTLE_US = const(130)  # Tstby2a: CE high to RX (datasheet); RPD is valid 40 us after that
DWELL_MIN_US = const(40)  # RPD needs 40 us of AGC after settling (datasheet, section 6.4)
DWELL_US = const(128)  # listening after settling, as the RF24 library's scanner example waits
SWEEPS = const(100)


class ChannelScanner:
    """Sweeps channels `first`..`last` of `radio` (the radio interface with `carrier()`), each
    for SETTLE_US + dwell_us on `clock`/`timer`; `hits[channel]` counts the sweeps that heard a
    carrier there. `start(sweeps, dwell_us, on_done)`; `on_done(scanner)` when every sweep is
    done. The radio is left not listening."""

    def __init__(self, radio, clock, timer, first=0, last=CHANNEL_MAX):
        if not 0 <= first <= last <= CHANNEL_MAX:
            raise ValueError("scan channels must be 0 <= first <= last <= " + str(CHANNEL_MAX))
        self.radio = radio
        self.clock = clock
        self.timer = timer
        self.first = first
        self.last = last
        self.hits = [0] * (CHANNEL_MAX + 1)
        self.sweeps = 0  # the sweeps asked for
        self.sweeps_done = 0
        self.dwell_us = DWELL_US
        self.running = False
        self._channel = first
        self._on_done = None

    def start(self, sweeps, dwell_us=DWELL_US, on_done=None):
        if self.running:
            raise RuntimeError("a scan is running")
        if sweeps < 1 or dwell_us < DWELL_MIN_US:
            raise ValueError("scan: sweeps >= 1 and dwell >= " + str(DWELL_MIN_US) + " us")
        for channel in range(len(self.hits)):
            self.hits[channel] = 0
        self.sweeps = sweeps
        self.sweeps_done = 0
        self.dwell_us = dwell_us
        self._on_done = on_done
        self._channel = self.first
        self.running = True
        self._listen()

    def stop(self):
        """Abandon the survey (no on_done); the radio stops listening."""
        if self.running:
            self.running = False
            self.timer.cancel()
            self.radio.stop_listening()

    def _listen(self):
        self.radio.set_channel(self._channel)
        self.radio.start_listening()
        self.timer.call_at(ticks_add(self.clock.ticks_us(), SETTLE_US + self.dwell_us), self._sample)

    def _sample(self):
        if not self.running:
            return
        radio = self.radio
        if radio.carrier():
            self.hits[self._channel] += 1
        radio.stop_listening()
        if self._channel < self.last:
            self._channel += 1
        else:
            self._channel = self.first
            self.sweeps_done += 1
            if self.sweeps_done >= self.sweeps:
                self.running = False
                if self._on_done is not None:
                    self._on_done(self)
                return
        self._listen()


class ScanService:
    """A survey on request, between the scheduler and its listener: `request(sweeps, dwell_us,
    on_done)` answers SCAN_OK (accepted), SCAN_BUSY or SCAN_BAD_REQUEST. It takes the
    scheduler's place with its listener and forwards every call; at the end of the scheduler's
    current cycle (every exchange of it settled, so the loss accounting stays exact) it stops
    the scheduler, flushes the radio's TX FIFO and surveys; afterwards it flushes the RX FIFO,
    starts the scheduler again and calls `on_done(scanner)`. A scheduler that is not running
    (or none) does not delay the survey."""

    def __init__(self, radio, clock, timer, scheduler=None):
        self.radio = radio
        self.scheduler = scheduler
        self.listener = None
        if scheduler is not None:
            self.listener = scheduler.listener
            scheduler.listener = self
        self.scanner = ChannelScanner(radio, clock, timer)
        self.surveys = 0
        self._pending = None  # (sweeps, dwell_us) waiting for the cycle to end
        self._on_done = None
        self._resume = False

    @property
    def busy(self):
        return self.scanner.running or self._pending is not None

    def request(self, sweeps, dwell_us, on_done):
        if self.busy:
            return SCAN_BUSY
        if sweeps < 1 or dwell_us < DWELL_MIN_US:
            return SCAN_BAD_REQUEST
        self._on_done = on_done
        self._pending = (sweeps, dwell_us)
        if self.scheduler is None or not self.scheduler.running:
            self._begin()
        return SCAN_OK

    def _begin(self):
        sweeps, dwell_us = self._pending
        self._pending = None
        self._resume = self.scheduler is not None and self.scheduler.running
        if self._resume:
            self.scheduler.stop()
        self.radio.flush_tx()
        self.radio.stop_listening()
        self.scanner.start(sweeps, dwell_us, self._done)

    def _done(self, scanner):
        self.surveys += 1
        self.radio.flush_rx()
        if self._resume:
            self.scheduler.start()
        if self._on_done is not None:
            self._on_done(scanner)

    # ----- the scheduler's listener calls, forwarded -----

    def on_sent(self, robot_id, seq, t):
        self.listener.on_sent(robot_id, seq, t)

    def on_reply(self, robot_id, seq, latency_us, feedback):
        self.listener.on_reply(robot_id, seq, latency_us, feedback)

    def on_lost(self, robot_id, seq, cause):
        self.listener.on_lost(robot_id, seq, cause)

    def on_cycle(self, t, polled):
        self.listener.on_cycle(t, polled)
        if self._pending is not None:
            self._begin()  # the scheduler checks `running` after this call: no new cycle

    def __getattr__(self, name):
        return getattr(self.listener, name)  # any other listener call the scheduler makes
