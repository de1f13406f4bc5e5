"""Loss models: spec parsing and measured mean loss within 3 sigma of the configured value."""

import math
import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim_radio.loss import Bernoulli, GilbertElliott, NoLoss, parse_loss_spec

PACKETS = 40_000


def measured_loss(model, seed=1, packets=PACKETS):
    rng = random.Random(seed)
    return sum(model.lost(rng) for _ in range(packets)) / packets


def gilbert_elliott_sigma(model, packets):
    """Standard deviation of the mean of `packets` correlated loss indicators.

    The per-packet state chain has lag-k correlation rho**k with rho = 1 - p_gb - p_bg; the loss
    indicator's lag-k covariance is (loss_bad - loss_good)**2 pi_g pi_b rho**k."""
    m = model.mean_loss
    rho = 1.0 - model.p_gb - model.p_bg
    pi_b = model.bad_fraction
    spread = (model.loss_bad - model.loss_good) ** 2 * (1 - pi_b) * pi_b
    variance_per_packet = m * (1 - m) + 2 * spread * rho / (1 - rho)
    return math.sqrt(variance_per_packet / packets)


def test_none_never_loses():
    assert measured_loss(parse_loss_spec("none"), packets=1000) == 0.0


@pytest.mark.parametrize("p", [0.01, 0.05, 0.3])
def test_bernoulli_loss_within_3_sigma(p):
    model = parse_loss_spec(f"bern:{p}")
    sigma = math.sqrt(p * (1 - p) / PACKETS)
    assert abs(measured_loss(model) - p) < 3 * sigma


@pytest.mark.parametrize("mean", [0.02, 0.05, 0.2])
def test_gilbert_elliott_default_shape_hits_its_mean_within_3_sigma(mean):
    model = parse_loss_spec(f"ge:{mean}")
    assert model.mean_loss == pytest.approx(mean)
    assert abs(measured_loss(model) - mean) < 3 * gilbert_elliott_sigma(model, PACKETS)


def test_gilbert_elliott_full_spec_within_3_sigma():
    model = parse_loss_spec("ge:0.02,0.2,0.01,0.6")
    expected = (0.2 / 0.22) * 0.01 + (0.02 / 0.22) * 0.6
    assert model.mean_loss == pytest.approx(expected)
    assert abs(measured_loss(model) - expected) < 3 * gilbert_elliott_sigma(model, PACKETS)


def test_gilbert_elliott_losses_come_in_bursts():
    model = parse_loss_spec("ge:0.05")
    rng = random.Random(3)
    outcomes = [model.lost(rng) for _ in range(PACKETS)]
    after_loss = [b for a, b in zip(outcomes, outcomes[1:], strict=False) if a]
    # default shape: the bad state lasts 4 packets on average, so a loss is followed by a loss
    # with probability 1 - p_bg = 0.75, far above the 0.05 mean
    assert sum(after_loss) / len(after_loss) > 0.6


def test_fresh_copies_do_not_share_channel_state():
    model = parse_loss_spec("ge:0.05")
    copy = model.fresh()
    assert copy is not model and copy.spec == model.spec


@pytest.mark.parametrize(
    "spec",
    ["", "bern", "bern:", "bern:x", "bern:1.5", "bern:0.1,0.2", "ge:0.1,0.2", "ge:1",
     "ge:-0.1", "gauss:0.1", "ge:0,0,0,1", 3],
)
def test_bad_specs_raise_one_line_value_errors(spec):
    with pytest.raises(ValueError) as info:
        parse_loss_spec(spec)
    assert "\n" not in str(info.value)


def test_spec_parsing_gives_the_right_types():
    assert isinstance(parse_loss_spec("none"), NoLoss)
    assert isinstance(parse_loss_spec(" BERN:0.1 "), Bernoulli)
    assert isinstance(parse_loss_spec("ge:0.1"), GilbertElliott)
    model = Bernoulli(0.2)
    assert parse_loss_spec(model) is model


@settings(max_examples=50)
@given(
    p_gb=st.floats(0.001, 1.0),
    p_bg=st.floats(0.001, 1.0),
    loss_good=st.floats(0.0, 1.0),
    loss_bad=st.floats(0.0, 1.0),
)
def test_gilbert_elliott_spec_round_trips(p_gb, p_bg, loss_good, loss_bad):
    model = GilbertElliott(p_gb, p_bg, loss_good, loss_bad)
    again = parse_loss_spec(model.spec)
    assert again.mean_loss == pytest.approx(model.mean_loss, rel=1e-4, abs=1e-6)
    assert 0.0 <= again.mean_loss <= 1.0


@settings(max_examples=50)
@given(mean=st.floats(0.0, 0.79))
def test_ge_mean_spec_keeps_its_mean(mean):
    assert parse_loss_spec(f"ge:{mean!r}").mean_loss == pytest.approx(mean, abs=1e-12)


# ----- the time model (ge-t): the state is the channel's and moves in simulated time -----

SIM_S = 100.0


