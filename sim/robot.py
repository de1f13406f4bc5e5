"""A whole simulated robot: the portable firmware on simulated peripherals, wired to the plant.

CPython only. `SimRobot.tick()` is one control period: the plant's state is written into the
sensors (ADC counts, encoder counters, IMU, fault flags), `Robot.control_tick()` runs, its outputs
(PWM duty, DIR, BRAKE, COAST, RESET, charger enable, kick pulses) are read back and the plant is
integrated over the period at its own sub-step. The radio, clock and timer are the caller's
(a sim_radio node's in the end-to-end demo, ticked by `schedule_on`); without them a
LoopbackRadio and a ManualClock that `tick()` advances are used. The firmware and the plant read
that one clock. It does not model other robots, walls or the ball outside the dribbler.
"""

from __future__ import annotations

from firmware.config import RobotConfig
from firmware.robot import Robot
from sim.hal import LoopbackRadio, ManualClock, ManualTimer, make_sim_hal
from sim.plant import Plant, PlantParams
from sim_radio.engine import Periodic, Simulator


def plant_params_for(config: RobotConfig, **overrides: object) -> PlantParams:
    """Plant constants consistent with a firmware configuration (geometry, sensors, motor)."""
    values: dict[str, object] = {
        "wheel_angles_deg": tuple(config.wheel_angles_deg),
        "wheel_radius_m": config.wheel_radius_m,
        "wheel_base_radius_m": config.wheel_base_radius_m,
        "gear_ratio": config.gear_ratio,
        "motor_kt_nm_a": config.motor_kt_nm_a,
        "motor_resistance_ohm": config.motor_resistance_ohm,
        "counts_per_motor_rev": config.counts_per_motor_rev,
        "current_a_per_count": config.current_a_per_count,
        "current_zero_count": config.current_zero_count,
        "battery_v_per_count": config.battery_v_per_count,
        "cap_v_per_count": config.cap_v_per_count,
        "gyro_rad_s_per_lsb": config.gyro_rad_s_per_lsb,
        "accel_m_s2_per_lsb": config.accel_m_s2_per_lsb,
        "cap_farad": config.cap_farad,
        "solenoid_resistance_ohm": config.solenoid_resistance_ohm,
        "kick_m_s_per_joule": config.kick_m_s_per_joule,
        "chip_m_s_per_joule": config.chip_m_s_per_joule,
    }
    values.update(overrides)
    return PlantParams(**values)  # type: ignore[arg-type]


