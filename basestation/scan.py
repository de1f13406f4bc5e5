"""The PC's side of the channel survey: asking a board for one (`survey`, over the serial link),
turning its counts into the fraction of sweeps with a carrier per channel, recommending the
cleanest channels of the team's plan (protocol.addresses.channel_plan), and showing the result
(a bar per channel in the terminal, a JSON document, a PNG plot).

The survey itself runs on the board (basestation.board.scan), or on the simulator with the same
code (`mrl-sim scan`, sim.scan). Nothing here opens a port by name or knows the simulator.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from basestation.link import BoardClient
from basestation.profiles import CHANNEL_BASE_MHZ
from basestation.stats import LinkStats
from protocol.radio import CHANNEL_MAX

BUSY_FRACTION = 0.1  # a channel where at least this fraction of sweeps heard a carrier is busy
RECOMMEND = 3
BAR_WIDTH = 40
WIFI_MARKS = {1: 2412, 6: 2437, 11: 2462}  # the usual non-overlapping Wi-Fi channels' centres


@dataclass
class ScanResult:
    """`hits[channel]` of `sweeps` sweeps heard a carrier on that channel (0..CHANNEL_MAX)."""

    sweeps: int
    dwell_us: int
    hits: list[int]
    source: str
    fractions: list[float] = field(init=False)

    def __post_init__(self) -> None:
        if len(self.hits) != CHANNEL_MAX + 1:
            raise ValueError(f"a survey has {CHANNEL_MAX + 1} channels, got {len(self.hits)}")
        if self.sweeps < 1 or any(not 0 <= h <= self.sweeps for h in self.hits):
            raise ValueError(f"hits must be 0..sweeps ({self.sweeps}) per channel")
        self.fractions = [h / self.sweeps for h in self.hits]

    def busy_ranges(self, threshold: float = BUSY_FRACTION) -> list[tuple[int, int]]:
        """(first, last) of each run of channels at or above `threshold`."""
        runs: list[tuple[int, int]] = []
        start = None
        for channel, fraction in enumerate(self.fractions + [0.0]):
            if fraction >= threshold and channel <= CHANNEL_MAX:
                start = channel if start is None else start
            elif start is not None:
                runs.append((start, channel - 1))
                start = None
        return runs


def survey(url: str, sweeps: int, dwell_us: int, timeout_s: float | None = None) -> ScanResult:
    """Ask the board at `url` for a survey and wait for its counts (basestation.link.LinkError
    when the port cannot be opened, the board refuses, or no result comes in `timeout_s`)."""
    client = BoardClient(url, LinkStats([]))  # the scheduler's events around the survey: not ours to count
    client.open()
    try:
        got_sweeps, hits = client.scan(sweeps, dwell_us, timeout_s)
    finally:
        client.close()
    return ScanResult(got_sweeps, dwell_us, hits, url)


def channel_score(result: ScanResult, channel: int) -> float:
    """How busy a channel is for us: a 2 Mbit/s nRF24 signal is about 2 MHz wide, so the busiest
    of the channel and its two neighbours."""
    lo, hi = max(0, channel - 1), min(CHANNEL_MAX, channel + 1)
    return max(result.fractions[lo : hi + 1])


def recommend(result: ScanResult, plan: list[int], count: int = RECOMMEND) -> list[int]:
    """The `count` cleanest channels of `plan` (by channel_score; ties keep the plan's order)."""
    ranked = sorted(range(len(plan)), key=lambda i: (channel_score(result, plan[i]), i))
    return [plan[i] for i in ranked[:count]]


def render_bars(result: ScanResult, plan: list[int], recommended: list[int], width: int = BAR_WIDTH) -> str:
    """A bar per channel: its frequency, the fraction of sweeps with a carrier, and marks for the
    plan's channels and the recommended ones; then the busy runs and the recommendation."""
    lines = [f"survey of {result.source}: {result.sweeps} sweeps, {result.dwell_us} us dwell after settling",
             " ch   MHz  carrier" + " " * (width - 5) + "fraction"]
    for channel, fraction in enumerate(result.fractions):
        filled = round(fraction * width)
        mark = ""
        if channel in recommended:
            mark = f"  <- recommended #{recommended.index(channel) + 1}"
        elif channel in plan:
            mark = "  (plan)"
        lines.append(f"{channel:3d} {CHANNEL_BASE_MHZ + channel:5d} |{'#' * filled}{' ' * (width - filled)}| "
                     f"{fraction:5.2f}{mark}")
    lines.append(summary_line(result, plan, recommended))
    return "\n".join(lines)


def summary_line(result: ScanResult, plan: list[int], recommended: list[int]) -> str:
    runs = ", ".join(f"{a}-{b}" if a != b else f"{a}" for a, b in result.busy_ranges()) or "none"
    return (f"busy (>= {BUSY_FRACTION:.0%} of sweeps): {runs}; plan {plan}; "
            f"recommended: {', '.join(map(str, recommended))}")


def as_json(result: ScanResult, plan: list[int], recommended: list[int], team_key: int) -> dict[str, Any]:
    return {
        "source": result.source,
        "sweeps": result.sweeps,
        "dwell_us": result.dwell_us,
        "team_key": team_key,
        "channels": [
            {"channel": c, "mhz": CHANNEL_BASE_MHZ + c, "hits": result.hits[c], "fraction": result.fractions[c]}
            for c in range(CHANNEL_MAX + 1)
        ],
        "busy_threshold": BUSY_FRACTION,
        "busy_ranges": [list(run) for run in result.busy_ranges()],
        "plan": plan,
        "recommended": recommended,
    }


def plot(result: ScanResult, plan: list[int], recommended: list[int], path: Path) -> None:
    """A bar per channel (the plan's in another colour, the recommended ones marked), with the
    usual Wi-Fi channels' centres for reference."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    channels = list(range(CHANNEL_MAX + 1))
    colours = ["tab:orange" if c in plan else "tab:blue" for c in channels]
    fig, ax = plt.subplots(figsize=(10, 3.8))
    ax.bar(channels, result.fractions, width=0.9, color=colours)
    ax.scatter(plan, [0.0] * len(plan), marker="^", color="tab:orange", zorder=3, clip_on=False)
    for rank, channel in enumerate(recommended, start=1):
        ax.annotate(f"#{rank}", (channel, result.fractions[channel]), textcoords="offset points", xytext=(0, 4),
                    ha="center", fontsize=8, color="tab:green")
    for wifi, mhz in WIFI_MARKS.items():
        ax.axvline(mhz - CHANNEL_BASE_MHZ, color="grey", linestyle=":", linewidth=0.8)
        ax.text(mhz - CHANNEL_BASE_MHZ, 1.02, f"Wi-Fi {wifi}", ha="center", fontsize=7, color="grey")
    ax.set_xlim(-1, CHANNEL_MAX + 1)
    ax.set_ylim(0, 1.08)
    ax.set_xlabel("nRF24 channel (2400 + n MHz)")
    ax.set_ylabel("fraction of sweeps with a carrier")
    ax.set_title(f"channel survey, {result.sweeps} sweeps ({result.source}); orange: the team's plan, "
                 f"#k: recommended", fontsize=9)
    ax.grid(True, axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
