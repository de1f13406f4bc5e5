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
