# portable: the robot's main-board firmware, the same file on the STM32F7 and under CPython
"""The robot: radio link in, 1 kHz control tick out, over a HAL passed in by the caller.

`Robot(robot_id, hal, config=None)`; `start()` brakes the wheels and configures the radio;
`control_tick()` runs one control period: battery and kicker, failsafe and battery cutoff,
acceleration-limited reference (+ a gyro heading-rate trim) -> inverse kinematics -> four wheel
speed/torque loops, least-squares forward kinematics + IMU fusion, dribbler torque loop, local log.
Commands arrive in the radio IRQ (firmware.radio_link) and only set targets; the tick never
allocates (integers, preallocated lists). It does not schedule itself: the board's timer or the
simulator calls `control_tick()` every `control_period_us`.
"""

from firmware.bldc import FAULT_NONE, MODE_BRAKE, MODE_SPEED, WheelDriver
from firmware.config import RobotConfig
from firmware.dribbler import DribblerDriver
from firmware.fusion import ImuEncoderFusion
from firmware.kicker import KickerDriver
from firmware.kinematics import AccelLimiter, OmniKinematics
from firmware.radio_link import RadioLink
from firmware.telemetry_log import LocalLog, LogPager
from protocol.portable import command_milli_into, set_feedback_milli
from protocol.telemetry import (
    LOG_BALL,
    LOG_CUTOFF,
    LOG_DRIBBLER_FAULT,
    LOG_ESTOP,
    LOG_FAILSAFE,
    LOG_KICKED,
    LOG_LOW_BATTERY,
    LOG_WHEEL_FAULT,
)


