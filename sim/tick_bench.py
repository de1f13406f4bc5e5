# portable: the control-tick benchmark body, run under MicroPython and CPython alike
"""Time `Robot.control_tick()` on simulated peripherals and count what it allocates.

A robot is built on sim.hal with a LoopbackRadio, fed one valid Command so the
wheel loops are active (moving, not braked; the link's last-valid time is refreshed every tick
so the failsafe never trips), and ticked `n` times with the sensors set to plausible running
values. A second figure is the cost of one received Command in the radio IRQ (decode, apply,
encode and send the one-by-one Feedback), which runs at the command rate, not every tick. Prints one line `tick_us=<mean> alloc_bytes=<per tick>`; under
MicroPython the allocation is from `gc.mem_alloc()` deltas with the collector disabled, under
CPython the caller measures it with tracemalloc instead (printed as -1 here). No plant: the point
is the firmware's own cost.
"""

import gc
import time

from firmware.robot import Robot
from protocol.messages import Command
from protocol.portable import COMMAND_LEN, encode_command_into
from sim.hal import LoopbackRadio, ManualClock, ManualTimer, make_sim_hal


def build_robot():
    clock = ManualClock()
    radio = LoopbackRadio()
    hal = make_sim_hal(radio, clock, ManualTimer(clock))
    robot = Robot(5, hal)
    robot.start()
    frame = bytearray(COMMAND_LEN)
    encode_command_into(frame, Command(robot_id=5, seq=1, vx_m_s=1.5, vy_m_s=-0.5, omega_rad_s=2.0, dribbler=0.5, kicker_arm=True))
    radio.deliver(frame)
    for k, wheel in enumerate(hal.wheels):
        wheel.current_adc.counts = 32768 + 1500 + 300 * k
    hal.dribbler.current_adc.counts = 34000
    hal.kicker.cap_adc.counts = 40000
    hal.imu.gyro_z = 1800
    hal.imu.accel_x = 120
    hal.imu.accel_y = -40
    return robot, hal, clock


def run(n):
    """Mean microseconds per tick and bytes allocated per tick (-1 where gc cannot tell)."""
    robot, hal, clock = build_robot()
    wheels = hal.wheels
    for _ in range(50):  # warm up: first-call costs, integrators away from zero
        clock.advance(1000)
        for wheel in wheels:
            wheel.counter.advance(150)
        robot.control_tick()
    alloc = getattr(gc, "mem_alloc", None)
    gc.collect()
    gc.disable()
    before = alloc() if alloc else 0
    start = _now_us()
    link = robot.link
    for _ in range(n):
        clock.now_us += 1000
        link.last_valid_us = clock.now_us
        for wheel in wheels:
            wheel.counter.count = (wheel.counter.count + 150) & 0xFFFF
        robot.control_tick()
    elapsed = _now_us() - start
    after = alloc() if alloc else 0
    gc.enable()
    return elapsed / n, ((after - before) / n) if alloc else -1


def _now_us():
    if hasattr(time, "ticks_us"):
        return time.ticks_us()
    return time.perf_counter_ns() // 1000


def run_frames(n):
    """Mean microseconds per received Command, one-by-one reply included."""
    robot, hal, clock = build_robot()
    radio = hal.radio
    frames = []
    for seq in range(8):
        frame = bytearray(COMMAND_LEN)
        encode_command_into(frame, Command(robot_id=5, seq=seq, vx_m_s=1.0 + seq / 10, omega_rad_s=0.5, dribbler=0.3))
        frames.append(bytes(frame))
    start = _now_us()
    for i in range(n):
        radio.rx_fifo.append(frames[i & 7])
        radio.handler(0x40)
        if len(radio.sent) > 16:  # the loopback radio keeps what it was given: keep it short
            radio.sent.clear()
            radio.ack_payloads.clear()
    elapsed = _now_us() - start
    return elapsed / n


def main(n=2000):
    tick_us, alloc_bytes = run(n)
    frame_us = run_frames(n // 4)
    print("tick_us=" + str(tick_us) + " alloc_bytes=" + str(alloc_bytes) + " frame_us=" + str(frame_us))
