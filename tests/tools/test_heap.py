"""The image heap runs, short: each image on register-level chips under the real micropython.

`make heap` runs them for 10 simulated minutes; here each runs a few simulated seconds after a
warm-up, enough to show a leak of anything per packet, per control tick or per command change
(thousands of each). The heap's level varies by up to ~256 bytes with what is in flight (the
event queue, transmissions on air), so the second half's peak may exceed the first half's by
TOLERANCE_BYTES before a short run counts as grown; the long runs allow nothing.
"""

import pytest

from tools.heap import (
    ISSUE_HEAPSIZE,
    HeapRunError,
    parse,
    prepare,
    run_once,
    settings,
)
from tools.images import MICROPYTHON, MPY_CROSS

SECONDS = 4
WARMUP_MS = 2000
SAMPLE_MS = 250
TOLERANCE_BYTES = 512
TIMEOUT_S = 120


@pytest.fixture(scope="module")
def path(tmp_path_factory):
    return prepare(tmp_path_factory.mktemp("heap"), MPY_CROSS, MICROPYTHON)


def _run(path, run, **overrides):
    values = settings(run, "nrf24-2mbps", "fast", SECONDS, SAMPLE_MS, WARMUP_MS, 16, path,
                      tolerance_bytes=TOLERANCE_BYTES)
    values.update(overrides)
    return run_once(values, MICROPYTHON, TIMEOUT_S)


@pytest.fixture(scope="module")
def robot_run(path):
    return _run(path, "robot")


@pytest.fixture(scope="module")
def board_run(path):
    return _run(path, "board")


def test_the_robot_image_runs_its_control_and_radio_without_the_heap_growing(robot_run):
    assert not robot_run.grew, robot_run.line()
    counts = robot_run.counts
    ticks = int(counts["ticks"])
    assert ticks >= (SECONDS * 1000 + WARMUP_MS)  # 1 kHz control over the whole run
    assert int(counts["accepted"]) > ticks  # the fast scheme commands one robot > 1 kHz
    assert counts["failsafe_trips"] == "0" and counts["lost"] == "0"


def test_the_board_image_serves_16_robots_without_the_heap_growing(board_run):
    assert not board_run.grew, board_run.line()
    counts = board_run.counts
    assert 0 <= int(counts["sent"]) - int(counts["replies"]) <= 1  # the last may be in flight
    assert int(counts["accepted"]) >= int(counts["replies"]) and counts["lost"] == "0"


@pytest.mark.parametrize("run", ["robot", "board"])
def test_the_image_itself_fits_the_issues_heap(robot_run, board_run, run):
    result = robot_run if run == "robot" else board_run
    assert 0 < result.image_bytes < int(ISSUE_HEAPSIZE.rstrip("K")) * 1024


def test_a_heap_above_the_first_halfs_peak_counts_as_grown(path):
    # a negative tolerance makes the ordinary level of the second half count as growth
    result = _run(path, "board", seconds=1, warmup_ms=0, robots=2, tolerance_bytes=-10**6)
    assert result.grew


def test_a_run_that_does_not_fit_its_heap_is_an_error_naming_it(path):
    with pytest.raises(HeapRunError, match="MemoryError"):
        _run(path, "board", seconds=1, heapsize="64K")


def test_output_without_figures_is_an_error():
    with pytest.raises(HeapRunError, match="no figures"):
        parse("Traceback (most recent call last):\nMemoryError\n")
