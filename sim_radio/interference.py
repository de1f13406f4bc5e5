"""Interferers: transmitters on the 2.4 GHz band that are not nRF24 nodes of ours, as data.

An interferer is a description (what it is, which frequencies it covers, when it is switched on
and off) that makes a train of transmissions in simulated time: an 802.11 station on a Wi-Fi
channel, another team's base station on an nRF24 channel, a wide-band burst source (a microwave
oven, a video sender). The simulator (sim_radio.engine.Simulator.add_interferer) draws each
interferer's train from its own seeded generator, lazily as packets ask about it, so an
interferer costs nothing between our packets and nothing at all on channels it does not cover.

What they do to our air: a packet (or ACK) of ours on a covered channel that overlaps one of the
interferer's transmissions in time is lost at every receiver (drop cause "interference"), and a
chip listening on a covered channel reads RPD = 1 (carrier above -64 dBm) when a transmission
overlapped its listening since RX settled. Like the engine's nodes, every interferer is heard
everywhere (no geometry, no power levels), and it is deaf: it neither senses our carrier nor
backs off from it, so our packets do not destroy its frames.

Frequencies: nRF24 channel n is 2400 + n MHz (Nordic nRF24L01+ Product Specification v1.0,
RF_CH); 802.11 channel c (1..13) is centred at 2407 + 5 c MHz, channel 14 at 2484 MHz (IEEE
802.11-2020, 2.4 GHz band). A source covers the nRF24 channels whose centre lies within its band
(a Wi-Fi signal is taken as 22 MHz wide, so channel 6 at 2437 MHz covers nRF24 channels 26-48).

Specs (`parse_interferers`), for the CLIs: one or more `KIND:KEY=VALUE,...` joined by ";".

    wifi:ch=C | mhz=F [,duty=D] [,frame=US | frame=LO-HI] [,width=MHZ] [,on=S] [,off=S]
    base:ch=N [,period=US] [,len=BYTES] [,reply=BYTES] [,rate=BPS] [,on=S] [,off=S]
    burst:lo=MHZ,hi=MHZ [,len=MS] [,every=MS] [,on=S] [,off=S]

Not here: adjacent-channel leakage outside a source's band, power levels and the capture effect,
802.11's carrier sense against our packets, Bluetooth's frequency hopping.
"""

from __future__ import annotations

import random
from collections.abc import Iterator

from basestation.profiles import CHANNEL_BASE_MHZ
from protocol.radio import (
    CHANNEL_MAX,
    DATA_RATES_BPS,
    MAX_PAYLOAD_BYTES,
    air_time_us,
)

WIFI_CHANNEL_1_MHZ = 2412  # 802.11 channel c (1..13) is centred at 2412 + 5 (c - 1) MHz
WIFI_CHANNEL_14_MHZ = 2484
WIFI_WIDTH_MHZ = 22.0  # the 802.11 (DSSS) transmit mask's main lobe
WIFI_DUTY = 0.5
WIFI_FRAME_US = (100, 1500)  # uniform: from a short frame at 54 Mb/s to a long one at a low rate
BASE_PERIOD_US = 600  # about one one-by-one exchange of nrf24-2mbps
BASE_LEN_BYTES = 12  # a command frame (protocol.portable.COMMAND_LEN)
BASE_RATE_BPS = 2_000_000
BASE_ADDRESS_BYTES = 5
BASE_CRC_BYTES = 2
BASE_TURNAROUND_US = 150  # RX/TX settling (130 us) and the robot's handling, command end to reply
BURST_LEN_MS = 1.0
BURST_EVERY_MS = 20.0
PRUNE_AFTER = 64  # transmissions a schedule keeps (queries come in time order)

KINDS = ("wifi", "base", "burst")
GRAMMAR = (
    "wifi:ch=C|mhz=F[,duty=D][,frame=US|LO-HI][,width=MHZ][,on=S][,off=S]; "
    "base:ch=N[,period=US][,len=BYTES][,reply=BYTES][,rate=BPS][,on=S][,off=S]; "
    "burst:lo=MHZ,hi=MHZ[,len=MS][,every=MS][,on=S][,off=S]; several joined by ';'"
)


