"""Closed-loop experiments on the simulated robot: each returns the figures it measured.

CPython only. The tests assert the issue's thresholds on these figures and the benchmark prints
them for docs/firmware.md, so one function serves both. Every experiment drives the robot through
its radio (encoded Command frames into a LoopbackRadio every `command_period_us`) except the
current step, which holds one wheel driver in torque mode directly (the robot has no torque
command on the air). Nothing here is tuned to pass: the plant's constants are PlantParams'.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from firmware.bldc import MODE_CURRENT
from firmware.config import RobotConfig
from protocol.messages import Command
from protocol.portable import COMMAND_LEN, encode_command_into
from sim.robot import SimRobot, plant_params_for

COMMAND_PERIOD_US = 10000  # 100 Hz command rate, about what one-by-one gives 11 robots


def send(sim: SimRobot, seq: int, **fields: object) -> None:
    frame = bytearray(COMMAND_LEN)
    encode_command_into(frame, Command(robot_id=sim.robot_id, seq=seq & 0xFF, **fields))
    sim.radio.deliver(frame)


def drive(sim: SimRobot, duration_s: float, each_tick=None, **fields: object) -> None:
    """Tick for `duration_s`, sending the same command every COMMAND_PERIOD_US."""
    every = COMMAND_PERIOD_US // sim.period_us
    for k in range(round(duration_s * 1e6 / sim.period_us)):
        if k % every == 0:
            send(sim, k // every, **fields)
        sim.tick()
        if each_tick is not None:
            each_tick(sim)


@dataclass
class VelocityStep:
    target_m_s: float
    ramp_end_s: float
    error_50ms_fraction: float  # |v - ref| / ref, 50 ms after the reference reached the target
    overshoot_fraction: float  # (max v - target) / target, over the whole run
    ramp_max_lag_m_s: float  # largest |v - ref| while ramping


def velocity_step(target_m_s: float = 2.0, heading_deg: float = 0.0, config: RobotConfig | None = None) -> VelocityStep:
    """Body-velocity step 0 -> target along `heading_deg` (robot frame), 0.5 s after the ramp."""
    sim = SimRobot(1, config=config)
    sim.start()
    vx = target_m_s * math.cos(math.radians(heading_deg))
    vy = target_m_s * math.sin(math.radians(heading_deg))
    ramp_s = target_m_s / sim.config.accel_max_m_s2
    rows: list[tuple[float, float, float, bool]] = []

    def record(s: SimRobot) -> None:
        lim = s.robot.limiter
        ref = math.hypot(lim.vx_um_s, lim.vy_um_s) * 1e-6
        bvx, bvy, _ = s.body_velocity
        # Speed along the commanded direction (a sideways drift counts against it).
        along = (bvx * vx + bvy * vy) / target_m_s
        done = lim.vx_um_s == lim.target_vx_um_s and lim.vy_um_s == lim.target_vy_um_s
        rows.append((s.time_s, ref, along, done))

    drive(sim, ramp_s + 0.5, record, vx_m_s=vx, vy_m_s=vy)
    end = next(i for i, row in enumerate(rows) if row[3])
    target_m_s = rows[end][1]  # the commanded speed after the codec's 1 mm/s rounding
    at_50 = rows[end + 50]
    return VelocityStep(
        target_m_s=target_m_s,
        ramp_end_s=rows[end][0],
        error_50ms_fraction=abs(at_50[2] - at_50[1]) / at_50[1],
        overshoot_fraction=max(0.0, max(r[2] for r in rows) - target_m_s) / target_m_s,
        ramp_max_lag_m_s=max(abs(r[2] - r[1]) for r in rows[: end + 1]),
    )


@dataclass
class CurrentStep:
    target_a: float
    settle_ms: float  # after this the current stays within +-5 % of the target
    overshoot_fraction: float
    samples_a: list[float]


def current_step(target_a: float = 2.0, wheel: int = 0, duration_ms: int = 30) -> CurrentStep:
    """Torque step on one wheel of a robot standing on the floor (other wheels braked)."""
    sim = SimRobot(1)
    sim.start()
    for _ in range(20):
        sim.tick()
    drv = sim.robot.wheels[wheel]
    drv.set_current(round(target_a * 1000))
    samples = []
    for _ in range(duration_ms):
        sim.write_sensors()
        drv.tick(sim.robot.vbus_mv)
        sim.read_outputs()
        sim.plant.step(sim.period_us * 1e-6)
        samples.append(sim.plant.motors[wheel].current_a)
    assert drv.mode == MODE_CURRENT
    # Sample i is taken (i + 1) periods after the step: settled from the sample after the last
    # one outside the band.
    outside = [i for i, a in enumerate(samples) if abs(a - target_a) > 0.05 * target_a]
    settle_ms = ((outside[-1] + 2) if outside else 1) * sim.period_us / 1000
    return CurrentStep(
        target_a=target_a,
        settle_ms=settle_ms,
        overshoot_fraction=max(0.0, max(samples) - target_a) / target_a,
        samples_a=samples,
    )


@dataclass
class DribblerLoad:
    setpoint_a: float
    max_deviation_fraction: float  # over every tick after the load change
    mean_before_a: float
    mean_after_a: float
    ball_seen: bool


def dribbler_load_change(dribbler: float = 0.5, load_before: float = 1.0, load_after: float = 1.6) -> DribblerLoad:
    """Dribbler at a torque setpoint with a ball; the ball's load jumps; the current is watched."""
    sim = SimRobot(1)
    sim.start()
    drive(sim, 0.5, dribbler=dribbler)
    sim.put_ball(load_before)
    before: list[float] = []
    drive(sim, 0.3, lambda s: before.append(s.plant.dribbler.current_a), dribbler=dribbler)
    ball_seen = sim.robot.dribbler.ball
    sim.put_ball(load_after)
    after: list[float] = []
    drive(sim, 0.3, lambda s: after.append(s.plant.dribbler.current_a), dribbler=dribbler)
    setpoint = sim.robot.dribbler.current_ref_ma / 1000
    return DribblerLoad(
        setpoint_a=setpoint,
        max_deviation_fraction=max(abs(a - setpoint) for a in after) / setpoint,
        mean_before_a=sum(before[-100:]) / 100,
        mean_after_a=sum(after[-100:]) / 100,
        ball_seen=ball_seen,
    )


