# portable: the simulated peripherals keep bounded logs (they run in the image heap runs)
from sim.hal import PULSES_KEPT, SimPulse


def test_a_pulse_output_counts_every_pulse_and_keeps_only_the_last_widths():
    pulse = SimPulse()
    for width_us in range(1, 2 * PULSES_KEPT + 1):
        pulse.fire(width_us)
    assert pulse.fires == 2 * PULSES_KEPT
    assert pulse.fired_us == list(range(PULSES_KEPT + 1, 2 * PULSES_KEPT + 1))
