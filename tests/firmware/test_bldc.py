# portable: the A3930 wheel driver's pins, faults and loops, on simulated pins
from firmware.bldc import (
    FAULT_NONE,
    FAULT_SHORT_TO_GROUND,
    FAULT_UNDERVOLTAGE_OVERTEMP_LOGIC,
    MODE_BRAKE,
    MODE_COAST,
    WheelDriver,
    fault_name,
)
from firmware.config import RobotConfig
from sim.hal import make_wheel_hal

VBUS_MV = 16000


def make_driver(**overrides):
    hal = make_wheel_hal()
    return WheelDriver(hal, RobotConfig(**overrides)), hal


def test_starts_coasting_with_no_duty():
    drv, hal = make_driver()
    assert drv.mode == MODE_COAST
    assert hal.coast.level == 0 and hal.pwm.duty == 0


def test_brake_pulls_the_active_low_brake_input():
    drv, hal = make_driver()
    drv.brake()
    assert drv.mode == MODE_BRAKE
    assert hal.brake.level == 0 and hal.coast.level == 1 and hal.pwm.duty == 0


def test_current_command_drives_the_pwm_with_its_sign_on_dir():
    drv, hal = make_driver()
    drv.set_current(2000)
    drv.tick(VBUS_MV)
    assert hal.pwm.duty > 0 and hal.dir_pin.level == 0
    drv.set_current(-2000)
    for _ in range(5):
        drv.tick(VBUS_MV)
    assert hal.pwm.duty > 0 and hal.dir_pin.level == 1


def test_current_command_is_clamped_to_the_limit():
    drv, _ = make_driver(wheel_current_max_a=5.0)
    drv.set_current(90000)
    assert drv.current_ref_ma == 5000


def test_integrator_saturates_at_the_bus_voltage():
    drv, hal = make_driver()
    drv.set_current(5000)  # the sensed current stays 0: the loop winds up, but only to full duty
    for _ in range(500):
        drv.tick(VBUS_MV)
    assert hal.pwm.duty == 65535
    assert drv.loop.voltage_mv == VBUS_MV


def test_speed_follows_the_counter_across_its_16_bit_wrap():
    drv, hal = make_driver()
    drv.set_speed(0)
    hal.counter.count = 65500
    drv.tick(VBUS_MV)
    for _ in range(200):
        hal.counter.advance(100)  # 100 counts per ms
        drv.tick(VBUS_MV)
    cfg = RobotConfig()
    expected = 100 * 1000 * 6.283185307179586 / (cfg.counts_per_motor_rev * cfg.gear_ratio) * 1000
    assert abs(drv.speed_mrad_s - expected) < 0.01 * expected, (drv.speed_mrad_s, expected)


def test_speed_error_asks_for_current_in_its_direction():
    drv, _ = make_driver()
    drv.set_speed(20000)
    drv.tick(VBUS_MV)
    assert drv.current_ref_ma > 0
    drv.set_speed(-20000)
    drv.tick(VBUS_MV)
    assert drv.current_ref_ma < 0


def test_fault_flags_are_decoded_by_name():
    assert fault_name(FAULT_NONE) == "none"
    drv, hal = make_driver()
    drv.set_current(1000)
    hal.ff1.level = 1
    hal.ff2.level = 1
    drv.tick(VBUS_MV)
    assert drv.fault == FAULT_UNDERVOLTAGE_OVERTEMP_LOGIC
    assert fault_name(drv.fault) == "undervoltage_overtemp_logic"


def test_a_fault_coasts_the_wheel_and_cuts_the_duty():
    drv, hal = make_driver()
    drv.set_current(3000)
    drv.tick(VBUS_MV)
    assert hal.pwm.duty > 0
    hal.ff2.level = 1
    drv.tick(VBUS_MV)
    assert drv.fault == FAULT_SHORT_TO_GROUND and drv.fault_count == 1
    assert hal.pwm.duty == 0 and hal.coast.level == 0
    for _ in range(10):
        drv.tick(VBUS_MV)
    assert hal.pwm.duty == 0


def test_a_latched_fault_is_retried_with_a_reset_pulse_and_clears():
    drv, hal = make_driver(fault_retry_us=5000)
    drv.set_current(1000)
    hal.ff1.level = 1
    drv.tick(VBUS_MV)
    resets = 0
    for _ in range(6):
        drv.tick(VBUS_MV)
        if hal.reset.level == 0:
            resets += 1
    assert resets == 1  # still faulted after the hold-off: RESET pulsed low once
    hal.ff1.level = 0
    for _ in range(12):
        drv.tick(VBUS_MV)
    assert drv.fault == FAULT_NONE and hal.reset.level == 1 and hal.coast.level == 1
    drv.tick(VBUS_MV)
    assert hal.pwm.duty > 0