class Robot:
    """One robot's firmware; see the module docstring for the tick's order."""

    def __init__(self, robot_id, hal, config=None):
        cfg = config if config is not None else RobotConfig()
        self.config = cfg
        self.robot_id = robot_id
        self.hal = hal
        self.wheels = [WheelDriver(w, cfg) for w in hal.wheels]
        self.dribbler = DribblerDriver(hal.dribbler, cfg)
        self.kicker = KickerDriver(hal.kicker, cfg)
        self.kinematics = OmniKinematics(cfg)
        self.limiter = AccelLimiter(cfg)
        self.fusion = ImuEncoderFusion(cfg)
        self.log = LocalLog(cfg.log_records)
        self.pager = LogPager(self.log)
        self.link = RadioLink(
            robot_id, hal.radio, hal.clock, cfg, self._on_command, self._fill_feedback, hal.timer
        )
        self._battery_q16 = round(cfg.battery_v_per_count * 1000 * 65536)
        self._low_mv = round(cfg.battery_low_v * 1000)
        self._cutoff_mv = round(cfg.battery_cutoff_v * 1000)
        self._cutoff_ticks = cfg.battery_cutoff_ticks
        self._failsafe_us = cfg.failsafe_timeout_us
        self._log_period = cfg.log_period_ticks
        self._period_ms = cfg.control_period_us // 1000 or 1
        self._trim_ki_q8 = round(cfg.heading_rate_ki_per_s * cfg.control_period_us * 1e-6 * 1000 * 256)
        self._trim_max_urad_s = round(cfg.heading_trim_max_rad_s * 1e6)
        self.omega_trim_urad_s = 0
        self.vbus_mv = (hal.battery_adc.read_u16() * self._battery_q16) >> 16
        self.low_battery = False
        self.cutoff = False
        self._below_cutoff = 0
        self.failsafe = True  # no valid command yet
        self._accepted_at_trip = 0
        self.failsafe_trips = 0
        self.estop = False
        self._kick_m_s = 0.0
        self._kick_chip = False
        self._kicked = False
        self._peak_ma = 0
        self.ticks = 0
        self.wheel_ref_mrad_s = [0, 0, 0, 0]
        self.wheel_speed_mrad_s = [0, 0, 0, 0]
        self.encoder_body = [0, 0, 0]  # vx mm/s, vy mm/s, omega mrad/s from the wheels alone
        self._imu = [0, 0, 0]
        self._command_milli = [0, 0, 0, 0]  # vx mm/s, vy mm/s, omega mrad/s, dribbler per mille

    def start(self):
        """Configure the radio, put the wheels under control (braked until a command arrives)."""
        for wheel in self.wheels:
            wheel.brake()
        self.link.start()

    # -- radio side (IRQ context) ---------------------------------------------------------
    def _on_command(self, cmd):
        self.estop = cmd.estop
        if cmd.estop:
            self.limiter.set_target(0, 0, 0)
            self.dribbler.set_torque(0)
            self.kicker.disarm()
            return
        milli = command_milli_into(self._command_milli, cmd)
        self.limiter.set_target(milli[0], milli[1], milli[2])
        self.dribbler.set_torque(milli[3])
        if cmd.kicker_arm and not self.cutoff:
            self.kicker.arm()
        else:
            self.kicker.disarm()
        self._kick_m_s = cmd.kick_m_s
        self._kick_chip = cmd.chip
        if cmd.kick_m_s > 0 and not self.kicker.can_fire():
            # Counted once per commanded request; the request stays pending and fires in the
            # tick as soon as the kicker is ready, for as long as the commands keep asking.
            self.kicker.kick(cmd.kick_m_s, cmd.chip)

    def _fill_feedback(self, fb):
        fusion = self.fusion
        # The codec rounds the readings to the frame's nearest steps and saturates them.
        set_feedback_milli(
            fb, self.vbus_mv, self.kicker.cap_dv * 100, fusion.vx_mm_s, fusion.vy_mm_s, fusion.omega_mrad_s
        )
        fb.ball_in_dribbler = self.dribbler.ball
        fb.wheel_fault = self.wheel_fault
        fb.dribbler_fault = self.dribbler.fault
        fb.low_battery = self.low_battery
        fb.kicker_fault = self.kicker.fault
        fb.telemetry_index, fb.telemetry_byte = self.pager.next_byte()

    @property
    def wheel_fault(self):
        for wheel in self.wheels:
            if wheel.fault != FAULT_NONE:
                return True
        return False

    # -- the 1 kHz control tick ------------------------------------------------------------
    def control_tick(self):
        self.ticks += 1
        vbus = (self.hal.battery_adc.read_u16() * self._battery_q16) >> 16
        self.vbus_mv += (vbus - self.vbus_mv) >> 3
        self._battery_check()
        kicker = self.kicker
        kicker.tick()
        if self._kick_m_s > 0 and kicker.can_fire() and not self.failsafe:
            if kicker.kick(self._kick_m_s, self._kick_chip):
                self._kick_m_s = 0.0
                self._kicked = True
        self._failsafe_check()
        limiter = self.limiter
        limiter.step(self.failsafe or self.estop)
        refs = self.wheel_ref_mrad_s
        stopping = self.failsafe or self.estop
        omega_ref = limiter.omega_urad_s // 1000
        self._heading_rate_trim(omega_ref, stopping or limiter.omega_urad_s != limiter.target_omega_urad_s)
        self.kinematics.to_wheels(
            limiter.vx_um_s // 1000, limiter.vy_um_s // 1000, omega_ref + self.omega_trim_urad_s // 1000, refs
        )
        speeds = self.wheel_speed_mrad_s
        at_rest = stopping and limiter.vx_um_s == 0 and limiter.vy_um_s == 0 and limiter.omega_urad_s == 0
        if at_rest and self.wheels[0].mode != MODE_BRAKE:
            # Brake all four together once all are slow: braking one early would yaw the robot.
            # Braked (all four are, together), they stay braked while the robot is to be at rest:
            # a wheel settling by a count a tick (426 mrad/s) read as moving released them into
            # the speed loop, whose kick moved them again (brake and speed mode chattering).
            for speed in speeds:
                if speed > 200 or speed < -200:
                    at_rest = False
        vbus = self.vbus_mv
        peak = self._peak_ma
        i = 0
        for wheel in self.wheels:
            if self.cutoff:
                # Dynamic braking (windings shorted) stops the robot without battery energy.
                if wheel.mode != MODE_BRAKE:
                    wheel.brake()
            elif at_rest:
                if wheel.mode != MODE_BRAKE:
                    wheel.brake()
            else:
                if wheel.mode != MODE_SPEED:
                    wheel.set_speed(refs[i])
                wheel.speed_ref_mrad_s = refs[i]
            wheel.tick(vbus)
            speeds[i] = wheel.speed_mrad_s
            cur = wheel.current_ma
            if cur < 0:
                cur = -cur
            if cur > peak:
                peak = cur
            i += 1
        self._peak_ma = peak
        body = self.encoder_body
        self.kinematics.to_body(speeds, body)
        self.hal.imu.read_into(self._imu)
        self.fusion.update(body[0], body[1], body[2], self._imu)
        self.dribbler.tick(vbus)
        if self.ticks % self._log_period == 0:
            self._write_log()

    def _heading_rate_trim(self, omega_ref_mrad_s, hold):
        """Integrate the gyro-fused heading-rate error into an omega offset for the wheels.

        The encoders cannot see wheel wear, a wrong radius or slip in rotation; the gyro can.
        Integration is held while the reference ramps (the wheels' lag is not an error to learn)
        and the trim is dropped when the robot stops.
        """
        if hold:
            if self.failsafe or self.estop:
                self.omega_trim_urad_s = 0
            return
        err = omega_ref_mrad_s - self.fusion.omega_mrad_s
        trim = self.omega_trim_urad_s + ((err * self._trim_ki_q8) >> 8)
        lim = self._trim_max_urad_s
        self.omega_trim_urad_s = lim if trim > lim else (-lim if trim < -lim else trim)

    def _battery_check(self):
        vbus = self.vbus_mv
        self.low_battery = vbus < self._low_mv
        if self.cutoff:
            return
        if vbus < self._cutoff_mv:
            self._below_cutoff += 1
            if self._below_cutoff >= self._cutoff_ticks:
                self.cutoff = True
                self.dribbler.disable()
                self.kicker.disarm()
        else:
            self._below_cutoff = 0

    def _failsafe_check(self):
        link = self.link
        link.poll()  # channel agility: a move falling due, a lost board, the search
        since = link.us_since_valid()
        # Latched until a command arrives after the trip: ticks_diff wraps after half a tick
        # period (about 9 minutes on the MCU), so an old command would look fresh again.
        expired = since is None or since >= self._failsafe_us or link.accepted == self._accepted_at_trip
        if expired and not self.failsafe:
            self.failsafe = True
            self.failsafe_trips += 1
            self._accepted_at_trip = link.accepted
            self.limiter.set_target(0, 0, 0)
            self.dribbler.set_torque(0)
            self.kicker.disarm()
            self._kick_m_s = 0.0
        elif not expired and self.failsafe:
            self.failsafe = False

    def _write_log(self):
        flags = 0
        if self.dribbler.ball:
            flags |= LOG_BALL
        if self.wheel_fault:
            flags |= LOG_WHEEL_FAULT
        if self.dribbler.fault:
            flags |= LOG_DRIBBLER_FAULT
        if self.low_battery:
            flags |= LOG_LOW_BATTERY
        if self.failsafe:
            flags |= LOG_FAILSAFE
        if self._kicked:
            flags |= LOG_KICKED
        if self.cutoff:
            flags |= LOG_CUTOFF
        if self.estop:
            flags |= LOG_ESTOP
        self.log.append(
            self.ticks * self._period_ms, self.vbus_mv // 100, self.kicker.cap_dv // 10, flags, self._peak_ma // 100
        )
        self._peak_ma = 0
        self._kicked = False