class SimRobot:
    """A Robot, its simulated hardware and its plant, stepped one control period at a time.
    `clock` needs `ticks_us()` (the firmware's) and `now_us` (the plant's), as a sim_radio node's
    clock and sim.hal.ManualClock have."""

    def __init__(
        self,
        robot_id: int,
        radio: object | None = None,
        clock: object | None = None,
        timer: object | None = None,
        config: RobotConfig | None = None,
        params: PlantParams | None = None,
    ) -> None:
        if clock is not None and not (hasattr(clock, "ticks_us") and hasattr(clock, "now_us")):
            raise TypeError(f"clock needs ticks_us() and now_us (a sim_radio node's clock or a "
                            f"sim.hal.ManualClock), got {clock!r}")
        self.config = config if config is not None else RobotConfig()
        self.owns_clock = clock is None
        self.clock = clock if clock is not None else ManualClock()
        self.radio = radio if radio is not None else LoopbackRadio()
        self.timer = timer if timer is not None else ManualTimer(self.clock)
        self.plant = Plant(params if params is not None else plant_params_for(self.config),
                           clock=self.clock)
        self.period_us = self.config.control_period_us
        self.hal = make_sim_hal(self.radio, self.clock, self.timer)
        self.hal.kicker.flat_pulse.on_fire = lambda width_us: self.plant.kick(width_us, chip=False)
        self.hal.kicker.chip_pulse.on_fire = lambda width_us: self.plant.kick(width_us, chip=True)
        self.fault_flags = [(0, 0)] * 4
        self.write_sensors()
        self.robot = Robot(robot_id, self.hal, self.config)

    # -- placing and reading ---------------------------------------------------------------
    @property
    def robot_id(self) -> int:
        return self.robot.robot_id

    @property
    def time_s(self) -> float:
        return self.plant.time_s

    @property
    def pose(self) -> tuple[float, float, float]:
        """(x_m, y_m, heading_rad) in the world frame."""
        p = self.plant
        return p.x_m, p.y_m, p.heading_rad

    @property
    def velocity(self) -> tuple[float, float, float]:
        """(vx_m_s, vy_m_s, omega_rad_s) in the world frame."""
        p = self.plant
        return p.vx_m_s, p.vy_m_s, p.omega_rad_s

    @property
    def body_velocity(self) -> tuple[float, float, float]:
        """(vx_m_s, vy_m_s, omega_rad_s) in the robot's own frame (x forward)."""
        vx, vy = self.plant.body_velocity()
        return vx, vy, self.plant.omega_rad_s

    def set_pose(self, x_m: float, y_m: float, heading_rad: float = 0.0) -> None:
        self.plant.set_pose(x_m, y_m, heading_rad)

    def put_ball(self, load_scale: float = 1.0) -> None:
        """Put a ball against the dribbler; `load_scale` scales how hard it is held."""
        self.plant.ball_in_dribbler = True
        self.plant.ball_load_scale = load_scale

    def take_ball(self) -> None:
        self.plant.ball_in_dribbler = False

    @property
    def has_ball(self) -> bool:
        return self.plant.ball_in_dribbler

    def set_driver_fault(self, wheel: int, ff1: int, ff2: int) -> None:
        """Drive wheel `wheel`'s A3930 FF1/FF2 flags (both 0 clears the fault condition)."""
        self.fault_flags[wheel] = (ff1, ff2)

    # -- stepping ----------------------------------------------------------------------------
    def start(self) -> None:
        self.robot.start()

    def tick(self) -> None:
        """One control period: sensors -> control_tick -> outputs -> plant."""
        self.write_sensors()
        self.robot.control_tick()
        self.read_outputs()
        self.plant.step(self.period_us * 1e-6)
        if self.owns_clock:
            self.clock.advance(self.period_us)
            self.timer.poll()

    def reboot(self, radio: object) -> None:
        """Power-on: the firmware starts afresh (a new `Robot`, started) on this hardware and
        plant, with `radio` (the driver the node booted; the old one went with the supply)."""
        self.radio = self.hal.radio = radio
        self.robot = Robot(self.robot_id, self.hal, self.config)
        self.robot.start()

    def schedule_on(self, simulator: Simulator, start_us: int | None = None) -> Periodic:
        """Tick every control period on `simulator` from `start_us` (default: the next period
        boundary); the returned handle's `cancel()` stops it. The radio, clock and timer must be
        that simulator's node's: a robot on its own ManualClock is refused."""
        if self.owns_clock:
            raise ValueError("this robot keeps its own ManualClock: build it with the "
                             "simulator node's radio, clock and timer to run it on a simulator")
        period = self.period_us
        first = start_us if start_us is not None else (simulator.now_us // period + 1) * period
        return simulator.every(period, self.tick, first)

    def run(self, duration_s: float, each_tick: object | None = None) -> None:
        """Tick for `duration_s`; `each_tick(self)` is called after every tick if given."""
        for _ in range(round(duration_s * 1e6 / self.period_us)):
            self.tick()
            if each_tick is not None:
                each_tick(self)  # type: ignore[operator]

    def write_sensors(self) -> None:
        plant, hal, p = self.plant, self.hal, self.plant.params
        for k, wheel in enumerate(hal.wheels):
            wheel.counter.advance(plant.take_counts(k))
            wheel.current_adc.counts = plant.current_counts(plant.motors[k].current_a)
            ff1, ff2 = self.fault_flags[k]
            wheel.ff1.level, wheel.ff2.level = ff1, ff2
        hal.dribbler.current_adc.counts = plant.current_counts(plant.dribbler.current_a)
        hal.battery_adc.counts = max(0, min(65535, round(plant.battery_v / p.battery_v_per_count)))
        hal.kicker.cap_adc.counts = max(0, min(65535, round(plant.cap_v / p.cap_v_per_count)))
        hal.imu.gyro_z = plant.gyro_lsb()
        hal.imu.accel_x, hal.imu.accel_y = plant.accel_lsb()

    def read_outputs(self) -> None:
        plant, hal = self.plant, self.hal
        for wheel, drive in zip(hal.wheels, plant.drives, strict=True):
            drive.duty = wheel.pwm.duty / 65535
            drive.reverse = wheel.dir_pin.level == 1
            drive.brake = wheel.brake.level == 0
            drive.enabled = wheel.coast.level == 1 and wheel.reset.level == 1
        d = plant.dribbler_drive
        d.duty = hal.dribbler.pwm.duty / 65535
        d.reverse = hal.dribbler.dir_pin.level == 1
        d.enabled = True
        plant.charging = hal.kicker.charge_pin.level == 1

