# portable: the robot's tick: failsafe, emergency stop, battery cutoff, kicks and telemetry
from firmware.bldc import MODE_BRAKE, MODE_SPEED
from firmware.config import RobotConfig
from protocol.messages import Feedback
from protocol.portable import decode_feedback_into
from protocol.telemetry import LOG_FAILSAFE, LogAssembler
from tests.firmware.helpers import command_frame, make_robot, tick

BATTERY_V_PER_COUNT = 25.5 / 65536


def test_wheels_are_braked_until_the_first_command():
    robot, hal, clock, radio = make_robot()
    tick(robot, clock, 10)
    assert robot.failsafe
    for wheel in robot.wheels:
        assert wheel.mode == MODE_BRAKE and wheel.hal.brake.level == 0


def test_a_command_releases_the_brakes_and_ramps_the_reference():
    robot, hal, clock, radio = make_robot()
    radio.deliver(command_frame(vx_m_s=1.0))
    tick(robot, clock, 10)
    assert not robot.failsafe
    assert robot.limiter.vx_um_s == 30000  # 3 m/s^2 for 10 ms
    for wheel in robot.wheels:
        assert wheel.mode == MODE_SPEED and wheel.hal.brake.level == 1
    refs = robot.wheel_ref_mrad_s  # rim speed -sin(angle) * vx: left wheels back, right forward
    assert refs[0] < 0 and refs[1] < 0 and refs[2] > 0 and refs[3] > 0


def failsafe_trip_tick(timeout_us):
    robot, hal, clock, radio = make_robot(RobotConfig(failsafe_timeout_us=timeout_us))
    radio.deliver(command_frame(vx_m_s=1.0))
    for k in range(1, 1000):
        tick(robot, clock)
        if robot.failsafe:
            return k, robot
    raise AssertionError("failsafe never tripped")


def test_failsafe_trips_right_after_the_timeout():
    k, robot = failsafe_trip_tick(100000)
    assert k == 100  # the tick 100 ms after the last valid command
    assert robot.limiter.target_vx_um_s == 0 and robot.failsafe_trips == 1


def test_failsafe_timeout_is_configurable():
    k, _ = failsafe_trip_tick(30000)
    assert k == 30


def test_a_valid_command_clears_the_failsafe():
    robot, hal, clock, radio = make_robot()
    radio.deliver(command_frame(vx_m_s=1.0))
    tick(robot, clock, 150)
    assert robot.failsafe
    radio.deliver(command_frame(seq=2, vx_m_s=1.0))
    tick(robot, clock)
    assert not robot.failsafe and robot.limiter.target_vx_um_s == 1000000


def test_estop_stops_and_disarms():
    robot, hal, clock, radio = make_robot()
    radio.deliver(command_frame(vx_m_s=2.0, dribbler=0.5, kicker_arm=True))
    tick(robot, clock, 50)
    radio.deliver(command_frame(seq=2, vx_m_s=2.0, dribbler=0.5, kicker_arm=True, estop=True))
    tick(robot, clock)
    assert robot.estop and robot.limiter.target_vx_um_s == 0
    assert robot.dribbler.current_ref_ma == 0 and not robot.kicker.charging


def set_battery(hal, volts):
    hal.battery_adc.counts = round(volts / BATTERY_V_PER_COUNT)


def test_low_battery_is_flagged_and_cutoff_brakes_the_wheels_and_stops_the_rest():
    robot, hal, clock, radio = make_robot(RobotConfig(battery_cutoff_ticks=50))
    radio.deliver(command_frame(vx_m_s=1.0, dribbler=0.5, kicker_arm=True))
    set_battery(hal, 13.8)
    tick(robot, clock, 40)
    assert robot.low_battery and not robot.cutoff
    set_battery(hal, 12.5)
    for _ in range(30):
        radio.deliver(command_frame(vx_m_s=1.0, dribbler=0.5, kicker_arm=True))
        tick(robot, clock)
    assert not robot.cutoff  # the 1/8 low-pass and 50 ticks in a row are not over yet
    for _ in range(60):
        radio.deliver(command_frame(vx_m_s=1.0, dribbler=0.5, kicker_arm=True))
        tick(robot, clock)
    assert robot.cutoff
    for wheel in robot.wheels:
        assert wheel.mode == MODE_BRAKE and wheel.hal.pwm.duty == 0 and wheel.hal.brake.level == 0
    assert hal.dribbler.pwm.duty == 0 and hal.kicker.charge_pin.level == 0


