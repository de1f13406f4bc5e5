"""The robot's physics for closed-loop tests: motors, wheel-floor friction with slip, body, battery,
dribbler with ball, kicker capacitor and the IMU, integrated at a fixed sub-step.

CPython only. It reads the firmware's outputs as electrical quantities (terminal voltage from PWM
duty, DIR, BRAKE, COAST) and produces what the sensors see (motor currents, shaft angles,
gyro/accelerometer, battery and capacitor voltages). It deliberately models no PWM ripple
(average voltage only), no hall commutation and no ball flight (kicks are recorded, not flown);
collisions with the field or other robots are the caller's business.

Integration: the stiff electrical part is solved exactly over each sub-step (first-order
exponential with the speed frozen); the mechanics use semi-implicit Euler at `substep_s`.

Time: the plant keeps no clock. It reads `clock.now_us` (sim.clock) for what it stamps (kicks);
whoever steps it moves that clock (sim.robot: the simulator's, or a ManualClock it advances).
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field

from sim.clock import SimClock

G_M_S2 = 9.81


@dataclass
class PlantParams:
    """Physical constants of one robot (a 50 W flat BLDC wheel drive, 4S LiPo)."""

    mass_kg: float = 2.6
    inertia_kg_m2: float = 0.018
    wheel_angles_deg: tuple[float, ...] = (60.0, 135.0, 225.0, 300.0)
    wheel_radius_m: float = 0.028
    wheel_base_radius_m: float = 0.080
    gear_ratio: float = 3.6
    motor_resistance_ohm: float = 1.0
    motor_inductance_h: float = 0.00056
    motor_kt_nm_a: float = 0.0369
    rotor_inertia_kg_m2: float = 1.8e-5
    wheel_inertia_kg_m2: float = 2.0e-5
    wheel_viscous_nm_s: float = 2.0e-5
    friction_mu: float = 0.8
    slip_speed_m_s: float = 0.05  # slip at which friction saturates (linear below)
    rolling_resistance_n: float = 0.3
    counts_per_motor_rev: int = 4096
    battery_ocv_v: float = 16.0
    battery_resistance_ohm: float = 0.06
    # Dribbler: a small brushed DC motor with a roller.
    dribbler_resistance_ohm: float = 2.0
    dribbler_inductance_h: float = 0.0003
    dribbler_kt_nm_a: float = 0.0068
    dribbler_inertia_kg_m2: float = 4.0e-6
    dribbler_viscous_nm_s: float = 2.0e-6
    dribbler_coulomb_nm: float = 0.0005
    ball_load_nm: float = 0.006  # friction torque while the ball is held against the roller
    ball_viscous_nm_s: float = 2.0e-5
    # Kicker: boost charger into a capacitor, solenoid discharge.
    cap_farad: float = 0.0044
    charger_power_w: float = 70.0
    charger_max_v: float = 250.0
    solenoid_resistance_ohm: float = 2.5
    kick_m_s_per_joule: float = 0.12
    chip_m_s_per_joule: float = 0.10
    # Sensors.
    current_a_per_count: float = 20.0 / 65536
    current_zero_count: int = 32768
    current_noise_a: float = 0.01
    battery_v_per_count: float = 25.5 / 65536
    cap_v_per_count: float = 255.0 / 65536
    gyro_rad_s_per_lsb: float = 0.0010642
    gyro_bias_rad_s: float = 0.004
    gyro_noise_rad_s: float = 0.002
    accel_m_s2_per_lsb: float = 0.0023942
    accel_noise_m_s2: float = 0.02
    substep_s: float = 0.0002
    seed: int = 1


@dataclass
class MotorState:
    current_a: float = 0.0
    speed_rad_s: float = 0.0  # wheel (output) shaft
    counts_frac: float = 0.0


@dataclass
class Kick:
    t_us: int  # the plant's clock when the pulse fired
    chip: bool
    width_us: int
    cap_before_v: float
    ball_speed_m_s: float


@dataclass
class DriveInputs:
    """What one motor's power stage applies, read from the firmware's pins each control tick."""

    duty: float = 0.0  # 0..1
    reverse: bool = False
    brake: bool = False
    enabled: bool = False  # COAST and RESET inactive


@dataclass
class Plant:
    """State and integration of one robot; `step(dt_s)` advances it with the current inputs.
    `clock` is the simulation's clock (sim.clock); the plant only reads it."""

    params: PlantParams = field(default_factory=PlantParams)
    clock: SimClock = field(kw_only=True)

    def __post_init__(self) -> None:
        p = self.params
        self.rng = random.Random(p.seed)
        # World-frame pose and velocity.
        self.x_m = 0.0
        self.y_m = 0.0
        self.heading_rad = 0.0
        self.vx_m_s = 0.0
        self.vy_m_s = 0.0
        self.omega_rad_s = 0.0
        self.ax_body_m_s2 = 0.0
        self.ay_body_m_s2 = 0.0
        self.motors = [MotorState() for _ in p.wheel_angles_deg]
        self.drives = [DriveInputs() for _ in p.wheel_angles_deg]
        self.floor_force_n = [0.0 for _ in p.wheel_angles_deg]
        self._dirs = [
            (-math.sin(math.radians(a)), math.cos(math.radians(a))) for a in p.wheel_angles_deg
        ]
        self.battery_v = p.battery_ocv_v
        self.dribbler = MotorState()
        self.dribbler_drive = DriveInputs()
        self.ball_in_dribbler = False
        self.ball_load_scale = 1.0
        self.cap_v = 0.0
        self.charging = False
        self.kicks: list[Kick] = []
        self._bus_current_a = 0.0

    # -- helpers -----------------------------------------------------------------------------
    @property
    def time_s(self) -> float:
        """The clock's time in seconds."""
        return self.clock.now_us / 1e6

    @property
    def wheel_inertia_kg_m2(self) -> float:
        p = self.params
        return p.rotor_inertia_kg_m2 * p.gear_ratio**2 + p.wheel_inertia_kg_m2

    def body_velocity(self) -> tuple[float, float]:
        """Velocity in the robot's own frame (x forward)."""
        c, s = math.cos(self.heading_rad), math.sin(self.heading_rad)
        return c * self.vx_m_s + s * self.vy_m_s, -s * self.vx_m_s + c * self.vy_m_s

    def set_pose(self, x_m: float, y_m: float, heading_rad: float) -> None:
        self.x_m, self.y_m, self.heading_rad = x_m, y_m, heading_rad

    def kick(self, width_us: int, chip: bool) -> Kick:
        """Dump the capacitor into a solenoid for `width_us`; ball speed from the energy spent."""
        p = self.params
        before = self.cap_v
        after = before * math.exp(-width_us * 1e-6 / (p.solenoid_resistance_ohm * p.cap_farad))
        energy_j = 0.5 * p.cap_farad * (before**2 - after**2)
        self.cap_v = after
        k = p.chip_m_s_per_joule if chip else p.kick_m_s_per_joule
        speed = k * energy_j if self.ball_in_dribbler else 0.0
        kick = Kick(self.clock.now_us, chip, width_us, before, speed)
        self.kicks.append(kick)
        return kick

    # -- integration -------------------------------------------------------------------------
    def step(self, dt_s: float) -> None:
        """Integrate the state over `dt_s` with the current inputs (the clock is the caller's)."""
        n = max(1, round(dt_s / self.params.substep_s))
        h = dt_s / n
        for _ in range(n):
            self._substep(h)

    @staticmethod
    def _terminal_voltage(drive: DriveInputs, bus_v: float) -> float | None:
        """Voltage across the winding, or None when the bridge is off (coasting)."""
        if not drive.enabled:
            return None
        if drive.brake:
            return 0.0
        v = drive.duty * bus_v
        return -v if drive.reverse else v

    def _electrical(self, m: MotorState, v: float | None, r: float, l_h: float, ke: float, speed_motor: float, h: float) -> None:
        if v is None:
            # Bridge off: the winding current freewheels through the body diodes into the
            # supply within microseconds (orders of magnitude below a sub-step).
            m.current_a = 0.0
            return
        i_ss = (v - ke * speed_motor) / r
        m.current_a = i_ss + (m.current_a - i_ss) * math.exp(-r * h / l_h)

    def _substep(self, h: float) -> None:
        p = self.params
        bus_v = self.battery_v
        vbx, vby = self.body_velocity()
        normal_n = p.mass_kg * G_M_S2 / len(self.motors)
        f_max = p.friction_mu * normal_n
        j_w = self.wheel_inertia_kg_m2
        fx = fy = torque = 0.0
        power_w = 0.0
        for k, (m, drive) in enumerate(zip(self.motors, self.drives, strict=True)):
            dx, dy = self._dirs[k]
            v = self._terminal_voltage(drive, bus_v)
            self._electrical(
                m, v, p.motor_resistance_ohm, p.motor_inductance_h, p.motor_kt_nm_a,
                m.speed_rad_s * p.gear_ratio, h,
            )
            if v is not None and not drive.brake:
                power_w += v * m.current_a
            ground_m_s = dx * vbx + dy * vby + p.wheel_base_radius_m * self.omega_rad_s
            slip = m.speed_rad_s * p.wheel_radius_m - ground_m_s
            f = f_max * max(-1.0, min(1.0, slip / p.slip_speed_m_s))
            self.floor_force_n[k] = f
            shaft_nm = p.gear_ratio * p.motor_kt_nm_a * m.current_a
            m.speed_rad_s += h * (shaft_nm - p.wheel_viscous_nm_s * m.speed_rad_s - f * p.wheel_radius_m) / j_w
            counts = m.speed_rad_s * h * p.gear_ratio * p.counts_per_motor_rev / (2 * math.pi)
            m.counts_frac += counts
            fx += f * dx
            fy += f * dy
            torque += f * p.wheel_base_radius_m
        # Rolling resistance opposes motion (a small Coulomb term, smoothed near zero).
        speed = math.hypot(vbx, vby)
        if speed > 1e-9:
            scale = p.rolling_resistance_n * min(1.0, speed / 0.01) / speed
            fx -= vbx * scale
            fy -= vby * scale
        ax_b, ay_b = fx / p.mass_kg, fy / p.mass_kg
        # Body-frame acceleration as an accelerometer sees it (no gravity: the floor is level).
        self.ax_body_m_s2, self.ay_body_m_s2 = ax_b, ay_b
        c, s = math.cos(self.heading_rad), math.sin(self.heading_rad)
        self.vx_m_s += h * (c * ax_b - s * ay_b)
        self.vy_m_s += h * (s * ax_b + c * ay_b)
        self.omega_rad_s += h * torque / p.inertia_kg_m2
        self.x_m += h * self.vx_m_s
        self.y_m += h * self.vy_m_s
        self.heading_rad = math.remainder(self.heading_rad + h * self.omega_rad_s, 2 * math.pi)
        power_w += self._dribbler_substep(h, bus_v)
        self._kicker_substep(h)
        self._bus_current_a = max(0.0, power_w) / max(bus_v, 1.0)
        self.battery_v = p.battery_ocv_v - p.battery_resistance_ohm * self._bus_current_a

    def _dribbler_substep(self, h: float, bus_v: float) -> float:
        p = self.params
        d = self.dribbler
        v = self._terminal_voltage(self.dribbler_drive, bus_v)
        self._electrical(d, v, p.dribbler_resistance_ohm, p.dribbler_inductance_h, p.dribbler_kt_nm_a, d.speed_rad_s, h)
        load = p.dribbler_viscous_nm_s * d.speed_rad_s
        coulomb = p.dribbler_coulomb_nm
        if self.ball_in_dribbler:
            load += self.ball_load_scale * p.ball_viscous_nm_s * d.speed_rad_s
            coulomb += self.ball_load_scale * p.ball_load_nm
        drive_nm = p.dribbler_kt_nm_a * d.current_a - load
        if abs(d.speed_rad_s) < 1e-3 and abs(drive_nm) <= coulomb:
            d.speed_rad_s = 0.0  # static friction holds the roller
        else:
            sign = 1.0 if (d.speed_rad_s if abs(d.speed_rad_s) >= 1e-3 else drive_nm) > 0 else -1.0
            new = d.speed_rad_s + h * (drive_nm - sign * coulomb) / p.dribbler_inertia_kg_m2
            d.speed_rad_s = 0.0 if new * d.speed_rad_s < 0 else new
        return (v or 0.0) * d.current_a

    def _kicker_substep(self, h: float) -> None:
        p = self.params
        if self.charging and self.cap_v < p.charger_max_v:
            # Constant-power flyback: d(V^2)/dt = 2 P / C.
            self.cap_v = math.sqrt(self.cap_v**2 + 2 * p.charger_power_w * h / p.cap_farad)

    # -- sensors -----------------------------------------------------------------------------
    def take_counts(self, k: int) -> int:
        """Whole encoder counts moved by motor k since the last call (the remainder is kept)."""
        m = self.motors[k]
        whole = math.floor(m.counts_frac)
        m.counts_frac -= whole
        return whole

    def current_counts(self, current_a: float) -> int:
        p = self.params
        noisy = current_a + self.rng.gauss(0.0, p.current_noise_a)
        return _clamp_u16(round(p.current_zero_count + noisy / p.current_a_per_count))

    def gyro_lsb(self) -> int:
        p = self.params
        rate = self.omega_rad_s + p.gyro_bias_rad_s + self.rng.gauss(0.0, p.gyro_noise_rad_s)
        return _clamp_s16(round(rate / p.gyro_rad_s_per_lsb))

    def accel_lsb(self) -> tuple[int, int]:
        p = self.params
        ax = self.ax_body_m_s2 + self.rng.gauss(0.0, p.accel_noise_m_s2)
        ay = self.ay_body_m_s2 + self.rng.gauss(0.0, p.accel_noise_m_s2)
        return _clamp_s16(round(ax / p.accel_m_s2_per_lsb)), _clamp_s16(round(ay / p.accel_m_s2_per_lsb))


def _clamp_u16(value: int) -> int:
    return max(0, min(65535, value))


def _clamp_s16(value: int) -> int:
    return max(-32768, min(32767, value))
