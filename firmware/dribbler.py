# portable: the dribbler driver runs in the robot's 1 kHz control tick
"""The dribbler: a brushed DC motor held at a torque (current) setpoint, and ball detection.

The setpoint is a fraction of the maximum dribbler torque (the Command's `dribbler`, 0..1,
kept here as 0..1000). The torque loop's voltage is capped at `dribbler_voltage_max_v`, which
limits the free-running speed: without a ball the roller spins up until that cap and draws
only its friction current; with a ball against it the load holds the speed down and the loop
reaches the setpoint. So "ball on the dribbler" is a current above the free-running current
(learned while the loop is voltage-limited and well short of its setpoint) by `dribbler_ball_current_a`, for `dribbler_ball_ticks` in a row. Detection therefore
needs the dribbler on at a setpoint above that margin; it does not see a ball otherwise.
"""

from firmware.current_loop import CurrentLoop, CurrentSense


class DribblerDriver:
    """Torque loop and ball detector for the dribbler motor behind a DribblerHal."""

    def __init__(self, hal, config):
        self.hal = hal
        self.sense = CurrentSense(hal.current_adc, config.current_a_per_count, config.current_zero_count)
        self.loop = CurrentLoop(
            hal.pwm, hal.dir_pin, config.dribbler_kp_v_a, config.dribbler_ki_v_as, config.control_period_us
        )
        self._max_ma = round(config.dribbler_current_max_a * 1000)
        self._vmax_mv = round(config.dribbler_voltage_max_v * 1000)
        self._ball_margin_ma = round(config.dribbler_ball_current_a * 1000)
        self._ball_ticks = config.dribbler_ball_ticks
        self._spinup_ticks = config.dribbler_spinup_us // config.control_period_us
        self._running_ticks = 0
        self._spun_up = False
        self.torque_permille = 0
        self.current_ref_ma = 0
        self.current_ma = 0
        self.free_current_ma = 0
        self.ball = False
        self._ball_count = 0
        self.enabled = True
        self.fault = False

    def set_torque(self, permille):
        """Hold `permille` / 1000 of the maximum dribbler torque (0 = off)."""
        permille = 0 if permille < 0 else (1000 if permille > 1000 else permille)
        if permille == 0 or self.torque_permille == 0:
            self._running_ticks = 0
            self._spun_up = False
        self.torque_permille = permille
        self.current_ref_ma = (permille * self._max_ma) // 1000

    def disable(self):
        self.enabled = False
        self.loop.reset()
        self.hal.pwm.duty_u16(0)

    def tick(self, vbus_mv):
        meas = self.sense.read_ma()
        self.current_ma = meas
        self.fault = self.hal.fault.value() == 1
        if not self.enabled or self.fault or self.current_ref_ma == 0:
            if self.loop.voltage_mv != 0:
                self.loop.reset()
            self.hal.pwm.duty_u16(0)
            self._see_ball(False)
            return
        saturated = self.loop.run(self.current_ref_ma, meas, 0, self._vmax_mv, vbus_mv)
        if saturated and meas < self.current_ref_ma - self._ball_margin_ma:
            # Voltage-limited and well short of the setpoint means free-running: learn its
            # current (a slow low-pass, so a ball arriving does not drag it up).
            if self._spun_up:
                self.free_current_ma += (meas - self.free_current_ma) >> 5
            else:
                self.free_current_ma = meas
                self._spun_up = True
        if self._running_ticks < self._spinup_ticks:
            self._running_ticks += 1
        elif not self._spun_up:
            self._spun_up = True  # never reached free running: a ball was there from the start
        # While spinning up the roller draws its full setpoint without any ball: no verdict.
        self._see_ball(self._spun_up and meas - self.free_current_ma > self._ball_margin_ma)

    def _see_ball(self, loaded):
        if loaded == self.ball:
            self._ball_count = 0
            return
        self._ball_count += 1
        if self._ball_count >= self._ball_ticks:
            self.ball = loaded
            self._ball_count = 0
