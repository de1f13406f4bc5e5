# portable: the torque (current) loop shared by the wheel and dribbler drivers, run every tick
"""PI control of a motor's sensed current, giving a PWM duty and a direction bit.

Integers only: current in mA, voltage in mV, gains in Q10 (volts per amp is mV per mA). The
integrator is clamped to the voltage limit (anti-windup). A caller-supplied feed-forward
voltage (back-EMF for the wheels) is added before the limit. The duty is the voltage over the
measured bus voltage, so battery sag does not change the loop gain. It reads no pins itself
apart from writing the PWM and DIR it is given.
"""

from protocol.compat import const

_DUTY_MAX = const(65535)


class CurrentSense:
    """ADC counts -> mA for a bidirectional current-sense amplifier centred on `zero_count`."""

    def __init__(self, adc, a_per_count, zero_count):
        self.adc = adc
        self._q16 = round(a_per_count * 1000 * 65536)
        self._zero = zero_count

    def read_ma(self):
        return ((self.adc.read_u16() - self._zero) * self._q16) >> 16


class CurrentLoop:
    """One PI current controller driving `pwm` (duty_u16) and `dir_pin` (1 = reverse)."""

    def __init__(self, pwm, dir_pin, kp_v_a, ki_v_as, period_us):
        self.pwm = pwm
        self.dir_pin = dir_pin
        self._kp_q10 = round(kp_v_a * 1024)
        self._ki_q10 = round(ki_v_as * period_us * 1e-6 * 1024)
        self._integ_q10 = 0
        self.voltage_mv = 0
        self._reverse = -1

    def reset(self):
        self._integ_q10 = 0
        self.voltage_mv = 0

    def run(self, ref_ma, meas_ma, ff_mv, vmax_mv, vbus_mv):
        """One step; returns True when the voltage limit was hit (the loop is saturated)."""
        err = ref_ma - meas_ma
        integ = self._integ_q10 + err * self._ki_q10
        lim = vmax_mv << 10
        integ = lim if integ > lim else (-lim if integ < -lim else integ)
        self._integ_q10 = integ
        volts = (err * self._kp_q10 + integ) >> 10
        volts += ff_mv
        saturated = True
        if volts > vmax_mv:
            volts = vmax_mv
        elif volts < -vmax_mv:
            volts = -vmax_mv
        else:
            saturated = False
        self.voltage_mv = volts
        reverse = 1 if volts < 0 else 0
        if reverse != self._reverse:
            self.dir_pin.value(reverse)
            self._reverse = reverse
        if reverse:
            volts = -volts
        duty = (volts * _DUTY_MAX) // vbus_mv if vbus_mv > 0 else 0
        self.pwm.duty_u16(duty if duty < _DUTY_MAX else _DUTY_MAX)
        return saturated
