"""The statistics: quantiles kept as counts and read as if every sample had been kept, and time
and rates in the board's own time."""

from collections import Counter

import pytest
from hypothesis import given
from hypothesis import strategies as st

from basestation.stats import LinkStats, counted_percentile, percentile
from protocol.compat import TICKS_PERIOD, ticks_add
from protocol.messages import Feedback
from sim.board import SimSystem


@given(st.lists(st.integers(0, 5000), max_size=200), st.floats(0.0, 1.0))
def test_counted_quantiles_equal_the_quantiles_of_the_samples(samples, q):
    assert counted_percentile(dict(Counter(samples)), q) == percentile(sorted(samples), q)


def _steady_board(stats, start_ticks, cycles, robots=3, cycle_us=1000, slot_us=300):
    """A board polling `robots` robots every `cycle_us`, every reply received, its clock starting
    at `start_ticks` (wrapped like the board's ticks_us)."""
    fb = Feedback()
    for k in range(cycles):
        for robot_id in range(robots):
            stats.on_sent(robot_id, k & 0xFF, ticks_add(start_ticks, k * cycle_us + robot_id * slot_us))
            stats.on_reply(robot_id, k & 0xFF, slot_us // 2, fb)
        stats.on_cycle(ticks_add(start_ticks, (k + 1) * cycle_us), robots)


def test_elapsed_time_is_the_boards_from_its_first_event_whatever_its_tick_origin():
    snapshots = []
    for start in (0, 123_456_789 % TICKS_PERIOD, TICKS_PERIOD - 1_500):  # the last crosses the wrap
        stats = LinkStats([0, 1, 2])
        _steady_board(stats, start, cycles=2500)
        assert stats.elapsed_s == 2.5
        snapshots.append(stats.snapshot())
    assert snapshots[0] == snapshots[1] == snapshots[2]


def test_window_rates_equal_the_steady_rate_once_the_run_is_longer_than_the_window():
    for cycles in (300, 2500):  # shorter and longer than the 1 s window
        stats = LinkStats([0, 1, 2])
        _steady_board(stats, 77, cycles)
        snap = stats.snapshot()
        assert snap["cycle_hz"] == snap["window_cycle_hz"] == 1000.0
        for row in snap["robots"]:
            assert row["rate_hz"] == row["window_rate_hz"] == 1000.0
            assert row["window_loss_pct"] == 0.0


def test_a_window_that_is_not_positive_is_refused():
    with pytest.raises(ValueError, match="window_s"):
        LinkStats([0], window_s=0.0)


def test_on_the_simulator_the_statistics_are_in_simulated_time():
    system = SimSystem("one-by-one", 3)
    snap = system.run_for(2.0)
    cycle_s = 1.0 / snap["cycle_hz"]
    assert 2.0 - cycle_s <= snap["elapsed_s"] <= 2.0
    assert abs(snap["window_cycle_hz"] - snap["cycle_hz"]) <= 1.0 / system.stats.window_s + 1e-9
