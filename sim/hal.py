# portable: simulated peripherals, usable under MicroPython for flash-less tests and the benchmark
"""Simulated hardware objects with the `machine`-style API of firmware.hal.

Each object is a plain register: the firmware writes outputs and reads inputs exactly as on the
board, and whoever drives the simulation (a test, or sim.plant through sim.robot) reads
the outputs and sets the inputs. They model no physics themselves; `make_sim_hal` builds a full
bundle around a given radio, clock and timer. ManualClock, ManualTimer and LoopbackRadio stand in
for docs/radio_interface.md's objects when no radio simulator runs (unit tests, benchmark).
"""

from firmware.hal import DribblerHal, Hal, KickerHal, WheelHal
from protocol.compat import ticks_add, ticks_diff
from protocol.radio import RX_DR, TX_DS


class SimPin:
    """A GPIO line; `value()` reads it, `value(v)` drives it; `writes` counts output changes."""

    def __init__(self, level=0):
        self.level = level
        self.writes = 0

    def value(self, level=None):
        if level is None:
            return self.level
        level = 1 if level else 0
        if level != self.level:
            self.writes += 1
        self.level = level
        return None


class SimPwm:
    """A PWM channel; `duty` holds the last `duty_u16` written."""

    def __init__(self):
        self.duty = 0

    def duty_u16(self, duty=None):
        if duty is None:
            return self.duty
        if duty < 0 or duty > 65535:
            raise ValueError("duty_u16 out of 0..65535: " + str(duty))
        self.duty = duty
        return None


class SimAdc:
    """An ADC channel returning `counts` (0..65535)."""

    def __init__(self, counts=0):
        self.counts = counts

    def read_u16(self):
        return self.counts


class SimCounter:
    """A 16-bit hardware counter; `advance(n)` moves it by n counts (either sign)."""

    def __init__(self):
        self.count = 0

    def advance(self, counts):
        self.count = (self.count + counts) & 0xFFFF

    def value(self):
        return self.count


PULSES_KEPT = 16  # a simulated peripheral keeps no unbounded log (the heap runs)


class SimPulse:
    """A one-pulse timer output; `fires` counts the pulses, `fired_us` keeps the widths of the
    last PULSES_KEPT, and `on_fire`, if set, is told each one."""

    def __init__(self):
        self.fires = 0
        self.fired_us = []
        self.on_fire = None

    def fire(self, width_us):
        if width_us <= 0:
            raise ValueError("pulse width must be positive: " + str(width_us))
        self.fires += 1
        if len(self.fired_us) >= PULSES_KEPT:
            self.fired_us.pop(0)
        self.fired_us.append(width_us)
        if self.on_fire is not None:
            self.on_fire(width_us)


class SimImu:
    """An IMU whose raw gyro z / accel x / accel y counts are set from outside."""

    def __init__(self):
        self.gyro_z = 0
        self.accel_x = 0
        self.accel_y = 0

    def read_into(self, buf):
        buf[0] = self.gyro_z
        buf[1] = self.accel_x
        buf[2] = self.accel_y


def make_wheel_hal():
    # The A3930's active-low inputs idle high (not braking, not coasting, not in reset).
    return WheelHal(
        pwm=SimPwm(),
        dir_pin=SimPin(),
        brake=SimPin(1),
        coast=SimPin(1),
        reset=SimPin(1),
        ff1=SimPin(),
        ff2=SimPin(),
        current_adc=SimAdc(32768),
        counter=SimCounter(),
    )


def make_sim_hal(radio, clock, timer, battery_counts=41000):
    """A complete simulated Hal around the given radio/clock/timer (battery ~16 V by default)."""
    wheels = [make_wheel_hal() for _ in range(4)]
    dribbler = DribblerHal(pwm=SimPwm(), dir_pin=SimPin(), current_adc=SimAdc(32768), fault=SimPin())
    kicker = KickerHal(
        charge_pin=SimPin(), cap_adc=SimAdc(0), flat_pulse=SimPulse(), chip_pulse=SimPulse()
    )
    return Hal(
        wheels=wheels,
        dribbler=dribbler,
        kicker=kicker,
        imu=SimImu(),
        battery_adc=SimAdc(battery_counts),
        radio=radio,
        clock=clock,
        timer=timer,
    )


class ManualClock:
    """A clock the caller moves: `ticks_us()` wraps like MicroPython's, `now_us` does not."""

    def __init__(self, now_us=0):
        self.now_us = now_us
        # The tick period minus one, as a small int (TICKS_PERIOD itself is a big int on the
        # 64-bit unix port and would allocate on every call).
        self._mask = ticks_add(0, -1)

    def ticks_us(self):
        return self.now_us & self._mask

    def advance(self, delta_us):
        self.now_us += delta_us


class ManualTimer:
    """A one-shot timer on a ManualClock; `poll()` fires the callback once its deadline passed."""

    def __init__(self, clock):
        self.clock = clock
        self.deadline = None
        self.callback = None

    def call_at(self, ticks, callback):
        self.deadline = ticks
        self.callback = callback

    def cancel(self):
        self.deadline = None
        self.callback = None

    def poll(self):
        if self.deadline is not None and ticks_diff(self.clock.ticks_us(), self.deadline) >= 0:
            callback = self.callback
            self.cancel()
            callback()


class LoopbackRadio:
    """A radio whose air is the caller: `deliver(packet)` plays a packet arriving on a pipe.

    Transmissions complete at once (TX_DS) and are kept in `sent`; ACK payloads in `ack_payloads`.
    It checks the calls' preconditions (listening state, payload size) like the real chip would
    misbehave, raising instead.
    """

    def __init__(self):
        self.channel = None
        self.tx_address = None
        self.rx_addresses = {}
        self.listening = False
        self.rx_fifo = []
        self.sent = []
        self.ack_payloads = []
        self.handler = None
        self.calls = []
        self.flushes = 0

    def set_channel(self, channel):
        self.channel = channel

    def open_tx_pipe(self, address):
        self.tx_address = bytes(address)

    def open_rx_pipe(self, pipe, address):
        self.rx_addresses[pipe] = bytes(address)

    def set_retries(self, ard_us, arc):
        self.calls.append(("set_retries", ard_us, arc))

    def start_listening(self):
        self.listening = True

    def stop_listening(self):
        self.listening = False

    def any(self):
        return len(self.rx_fifo) > 0

    def recv(self):
        return self.rx_fifo.pop(0)

    def send_start(self, buf, no_ack=False):
        if self.listening:
            raise RuntimeError("send_start while listening")
        if len(buf) > 32:
            raise ValueError("payload over 32 bytes")
        self.sent.append((self.tx_address, bytes(buf), no_ack))
        if self.handler is not None:
            self.handler(TX_DS)

    def send_done(self):
        return 1

    def write_ack_payload(self, pipe, buf):
        if len(buf) > 32:
            raise ValueError("ACK payload over 32 bytes")
        self.ack_payloads.append((pipe, bytes(buf)))
        return True

    def observe_tx(self):
        return (0, 0)

    def flush_tx(self):
        self.flushes += 1

    def irq(self, handler):
        self.handler = handler

    def power_up(self):
        pass

    def power_down(self):
        pass

    def deliver(self, packet):
        """A packet arrives (while listening it lands in the 3-deep FIFO and raises RX_DR)."""
        if not self.listening:
            return False
        if len(self.rx_fifo) >= 3:
            return False
        self.rx_fifo.append(bytes(packet))
        if self.handler is not None:
            self.handler(RX_DR)
        return True
