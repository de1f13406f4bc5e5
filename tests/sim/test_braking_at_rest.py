"""The firmware's brake after a stop, closed loop on the plant: once all four wheels are braked
at rest they stay braked (firmware.robot's control tick), whatever the sensors' noise. Before,
a wheel settling by a count a tick read as moving released the brakes into the speed loop,
whose kick moved the wheels again: brake and speed mode chattered after the failsafe's stop in
4 of 20 noise seeds (the plant's old integration as well as its new one)."""

import pytest

from firmware.config import RobotConfig
from sim import closed_loop
from sim.robot import SimRobot, plant_params_for


@pytest.mark.parametrize("seed", [7, 8, 15, 19])
def test_the_wheels_stay_braked_and_still_after_the_failsafe_stop(seed):
    sim = SimRobot(1, params=plant_params_for(RobotConfig(), seed=seed))
    sim.start()
    closed_loop.drive(sim, 1.2, vx_m_s=2.0)
    sim.run(0.6)  # the failsafe trips after 0.1 s and brakes the robot to rest within 0.45 s
    braked, spinning = [], []
    for _ in range(200):
        sim.tick()
        braked.append(all(w.hal.brake.level == 0 for w in sim.robot.wheels))
        spinning.append(max(abs(m.speed_rad_s) for m in sim.plant.motors))
    assert all(braked) and max(spinning) < 0.1


def test_a_command_after_the_stop_releases_the_brakes():
    sim = SimRobot(1)
    sim.start()
    closed_loop.drive(sim, 0.5, vx_m_s=1.0)
    sim.run(0.6)
    assert all(w.hal.brake.level == 0 for w in sim.robot.wheels)
    closed_loop.drive(sim, 0.3, vx_m_s=1.0)
    assert all(w.hal.brake.level == 1 for w in sim.robot.wheels)
    assert sim.body_velocity[0] > 0.5
