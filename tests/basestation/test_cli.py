"""The `basestation` command: one code path over a serial URL, its outputs, its one-line errors."""

import json

import pytest

from basestation.cli import board_url, main
from sim.emulator import Emulator


def test_without_a_port_run_opens_the_simulator_with_its_robots_and_scheme():
    assert board_url(None, 3, "fast") == ("sim://?robots=3&scheme=fast", 3, "fast")
    assert board_url("sim://?loss=bern:0.1", 5, "one-by-one") == (
        "sim://?loss=bern:0.1&robots=5&scheme=one-by-one", 5, "one-by-one")
    # the URL's own settings win: one board, one robot count for the commands and the table
    assert board_url("sim://?robots=4&scheme=slotted", 5, "fast") == ("sim://?robots=4&scheme=slotted", 4, "slotted")
    assert board_url("/dev/ttyACM0", 5, "fast") == ("/dev/ttyACM0", 5, "fast")


def test_run_on_a_simulated_board_prints_the_table_and_the_link_and_writes_json(tmp_path, capsys):
    out = tmp_path / "run.json"
    assert main(["run", "--robots", "3", "--port", "sim://?loss=bern:0.1&seed=2", "--duration", "0.6",
                 "--plain", "--json", str(out)]) == 0
    snap = json.loads(out.read_text())
    assert len(snap["robots"]) == 3 and snap["lost"] > 0 and snap["received"] > 0
    assert snap["link"]["sets_delivered"] > 10 and snap["link"]["frames_in"] > snap["sent"]
    printed = capsys.readouterr().out
    assert "| robot | loss % |" in printed and "command sets: sent" in printed


def test_run_against_the_emulator_over_a_pty(tmp_path, capsys):
    path = tmp_path / "board"
    with Emulator(path, "fast", 3):
        assert main(["run", "--robots", "3", "--scheme", "fast", "--port", str(path), "--duration", "0.5",
                     "--plain"]) == 0
    out = capsys.readouterr().out
    assert "command sets: sent" in out and "dropped 0" in out


@pytest.mark.parametrize("argv", [
    ["run", "--robots", "17"],
    ["run", "--scheme", "smoke"],
    ["run", "--duration", "nan"],
    ["run", "--loss", "bern:0.1"],  # simulator settings belong in the sim:// URL
    ["run", "--port", "sim://?robots=40"],
    ["run", "--port", "sim://?scheme=smoke"],
    ["bench"],  # the rate benchmark is the simulator's (mrl-sim bench)
    ["fly"],
])
def test_bad_arguments_are_one_line_and_exit_2(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("basestation: ")


@pytest.mark.parametrize("port", ["{tmp}/no-board", "sim://?loss=bern:2", "sim://?colour=red", "sim://nobody"])
def test_a_port_that_cannot_be_opened_is_one_line_naming_it_and_exit_1(tmp_path, capsys, port):
    port = port.format(tmp=tmp_path)
    assert main(["run", "--port", port, "--duration", "0.2"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("basestation: cannot open ")
    assert port.split("?")[0] in err[0]
