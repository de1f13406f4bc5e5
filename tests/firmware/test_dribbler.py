# portable: the dribbler's torque loop and ball detection, on simulated pins
from firmware.config import RobotConfig
from firmware.dribbler import DribblerDriver
from firmware.hal import DribblerHal
from sim.hal import SimAdc, SimPin, SimPwm

VBUS_MV = 16000
A_PER_COUNT = 20.0 / 65536


def make_driver(**overrides):
    hal = DribblerHal(pwm=SimPwm(), dir_pin=SimPin(), current_adc=SimAdc(32768), fault=SimPin())
    return DribblerDriver(hal, RobotConfig(**overrides)), hal


def set_current(hal, amps):
    hal.current_adc.counts = 32768 + round(amps / A_PER_COUNT)


def test_torque_fraction_maps_to_a_current_setpoint():
    drv, _ = make_driver(dribbler_current_max_a=3.0)
    drv.set_torque(500)
    assert drv.current_ref_ma == 1500
    drv.set_torque(2000)
    assert drv.current_ref_ma == 3000


def test_off_means_no_duty():
    drv, hal = make_driver()
    drv.set_torque(0)
    drv.tick(VBUS_MV)
    assert hal.pwm.duty == 0


def test_voltage_is_capped_at_the_free_running_limit():
    drv, hal = make_driver(dribbler_voltage_max_v=6.0)
    drv.set_torque(800)
    set_current(hal, 0.2)
    for _ in range(200):
        drv.tick(VBUS_MV)
    assert drv.loop.voltage_mv == 6000
    assert abs(hal.pwm.duty - 6000 * 65535 // VBUS_MV) <= 1


def test_ball_is_seen_when_the_current_rises_above_free_running():
    drv, hal = make_driver(dribbler_ball_current_a=0.4, dribbler_ball_ticks=20)
    drv.set_torque(500)
    set_current(hal, 0.3)  # free running: saturated at the voltage cap
    for _ in range(300):
        drv.tick(VBUS_MV)
    assert not drv.ball
    assert 250 < drv.free_current_ma < 350
    set_current(hal, 1.5)  # the ball loads the roller: the loop reaches its setpoint
    for _ in range(19):
        drv.tick(VBUS_MV)
    assert not drv.ball  # not before the debounce
    for _ in range(5):
        drv.tick(VBUS_MV)
    assert drv.ball
    set_current(hal, 0.3)
    for _ in range(25):
        drv.tick(VBUS_MV)
    assert not drv.ball


def test_fault_pin_stops_the_motor():
    drv, hal = make_driver()
    drv.set_torque(500)
    drv.tick(VBUS_MV)
    assert hal.pwm.duty > 0
    hal.fault.level = 1
    drv.tick(VBUS_MV)
    assert drv.fault and hal.pwm.duty == 0
