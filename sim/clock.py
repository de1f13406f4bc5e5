"""The one clock a simulation's parts read: anything with an integer `now_us` (microseconds).

CPython only. Under the discrete-event engine the clock is the engine's time: the
`sim_radio.Simulator` itself, or a node's `clock` (its `now_us` is the same time, unwrapped). Run
standalone (unit tests, skill trials, closed-loop experiments, benchmarks), a part gets
`sim.hal.ManualClock`, the one manual clock, and whatever steps it advances that clock. So the
plant (sim.plant) and the field physics (sim.physics) keep no time counter of their own: their
time is always the clock's. This module only names the interface; it defines no clock.
"""

from __future__ import annotations

from typing import Protocol


class SimClock(Protocol):
    """What the simulated parts read time from (Simulator, Node.clock, sim.hal.ManualClock)."""

    @property
    def now_us(self) -> int: ...
