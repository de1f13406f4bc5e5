# portable: shared set-up for the firmware's flash-less tests (CPython and MicroPython)
"""Builders for a Robot on simulated peripherals and for radio frames, used by the portable tests."""

from firmware.robot import Robot
from protocol.messages import Command
from protocol.portable import COMMAND_LEN, encode_command_into
from sim.hal import LoopbackRadio, ManualClock, ManualTimer, make_sim_hal

ROBOT_ID = 4


def make_robot(config=None, robot_id=ROBOT_ID):
    clock = ManualClock()
    radio = LoopbackRadio()
    hal = make_sim_hal(radio, clock, ManualTimer(clock))
    robot = Robot(robot_id, hal, config)
    robot.start()
    return robot, hal, clock, radio


def command_frame(robot_id=ROBOT_ID, seq=1, vx_m_s=0.0, vy_m_s=0.0, omega_rad_s=0.0, dribbler=0.0, kick_m_s=0.0, kicker_arm=False, estop=False):
    frame = bytearray(COMMAND_LEN)
    encode_command_into(
        frame,
        Command(
            robot_id=robot_id, seq=seq, vx_m_s=vx_m_s, vy_m_s=vy_m_s, omega_rad_s=omega_rad_s,
            dribbler=dribbler, kick_m_s=kick_m_s, kicker_arm=kicker_arm, estop=estop,
        ),
    )
    return frame


def tick(robot, clock, n=1):
    for _ in range(n):
        clock.advance(1000)
        robot.control_tick()


def outputs(hal):
    """Every motor-side output level, to compare before/after."""
    levels = []
    for wheel in hal.wheels:
        levels.append((wheel.pwm.duty, wheel.dir_pin.level, wheel.brake.level, wheel.coast.level, wheel.reset.level))
    levels.append((hal.dribbler.pwm.duty, hal.dribbler.dir_pin.level))
    levels.append((hal.kicker.charge_pin.level, len(hal.kicker.flat_pulse.fired_us), len(hal.kicker.chip_pulse.fired_us)))
    return levels
