"""The simulation paced to the wall clock (`mrl-sim match --realtime`), and the AI's late frames.

CPython only. The discrete-event clock (the sim_radio Simulator) stays the one owner of simulated
time: `WallPacer` puts an event on it every `pace_us` that sleeps until that instant's wall time
(the wall time at `start()` plus the simulated time since, at 1x), so the world never runs ahead
of the wall clock by more than one pace period. When the world is behind (its events took longer
than the time they cover) the event does not sleep and the world catches up as fast as it can;
how far behind it fell is kept (`behind_s_max`, `behind_events`). The pacer changes nothing the
simulation computes, only when the wall clock sees it.

`FrameDeadlines` keeps the AI's frames against their deadline, one frame period after the frame
reached the AI on the wall clock (the instant it was due, so a world that fell behind makes its
frames late too): how many missed it and by how much.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from basestation.stats import percentile
from sim_radio import Simulator
from sim_radio.air import Periodic

PACE_US = 1000
"""How often the pacer looks at the wall clock: the firmware's control period, the finest
step anything in the world is driven at."""


class WallPacer:
    """Sleeps the simulation into step with the wall clock (see the module's docstring)."""

    def __init__(self, sim: Simulator, pace_us: int = PACE_US, clock: Callable[[], float] = time.perf_counter,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        if pace_us <= 0:
            raise ValueError(f"pace_us must be positive, got {pace_us}")
        self.sim = sim
        self.pace_us = pace_us
        self.clock = clock
        self.sleep = sleep
        self.behind_s_max = 0.0
        self.behind_events = 0
        self.paced_events = 0
        self.slept_s = 0.0
        self._anchor_wall_s = 0.0
        self._anchor_us = 0
        self._periodic: Periodic | None = None

    def start(self) -> None:
        """From now on simulated time and wall time move together (call once)."""
        if self._periodic is not None:
            raise RuntimeError("the pacer is already running")
        self._anchor_wall_s = self.clock()
        self._anchor_us = self.sim.now_us
        self._periodic = self.sim.every(self.pace_us, self._pace, self.sim.now_us + self.pace_us)

    def wall_at(self, t_us: int) -> float:
        """The wall time (on `clock`) at which simulated instant `t_us` is due."""
        return self._anchor_wall_s + (t_us - self._anchor_us) / 1e6

    def sim_us_at(self, wall_s: float) -> int:
        """The simulated instant due at wall time `wall_s`."""
        return self._anchor_us + round((wall_s - self._anchor_wall_s) * 1e6)

    def _pace(self) -> None:
        self.paced_events += 1
        ahead_s = self.wall_at(self.sim.now_us) - self.clock()
        if ahead_s > 0.0:
            self.sleep(ahead_s)
            self.slept_s += ahead_s
        else:
            self.behind_events += 1
            if -ahead_s > self.behind_s_max:
                self.behind_s_max = -ahead_s

    def report(self) -> dict[str, Any]:
        return {
            "pace_us": self.pace_us,
            "paced_events": self.paced_events,
            "behind_events": self.behind_events,
            "behind_ms_max": 1e3 * self.behind_s_max,
            "slept_s": self.slept_s,
        }


class FrameDeadlines:
    """The AI's frames against a deadline of one frame period after each frame was due."""

    def __init__(self, frame_period_s: float) -> None:
        if frame_period_s <= 0.0:
            raise ValueError(f"frame_period_s must be positive, got {frame_period_s}")
        self.frame_period_s = frame_period_s
        self.frames = 0
        self.response_ms: list[float] = []
        self.late_ms: list[float] = []

    def record(self, due_wall_s: float, done_wall_s: float) -> float:
        """One frame, due at `due_wall_s`, whose commands left at `done_wall_s`; returns how late
        it was in seconds (0 when in time)."""
        response_s = done_wall_s - due_wall_s
        self.frames += 1
        self.response_ms.append(1e3 * response_s)
        late_s = response_s - self.frame_period_s
        if late_s <= 0.0:
            return 0.0
        self.late_ms.append(1e3 * late_s)
        return late_s

    @property
    def late(self) -> int:
        return len(self.late_ms)

    @property
    def late_fraction(self) -> float:
        return self.late / self.frames if self.frames else 0.0

    def report(self) -> dict[str, Any]:
        """Counts, and the lateness of the late frames and the response of all (ms; 0 if none)."""
        late, response = sorted(self.late_ms), sorted(self.response_ms)
        return {
            "frame_period_ms": 1e3 * self.frame_period_s,
            "frames": self.frames,
            "late": self.late,
            "late_fraction": self.late_fraction,
            "late_ms_p50": percentile(late, 0.5) or 0.0,
            "late_ms_p99": percentile(late, 0.99) or 0.0,
            "late_ms_max": late[-1] if late else 0.0,
            "response_ms_p50": percentile(response, 0.5) or 0.0,
            "response_ms_p99": percentile(response, 0.99) or 0.0,
            "response_ms_max": response[-1] if response else 0.0,
        }


def render_late_frames(report: dict[str, Any]) -> str:
    """One line of a FrameDeadlines report (the live table's title and the summary)."""
    return (f"{report['late']} of {report['frames']} AI frames late ({100 * report['late_fraction']:.2f} %), "
            f"late by p50 {report['late_ms_p50']:.1f} / p99 {report['late_ms_p99']:.1f} / max "
            f"{report['late_ms_max']:.1f} ms (deadline {report['frame_period_ms']:.1f} ms)")
