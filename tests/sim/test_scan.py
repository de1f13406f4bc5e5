"""The channel survey on the simulator (`mrl-sim scan`, sim.scan): the board's portable survey on
a simulated board node reads the interferers where they are, and recommends around them."""

import json

import pytest

from basestation.board.scan import ScanService
from basestation.scan import recommend
from protocol.addresses import channel_plan
from sim.board import SimSystem
from sim.cli import bench_rows, main
from sim.scan import simulate_scan

WIFI_6 = range(26, 49)  # 2437 MHz +- 11 MHz


def test_a_wifi_interferer_on_channel_6_reads_high_on_26_to_48_and_nowhere_else():
    result = simulate_scan("wifi:ch=6,duty=0.5", sweeps=100)
    inside = [result.fractions[c] for c in WIFI_6]
    outside = [f for c, f in enumerate(result.fractions) if c not in WIFI_6]
    assert min(inside) > 0.3 and sum(inside) / len(inside) > 0.45  # duty 0.5, and a frame starting in the dwell
    assert max(outside) == 0.0
    assert result.busy_ranges() == [(26, 48)]
    chosen = recommend(result, channel_plan(), 3)
    assert not set(chosen) & set(range(25, 50))  # outside it, and not next to it


def test_a_clean_band_reads_nothing():
    assert sum(simulate_scan(None, sweeps=5).hits) == 0


def test_another_teams_base_reads_on_its_one_channel():
    result = simulate_scan("base:ch=40,period=400", sweeps=50)
    assert [c for c, f in enumerate(result.fractions) if f] == [40]
    assert result.fractions[40] > 0.3


def test_the_survey_starts_when_asked_and_sees_an_interferer_switched_on_before():
    assert sum(simulate_scan("wifi:ch=1,duty=1,on=0.5", sweeps=3).hits) == 0
    late = simulate_scan("wifi:ch=1,duty=1,on=0.5", sweeps=3, start_s=0.6)
    assert late.busy_ranges() == [(1, 23)] and late.fractions[10] == 1.0


def test_mrl_sim_scan_prints_the_bars_and_writes_json(tmp_path, capsys):
    out = tmp_path / "scan.json"
    assert main(["scan", "--interferers", "wifi:ch=6,duty=0.5", "--sweeps", "20", "--json", str(out)]) == 0
    assert capsys.readouterr().out.splitlines()[-1].startswith("busy (>= 10% of sweeps): 26-48;")
    doc = json.loads(out.read_text())
    assert doc["busy_ranges"] == [[26, 48]] and doc["plan"] == channel_plan()


@pytest.mark.parametrize("argv", [
    ["scan", "--interferers", "wifi:ch=66"],
    ["scan", "--interferers", "laser:on=1"],
    ["scan", "--start", "-1"],
    ["scan", "--sweeps", "0"],
    ["scan", "--profile", "nope"],
])
def test_bad_scan_arguments_are_one_line_and_exit_2(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("mrl-sim: ")


def test_the_rate_bench_takes_interferers_on_its_air():
    clean, jammed = (bench_rows(["fast"], [3], "nrf24-2mbps", "none", 0.3, 0, spec)[0]
                     for spec in ("none", "base:ch=100,period=400"))
    # the base jams channel 100 until channel agility moves the team (about 30 ms in): loss shows
    assert clean["loss"] == 0.0 and jammed["loss"] > 0.02


@pytest.mark.parametrize("scheme", ["broadcast", "one-by-one", "fast", "slotted"])
def test_a_survey_between_cycles_keeps_every_schemes_accounting_exact(scheme):
    system = SimSystem(scheme, 4)
    service = ScanService(system.board.radio, system.board.clock, system.board.timer, system.scheduler)
    system.run_for(0.05)
    done = []
    assert service.request(3, 128, done.append) == 0
    system.run_for(0.2)
    assert done and done[0].sweeps_done == 3 and system.scheduler.running
    cycles_after = system.scheduler.cycles
    snap = system.run_for(0.1)
    assert system.scheduler.cycles > cycles_after  # it serves the robots again
    if scheme == "broadcast":
        return  # no replies: nothing to account
    for robot in snap["robots"]:
        assert robot["sent"] == robot["received"] + robot["lost"] + robot["pending"]
        assert robot["pending"] <= 1 and robot["lost_by_cause"]["outage"] == 0