def sampled_states(state, step_us, seconds):
    """The channel's bad flag every `step_us` for `seconds` of simulated time."""
    return [state.bad_at(i * step_us) for i in range(int(seconds * 1e6 / step_us))]


def time_fraction_sigma(model, seconds):
    """Standard deviation of the bad fraction of time over `seconds`: the two-state chain in time
    has indicator covariance f (1 - f) exp(-(1/good + 1/bad) t)."""
    f = model.bad_fraction
    rate_per_us = 1.0 / model.good_us + 1.0 / model.bad_us
    return math.sqrt(2.0 * f * (1.0 - f) / (rate_per_us * seconds * 1e6))


@pytest.mark.parametrize("spec", ["ge-t:0.1,2", "ge-t:0.05,0.5"])
def test_time_model_mean_loss_within_3_sigma(spec):
    model = parse_loss_spec(spec)
    state = model.channel(random.Random(4))
    rng = random.Random(5)
    samples = [state.lost_at(i * 100, rng) for i in range(int(SIM_S * 1e4))]
    assert abs(sum(samples) / len(samples) - model.mean_loss) < 3 * time_fraction_sigma(model, SIM_S)


def test_time_model_bad_periods_have_their_mean_length():
    model = parse_loss_spec("ge-t:0.1,2")
    step_us = 50
    states = sampled_states(model.channel(random.Random(7)), step_us, 30.0)
    runs, run = [], 0
    for bad in states:
        if bad:
            run += 1
        elif run:
            runs.append(run * step_us)
            run = 0
    mean_us = sum(runs) / len(runs)
    # about 1500 bad periods: the mean of exponentials has sigma 2000 / sqrt(1500) = 52 us
    assert len(runs) > 1000
    assert abs(mean_us - 2000) < 4 * 2000 / math.sqrt(len(runs)) + step_us


def test_time_model_four_parameter_form_keeps_its_mean():
    model = parse_loss_spec("ge-t:0.1,2,0.02,0.6")
    assert model.bad_fraction == pytest.approx((0.1 - 0.02) / (0.6 - 0.02))
    state = model.channel(random.Random(1))
    rng = random.Random(2)
    samples = [state.lost_at(i * 100, rng) for i in range(int(SIM_S * 1e4))]
    # the chain's spread plus the packets' own draws
    sigma = math.hypot(0.58 * time_fraction_sigma(model, SIM_S), math.sqrt(0.1 * 0.9 / len(samples)))
    assert abs(sum(samples) / len(samples) - 0.1) < 3 * sigma


def recovery_us(lost_at, spacing_us, bursts=400):
    """Mean time from a lost packet to the first retry that gets through, retrying every
    `spacing_us`; a new burst is looked for 50 ms after each recovery."""
    total, t, found = 0, 0, 0
    while found < bursts:
        if lost_at(t):
            start = t
            while lost_at(t):
                t += spacing_us
            total += t - start
            found += 1
            t += 50_000
        else:
            t += 1000
    return total / bursts


def test_retrying_faster_does_not_get_through_a_time_burst():
    model = parse_loss_spec("ge-t:0.1,2")
    rng = random.Random(0)
    slow = model.channel(random.Random(3))
    fast = model.channel(random.Random(3))
    slow_us = recovery_us(lambda t: slow.lost_at(t, rng), 500)
    fast_us = recovery_us(lambda t: fast.lost_at(t, rng), 50)
    # memoryless bad periods of 2 ms mean: whatever the spacing, the wait is the rest of the burst
    assert 1700 < fast_us < 2300
    assert fast_us > slow_us - 500


def test_retrying_faster_gets_through_a_per_packet_burst():
    # the contrast: in the per-packet chain a burst is 4 packets, however fast they come
    model = parse_loss_spec("ge:0.1")
    rng = random.Random(0)
    assert recovery_us(lambda t: model.lost(rng), 50) < 300


def test_time_model_spec_round_trips():
    for spec in ["ge-t:0.1,2", "ge-t:0.05,0.5,0.01,0.9", "GE-T:0,3"]:
        model = parse_loss_spec(spec)
        again = parse_loss_spec(model.spec)
        assert (again.mean_loss, again.bad_ms, again.loss_good, again.loss_bad) == (
            model.mean_loss, model.bad_ms, model.loss_good, model.loss_bad)


def test_time_model_with_no_mean_loss_is_never_bad():
    state = parse_loss_spec("ge-t:0,2").channel(random.Random(1))
    assert not any(sampled_states(state, 1000, 10.0))


@pytest.mark.parametrize(
    "spec",
    ["ge-t:0.1", "ge-t:0.1,0", "ge-t:0.1,-2", "ge-t:1,2", "ge-t:0.1,2,0.5", "ge-t:0.1,2,0.2,0.6",
     "ge-t:0.1,2,0.6,0.2", "ge-t:0.1,inf", "ge-t:x,2"],
)
def test_bad_time_specs_raise_one_line_value_errors(spec):
    with pytest.raises(ValueError) as info:
        parse_loss_spec(spec)
    assert "\n" not in str(info.value)
