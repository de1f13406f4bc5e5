# portable: hand-driven hardware for the scheduler tests under MicroPython and CPython
"""A clock, a one-shot timer and a radio that a test drives by hand: it fires the IRQ, the timer
and sets the time itself, and reads back what the code under test asked the radio to do. The
clock and timer are firmware's simulated ones with two conveniences."""

from sim.hal import ManualClock, ManualTimer


class FakeClock(ManualClock):
    """firmware's ManualClock, starting at 1000 us, with `now` as the tests write it."""

    def __init__(self):
        super().__init__(1000)

    @property
    def now(self):
        return self.now_us

    @now.setter
    def now(self, value):
        self.now_us = value


class FakeTimer(ManualTimer):
    """firmware's ManualTimer; `fire(clock)` jumps the clock to the deadline and fires."""

    def __init__(self, clock=None):
        super().__init__(clock)

    def fire(self, clock):
        self.clock = clock
        clock.now_us = self.deadline
        self.poll()


class FakeRadio:
    def __init__(self):
        self.sent = []  # (tx address, payload, no_ack)
        self.rx = []
        self.handler = None
        self.tx_address = None
        self.listening = False
        self.flushes = 0
        self.retries = None
        self.channel = None
        self.pipes = {}

    def irq(self, handler):
        self.handler = handler

    def set_channel(self, channel):
        self.channel = channel

    def set_retries(self, ard_us, arc):
        self.retries = (ard_us, arc)

    def open_tx_pipe(self, address):
        self.tx_address = bytes(address)

    def open_rx_pipe(self, pipe, address):
        self.pipes[pipe] = bytes(address)

    def start_listening(self):
        self.listening = True

    def stop_listening(self):
        self.listening = False

    def send_start(self, buf, no_ack=False):
        self.sent.append((self.tx_address, bytes(buf), no_ack))

    def any(self):
        return len(self.rx) > 0

    def recv(self):
        return self.rx.pop(0)

    def flush_tx(self):
        self.flushes += 1

    def write_ack_payload(self, pipe, buf):
        pass

    def fire(self, flags):
        self.handler(flags)


class Events:
    """A scheduler listener that records every call."""

    def __init__(self):
        self.calls = []

    def on_sent(self, robot_id, seq, t):
        self.calls.append(("sent", robot_id, seq))

    def on_reply(self, robot_id, seq, latency_us, feedback):
        self.calls.append(("reply", robot_id, seq, latency_us, feedback.battery_v))

    def on_lost(self, robot_id, seq, cause):
        self.calls.append(("lost", robot_id, seq, cause))

    def on_cycle(self, t, polled):
        self.calls.append(("cycle", polled))

    def kinds(self):
        return [call[0] for call in self.calls]
