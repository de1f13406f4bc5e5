# portable: kicker charge control, refusal rules, pulse widths and safe discharge
from firmware.config import RobotConfig
from firmware.hal import KickerHal
from firmware.kicker import STATE_DISCHARGING, STATE_IDLE, KickerDriver
from sim.hal import SimAdc, SimPin, SimPulse

V_PER_COUNT = 255.0 / 65536


def make_kicker(**overrides):
    hal = KickerHal(charge_pin=SimPin(), cap_adc=SimAdc(0), flat_pulse=SimPulse(), chip_pulse=SimPulse())
    return KickerDriver(hal, RobotConfig(**overrides)), hal


def set_cap(hal, volts):
    hal.cap_adc.counts = round(volts / V_PER_COUNT)


def charged(**overrides):
    kicker, hal = make_kicker(**overrides)
    kicker.arm()
    set_cap(hal, 200.0)
    kicker.tick()
    return kicker, hal


def test_does_not_charge_until_armed():
    kicker, hal = make_kicker()
    kicker.tick()
    assert hal.charge_pin.level == 0
    kicker.arm()
    kicker.tick()
    assert hal.charge_pin.level == 1


def test_charger_has_hysteresis_around_the_target():
    kicker, hal = make_kicker(cap_target_v=200.0, cap_recharge_v=195.0)
    kicker.arm()
    set_cap(hal, 150.0)
    kicker.tick()
    assert hal.charge_pin.level == 1
    set_cap(hal, 201.0)
    kicker.tick()
    assert hal.charge_pin.level == 0
    set_cap(hal, 197.0)
    kicker.tick()
    assert hal.charge_pin.level == 0
    set_cap(hal, 194.0)
    kicker.tick()
    assert hal.charge_pin.level == 1


def test_refuses_to_fire_when_not_armed():
    kicker, hal = make_kicker()
    set_cap(hal, 200.0)
    kicker.tick()
    assert kicker.kick(3.0) == 0
    assert kicker.refused_not_armed == 1 and hal.flat_pulse.fired_us == []


def test_refuses_to_fire_when_not_charged():
    kicker, hal = make_kicker(cap_ready_v=180.0)
    kicker.arm()
    set_cap(hal, 120.0)
    kicker.tick()
    assert kicker.kick(3.0) == 0
    assert kicker.refused_not_charged == 1 and hal.flat_pulse.fired_us == []


def test_flat_and_chip_fire_their_own_output():
    kicker, hal = charged(kick_holdoff_us=0)
    assert kicker.kick(3.0) > 0
    assert kicker.kick(2.0, chip=True) > 0
    assert len(hal.flat_pulse.fired_us) == 1 and len(hal.chip_pulse.fired_us) == 1


def test_pulse_width_grows_with_requested_speed_and_lower_voltage():
    kicker, hal = charged()
    widths = [kicker.pulse_width_us(s, False) for s in (1.0, 2.0, 4.0, 6.0)]
    assert widths == sorted(widths) and widths[0] < widths[-1]
    full = kicker.pulse_width_us(3.0, False)
    set_cap(hal, 185.0)
    kicker.tick()
    assert kicker.pulse_width_us(3.0, False) > full


def test_pulse_width_is_clamped():
    kicker, _ = charged(kick_max_us=6000, kick_min_us=100)
    assert kicker.pulse_width_us(50.0, False) == 6000
    assert kicker.pulse_width_us(0.001, False) == 100


def test_holdoff_blocks_a_second_kick():
    kicker, _ = charged(kick_holdoff_us=100000)
    assert kicker.kick(3.0) > 0
    assert kicker.kick(3.0) == 0 and kicker.refused_holdoff == 1
    for _ in range(100):
        kicker.tick()
    assert kicker.kick(3.0) > 0


def test_disarm_stops_charging_and_discharges_to_safe():
    kicker, hal = charged(cap_safe_v=30.0, discharge_period_us=10000)
    set_cap(hal, 150.0)
    kicker.tick()
    assert kicker.charging
    kicker.disarm()
    assert kicker.state == STATE_DISCHARGING and hal.charge_pin.level == 0
    for _ in range(30):
        kicker.tick()
    assert len(hal.flat_pulse.fired_us) == 3  # one bleed pulse every 10 ms
    set_cap(hal, 25.0)
    kicker.tick()
    assert kicker.state == STATE_IDLE
    fired = len(hal.flat_pulse.fired_us)
    for _ in range(30):
        kicker.tick()
    assert len(hal.flat_pulse.fired_us) == fired


def test_a_charger_that_never_reaches_the_target_is_a_fault():
    kicker, hal = make_kicker(charge_timeout_us=50000)
    kicker.arm()
    set_cap(hal, 100.0)
    for _ in range(49):
        kicker.tick()
    assert not kicker.fault
    for _ in range(5):
        kicker.tick()
    assert kicker.fault
    set_cap(hal, 201.0)
    kicker.tick()
    assert not kicker.fault


def test_can_fire_only_when_armed_charged_and_out_of_holdoff():
    kicker, hal = make_kicker(kick_holdoff_us=10000)
    set_cap(hal, 200.0)
    kicker.tick()
    assert not kicker.can_fire()
    kicker.arm()
    assert kicker.can_fire()
    kicker.kick(2.0)
    assert not kicker.can_fire()
    for _ in range(10):
        kicker.tick()
    assert kicker.can_fire()
