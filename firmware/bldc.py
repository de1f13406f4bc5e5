# portable: the wheel motor driver runs in the robot's 1 kHz control tick
"""One wheel: an Allegro A3930/A3931 BLDC controller driven in torque (current) control.

Cascade per control tick: wheel speed from the 16-bit counter -> speed PI (+ acceleration
feed-forward) -> current setpoint -> current PI on the sensed current (+ back-EMF and R*i feed-forward)
-> voltage -> PWM duty against the measured bus voltage, DIR for the sign. The driver's
active-low BRAKE/COAST/RESET inputs and its FF1/FF2 fault flags are handled here; a latched
fault coasts the wheel and is retried with a RESET pulse.

Fixed-point integers throughout (mA, mV, mrad/s, Q10/Q16 gains): MicroPython boxes every float
on the heap, so integer arithmetic keeps the tick allocation-free. Every product stays below
2**30 so it is a small int on a 32-bit MCU as well. It does not commutate (the A3930 does that
from the halls) and does not know about the robot body (firmware.kinematics does).
"""

from firmware.current_loop import CurrentLoop, CurrentSense
from protocol.compat import const

MODE_COAST = const(0)
MODE_SPEED = const(1)
MODE_CURRENT = const(2)
MODE_BRAKE = const(3)

# FF1/FF2 decoded (FF1 is bit 1, FF2 bit 0). Grouping after the A3930/A3931 diagnostic table:
# both flags low is "no fault"; each flag alone names a bridge short; both high is the
# supply/thermal/logic group. Check the polarity against the datasheet revision on hardware.
FAULT_NONE = const(0)
FAULT_SHORT_TO_GROUND = const(1)
FAULT_SHORT_TO_SUPPLY = const(2)
FAULT_UNDERVOLTAGE_OVERTEMP_LOGIC = const(3)
FAULT_NAMES = ("none", "short_to_ground", "short_to_supply", "undervoltage_overtemp_logic")


def fault_name(code):
    return FAULT_NAMES[code]


