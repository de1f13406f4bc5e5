"""The statistics: quantiles kept as counts and read as if every sample had been kept; time and
rates on the PC's clock, whatever the board's ticks say; a lost board and a reset board named,
the rates over the time the board was there, and every command accounted for."""

from collections import Counter

import pytest
from hypothesis import given
from hypothesis import strategies as st

from basestation.stats import LOSS_CAUSES, LinkStats, counted_percentile, percentile, summary_line
from protocol.compat import TICKS_PERIOD, ticks_add
from protocol.messages import Feedback
from sim.board import SimSystem


@given(st.lists(st.integers(0, 5000), max_size=200), st.floats(0.0, 1.0))
def test_counted_quantiles_equal_the_quantiles_of_the_samples(samples, q):
    assert counted_percentile(dict(Counter(samples)), q) == percentile(sorted(samples), q)


class PcClock:
    """The PC's clock as a test sets it (seconds)."""

    def __init__(self, now_s: float = 100.0) -> None:
        self.now_s = now_s

    def __call__(self) -> float:
        return self.now_s


def _steady_board(stats, clock, start_ticks, cycles, robots=3, cycle_us=1000, slot_us=300,
                  first_cycle=0):
    """A board polling `robots` robots every `cycle_us`, every reply received, its clock starting
    at `start_ticks` (wrapped like the board's ticks_us); the PC's clock moves with it."""
    fb = Feedback()
    pc_start_s = clock.now_s
    for k in range(cycles):
        for robot_id in range(robots):
            at_us = k * cycle_us + robot_id * slot_us
            clock.now_s = pc_start_s + at_us / 1e6
            stats.on_sent(robot_id, (first_cycle + k) & 0xFF, ticks_add(start_ticks, at_us))
            stats.on_reply(robot_id, (first_cycle + k) & 0xFF, slot_us // 2, fb)
        clock.now_s = pc_start_s + (k + 1) * cycle_us / 1e6
        stats.on_cycle(ticks_add(start_ticks, (k + 1) * cycle_us), robots)


def test_elapsed_time_is_the_pcs_from_the_first_event_whatever_the_boards_ticks():
    snapshots = []
    for start in (0, 123_456_789 % TICKS_PERIOD, TICKS_PERIOD - 1_500):  # the last crosses the wrap
        clock = PcClock()
        stats = LinkStats([0, 1, 2], clock=clock)
        _steady_board(stats, clock, start, cycles=2500)
        assert stats.elapsed_s == pytest.approx(2.5)
        snapshots.append(stats.snapshot())
    assert snapshots[0] == snapshots[1] == snapshots[2]


def test_window_rates_equal_the_steady_rate_once_the_run_is_longer_than_the_window():
    for cycles in (300, 2500):  # shorter and longer than the 1 s window
        clock = PcClock()
        stats = LinkStats([0, 1, 2], clock=clock)
        _steady_board(stats, clock, 77, cycles)
        snap = stats.snapshot()
        assert snap["cycle_hz"] == pytest.approx(1000.0)
        assert snap["window_cycle_hz"] == pytest.approx(1000.0)
        for row in snap["robots"]:
            assert row["rate_hz"] == pytest.approx(1000.0)
            assert row["window_rate_hz"] == pytest.approx(1000.0, rel=2e-3)
            assert row["window_loss_pct"] == 0.0


def test_a_board_that_resets_leaves_elapsed_time_and_rates_true():
    # 10 s of a 1 kHz board, a reset (its ticks start again at 0), 20 s more: the board's ticks
    # went back 10 s, the PC's clock did not.
    clock = PcClock()
    stats = LinkStats([0, 1, 2], clock=clock)
    _steady_board(stats, clock, 5_000_000, cycles=10_000)
    stats.on_reset()
    _steady_board(stats, clock, 0, cycles=20_000)
    snap = stats.snapshot()
    assert snap["elapsed_s"] == pytest.approx(30.0)
    assert snap["cycle_hz"] == pytest.approx(1000.0)
    assert snap["board"]["resets_at_s"] == [pytest.approx(10.0)]
    assert "board reset at 10.0 s" in summary_line(snap)


def test_hostile_cycle_times_do_not_move_the_pcs_time():
    clock = PcClock()
    stats = LinkStats([0], clock=clock)
    for k, t in enumerate((0, 2**31, 5, 2**32 - 1, 7)):
        clock.now_s = 100.0 + 0.01 * k
        stats.on_cycle(t, 1)
    assert stats.elapsed_s == pytest.approx(0.04)
    assert stats.snapshot()["cycle_hz"] == pytest.approx(5 / 0.04)


def test_a_board_lost_mid_run_is_named_and_rates_are_over_the_time_it_was_there():
    clock = PcClock()
    stats = LinkStats([0, 1, 2], clock=clock)
    _steady_board(stats, clock, 0, cycles=2000)  # 2 s
    clock.now_s += 4.1  # nothing for 4.1 s
    _steady_board(stats, clock, 3_000_000, cycles=1000, first_cycle=2000)  # 1 s more
    snap = stats.snapshot()
    assert snap["elapsed_s"] == pytest.approx(7.1)
    assert snap["present_s"] == pytest.approx(3.0)
    assert snap["cycle_hz"] == pytest.approx(1000.0)
    assert snap["board"]["lost_since_s"] is None
    assert "board lost at 2.0 s for 4.1 s" in summary_line(snap)


def test_a_board_lost_at_the_end_is_named_and_the_window_rate_falls_to_zero():
    clock = PcClock()
    stats = LinkStats([0, 1, 2], clock=clock)
    _steady_board(stats, clock, 0, cycles=3050)
    clock.now_s += 5.0
    stats.finish()
    clock.now_s += 100.0  # after finish() the snapshot is as of the finish
    snap = stats.snapshot()
    assert snap["board"]["lost_since_s"] == pytest.approx(3.05)
    assert snap["elapsed_s"] == pytest.approx(8.05)
    assert snap["cycle_hz"] == pytest.approx(1000.0)  # over the 3.05 s it was there
    assert snap["window_cycle_hz"] == 0.0
    assert all(row["window_rate_hz"] == 0.0 for row in snap["robots"])
    assert "board lost at 3.0 s, not back" in summary_line(snap)


def test_a_reset_settles_the_commands_the_board_had_pending():
    clock = PcClock()
    stats = LinkStats([0, 1], clock=clock)
    for seq in range(5):  # sent, the outcomes never come: the board reset
        stats.on_sent(0, seq, seq * 1000)
    stats.on_sent(1, 0, 6000)
    stats.on_reset()
    rows = stats.snapshot()["robots"]
    assert [row["pending"] for row in rows] == [0, 0]
    assert [row["lost_by_cause"]["outage"] for row in rows] == [5, 1]


events = st.lists(
    st.one_of(
        st.tuples(st.just("sent"), st.integers(0, 2)),
        st.tuples(st.just("reply"), st.integers(0, 2)),
        st.tuples(st.sampled_from(["timeout", "crc", "gap"]), st.integers(0, 2)),
        st.tuples(st.just("cycle"), st.integers(0, 2**32 - 1)),
        st.tuples(st.just("reset"), st.just(0)),
        st.tuples(st.just("silence"), st.floats(0.0, 3.0)),
    ),
    max_size=80,
)


@given(events)
def test_every_command_is_received_lost_or_pending_and_pending_is_at_most_one(script):
    clock = PcClock()
    stats = LinkStats([0, 1, 2], clock=clock)
    unsettled = dict.fromkeys(range(3), 0)  # sends since that robot's last outcome
    for kind, value in script:
        clock.now_s += 0.001
        if kind == "sent":
            if unsettled[value]:  # a board sends again only after the slot's outcome
                continue
            stats.on_sent(value, 0, 0)
            unsettled[value] += 1
        elif kind == "reply":
            stats.on_reply(value, 0, 100, Feedback())
            unsettled[value] = 0
        elif kind in ("timeout", "crc", "gap"):
            stats.on_lost(value, 0, kind)
            unsettled[value] = 0
        elif kind == "cycle":
            stats.on_cycle(value, 3)
        elif kind == "reset":
            stats.on_reset()
            unsettled = dict.fromkeys(range(3), 0)
        else:
            clock.now_s += value
    snap = stats.snapshot()
    for row in snap["robots"]:
        assert row["sent"] == row["received"] + row["lost"] + row["pending"]
        assert row["lost"] == sum(row["lost_by_cause"][c] for c in LOSS_CAUSES)
        assert row["pending"] in (0, 1)
    assert 0.0 <= snap["present_s"] <= snap["elapsed_s"]


def test_a_window_that_is_not_positive_is_refused():
    with pytest.raises(ValueError, match="window_s"):
        LinkStats([0], window_s=0.0)


def test_on_the_simulator_the_statistics_are_in_simulated_time():
    system = SimSystem("one-by-one", 3)
    snap = system.run_for(2.0)
    cycle_s = 1.0 / snap["cycle_hz"]
    assert 2.0 - cycle_s <= snap["elapsed_s"] <= 2.0
    assert snap["present_s"] == snap["elapsed_s"]  # the simulated board was there all along
    assert abs(snap["window_cycle_hz"] - snap["cycle_hz"]) <= 1.0 / system.stats.window_s + 1e-9
