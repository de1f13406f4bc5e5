"""Packet loss models for one radio link, and the spec strings the CLIs pass through.

A model answers, once per packet crossing its link, whether that packet is lost, drawing from
the random generator it is given (the simulator seeds one per link). Models hold their own
state (the Gilbert-Elliott channel state); `fresh()` gives an independent copy in its initial
state, so one parsed spec can serve many links. Loss here is the channel's random loss only:
collisions, CRC failures and fault injection are decided elsewhere.

Specs: "none", "bern:P", "ge:MEAN" (the default burst shape below, scaled to that mean loss),
"ge:P_GB,P_BG,LOSS_GOOD,LOSS_BAD".
"""

from __future__ import annotations

import random

# "ge:MEAN": the classic Gilbert channel (no loss in the good state, all lost in the bad one)
# with a mean burst of 1 / GE_DEFAULT_P_BG = 4 packets; p_gb is then chosen for the mean.
GE_DEFAULT_P_BG = 0.25
GE_DEFAULT_LOSS_GOOD = 0.0
GE_DEFAULT_LOSS_BAD = 1.0


class LossModel:
    """Base: `lost(rng)` once per packet; `mean_loss` is the long-run loss fraction."""

    spec: str = ""
    mean_loss: float = 0.0

    def lost(self, rng: random.Random) -> bool:
        raise NotImplementedError

    def fresh(self) -> LossModel:
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.spec}>"


class NoLoss(LossModel):
    spec = "none"

    def lost(self, rng: random.Random) -> bool:
        return False

    def fresh(self) -> NoLoss:
        return self


class Bernoulli(LossModel):
    """Each packet lost independently with probability p."""

    def __init__(self, p: float) -> None:
        self.p = _probability("bern", "p", p)
        self.mean_loss = self.p
        self.spec = f"bern:{self.p:g}"

    def lost(self, rng: random.Random) -> bool:
        return rng.random() < self.p

    def fresh(self) -> Bernoulli:
        return self


class GilbertElliott(LossModel):
    """Two-state Markov channel: per packet the state moves (good->bad with p_gb, bad->good with
    p_bg), then the packet is lost with the new state's loss probability. The first packet's
    state is drawn from the stationary distribution, so the mean loss holds from the start."""

    def __init__(self, p_gb: float, p_bg: float, loss_good: float, loss_bad: float) -> None:
        self.p_gb = _probability("ge", "p_gb", p_gb)
        self.p_bg = _probability("ge", "p_bg", p_bg)
        self.loss_good = _probability("ge", "loss_good", loss_good)
        self.loss_bad = _probability("ge", "loss_bad", loss_bad)
        if self.p_gb + self.p_bg == 0.0:
            raise ValueError("ge: p_gb and p_bg cannot both be 0 (the channel would never mix)")
        self.bad_fraction = self.p_gb / (self.p_gb + self.p_bg)
        self.mean_loss = (
            (1.0 - self.bad_fraction) * self.loss_good + self.bad_fraction * self.loss_bad
        )
        self.spec = f"ge:{self.p_gb:g},{self.p_bg:g},{self.loss_good:g},{self.loss_bad:g}"
        self._bad: bool | None = None

    @classmethod
    def with_mean(cls, mean_loss: float) -> GilbertElliott:
        """The default burst shape scaled so that the stationary mean loss is `mean_loss`."""
        mean_loss = _probability("ge", "mean loss", mean_loss)
        span = GE_DEFAULT_LOSS_BAD - GE_DEFAULT_LOSS_GOOD
        bad_fraction = (mean_loss - GE_DEFAULT_LOSS_GOOD) / span
        if not 0.0 <= bad_fraction < 1.0:
            raise ValueError(f"ge: mean loss must be in [0, 1), got {mean_loss:g}")
        p_gb = GE_DEFAULT_P_BG * bad_fraction / (1.0 - bad_fraction)
        if p_gb > 1.0:
            raise ValueError(f"ge: mean loss {mean_loss:g} too high for the default burst shape")
        return cls(p_gb, GE_DEFAULT_P_BG, GE_DEFAULT_LOSS_GOOD, GE_DEFAULT_LOSS_BAD)

    def lost(self, rng: random.Random) -> bool:
        bad = self._bad
        if bad is None:
            bad = rng.random() < self.bad_fraction
        elif bad:
            bad = rng.random() >= self.p_bg
        else:
            bad = rng.random() < self.p_gb
        self._bad = bad
        return rng.random() < (self.loss_bad if bad else self.loss_good)

    def fresh(self) -> GilbertElliott:
        return GilbertElliott(self.p_gb, self.p_bg, self.loss_good, self.loss_bad)


def _probability(kind: str, name: str, value: float) -> float:
    value = float(value)
    if not 0.0 <= value <= 1.0:
        raise ValueError(f"{kind}: {name} must be a probability in [0, 1], got {value:g}")
    return value


def parse_loss_spec(spec: str | LossModel | None) -> LossModel:
    """A loss model from its spec string (a LossModel passes through; None means "none")."""
    if spec is None:
        return NoLoss()
    if isinstance(spec, LossModel):
        return spec
    if not isinstance(spec, str):
        raise ValueError(f"loss spec must be a string, got {type(spec).__name__}")
    text = spec.strip().lower()
    if text == "none":
        return NoLoss()
    kind, colon, rest = text.partition(":")
    try:
        numbers = [float(part) for part in rest.split(",")] if colon and rest else []
    except ValueError:
        numbers = None
    if kind == "bern" and numbers and len(numbers) == 1:
        return Bernoulli(numbers[0])
    if kind == "ge" and numbers and len(numbers) == 1:
        return GilbertElliott.with_mean(numbers[0])
    if kind == "ge" and numbers and len(numbers) == 4:
        return GilbertElliott(*numbers)
    raise ValueError(
        f"bad loss spec {spec!r}: expected none, bern:P, ge:MEAN or ge:P_GB,P_BG,LOSS_GOOD,LOSS_BAD"
    )
