"""The robot's physics for closed-loop tests: motors, wheel-floor friction with slip, body, battery,
dribbler with ball, kicker capacitor and the IMU, integrated at a fixed sub-step.

CPython only. It reads the firmware's outputs as electrical quantities (terminal voltage from PWM
duty, DIR, BRAKE, COAST) and produces what the sensors see (motor currents, shaft angles,
gyro/accelerometer, battery and capacitor voltages). It deliberately models no PWM ripple
(average voltage only), no hall commutation and no ball flight (kicks are recorded, not flown);
collisions with the field or other robots are the caller's business.

Integration: one step per control period (`substep_s`, 1 ms), shown against the explicit Euler
at 0.2 ms sub-steps it replaced in tests/sim/test_plant.py (docs/sim.md, "Speed"). The windings
are solved exactly over the step with the shaft's speed ramping as over the last step (an
exponential), and the torque is their mean current over it; the floor forces are linearly implicit
(on the slip half way into the step, a 4x4 solve whose matrix is fixed for a step size, re-solved
with the saturated wheels held at the friction limit), which removes the stiff slip mode (about 2.5 ms)
that held explicit Euler to 0.2 ms; wheels, body and pose use semi-implicit Euler on those forces.
The parameters are read at construction: change them by building a new plant.

Time: the plant keeps no clock. It reads `clock.now_us` (sim.clock) for what it stamps (kicks);
whoever steps it moves that clock (sim.robot: the simulator's, or a ManualClock it advances).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sim.clock import SimClock

G_M_S2 = 9.81
NOISE_BLOCK = 4096
FRICTION_THETA = 0.5
"""Where in the step the floor forces are taken (0: its start, explicit; 1: its end, implicit
Euler): half way, the trapezoid, the most accurate (at 3/4 the trajectories' deviation in
tests/sim/test_plant.py grew by half). The slip mode's 2.5 ms is not stiff for a 1 ms step (it decays by
0.67 a step, as exactly), so the trapezoid's weak damping of far faster modes costs nothing."""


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
    substep_s: float = 0.001  # the integration step (a control period: one step per tick)
    seed: int = 1


