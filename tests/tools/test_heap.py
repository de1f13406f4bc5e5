"""The image heap runs, short: each image under the real `micropython -X heapsize=128K`, its
radio's chip, the air and its peers co-simulated in CPython over a pipe.

`make heap` runs them for 10 simulated minutes; here each runs a few simulated seconds after a
warm-up, enough to show a leak of anything per packet, per control tick or per command change
(thousands of each). The heap's level varies by a few hundred bytes with what is in flight, so
the second half's peak may exceed the first half's by TOLERANCE_BYTES before a short run counts
as grown; the long runs allow nothing.
"""

import sys

import pytest

from sim_radio import Simulator
from tools.heap import (
    ISSUE_HEAPSIZE,
    Device,
    HeapRunError,
    heapsize_bytes,
    prepare,
    run_once,
    settings,
)
from tools.heap_wire import EV_BUILD
from tools.images import MICROPYTHON, MPY_CROSS

SECONDS = 3
WARMUP_MS = 2000
SAMPLE_MS = 250
TOLERANCE_BYTES = 512
TIMEOUT_S = 120


@pytest.fixture(scope="module")
def out_root(tmp_path_factory):
    return prepare(tmp_path_factory.mktemp("heap"), MPY_CROSS, MICROPYTHON)


def _run(out_root, run, **overrides):
    values = settings(run, "nrf24-2mbps", "fast", SECONDS, SAMPLE_MS, WARMUP_MS, 16, out_root,
                      tolerance_bytes=TOLERANCE_BYTES)
    values.update(overrides)
    return run_once(values, MICROPYTHON, TIMEOUT_S)


@pytest.fixture(scope="module")
def robot_run(out_root):
    return _run(out_root, "robot")


@pytest.fixture(scope="module")
def board_run(out_root):
    return _run(out_root, "board")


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
def test_the_run_fits_the_issues_heap(robot_run, board_run, run):
    result = robot_run if run == "robot" else board_run
    assert result.heap["heapsize"] == ISSUE_HEAPSIZE
    assert 0 < result.image_bytes < int(result.heap["peak_bytes"]) < heapsize_bytes(ISSUE_HEAPSIZE)


def test_a_heap_above_the_first_halfs_peak_counts_as_grown(out_root):
    # a negative tolerance makes the ordinary level of the second half count as growth
    result = _run(out_root, "board", seconds=1, warmup_ms=0, robots=2, tolerance_bytes=-10**6)
    assert result.grew


def test_a_run_that_does_not_fit_its_heap_is_an_error_naming_it(out_root):
    with pytest.raises(HeapRunError, match="MemoryError"):
        _run(out_root, "board", seconds=1, heapsize="48K")


@pytest.mark.parametrize(("size", "expected"), [("128K", 131_072), ("1M", 1_048_576), ("4096", 4096)])
def test_heapsizes_read_as_micropython_reads_them(size, expected):
    assert heapsize_bytes(size) == expected


def _fake_device(tmp_path, script, timeout_s=30.0):
    sim = Simulator("nrf24-2mbps")
    node = sim.add_node("device", driver=False)
    return Device([sys.executable, "-c", script], [str(tmp_path)], sim, node, timeout_s)


def test_a_device_sending_an_unknown_request_is_an_error_naming_it(tmp_path):
    # a frame of kind 0x7f: length 1, kind, no payload
    device = _fake_device(tmp_path, "import sys; sys.stdin.buffer.read(11); "
                          "sys.stdout.buffer.write(bytes((1, 0, 0x7F))); sys.stdout.flush()")
    try:
        with pytest.raises(HeapRunError, match="unknown request 0x7f"):
            device.event(EV_BUILD)
    finally:
        device.close()


def test_a_device_that_never_answers_is_an_error_after_the_timeout(tmp_path):
    device = _fake_device(tmp_path, "import time; time.sleep(30)", timeout_s=0.5)
    try:
        with pytest.raises(HeapRunError, match="no result within"):
            device.event(EV_BUILD)
    finally:
        device.close()