def nrf24_mhz(channel: int) -> int:
    """The centre frequency of nRF24 channel `channel` (0..125)."""
    return CHANNEL_BASE_MHZ + channel


def wifi_centre_mhz(channel: int) -> int:
    """The centre frequency of 802.11 channel `channel` (1..14) in the 2.4 GHz band."""
    if type(channel) is not int or not 1 <= channel <= 14:
        raise ValueError(f"wifi: channel must be 1..14, got {channel!r}")
    return WIFI_CHANNEL_14_MHZ if channel == 14 else WIFI_CHANNEL_1_MHZ + 5 * (channel - 1)


class Interferer:
    """Base: covers the nRF24 channels whose centre lies in [lo_mhz, hi_mhz], switched on at
    `on_s` and off at `off_s` (None: never) of simulated time; `train(rng, from_us)` yields its
    transmissions (start_us, end_us), in order and not overlapping, from `from_us` on."""

    kind = ""

    def __init__(self, lo_mhz: float, hi_mhz: float, on_s: float, off_s: float | None) -> None:
        if not lo_mhz <= hi_mhz:
            raise ValueError(f"{self.kind}: band {lo_mhz:g}-{hi_mhz:g} MHz is empty")
        on_s = float(on_s)
        if not 0.0 <= on_s < float("inf"):
            raise ValueError(f"{self.kind}: on must be a time >= 0 s, got {on_s:g}")
        if off_s is not None:
            off_s = float(off_s)
            if not on_s < off_s:
                raise ValueError(f"{self.kind}: off ({off_s:g} s) must come after on ({on_s:g} s)")
        self.lo_mhz = lo_mhz
        self.hi_mhz = hi_mhz
        self.on_s = on_s
        self.off_s = off_s
        self.on_us = round(on_s * 1e6)
        self.off_us = None if off_s is None else round(off_s * 1e6)
        self.channels = [
            n for n in range(CHANNEL_MAX + 1) if lo_mhz <= nrf24_mhz(n) <= hi_mhz
        ]

    def covers(self, channel: int) -> bool:
        return channel in self.channels

    def train(self, rng: random.Random, from_us: int) -> Iterator[tuple[int, int]]:
        raise NotImplementedError

    def _times(self) -> str:
        off = "" if self.off_s is None else f",off={self.off_s:g}"
        return f",on={self.on_s:g}{off}" if self.on_s or off else ""

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.spec}>"

    @property
    def spec(self) -> str:
        raise NotImplementedError