@dataclass
class Failsafe:
    speed_m_s: float
    timeout_ms: float
    trip_ms: float  # last valid command -> wheels commanded to stop
    braking_bound_ms: float  # speed / failsafe deceleration
    rest_ms: float  # last valid command -> robot at rest (< 1 cm/s, < 0.05 rad/s)
    brakes_engaged: bool


def failsafe_stop(speed_m_s: float = 2.0) -> Failsafe:
    """Drive at `speed_m_s`, then the commands stop: when is the stop commanded, when at rest."""
    sim = SimRobot(1)
    sim.start()
    drive(sim, speed_m_s / sim.config.accel_max_m_s2 + 0.3, vx_m_s=speed_m_s)
    last_valid_us = sim.robot.link.last_valid_us
    trip_ms = rest_ms = None
    for _ in range(2000):
        tick_us = sim.clock.now_us  # the time the control tick below runs at
        sim.tick()
        if trip_ms is None and sim.robot.failsafe:
            trip_ms = (tick_us - last_valid_us) / 1000
        vx, vy, omega = sim.velocity  # the plant at the end of that tick's period
        if trip_ms is not None and math.hypot(vx, vy) < 0.01 and abs(omega) < 0.05:
            rest_ms = (sim.clock.now_us - last_valid_us) / 1000
            break
    for _ in range(50):
        sim.tick()
    return Failsafe(
        speed_m_s=speed_m_s,
        timeout_ms=sim.config.failsafe_timeout_us / 1000,
        trip_ms=float(trip_ms) if trip_ms is not None else math.inf,
        braking_bound_ms=speed_m_s / sim.config.failsafe_decel_m_s2 * 1000,
        rest_ms=float(rest_ms) if rest_ms is not None else math.inf,
        brakes_engaged=all(w.hal.brake.level == 0 for w in sim.robot.wheels),
    )


@dataclass
class KickAccuracy:
    requested_m_s: float
    ball_m_s: float
    width_us: int


def kick(requested_m_s: float = 5.0, chip: bool = False) -> KickAccuracy:
    """Arm, charge on the plant's charger, put a ball in, kick: the plant's ball speed."""
    sim = SimRobot(1)
    sim.start()
    drive(sim, 3.0, kicker_arm=True)
    sim.put_ball()
    drive(sim, 0.05, kicker_arm=True, kick_m_s=requested_m_s, chip=chip)
    kicks = [k for k in sim.plant.kicks if k.width_us != sim.config.discharge_pulse_us]
    if not kicks:
        return KickAccuracy(requested_m_s, 0.0, 0)
    return KickAccuracy(requested_m_s, kicks[0].ball_speed_m_s, kicks[0].width_us)


@dataclass
class HeadingRate:
    commanded_rad_s: float
    measured_rad_s: float  # the plant's true rate, averaged over the last 0.5 s
    error_fraction: float
    trim_rad_s: float


def heading_rate(omega_rad_s: float = 2.0, true_wheel_radius_m: float = 0.027, trim: bool = True) -> HeadingRate:
    """Spin at `omega_rad_s` on wheels whose true radius differs from the configured 28 mm."""
    config = RobotConfig() if trim else RobotConfig(heading_rate_ki_per_s=0.0)
    params = plant_params_for(config, wheel_radius_m=true_wheel_radius_m)
    sim = SimRobot(1, config=config, params=params)
    sim.start()
    drive(sim, 0.5, omega_rad_s=omega_rad_s)  # the gyro bias is learned at rest before this
    rates: list[float] = []
    drive(sim, 1.5, lambda s: rates.append(s.velocity[2]), omega_rad_s=omega_rad_s)
    measured = sum(rates[-500:]) / 500
    return HeadingRate(
        commanded_rad_s=omega_rad_s,
        measured_rad_s=measured,
        error_fraction=abs(measured - omega_rad_s) / omega_rad_s,
        trim_rad_s=sim.robot.omega_trim_urad_s * 1e-6,
    )
