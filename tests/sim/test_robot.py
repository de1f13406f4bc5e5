"""SimRobot: what the end-to-end demo relies on (placing, stepping, reading, ball in and out)."""

import math

import pytest

from firmware.config import RobotConfig
from protocol.messages import Feedback
from protocol.portable import decode_feedback_into
from protocol.telemetry import LogAssembler
from sim import closed_loop
from sim.robot import SimRobot, plant_params_for
from sim_radio.engine import Simulator


def test_set_pose_places_the_robot_and_it_stays_put_without_commands():
    sim = SimRobot(2)
    sim.set_pose(1.5, -0.75, math.pi / 2)
    sim.start()
    sim.run(0.2)
    x, y, heading = sim.pose
    assert abs(x - 1.5) < 1e-6 and abs(y + 0.75) < 1e-6 and abs(heading - math.pi / 2) < 1e-6


def test_a_body_frame_command_moves_the_robot_in_the_world_by_its_heading():
    sim = SimRobot(2)
    sim.set_pose(0.0, 0.0, math.pi / 2)  # facing +y
    sim.start()
    closed_loop.drive(sim, 1.0, vx_m_s=1.0)  # forward in the robot frame
    vx, vy, _ = sim.velocity
    assert abs(vx) < 0.05 and abs(vy - 1.0) < 0.05
    assert sim.pose[1] > 0.5


def test_rotation_command_turns_the_heading():
    sim = SimRobot(2)
    sim.start()
    closed_loop.drive(sim, 1.0, omega_rad_s=2.0)
    assert abs(sim.velocity[2] - 2.0) < 0.1
    fused = sim.robot.fusion.omega_mrad_s / 1000
    assert abs(fused - sim.velocity[2]) < 0.05


def test_fused_velocity_tracks_the_true_body_velocity():
    sim = SimRobot(2)
    sim.start()
    closed_loop.drive(sim, 1.0, vx_m_s=1.2, vy_m_s=-0.6, omega_rad_s=1.0)
    bvx, bvy, _ = sim.body_velocity
    assert abs(sim.robot.fusion.vx_mm_s / 1000 - bvx) < 0.03
    assert abs(sim.robot.fusion.vy_mm_s / 1000 - bvy) < 0.03


def test_ball_in_and_out_of_the_dribbler_is_detected_from_current():
    sim = SimRobot(2)
    sim.start()
    closed_loop.drive(sim, 0.6, dribbler=0.5)
    assert not sim.robot.dribbler.ball
    sim.put_ball()
    closed_loop.drive(sim, 0.2, dribbler=0.5)
    assert sim.has_ball and sim.robot.dribbler.ball
    sim.take_ball()
    closed_loop.drive(sim, 0.3, dribbler=0.5)
    assert not sim.robot.dribbler.ball


def test_battery_sags_under_acceleration_and_the_firmware_sees_it():
    sim = SimRobot(2)
    sim.start()
    rest_v = sim.plant.battery_v
    lowest = []
    closed_loop.drive(sim, 0.5, lambda s: lowest.append(s.plant.battery_v), vx_m_s=3.0, vy_m_s=1.5)
    assert min(lowest) < rest_v - 0.02
    assert abs(sim.robot.vbus_mv / 1000 - sim.plant.battery_v) < 0.2


def test_driver_fault_on_one_wheel_is_reported_in_feedback():
    sim = SimRobot(2)
    sim.start()
    closed_loop.drive(sim, 0.1, vx_m_s=0.5)
    sim.set_driver_fault(1, 1, 0)
    closed_loop.drive(sim, 0.05, vx_m_s=0.5)
    fb = decode_feedback_into(Feedback(), sim.radio.sent[-1][1])
    assert fb.wheel_fault
    assert sim.robot.wheels[1].hal.coast.level == 0


