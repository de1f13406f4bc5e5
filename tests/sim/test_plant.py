"""sim.plant's integration (one 1 ms step per control tick) against the one it replaced (explicit
Euler at 0.2 ms sub-steps, kept here as the reference): the same trajectories within stated
tolerances, closed loop (the firmware in the loop) and open loop (wheelspin), the same kick, and
encoder counts that account for every radian the wheel turned."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from firmware.config import RobotConfig
from sim import closed_loop
from sim.hal import ManualClock
from sim.plant import G_M_S2, Plant
from sim.robot import SimRobot, plant_params_for

REFERENCE_SUBSTEP_S = 0.0002


class ExplicitEulerPlant(Plant):
    """The plant's integration before issue 14: explicit Euler on the floor forces (the slip at
    the start of each sub-step), the windings exact with the speed frozen and the torque from
    the current at the sub-step's end, 0.2 ms sub-steps (wheels, body and battery; the dribbler
    and the kicker step as the plant's own do)."""

    def step(self, dt_s: float) -> None:
        n = max(1, round(dt_s / REFERENCE_SUBSTEP_S))
        h = dt_s / n
        if h != self._h:
            self._prepare(h)  # the dribbler's winding constants, which this class shares
        for _ in range(n):
            self._reference_substep(h)

    def _reference_substep(self, h: float) -> None:
        p = self.params
        bus_v = self.battery_v
        vbx, vby = self.body_velocity()
        f_max = p.friction_mu * p.mass_kg * G_M_S2 / len(self.motors)
        j_w = self.wheel_inertia_kg_m2
        fx = fy = torque = power_w = 0.0
        for k, (m, drive) in enumerate(zip(self.motors, self.drives, strict=True)):
            dx, dy = self._dirs[k]
            v = self._terminal_voltage(drive, bus_v)
            if v is None:
                m.current_a = 0.0
            else:
                i_ss = (v - p.motor_kt_nm_a * m.speed_rad_s * p.gear_ratio) / p.motor_resistance_ohm
                m.current_a = i_ss + (m.current_a - i_ss) * math.exp(-p.motor_resistance_ohm * h / p.motor_inductance_h)
                if not drive.brake:
                    power_w += v * m.current_a
            ground_m_s = dx * vbx + dy * vby + p.wheel_base_radius_m * self.omega_rad_s
            slip = m.speed_rad_s * p.wheel_radius_m - ground_m_s
            f = f_max * max(-1.0, min(1.0, slip / p.slip_speed_m_s))
            shaft_nm = p.gear_ratio * p.motor_kt_nm_a * m.current_a
            m.speed_rad_s += h * (shaft_nm - p.wheel_viscous_nm_s * m.speed_rad_s - f * p.wheel_radius_m) / j_w
            m.counts_frac += m.speed_rad_s * h * p.gear_ratio * p.counts_per_motor_rev / (2 * math.pi)
            fx += f * dx
            fy += f * dy
            torque += f * p.wheel_base_radius_m
        speed = math.hypot(vbx, vby)
        if speed > 1e-9:
            scale = p.rolling_resistance_n * min(1.0, speed / 0.01) / speed
            fx -= vbx * scale
            fy -= vby * scale
        ax_b, ay_b = fx / p.mass_kg, fy / p.mass_kg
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


def _robot(reference: bool) -> SimRobot:
    sim = SimRobot(1)
    if reference:
        sim.plant = ExplicitEulerPlant(sim.plant.params, clock=sim.clock)
    sim.start()
    return sim


def _deviation(a: list[tuple[float, ...]], b: list[tuple[float, ...]]) -> list[float]:
    """Largest difference of each column over two equally long runs (heading wrapped)."""
    worst = [0.0] * len(a[0])
    for row_a, row_b in zip(a, b, strict=True):
        for i, (x, y) in enumerate(zip(row_a, row_b, strict=True)):
            d = math.remainder(x - y, 2 * math.pi) if i == 2 else x - y
            worst[i] = max(worst[i], abs(d))
    return worst


