# portable: the hardware bundles the robot's firmware is built on, the same on the board and in tests
"""The hardware abstraction layer: which hardware objects the firmware needs, bundled per device.

Every object is passed in; the firmware never imports `machine`. The objects follow
MicroPython's `machine` API so that on the STM32F7 board the real peripherals fit directly:

- pin: `value()` reads, `value(v)` writes 0/1 (machine.Pin).
- pwm: `duty_u16(d)` sets the duty cycle 0..65535 (machine.PWM).
- adc: `read_u16()` returns 0..65535 (machine.ADC).
- counter: `value()` returns a 16-bit wrapping count (a timer in encoder or hall-edge mode).
- pulse: `fire(width_us)` starts one pulse of that width (a timer in one-pulse mode).
- imu: `read_into(buf)` fills `buf[0..2]` with raw signed gyro z, accel x, accel y counts.
- radio, clock, timer: as in docs/radio_interface.md.

This module only names and groups them; simulated implementations live in sim.hal.
"""


class WheelHal:
    """One wheel: an Allegro A3930/A3931 BLDC controller, its current sense and speed counter.

    `brake`, `coast` and `reset` are the driver's active-low inputs; `ff1`/`ff2` its fault flags.
    """

    def __init__(self, pwm, dir_pin, brake, coast, reset, ff1, ff2, current_adc, counter):
        self.pwm = pwm
        self.dir_pin = dir_pin
        self.brake = brake
        self.coast = coast
        self.reset = reset
        self.ff1 = ff1
        self.ff2 = ff2
        self.current_adc = current_adc
        self.counter = counter


class DribblerHal:
    """The dribbler: a brushed DC motor on an H-bridge (PWM + DIR) with a current sensor."""

    def __init__(self, pwm, dir_pin, current_adc, fault):
        self.pwm = pwm
        self.dir_pin = dir_pin
        self.current_adc = current_adc
        self.fault = fault


class KickerHal:
    """The kicker: a boost charger enable, the capacitor voltage and two IGBT pulse outputs."""

    def __init__(self, charge_pin, cap_adc, flat_pulse, chip_pulse):
        self.charge_pin = charge_pin
        self.cap_adc = cap_adc
        self.flat_pulse = flat_pulse
        self.chip_pulse = chip_pulse


class Hal:
    """Everything the robot's firmware touches: four wheels, dribbler, kicker, IMU, battery, radio."""

    def __init__(self, wheels, dribbler, kicker, imu, battery_adc, radio, clock, timer):
        if len(wheels) != 4:
            raise ValueError("the robot has 4 wheels, got " + str(len(wheels)))
        self.wheels = wheels
        self.dribbler = dribbler
        self.kicker = kicker
        self.imu = imu
        self.battery_adc = battery_adc
        self.radio = radio
        self.clock = clock
        self.timer = timer