def test_log_pages_reassemble_at_the_base():
    sim = SimRobot(2)
    sim.start()
    assembler = LogAssembler()
    fb = Feedback()
    records = []

    def collect(s):
        if s.radio.sent:
            decode_feedback_into(fb, s.radio.sent.pop()[1])
            record = assembler.feed(fb.telemetry_index, fb.telemetry_byte)
            if record is not None:
                records.append(record)

    closed_loop.drive(sim, 2.0, collect, vx_m_s=1.0)
    assert len(records) >= 5 and assembler.bad_crc == 0
    assert max(r.peak_current_a for r in records) > 0.2


def test_disarming_bleeds_the_capacitor_below_the_safe_voltage():
    sim = SimRobot(2)
    sim.start()
    closed_loop.drive(sim, 2.0, kicker_arm=True)
    assert sim.plant.cap_v > 190.0
    trace = []
    closed_loop.drive(sim, 1.5, lambda s: trace.append(s.plant.cap_v), kicker_arm=False)
    below = next(i for i, v in enumerate(trace) if v < sim.config.cap_safe_v)
    assert below < 1000  # under a second of 300 us bleed pulses every 10 ms
    assert not sim.plant.charging


def test_a_flat_battery_trips_the_cutoff_and_the_wheels_brake_the_robot_to_a_stop():
    config_params = plant_params_for(RobotConfig(), battery_ocv_v=13.0)
    sim = SimRobot(2, params=config_params)
    sim.start()
    closed_loop.drive(sim, 0.6, vx_m_s=1.0)
    assert sim.robot.cutoff and sim.robot.low_battery
    assert all(w.hal.brake.level == 0 and w.hal.pwm.duty == 0 for w in sim.robot.wheels)
    closed_loop.drive(sim, 0.5, vx_m_s=1.0)
    assert math.hypot(*sim.velocity[:2]) < 0.01


def test_standalone_the_firmware_and_the_plant_read_one_clock_that_tick_advances():
    sim = SimRobot(2)
    sim.start()
    kicked_during = []

    def note_kick_tick(s):
        if len(s.plant.kicks) > len(kicked_during):
            kicked_during.append(s.clock.now_us - s.period_us)  # the tick that just ran

    closed_loop.drive(sim, 3.0, kicker_arm=True)
    sim.put_ball()
    closed_loop.drive(sim, 0.05, note_kick_tick, kicker_arm=True, kick_m_s=4.0)
    assert kicked_during and [k.t_us for k in sim.plant.kicks] == kicked_during
    assert sim.clock.now_us == round(3.05e6)
    assert sim.time_s == sim.plant.time_s == sim.clock.now_us / 1e6


def on_simulator(start_us=None):
    simulator = Simulator()
    node = simulator.add_node("robot2")
    robot = SimRobot(2, radio=node.radio, clock=node.clock, timer=node.timer)
    robot.start()
    return simulator, robot, robot.schedule_on(simulator, start_us)


def test_on_a_simulator_the_robot_ticks_every_period_and_the_plant_reads_the_simulators_time():
    simulator, robot, ticking = on_simulator(start_us=2500)
    period = robot.period_us
    simulator.run_until(2500 + 9 * period)
    assert ticking.calls == 10 and ticking.next_us == 2500 + 10 * period
    simulator.schedule_at(12_345, lambda: robot.plant.kick(200, chip=False))
    simulator.run_until(20_000)
    assert robot.plant.kicks[-1].t_us == 12_345
    assert robot.plant.time_s == robot.time_s == 20_000 / 1e6


def test_schedule_on_starts_at_the_next_period_boundary_and_its_handle_stops_it():
    simulator, robot, ticking = on_simulator()
    assert ticking.start_us == robot.period_us
    simulator.run_until(5 * robot.period_us)
    ticking.cancel()
    simulator.run_until(50 * robot.period_us)
    assert ticking.calls == 5


def test_a_robot_on_its_own_clock_is_not_run_on_a_simulator():
    with pytest.raises(ValueError, match="ManualClock"):
        SimRobot(2).schedule_on(Simulator())


def test_a_clock_the_plant_cannot_read_is_refused():
    class TicksOnly:
        def ticks_us(self):
            return 0

    with pytest.raises(TypeError, match="now_us"):
        SimRobot(2, clock=TicksOnly())