class WifiTransmitter(Interferer):
    """An 802.11 station: frames of a length drawn uniformly from `frame_us` (lo, hi), separated
    by exponential gaps chosen so that the long-run fraction of time on air is `duty` (with
    duty 1 the frames follow each other without a gap)."""

    kind = "wifi"

    def __init__(
        self, centre_mhz: float, duty: float = WIFI_DUTY, frame_us: tuple[int, int] = WIFI_FRAME_US,
        width_mhz: float = WIFI_WIDTH_MHZ, on_s: float = 0.0, off_s: float | None = None,
        wifi_channel: int | None = None,
    ) -> None:
        duty = float(duty)
        if not 0.0 < duty <= 1.0:
            raise ValueError(f"wifi: duty must be in (0, 1], got {duty:g}")
        lo, hi = frame_us
        if type(lo) is not int or type(hi) is not int or not 1 <= lo <= hi:
            raise ValueError(f"wifi: frame lengths must be whole microseconds 1 <= LO <= HI, got {lo}-{hi}")
        width_mhz = float(width_mhz)
        if not 0.0 < width_mhz <= 100.0:
            raise ValueError(f"wifi: width must be in (0, 100] MHz, got {width_mhz:g}")
        self.centre_mhz = float(centre_mhz)
        self.wifi_channel = wifi_channel
        self.duty = duty
        self.frame_us = (lo, hi)
        self.width_mhz = width_mhz
        self._mean_gap_us = (lo + hi) / 2.0 * (1.0 - duty) / duty
        super().__init__(centre_mhz - width_mhz / 2, centre_mhz + width_mhz / 2, on_s, off_s)

    @property
    def spec(self) -> str:
        where = f"ch={self.wifi_channel}" if self.wifi_channel is not None else f"mhz={self.centre_mhz:g}"
        lo, hi = self.frame_us
        frame = f"{lo}" if lo == hi else f"{lo}-{hi}"
        width = "" if self.width_mhz == WIFI_WIDTH_MHZ else f",width={self.width_mhz:g}"
        return f"wifi:{where},duty={self.duty:g},frame={frame}{width}{self._times()}"

    def train(self, rng: random.Random, from_us: int) -> Iterator[tuple[int, int]]:
        lo, hi = self.frame_us
        mean_gap = self._mean_gap_us
        t = float(from_us)
        while True:
            if mean_gap > 0.0:
                t += rng.expovariate(1.0 / mean_gap)
            start = round(t)
            end = start + rng.randint(lo, hi)
            yield start, end
            t = float(end)


class OtherBase(Interferer):
    """Another team's base station as a transmitter pattern with nRF24 timing (not nodes of the
    engine: sim/two_teams.py runs a whole second team on real nodes when its behaviour matters):
    every `period_us` a `len_bytes` packet at `rate_bps`, then, `BASE_TURNAROUND_US` after its
    end, its robot's `reply_bytes` reply (0: none); the phase is drawn once, uniformly."""

    kind = "base"

    def __init__(
        self, channel: int, period_us: int = BASE_PERIOD_US, len_bytes: int = BASE_LEN_BYTES,
        reply_bytes: int = BASE_LEN_BYTES, rate_bps: int = BASE_RATE_BPS, on_s: float = 0.0,
        off_s: float | None = None,
    ) -> None:
        if type(channel) is not int or not 0 <= channel <= CHANNEL_MAX:
            raise ValueError(f"base: channel must be 0..{CHANNEL_MAX}, got {channel!r}")
        for name, value, low in (("len", len_bytes, 1), ("reply", reply_bytes, 0)):
            if type(value) is not int or not low <= value <= MAX_PAYLOAD_BYTES:
                raise ValueError(f"base: {name} must be {low}..{MAX_PAYLOAD_BYTES} bytes, got {value!r}")
        if rate_bps not in DATA_RATES_BPS:
            raise ValueError(f"base: rate must be one of {', '.join(map(str, DATA_RATES_BPS))}, got {rate_bps!r}")
        self.channel = channel
        self.len_bytes = len_bytes
        self.reply_bytes = reply_bytes
        self.rate_bps = rate_bps
        self.packet_us = air_time_us(BASE_ADDRESS_BYTES, len_bytes, BASE_CRC_BYTES, rate_bps)
        self.reply_us = (
            air_time_us(BASE_ADDRESS_BYTES, reply_bytes, BASE_CRC_BYTES, rate_bps) if reply_bytes else 0
        )
        busy_us = self.packet_us + (BASE_TURNAROUND_US + self.reply_us if reply_bytes else 0)
        if type(period_us) is not int or period_us <= busy_us:
            raise ValueError(f"base: period must be whole microseconds above its {busy_us} us on air, got {period_us!r}")
        self.period_us = period_us
        mhz = nrf24_mhz(channel)
        super().__init__(mhz, mhz, on_s, off_s)

    @property
    def spec(self) -> str:
        rate = "" if self.rate_bps == BASE_RATE_BPS else f",rate={self.rate_bps}"
        return (f"base:ch={self.channel},period={self.period_us},len={self.len_bytes},"
                f"reply={self.reply_bytes}{rate}{self._times()}")

    def train(self, rng: random.Random, from_us: int) -> Iterator[tuple[int, int]]:
        start = from_us + rng.randrange(self.period_us)
        while True:
            end = start + self.packet_us
            yield start, end
            if self.reply_bytes:
                reply = end + BASE_TURNAROUND_US
                yield reply, reply + self.reply_us
            start += self.period_us