def test_kick_fires_once_when_armed_and_charged():
    robot, hal, clock, radio = make_robot()
    hal.kicker.cap_adc.counts = round(200.0 / (255.0 / 65536))
    radio.deliver(command_frame(kick_m_s=4.0, kicker_arm=True))
    tick(robot, clock, 5)
    assert len(hal.kicker.flat_pulse.fired_us) == 1 and hal.kicker.chip_pulse.fired_us == []


def test_kick_is_refused_while_not_armed():
    robot, hal, clock, radio = make_robot()
    hal.kicker.cap_adc.counts = round(200.0 / (255.0 / 65536))
    radio.deliver(command_frame(kick_m_s=4.0, kicker_arm=False))
    tick(robot, clock, 5)
    assert hal.kicker.flat_pulse.fired_us == []


def test_feedback_reports_battery_and_carries_the_log():
    robot, hal, clock, radio = make_robot(RobotConfig(log_period_ticks=10))
    set_battery(hal, 15.6)
    assembler = LogAssembler()
    records = []
    fb = Feedback()
    tick(robot, clock, 25)  # two records while no command has arrived yet
    for seq in range(200):
        tick(robot, clock, 5)
        radio.deliver(command_frame(seq=seq & 0xFF))
        decode_feedback_into(fb, radio.sent[-1][1])
        record = assembler.feed(fb.telemetry_index, fb.telemetry_byte)
        if record is not None:
            records.append(record)
    assert abs(fb.battery_v - 15.6) <= 0.1
    assert len(records) >= 10
    assert records[0].flags & LOG_FAILSAFE  # logged before the first command arrived
    assert abs(records[-1].battery_v - 15.6) <= 0.1
    times = [r.time_ms for r in records]
    assert times == sorted(times)


def test_a_kick_requested_before_charging_is_counted_once_per_command_then_fires():
    robot, hal, clock, radio = make_robot()
    radio.deliver(command_frame(kick_m_s=3.0, kicker_arm=True))  # capacitor still empty
    tick(robot, clock, 5)
    assert robot.kicker.refused_not_charged == 1 and hal.kicker.flat_pulse.fired_us == []
    hal.kicker.cap_adc.counts = round(200.0 / (255.0 / 65536))
    radio.deliver(command_frame(seq=2, kick_m_s=3.0, kicker_arm=True))
    tick(robot, clock, 2)
    assert len(hal.kicker.flat_pulse.fired_us) == 1


def test_failsafe_stays_latched_when_the_tick_counter_wraps_around():
    robot, hal, clock, radio = make_robot()
    radio.deliver(command_frame(vx_m_s=1.0))  # at tick 0
    tick(robot, clock, 150)
    assert robot.failsafe
    # One whole tick period after that command its timestamp looks 20 ms old again.
    assert robot.link.last_valid_us == 0
    clock.now_us = (clock._mask + 1) + 20000
    assert 0 <= robot.link.us_since_valid() < 100000
    tick(robot, clock)
    assert robot.failsafe and robot.limiter.target_vx_um_s == 0
    radio.deliver(command_frame(seq=2, vx_m_s=1.0))
    tick(robot, clock)
    assert not robot.failsafe


def test_feedback_rounds_to_the_frames_steps_instead_of_flooring():
    robot, hal, clock, radio = make_robot()
    fb = Feedback()
    for omega_mrad_s, expected in ((-150, -0.2), (-50, 0.0), (99, 0.0), (100, 0.2), (290, 0.2), (310, 0.4)):
        robot.fusion.omega_mrad_s = omega_mrad_s
        robot._fill_feedback(fb)
        assert abs(fb.omega_rad_s - expected) < 1e-9, (omega_mrad_s, fb.omega_rad_s)