def test_closed_loop_trajectories_match_the_reference_integration():
    """A 0 -> 2 m/s step, a translating spin at 3 rad/s, then the commands stop (failsafe braking):
    pose within 8 mm / 8 mrad and velocity within 12 mm/s / 0.05 rad/s of the reference at every
    tick over the 2.6 s (measured 1.8 / 4.9 mm, 4.1 mrad, 5.8 / 6.7 mm/s, 0.026 rad/s; the
    reference itself is within 0.7 mm/s and 0.005 rad/s of a 0.02 ms integration)."""
    phases = [({"vx_m_s": 2.0}, 1.0), ({"vx_m_s": 1.0, "vy_m_s": 1.0, "omega_rad_s": 3.0}, 1.0), ({}, 0.6)]
    runs = []
    for reference in (True, False):
        sim, rows = _robot(reference), []
        for fields, duration_s in phases:
            closed_loop.drive(sim, duration_s, lambda s, rows=rows: rows.append(s.pose + s.velocity), **fields)
        runs.append(rows)
    dx, dy, dheading, dvx, dvy, domega = _deviation(*runs)
    assert max(dx, dy) < 0.008 and dheading < 0.008
    assert max(dvx, dvy) < 0.012 and domega < 0.05


def test_wheelspin_open_loop_matches_the_reference_integration():
    """Fixed duties hard enough to spin the wheels on the floor (friction saturated), the hardest
    case for a 1 ms step: body velocity within 3 mm/s and 0.03 rad/s, wheel speed within
    1.5 rad/s of the reference (measured 1.9 mm/s, 0.023 rad/s, 0.56 rad/s; against a 0.02 ms
    integration the reference itself is 0.001 rad/s and 0.64 rad/s off)."""
    runs = []
    for cls in (ExplicitEulerPlant, Plant):
        plant = cls(plant_params_for(RobotConfig()), clock=ManualClock())
        for drive, duty in zip(plant.drives, (0.9, -0.3, -0.9, 0.5), strict=True):
            drive.enabled, drive.duty, drive.reverse = True, abs(duty), duty < 0
        rows = []
        for _ in range(500):
            plant.step(0.001)
            rows.append((plant.vx_m_s, plant.vy_m_s, plant.omega_rad_s, plant.motors[0].speed_rad_s))
        runs.append(rows)
    worst = [max(abs(a[i] - b[i]) for a, b in zip(*runs, strict=True)) for i in range(4)]
    assert max(worst[0], worst[1]) < 0.003 and worst[2] < 0.03
    assert worst[3] < 1.5


def test_a_kick_leaves_at_the_reference_integrations_speed():
    speeds = [closed_loop.kick(4.0, chip=False).ball_m_s]
    reference = _robot(True)
    closed_loop.drive(reference, 1.5, kicker_arm=True)
    reference.put_ball()
    closed_loop.drive(reference, 0.05, kicker_arm=True, kick_m_s=4.0)
    speeds.append(reference.plant.kicks[-1].ball_speed_m_s)
    assert abs(speeds[0] - speeds[1]) < 0.05


def test_one_integration_step_per_control_tick():
    sim = SimRobot(1)
    calls = []
    step = sim.plant._substep
    sim.plant._substep = lambda h: (calls.append(h), step(h))
    sim.start()
    sim.run(0.01)
    assert calls == [sim.period_us * 1e-6] * 10


@settings(max_examples=30, deadline=None)
@given(duties=st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4), steps=st.integers(1, 300))
def test_encoder_counts_account_for_the_wheels_turn(duties, steps):
    """Whole counts taken plus the remainder held equal the wheel's turn (the trapezoid of its
    speed) in counts, for any drive."""
    plant = Plant(plant_params_for(RobotConfig()), clock=ManualClock())
    for drive, duty in zip(plant.drives, duties, strict=True):
        drive.enabled, drive.duty, drive.reverse = True, abs(duty), duty < 0
    p = plant.params
    counts_per_rad = p.gear_ratio * p.counts_per_motor_rev / (2 * math.pi)
    turned = [0.0] * 4
    taken = [0] * 4
    for _ in range(steps):
        before = [m.speed_rad_s for m in plant.motors]
        plant.step(0.001)
        for k, m in enumerate(plant.motors):
            turned[k] += 0.5 * (before[k] + m.speed_rad_s) * 0.001 * counts_per_rad
            taken[k] += plant.take_counts(k)
    for k, m in enumerate(plant.motors):
        assert 0.0 <= m.counts_frac <= 1.0  # 1.0 itself: a tiny negative remainder rounded
        assert abs(taken[k] + m.counts_frac - turned[k]) < 1e-6 * max(1.0, abs(turned[k]))