class BurstSource(Interferer):
    """A wide-band source over [lo_mhz, hi_mhz]: bursts of `len_ms`, starting on average every
    `every_ms` (the gap after each burst is exponential with mean every_ms - len_ms)."""

    kind = "burst"

    def __init__(
        self, lo_mhz: float, hi_mhz: float, len_ms: float = BURST_LEN_MS,
        every_ms: float = BURST_EVERY_MS, on_s: float = 0.0, off_s: float | None = None,
    ) -> None:
        len_ms, every_ms = float(len_ms), float(every_ms)
        if not 0.0 < len_ms < float("inf"):
            raise ValueError(f"burst: len must be a positive number of ms, got {len_ms:g}")
        if not len_ms < every_ms < float("inf"):
            raise ValueError(f"burst: every ({every_ms:g} ms) must exceed len ({len_ms:g} ms)")
        self.len_ms = len_ms
        self.every_ms = every_ms
        super().__init__(float(lo_mhz), float(hi_mhz), on_s, off_s)

    @property
    def spec(self) -> str:
        return (f"burst:lo={self.lo_mhz:g},hi={self.hi_mhz:g},len={self.len_ms:g},"
                f"every={self.every_ms:g}{self._times()}")

    def train(self, rng: random.Random, from_us: int) -> Iterator[tuple[int, int]]:
        length = round(self.len_ms * 1000)
        mean_gap = (self.every_ms - self.len_ms) * 1000.0
        t = float(from_us)
        while True:
            t += rng.expovariate(1.0 / mean_gap)
            start = round(t)
            yield start, start + length
            t = float(start + length)


class Schedule:
    """One interferer's transmissions in one simulation: its train from its switch-on, clipped
    at its switch-off, generated as far as the questions need. Questions come in time order (the
    simulator's events do); it keeps the last PRUNE_AFTER transmissions."""

    __slots__ = ("interferer", "_train", "_recent", "_done", "bursts")

    def __init__(self, interferer: Interferer, rng: random.Random) -> None:
        self.interferer = interferer
        self._train = interferer.train(rng, interferer.on_us)
        self._recent: list[tuple[int, int]] = []
        self._done = False
        self.bursts = 0  # transmissions generated so far

    def _extend(self, until_us: int) -> None:
        """Generate until a transmission starts at or after `until_us` (or the train ended)."""
        recent = self._recent
        off = self.interferer.off_us
        while not self._done and (not recent or recent[-1][0] < until_us):
            start, end = next(self._train)
            if off is not None and start >= off:
                self._done = True
                break
            recent.append((start, end if off is None or end <= off else off))
            self.bursts += 1
        if len(recent) > 2 * PRUNE_AFTER:
            del recent[:-PRUNE_AFTER]

    def on_air(self, start_us: int, end_us: int) -> bool:
        """One of its transmissions overlaps [start_us, end_us) (half-open, as collisions are)."""
        self._extend(end_us)
        recent = self._recent
        for i in range(len(recent) - 1, -1, -1):
            start, end = recent[i]
            if start < end_us:
                return end > start_us  # the latest to start before end_us ends last
        return False