class WheelDriver:
    """Speed and current loops for one A3930-driven wheel; outputs only through its WheelHal."""

    def __init__(self, hal, config):
        self.hal = hal
        period_s = config.control_period_us * 1e-6
        rad_per_count = 6.283185307179586 / (config.counts_per_motor_rev * config.gear_ratio)
        # counts per tick -> wheel mrad/s, Q10
        self._speed_q10 = round(rad_per_count / period_s * 1000 * 1024)
        self.sense = CurrentSense(hal.current_adc, config.current_a_per_count, config.current_zero_count)
        self.loop = CurrentLoop(
            hal.pwm, hal.dir_pin, config.current_kp_v_a, config.current_ki_v_as, config.control_period_us
        )
        self._current_max_ma = round(config.wheel_current_max_a * 1000)
        # back-EMF at the motor in mV per wheel mrad/s (ke = kt in SI), Q10
        self._bemf_q10 = round(config.motor_kt_nm_a * config.gear_ratio * 1024)
        self._r_q10 = round(config.motor_resistance_ohm * 1024)  # mV per mA
        self._spd_kp_q10 = round(config.speed_kp_a_rad_s * 1024)
        # integral state is in urad (mrad/s summed per 1 ms tick); mA per urad, Q16
        self._spd_ki_q16 = round(config.speed_ki_a_rad * period_s * 65536)
        self._spd_integ_max = (self._current_max_ma << 16) // max(self._spd_ki_q16, 1)
        self._ff_q10 = round(config.wheel_inertia_ff_a_rad_s2 / period_s * 1024)
        self._filter_shift = config.speed_filter_shift
        self._retry_ticks = config.fault_retry_us // config.control_period_us
        self._last_count = hal.counter.value()
        self.mode = MODE_COAST
        self.fault = FAULT_NONE
        self.fault_count = 0
        self._fault_ticks = 0
        self._in_reset = False
        self.speed_ref_mrad_s = 0
        self.current_ref_ma = 0
        self.speed_raw_mrad_s = 0
        self.speed_mrad_s = 0
        self.current_ma = 0
        self._last_speed_ref = 0
        self._spd_integ = 0
        self._apply_mode_pins()

    # -- commands -------------------------------------------------------------------------
    def set_speed(self, speed_mrad_s):
        """Speed control (torque loop underneath) towards this wheel speed."""
        self.speed_ref_mrad_s = speed_mrad_s
        self._set_mode(MODE_SPEED)

    def set_current(self, current_ma):
        """Torque control only: hold this motor current (the speed loop is bypassed)."""
        lim = self._current_max_ma
        self.current_ref_ma = lim if current_ma > lim else (-lim if current_ma < -lim else current_ma)
        self._set_mode(MODE_CURRENT)

    def brake(self):
        """Short the windings through the low-side FETs (A3930 BRAKE)."""
        self._set_mode(MODE_BRAKE)

    def coast(self):
        """All bridge FETs off (A3930 COAST): the wheel spins freely."""
        self._set_mode(MODE_COAST)

    def _set_mode(self, mode):
        if mode != self.mode:
            if self.mode != MODE_SPEED or mode != MODE_CURRENT:
                self.loop.reset()
            self._spd_integ = 0
            self._last_speed_ref = self.speed_mrad_s
            self.mode = mode
            self._apply_mode_pins()

    def _apply_mode_pins(self):
        hal = self.hal
        active = self.mode == MODE_SPEED or self.mode == MODE_CURRENT
        hal.brake.value(0 if self.mode == MODE_BRAKE else 1)
        hal.coast.value(1 if (active or self.mode == MODE_BRAKE) and self.fault == FAULT_NONE else 0)
        if not active:
            hal.pwm.duty_u16(0)

    # -- the control tick -------------------------------------------------------------------
    def tick(self, vbus_mv):
        hal = self.hal
        count = hal.counter.value()
        delta = (count - self._last_count) & 0xFFFF
        if delta >= 0x8000:
            delta -= 0x10000
        self._last_count = count
        raw = (delta * self._speed_q10) >> 10
        self.speed_raw_mrad_s = raw
        self.speed_mrad_s += (raw - self.speed_mrad_s) >> self._filter_shift
        self.current_ma = self.sense.read_ma()
        code = (hal.ff1.value() << 1) | hal.ff2.value()
        if code != FAULT_NONE or self.fault != FAULT_NONE:
            self._handle_fault(code)
            return
        mode = self.mode
        if mode == MODE_SPEED:
            ref = self.speed_ref_mrad_s
            integ = self._spd_integ + ref - raw
            lim = self._spd_integ_max
            integ = lim if integ > lim else (-lim if integ < -lim else integ)
            self._spd_integ = integ
            ff = ((ref - self._last_speed_ref) * self._ff_q10) >> 10
            self._last_speed_ref = ref
            cur = (((ref - self.speed_mrad_s) * self._spd_kp_q10) >> 10) + ((integ * self._spd_ki_q16) >> 16) + ff
            lim = self._current_max_ma
            self.current_ref_ma = lim if cur > lim else (-lim if cur < -lim else cur)
        elif mode != MODE_CURRENT:
            return
        ref = self.current_ref_ma
        ff = (self.speed_mrad_s * self._bemf_q10 + ref * self._r_q10) >> 10
        self.loop.run(ref, self.current_ma, ff, vbus_mv, vbus_mv)

    def _handle_fault(self, code):
        hal = self.hal
        if self.fault == FAULT_NONE:
            self.fault = code
            self.fault_count += 1
            self._fault_ticks = 0
            self.loop.reset()
            self._spd_integ = 0
            hal.pwm.duty_u16(0)
            hal.coast.value(0)
            return
        self._fault_ticks += 1
        if self._in_reset:
            hal.reset.value(1)
            self._in_reset = False
        elif self._fault_ticks >= self._retry_ticks:
            if code == FAULT_NONE:
                self.fault = FAULT_NONE
                self._last_speed_ref = self.speed_mrad_s
                self._apply_mode_pins()
            else:
                hal.reset.value(0)
                self._in_reset = True
                self._fault_ticks = 0
