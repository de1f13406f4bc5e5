"""`basestation scan`: the survey's fractions and busy runs, the recommendation from the team's
plan, the outputs, BoardClient.scan over a serial URL, and the command's one-line errors."""

import json
import threading

import pytest
from hypothesis import given
from hypothesis import strategies as st

from basestation.board.pc_link import BoardLink
from basestation.board.scheduler import CommandTable
from basestation.cli import main
from basestation.link import BoardClient, LinkError
from basestation.scan import ScanResult, as_json, channel_score, recommend, render_bars
from basestation.stats import LinkStats
from protocol.addresses import channel_plan
from protocol.radio import CHANNEL_MAX
from sim.emulator import PtyPort

CHANNELS = CHANNEL_MAX + 1


def result_with(busy, sweeps=10, hits=None):
    counts = [0] * CHANNELS
    for channel in busy:
        counts[channel] = sweeps if hits is None else hits
    return ScanResult(sweeps, 128, counts, "test")


def test_fractions_are_hits_over_sweeps():
    result = result_with([3], sweeps=8, hits=2)
    assert result.fractions[3] == 0.25 and sum(result.fractions) == 0.25


def test_busy_runs_are_the_channels_at_or_above_the_threshold():
    result = result_with([0, 1, 2, 26, 27, 125])
    assert result.busy_ranges() == [(0, 2), (26, 27), (125, 125)]
    assert result_with([]).busy_ranges() == []


@pytest.mark.parametrize("hits", [[0] * 125, [11] + [0] * 125, [-1] + [0] * 125])
def test_counts_that_cannot_be_a_survey_are_refused(hits):
    with pytest.raises(ValueError):
        ScanResult(10, 128, hits, "test")


def test_a_channel_is_as_busy_as_its_busiest_neighbour():
    result = result_with([41])
    assert [channel_score(result, c) for c in (39, 40, 41, 42, 43)] == [0, 1, 1, 1, 0]
    assert channel_score(result_with([0]), 0) == 1 and channel_score(result_with([125]), 124) == 1


def test_the_recommendation_is_the_plans_cleanest_in_plan_order():
    plan = channel_plan()  # [100, 21, 68, 115, 36, 83, 4, 51]
    assert recommend(result_with([]), plan, 3) == [100, 21, 68]
    assert recommend(result_with([99, 21]), plan, 3) == [68, 115, 36]


@given(st.lists(st.integers(0, 10), min_size=CHANNELS, max_size=CHANNELS))
def test_no_plan_channel_left_out_is_cleaner_than_one_recommended(hits):
    result = ScanResult(10, 128, hits, "test")
    plan = channel_plan(7)
    chosen = recommend(result, plan, 3)
    worst = max(channel_score(result, c) for c in chosen)
    assert all(channel_score(result, c) >= worst for c in plan if c not in chosen)
    assert len(chosen) == len(set(chosen)) == 3 and set(chosen) <= set(plan)


def test_the_bars_show_every_channel_and_mark_the_plan_and_the_choice():
    plan = channel_plan()
    text = render_bars(result_with(range(26, 49)), plan, [100, 21, 68])
    lines = text.splitlines()
    assert len(lines) == 2 + CHANNELS + 1
    assert "<- recommended #1" in lines[2 + 100] and "(plan)" in lines[2 + 36]
    assert lines[2 + 30].count("#") == 40 and lines[2 + 60].count("#") == 0
    assert lines[-1].startswith("busy (>= 10% of sweeps): 26-48;")


def test_the_json_has_every_channel_the_plan_and_the_choice():
    doc = as_json(result_with([40]), channel_plan(), [100, 21, 68], 0x32)
    assert len(doc["channels"]) == CHANNELS and doc["channels"][40] == {
        "channel": 40, "mhz": 2440, "hits": 10, "fraction": 1.0}
    assert doc["busy_ranges"] == [[40, 40]] and doc["recommended"] == [100, 21, 68]


# ----- over the serial link -----

def test_a_simulated_board_surveys_over_the_link():
    with BoardClient("sim://?robots=2&interferers=wifi:ch=11,duty=1", LinkStats([0, 1])) as client:
        sweeps, hits = client.scan(3, 128)
    assert sweeps == 3
    assert [c for c in range(CHANNELS) if hits[c]] == list(range(51, 74))
    assert all(hits[c] == 3 for c in range(51, 74))


def test_a_board_that_cannot_survey_is_a_link_error():
    port = PtyPort()
    board = BoardLink(port, CommandTable([0]))
    stop = threading.Event()

    def serve():
        while not stop.is_set():
            board.poll()
            stop.wait(0.005)

    server = threading.Thread(target=serve)
    server.start()
    try:
        with BoardClient(port.slave_name, LinkStats([0])) as client, pytest.raises(LinkError, match="unsupported"):
            client.scan(1, 128, timeout_s=3.0)
    finally:
        stop.set()
        server.join()
        port.close()


def test_no_answer_in_time_is_a_link_error():
    port = PtyPort()
    try:
        with BoardClient(port.slave_name, LinkStats([0])) as client, pytest.raises(LinkError, match="no complete survey"):
            client.scan(1, 128, timeout_s=0.2)
    finally:
        port.close()


# ----- the command -----

def test_scan_on_a_simulated_board_prints_bars_and_writes_json_and_a_plot(tmp_path, capsys):
    out, png = tmp_path / "scan.json", tmp_path / "scan.png"
    assert main(["scan", "--port", "sim://?robots=1&interferers=wifi:ch=6,duty=1", "--sweeps", "2",
                 "--json", str(out), "--plot", str(png)]) == 0
    printed = capsys.readouterr().out.splitlines()
    assert printed[-1].startswith("busy (>= 10% of sweeps): 26-48;")
    doc = json.loads(out.read_text())
    assert doc["sweeps"] == 2 and doc["busy_ranges"] == [[26, 48]]
    assert not set(doc["recommended"]) & set(range(25, 50))
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("argv", [
    ["scan", "--sweeps", "0"],
    ["scan", "--sweeps", "x"],
    ["scan", "--dwell", "39"],
    ["scan", "--recommend", "9"],
    ["scan", "--team-key", "300"],
    ["scan", "--plot", "/nonexistent/x.png"],
    ["scan", "--timeout", "0"],
])
def test_bad_scan_arguments_are_one_line_and_exit_2(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("basestation: ")


@pytest.mark.parametrize("port", ["{tmp}/no-board", "sim://?interferers=wifi:ch=66"])
def test_a_board_that_cannot_be_reached_is_one_line_and_exit_1(tmp_path, capsys, port):
    assert main(["scan", "--port", port.format(tmp=tmp_path), "--sweeps", "1"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("basestation: cannot open ")