def _number(kind: str, key: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{kind}: {key} must be a number, got {text!r}") from None
    if value != value:
        raise ValueError(f"{kind}: {key} must be a number, got {text!r}")
    return value


def _whole(kind: str, key: str, text: str) -> int:
    value = _number(kind, key, text)
    if value != int(value):
        raise ValueError(f"{kind}: {key} must be a whole number, got {text!r}")
    return int(value)


_KEYS = {
    "wifi": ("ch", "mhz", "duty", "frame", "width", "on", "off"),
    "base": ("ch", "period", "len", "reply", "rate", "on", "off"),
    "burst": ("lo", "hi", "len", "every", "on", "off"),
}


def parse_interferer(spec: str | Interferer) -> Interferer:
    """One interferer from its spec (an Interferer passes through); ValueError, one line."""
    if isinstance(spec, Interferer):
        return spec
    if not isinstance(spec, str):
        raise ValueError(f"interferer spec must be a string, got {type(spec).__name__}")
    text = spec.strip().lower()
    kind, _, rest = text.partition(":")
    if kind not in _KEYS:
        raise ValueError(f"bad interferer {spec!r}: expected {GRAMMAR}")
    values: dict[str, str] = {}
    for item in rest.split(",") if rest.strip() else []:
        key, eq, value = item.strip().partition("=")
        if not eq or not value.strip():
            raise ValueError(f"{kind}: expected KEY=VALUE, got {item.strip()!r} in {spec!r}")
        if key not in _KEYS[kind]:
            raise ValueError(f"{kind}: unknown key {key!r} (have {', '.join(_KEYS[kind])})")
        if key in values:
            raise ValueError(f"{kind}: {key} given twice in {spec!r}")
        values[key] = value.strip()
    times = {"on_s": _number(kind, "on", values.get("on", "0"))}
    if "off" in values:
        times["off_s"] = _number(kind, "off", values["off"])
    if kind == "wifi":
        return _wifi(values, times)
    if kind == "base":
        if "ch" not in values:
            raise ValueError("base: ch=N (its nRF24 channel) is required")
        return OtherBase(
            _whole(kind, "ch", values["ch"]),
            period_us=_whole(kind, "period", values.get("period", str(BASE_PERIOD_US))),
            len_bytes=_whole(kind, "len", values.get("len", str(BASE_LEN_BYTES))),
            reply_bytes=_whole(kind, "reply", values.get("reply", str(BASE_LEN_BYTES))),
            rate_bps=_whole(kind, "rate", values.get("rate", str(BASE_RATE_BPS))),
            **times,
        )
    if "lo" not in values or "hi" not in values:
        raise ValueError("burst: lo=MHZ and hi=MHZ (its band) are required")
    return BurstSource(
        _number(kind, "lo", values["lo"]), _number(kind, "hi", values["hi"]),
        len_ms=_number(kind, "len", values.get("len", str(BURST_LEN_MS))),
        every_ms=_number(kind, "every", values.get("every", str(BURST_EVERY_MS))),
        **times,
    )


def _wifi(values: dict[str, str], times: dict[str, float]) -> WifiTransmitter:
    if ("ch" in values) == ("mhz" in values):
        raise ValueError("wifi: give its channel (ch=1..14) or its centre (mhz=F), one of them")
    wifi_channel = None
    if "ch" in values:
        wifi_channel = _whole("wifi", "ch", values["ch"])
        centre = float(wifi_centre_mhz(wifi_channel))
    else:
        centre = _number("wifi", "mhz", values["mhz"])
    frame = WIFI_FRAME_US
    if "frame" in values:
        lo, dash, hi = values["frame"].partition("-")
        frame = (_whole("wifi", "frame", lo), _whole("wifi", "frame", hi if dash else lo))
    return WifiTransmitter(
        centre, duty=_number("wifi", "duty", values.get("duty", str(WIFI_DUTY))), frame_us=frame,
        width_mhz=_number("wifi", "width", values.get("width", str(WIFI_WIDTH_MHZ))),
        wifi_channel=wifi_channel, **times,
    )


def parse_interferers(text: str | None) -> list[Interferer]:
    """Interferers from specs joined by ";" (None or "" or "none": no interferer)."""
    if text is None:
        return []
    if not isinstance(text, str):
        raise ValueError(f"interferer specs must be a string, got {type(text).__name__}")
    if text.strip().lower() in ("", "none"):
        return []
    return [parse_interferer(part) for part in text.split(";") if part.strip()]
