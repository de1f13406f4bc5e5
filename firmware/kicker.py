# portable: the kicker's charge control runs in the control tick, kicks on command
"""The kicker: capacitor charge control, flat kick and chip, refusal rules and safe discharge.

Charging runs only while armed, with hysteresis between `cap_recharge_v` and `cap_target_v`.
A kick request fires at most once per `kick_holdoff_us`, and only when armed and the capacitor is
at least `cap_ready_v`; otherwise it is refused and counted by reason. The pulse width comes
from the solenoid model (energy = C/2 (V0^2 - V1^2), V1 = V0 exp(-t / RC), ball speed =
k * energy): the firmware inverts it for the measured capacitor voltage at the moment of firing
(floats there: one kick, not every tick). Charging longer than `charge_timeout_us` without
reaching the target sets `fault` (a dead charger or a shorted capacitor). Disarming, an emergency stop or a low battery stops
the charger and discharges the capacitor through short pulses until it is below `cap_safe_v`.
It does not decide when a ball is in front of it (the robot's command does).
"""

import math

from protocol.compat import const

STATE_IDLE = const(0)
STATE_ARMED = const(1)
STATE_DISCHARGING = const(2)


class KickerDriver:
    """Charge, fire and discharge through a KickerHal; call `tick()` every control period."""

    def __init__(self, hal, config):
        self.hal = hal
        self._v_q16 = round(config.cap_v_per_count * 10 * 65536)  # counts -> 0.1 V
        self._target_dv = round(config.cap_target_v * 10)
        self._recharge_dv = round(config.cap_recharge_v * 10)
        self._ready_dv = round(config.cap_ready_v * 10)
        self._safe_dv = round(config.cap_safe_v * 10)
        self._rc_s = config.solenoid_resistance_ohm * config.cap_farad
        self._half_c = 0.5 * config.cap_farad
        self._k_flat = config.kick_m_s_per_joule
        self._k_chip = config.chip_m_s_per_joule
        self._min_us = config.kick_min_us
        self._max_us = config.kick_max_us
        self._holdoff_ticks = config.kick_holdoff_us // config.control_period_us
        self._discharge_us = config.discharge_pulse_us
        self._discharge_ticks = max(1, config.discharge_period_us // config.control_period_us)
        self._charge_timeout_ticks = config.charge_timeout_us // config.control_period_us
        self._charge_ticks = 0
        self.fault = False  # charging for longer than charge_timeout_us without reaching target
        self.state = STATE_IDLE
        self.cap_dv = 0  # capacitor voltage in 0.1 V
        self.charging = False
        self._since_kick = self._holdoff_ticks
        self._since_pulse = 0
        self.kicks = 0
        self.refused_not_armed = 0
        self.refused_not_charged = 0
        self.refused_holdoff = 0
        self.last_width_us = 0

    @property
    def ready(self):
        return self.state == STATE_ARMED and self.cap_dv >= self._ready_dv

    def arm(self):
        if self.state != STATE_ARMED:
            self.state = STATE_ARMED

    def disarm(self):
        """Stop charging and bleed the capacitor down safely (pulses until below cap_safe_v)."""
        if self.state == STATE_ARMED or self.cap_dv > self._safe_dv:
            self.state = STATE_DISCHARGING
        self._set_charging(False)
        self._charge_ticks = 0

    def pulse_width_us(self, speed_m_s, chip):
        """Pulse that gives `speed_m_s` at the present capacitor voltage (clamped to limits)."""
        k = self._k_chip if chip else self._k_flat
        volts = self.cap_dv / 10
        stored_j = self._half_c * volts * volts
        wanted_j = speed_m_s / k
        if wanted_j >= stored_j:
            return self._max_us
        width = round(-self._rc_s / 2 * math.log(1 - wanted_j / stored_j) * 1e6)
        return self._min_us if width < self._min_us else (self._max_us if width > self._max_us else width)

    def can_fire(self):
        """Armed, charged and out of the hold-off: a kick now would fire."""
        return self.ready and self._since_kick >= self._holdoff_ticks

    def kick(self, speed_m_s, chip=False):
        """Fire now if allowed; returns the pulse width fired, or 0 when refused (counted)."""
        if speed_m_s <= 0:
            return 0
        if self.state != STATE_ARMED:
            self.refused_not_armed += 1
            return 0
        if self.cap_dv < self._ready_dv:
            self.refused_not_charged += 1
            return 0
        if self._since_kick < self._holdoff_ticks:
            self.refused_holdoff += 1
            return 0
        width = self.pulse_width_us(speed_m_s, chip)
        (self.hal.chip_pulse if chip else self.hal.flat_pulse).fire(width)
        self._since_kick = 0
        self.kicks += 1
        self.last_width_us = width
        return width

    def _set_charging(self, on):
        if on != self.charging:
            self.charging = on
            self.hal.charge_pin.value(1 if on else 0)

    def tick(self):
        self.cap_dv = (self.hal.cap_adc.read_u16() * self._v_q16) >> 16
        if self._since_kick < self._holdoff_ticks:
            self._since_kick += 1
        state = self.state
        if state == STATE_ARMED:
            if self.charging:
                if self.cap_dv >= self._target_dv:
                    self._set_charging(False)
                    self._charge_ticks = 0
                    self.fault = False
                else:
                    self._charge_ticks += 1
                    if self._charge_ticks > self._charge_timeout_ticks:
                        self.fault = True
            elif self.cap_dv < self._recharge_dv:
                self._set_charging(True)
        elif state == STATE_DISCHARGING:
            if self.cap_dv <= self._safe_dv:
                self.state = STATE_IDLE
                return
            self._since_pulse += 1
            if self._since_pulse >= self._discharge_ticks:
                self._since_pulse = 0
                self.hal.flat_pulse.fire(self._discharge_us)
