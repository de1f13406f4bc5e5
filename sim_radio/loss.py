"""Packet loss models for one radio link, and the spec strings the CLIs pass through.

A packet model (`LossModel`) answers, once per packet crossing its link, whether that packet is
lost, drawing from the random generator it is given (the simulator seeds one per link). Models
hold their own state (the Gilbert-Elliott chain's state); `fresh()` gives an independent copy in
its initial state, so one parsed spec can serve many links.

A time model (`ChannelLossModel`, "ge-t") is different: its good/bad state belongs to a radio
channel and moves in simulated time, whoever transmits. It makes one `ChannelState` per channel
(the simulator keeps them: every link on that channel sees the same bad periods), which answers
for a packet ending at `t_us` whether it is lost. A scheme that retries faster therefore meets
the same burst more often instead of getting through it.

Loss here is the channel's random loss only: collisions, interferers, CRC failures and fault
injection are decided elsewhere.

Specs: "none", "bern:P", "ge:MEAN" (the default burst shape below, scaled to that mean loss),
"ge:P_GB,P_BG,LOSS_GOOD,LOSS_BAD", "ge-t:MEAN,BAD_MS" and "ge-t:MEAN,BAD_MS,LOSS_GOOD,LOSS_BAD".
"""

from __future__ import annotations

import random

# "ge:MEAN": the classic Gilbert channel (no loss in the good state, all lost in the bad one)
# with a mean burst of 1 / GE_DEFAULT_P_BG = 4 packets; p_gb is then chosen for the mean.
GE_DEFAULT_P_BG = 0.25
GE_DEFAULT_LOSS_GOOD = 0.0
GE_DEFAULT_LOSS_BAD = 1.0
SPEC_FORMS = "none, bern:P, ge:MEAN, ge:P_GB,P_BG,LOSS_GOOD,LOSS_BAD, ge-t:MEAN,BAD_MS or ge-t:MEAN,BAD_MS,LOSS_GOOD,LOSS_BAD"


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


class ChannelLossModel:
    """Base of the time models: `channel(rng)` is one channel's state, drawing its sojourns
    from `rng`; `mean_loss` is the long-run loss fraction of packets at random times."""

    spec: str = ""
    mean_loss: float = 0.0

    def channel(self, rng: random.Random) -> ChannelState:
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.spec}>"


class ChannelState:
    """One channel's state under a time model: `lost_at(t_us, rng)` for a packet ending then."""

    def lost_at(self, t_us: float, rng: random.Random) -> bool:
        raise NotImplementedError


class GilbertElliottInTime(ChannelLossModel):
    """Two-state channel in continuous time: the good and bad periods are exponential with means
    `good_us` and `bad_us` (a Markov chain in time, so the state at any instant is stationary),
    and a packet is lost with the loss probability of the state at the instant it ends.

    `mean_loss` and `bad_ms` fix the shape: the bad fraction of time is
    (mean_loss - loss_good) / (loss_bad - loss_good) and good_us = bad_us (1 - f) / f."""

    def __init__(
        self, mean_loss: float, bad_ms: float, loss_good: float = GE_DEFAULT_LOSS_GOOD,
        loss_bad: float = GE_DEFAULT_LOSS_BAD,
    ) -> None:
        self.loss_good = _probability("ge-t", "loss_good", loss_good)
        self.loss_bad = _probability("ge-t", "loss_bad", loss_bad)
        self.mean_loss = _probability("ge-t", "mean loss", mean_loss)
        bad_ms = float(bad_ms)
        if not 0.0 < bad_ms < float("inf"):
            raise ValueError(f"ge-t: the mean bad period must be a positive number of ms, got {bad_ms:g}")
        if not self.loss_good < self.loss_bad:
            raise ValueError(
                f"ge-t: loss_good ({self.loss_good:g}) must be below loss_bad ({self.loss_bad:g})"
            )
        if not self.loss_good <= self.mean_loss < self.loss_bad:
            raise ValueError(
                f"ge-t: mean loss {self.mean_loss:g} must be in [loss_good, loss_bad) = "
                f"[{self.loss_good:g}, {self.loss_bad:g})"
            )
        self.bad_ms = bad_ms
        self.bad_us = bad_ms * 1000.0
        self.bad_fraction = (self.mean_loss - self.loss_good) / (self.loss_bad - self.loss_good)
        f = self.bad_fraction
        self.good_us = self.bad_us * (1.0 - f) / f if f > 0.0 else float("inf")
        shape = ""
        if (self.loss_good, self.loss_bad) != (GE_DEFAULT_LOSS_GOOD, GE_DEFAULT_LOSS_BAD):
            shape = f",{self.loss_good:g},{self.loss_bad:g}"
        self.spec = f"ge-t:{self.mean_loss:g},{self.bad_ms:g}{shape}"

    def channel(self, rng: random.Random) -> GilbertElliottChannel:
        return GilbertElliottChannel(self, rng)


class GilbertElliottChannel(ChannelState):
    """The state of one channel: drawn from the stationary distribution at the first question,
    then moved on lazily to each later instant asked about (the questions come in time order, as
    the simulator's events do; an earlier instant gets the current state)."""

    __slots__ = ("_model", "_rng", "_bad", "_until_us", "_partial")

    def __init__(self, model: GilbertElliottInTime, rng: random.Random) -> None:
        self._model = model
        self._rng = rng
        self._bad: bool | None = None
        self._until_us = 0.0
        self._partial = model.loss_good > 0.0 or model.loss_bad < 1.0

    def bad_at(self, t_us: float) -> bool:
        """Whether the channel is in its bad state at `t_us`."""
        bad = self._bad
        if bad is None:
            bad = self._rng.random() < self._model.bad_fraction
            self._until_us = t_us + self._sojourn_us(bad)
        while t_us >= self._until_us:
            bad = not bad
            self._until_us += self._sojourn_us(bad)
        self._bad = bad
        return bad

    def _sojourn_us(self, bad: bool) -> float:
        mean_us = self._model.bad_us if bad else self._model.good_us
        return mean_us if mean_us == float("inf") else self._rng.expovariate(1.0 / mean_us)

    def lost_at(self, t_us: float, rng: random.Random) -> bool:
        """A packet ending at `t_us` is lost (the packet's own draw, when the state's loss is
        neither 0 nor 1, comes from `rng`, so the state's sojourns do not depend on traffic)."""
        bad = self.bad_at(t_us)
        model = self._model
        if not self._partial:
            return bad
        return rng.random() < (model.loss_bad if bad else model.loss_good)


def _probability(kind: str, name: str, value: float) -> float:
    value = float(value)
    if not 0.0 <= value <= 1.0:
        raise ValueError(f"{kind}: {name} must be a probability in [0, 1], got {value:g}")
    return value


def parse_loss_spec(
    spec: str | LossModel | ChannelLossModel | None,
) -> LossModel | ChannelLossModel:
    """A loss model from its spec string (a model passes through; None means "none")."""
    if spec is None:
        return NoLoss()
    if isinstance(spec, LossModel | ChannelLossModel):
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
    if kind == "ge-t" and numbers and len(numbers) in (2, 4):
        return GilbertElliottInTime(*numbers)
    raise ValueError(f"bad loss spec {spec!r}: expected {SPEC_FORMS}")