@dataclass
class MotorState:
    current_a: float = 0.0
    speed_rad_s: float = 0.0  # wheel (output) shaft
    accel_rad_s2: float = 0.0  # over the last step (the winding's next step assumes it goes on)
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
        self.rng = np.random.default_rng(p.seed)
        self._normal: list[float] = []  # standard normal draws, taken from the end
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
        # the integration's constants (the params are read once, here and in `_prepare`)
        normal_n = p.mass_kg * G_M_S2 / len(p.wheel_angles_deg)
        self._f_max = p.friction_mu * normal_n
        self._stiffness = self._f_max / p.slip_speed_m_s  # N per m/s of slip below saturation
        self._j_w = self.wheel_inertia_kg_m2
        if len(p.wheel_angles_deg) != 4:
            raise ValueError(f"the plant drives four wheels, got {len(p.wheel_angles_deg)} angles")
        self._free_slip = [0.0 for _ in p.wheel_angles_deg]
        self._mean_current_a = [0.0 for _ in p.wheel_angles_deg]
        self._h = 0.0
        self._friction_solve: tuple[tuple[float, ...], ...] = ()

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
        """Integrate the state over `dt_s` with the current inputs (the clock is the caller's), in
        steps of at most `substep_s`."""
        n = max(1, math.ceil(dt_s / self.params.substep_s - 1e-9))
        h = dt_s / n
        if h != self._h:
            self._prepare(h)
        for _ in range(n):
            self._substep(h)

    def _prepare(self, h: float) -> None:
        """The constants of a step of `h`: the windings' response over it and the friction solve
        (see `_substep`)."""
        p = self.params
        self._h = h
        self._winding = _Winding(p.motor_resistance_ohm, p.motor_inductance_h, h)
        self._dribbler_winding = _Winding(p.dribbler_resistance_ohm, p.dribbler_inductance_h, h)
        j_w = self.wheel_inertia_kg_m2
        k = self._stiffness
        n = len(self._dirs)
        # M: a floor force's effect on the slip speeds per second (its wheel's spin-down and the
        # body's acceleration under it). Linear friction (stiffness K) on the slip a fraction
        # theta into the step, s0 + theta (s* - h M f - s0) with s0 the slip now and s* at the
        # step's end without floor forces, solves (1 + theta h K M) f = K (s0 + theta (s* - s0)).
        theta = FRICTION_THETA
        system = np.empty((n, n))
        for a, (ax, ay) in enumerate(self._dirs):
            for b, (bx, by) in enumerate(self._dirs):
                coupling = (ax * bx + ay * by) / p.mass_kg + p.wheel_base_radius_m**2 / p.inertia_kg_m2
                if a == b:
                    coupling += p.wheel_radius_m**2 / j_w
                system[a, b] = (a == b) + theta * h * k * coupling
        self._friction_system = system
        self._friction_solve = tuple(tuple(float(v) for v in row) for row in k * np.linalg.inv(system))

    @staticmethod
    def _terminal_voltage(drive: DriveInputs, bus_v: float) -> float | None:
        """Voltage across the winding, or None when the bridge is off (coasting)."""
        if not drive.enabled:
            return None
        if drive.brake:
            return 0.0
        v = drive.duty * bus_v
        return -v if drive.reverse else v

    @staticmethod
    def _electrical(m: MotorState, v: float | None, r: float, ke: float, speed_motor: float, accel_motor: float,
                    winding: _Winding) -> float:
        """The winding's current over a step, the shaft's speed ramping at `accel_motor`:
        `m.current_a` becomes the current at its end; returns the mean over the step (what the
        torque and the power are over it: a PWM change's transient is a large part of 1 ms)."""
        if v is None:
            # Bridge off: the winding current freewheels through the body diodes into the
            # supply within microseconds (orders of magnitude below a sub-step).
            m.current_a = 0.0
            return 0.0
        # the speed ramping on as over the last step: the back-EMF falls by ke a t, and the
        # current's steady state lags it by the winding's time constant
        ramp = ke * accel_motor / r
        i_ss = (v - ke * speed_motor) / r + ramp * winding.tau_s
        transient = m.current_a - i_ss
        m.current_a = i_ss - ramp * winding.h_s + transient * winding.decay
        return i_ss - 0.5 * ramp * winding.h_s + transient * winding.mean

    def _substep(self, h: float) -> None:
        """One step of `h` (prepared by `_prepare`), as the module's docstring says; the encoder
        counts the trapezoid of the wheel's speed."""
        p = self.params
        bus_v = self.battery_v
        heading = self.heading_rad
        c, s = math.cos(heading), math.sin(heading)
        vx, vy, omega = self.vx_m_s, self.vy_m_s, self.omega_rad_s
        vbx, vby = c * vx + s * vy, -s * vx + c * vy
        gear, kt, r_w, base = p.gear_ratio, p.motor_kt_nm_a, p.wheel_radius_m, p.wheel_base_radius_m
        viscous = p.wheel_viscous_nm_s
        j_w = self._j_w
        winding = self._winding
        resistance = p.motor_resistance_ohm
        power_w = 0.0
        # rolling resistance opposes motion (a small Coulomb term, smoothed near zero)
        speed = math.hypot(vbx, vby)
        if speed > 1e-9:
            scale = p.rolling_resistance_n * min(1.0, speed / 0.01) / speed
            roll_x, roll_y = -vbx * scale, -vby * scale
        else:
            roll_x = roll_y = 0.0
        # the body's velocity at the end of the step without floor forces, in the body's frame
        # then (turned by -omega h under the robot)
        turn = h * omega
        free_vbx = vbx + turn * vby + h * roll_x / p.mass_kg
        free_vby = vby - turn * vbx + h * roll_y / p.mass_kg
        free, mean_a = self._free_slip, self._mean_current_a
        motors = self.motors
        theta = FRICTION_THETA
        for k, (m, drive) in enumerate(zip(motors, self.drives, strict=True)):
            v = self._terminal_voltage(drive, bus_v)
            current = mean_a[k] = self._electrical(m, v, resistance, kt, m.speed_rad_s * gear, m.accel_rad_s2 * gear, winding)
            if v is not None and not drive.brake:
                power_w += v * current
            dx, dy = self._dirs[k]
            # the wheel's speed at the end of the step without its floor force
            w_free = m.speed_rad_s + h * (gear * kt * current - viscous * m.speed_rad_s) / j_w
            # the slip FRICTION_THETA into the step without floor forces
            slip_now = m.speed_rad_s * r_w - (dx * vbx + dy * vby + base * omega)
            free[k] = slip_now + theta * (w_free * r_w - (dx * free_vbx + dy * free_vby + base * omega) - slip_now)
        f_max = self._f_max
        forces = self.floor_force_n
        fx, fy, torque = roll_x, roll_y, 0.0
        counts_per_rad = gear * p.counts_per_motor_rev / (2 * math.pi)
        saturated = False
        for k, row in enumerate(self._friction_solve):
            f = forces[k] = row[0] * free[0] + row[1] * free[1] + row[2] * free[2] + row[3] * free[3]
            saturated = saturated or not -f_max <= f <= f_max
        if saturated:
            self._saturated_forces(free, forces)
        for k in range(4):
            f = forces[k]
            m = motors[k]
            before = m.speed_rad_s
            m.speed_rad_s = before + h * (gear * kt * mean_a[k] - viscous * before - f * r_w) / j_w
            m.counts_frac += 0.5 * (before + m.speed_rad_s) * h * counts_per_rad
            m.accel_rad_s2 = (m.speed_rad_s - before) / h
            dx, dy = self._dirs[k]
            fx += f * dx
            fy += f * dy
            torque += f * base
        ax_b, ay_b = fx / p.mass_kg, fy / p.mass_kg
        # Body-frame acceleration as an accelerometer sees it (no gravity: the floor is level).
        self.ax_body_m_s2, self.ay_body_m_s2 = ax_b, ay_b
        self.vx_m_s = vx + h * (c * ax_b - s * ay_b)
        self.vy_m_s = vy + h * (s * ax_b + c * ay_b)
        self.omega_rad_s = omega + h * torque / p.inertia_kg_m2
        self.x_m += h * self.vx_m_s
        self.y_m += h * self.vy_m_s
        self.heading_rad = math.remainder(heading + h * self.omega_rad_s, 2 * math.pi)
        power_w += self._dribbler_substep(h, bus_v)
        self._kicker_substep(h)
        self._bus_current_a = max(0.0, power_w) / max(bus_v, 1.0)
        self.battery_v = p.battery_ocv_v - p.battery_resistance_ohm * self._bus_current_a

    def _saturated_forces(self, slips: list[float], forces: list[float]) -> None:
        """The floor forces when a wheel's exceeds the friction limit: that wheel's is the limit
        and the others solve the system with it fixed (until no other one exceeds the limit)."""
        system = self._friction_system
        rhs = self._stiffness * np.array(slips)
        f_max = self._f_max
        fixed: dict[int, float] = {}
        while True:
            for k, f in enumerate(forces):
                if k not in fixed and not -f_max <= f <= f_max:
                    fixed[k] = math.copysign(f_max, f)
            free = [k for k in range(len(forces)) if k not in fixed]
            for k, f in fixed.items():
                forces[k] = f
            if not free:
                return
            known = np.array([fixed.get(k, 0.0) for k in range(len(forces))])
            solved = np.linalg.solve(system[np.ix_(free, free)], rhs[free] - system[free] @ known)
            for k, f in zip(free, solved, strict=True):
                forces[k] = float(f)
            if all(-f_max <= forces[k] <= f_max for k in free):
                return

    def _dribbler_substep(self, h: float, bus_v: float) -> float:
        p = self.params
        d = self.dribbler
        v = self._terminal_voltage(self.dribbler_drive, bus_v)
        before = d.speed_rad_s
        current = self._electrical(d, v, p.dribbler_resistance_ohm, p.dribbler_kt_nm_a, before, d.accel_rad_s2,
                                   self._dribbler_winding)
        load = p.dribbler_viscous_nm_s * d.speed_rad_s
        coulomb = p.dribbler_coulomb_nm
        if self.ball_in_dribbler:
            load += self.ball_load_scale * p.ball_viscous_nm_s * d.speed_rad_s
            coulomb += self.ball_load_scale * p.ball_load_nm
        drive_nm = p.dribbler_kt_nm_a * current - load
        if abs(d.speed_rad_s) < 1e-3 and abs(drive_nm) <= coulomb:
            d.speed_rad_s = 0.0  # static friction holds the roller
        else:
            sign = 1.0 if (d.speed_rad_s if abs(d.speed_rad_s) >= 1e-3 else drive_nm) > 0 else -1.0
            new = d.speed_rad_s + h * (drive_nm - sign * coulomb) / p.dribbler_inertia_kg_m2
            d.speed_rad_s = 0.0 if new * d.speed_rad_s < 0 else new
        d.accel_rad_s2 = (d.speed_rad_s - before) / h
        return (v or 0.0) * current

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

    def gauss(self) -> float:
        """One standard normal draw of the plant's noise (drawn NOISE_BLOCK at a time: a sensor
        reading takes eight a tick, and numpy draws a block faster than Python draws one)."""
        normal = self._normal
        if not normal:
            normal.extend(self.rng.standard_normal(NOISE_BLOCK).tolist())
        return normal.pop()

    def current_counts(self, current_a: float) -> int:
        p = self.params
        noisy = current_a + p.current_noise_a * self.gauss()
        return _clamp_u16(round(p.current_zero_count + noisy / p.current_a_per_count))

    def gyro_lsb(self) -> int:
        p = self.params
        rate = self.omega_rad_s + p.gyro_bias_rad_s + p.gyro_noise_rad_s * self.gauss()
        return _clamp_s16(round(rate / p.gyro_rad_s_per_lsb))

    def accel_lsb(self) -> tuple[int, int]:
        p = self.params
        ax = self.ax_body_m_s2 + p.accel_noise_m_s2 * self.gauss()
        ay = self.ay_body_m_s2 + p.accel_noise_m_s2 * self.gauss()
        return _clamp_s16(round(ax / p.accel_m_s2_per_lsb)), _clamp_s16(round(ay / p.accel_m_s2_per_lsb))


class _Winding:
    """A winding's response over a step of `h_s`: the transient's factor at the end (`decay`)
    and on average over the step (`mean`)."""

    def __init__(self, resistance_ohm: float, inductance_h: float, h_s: float) -> None:
        self.h_s = h_s
        self.tau_s = tau_s = inductance_h / resistance_ohm
        self.decay = math.exp(-h_s / tau_s)
        self.mean = (1.0 - self.decay) * tau_s / h_s


def _clamp_u16(value: int) -> int:
    return max(0, min(65535, value))


def _clamp_s16(value: int) -> int:
    return max(-32768, min(32767, value))
