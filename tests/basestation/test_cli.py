"""The `basestation` command: its outputs, its JSON, and its one-line errors."""

import json

import pytest

from basestation.cli import main
from sim.emulator import Emulator


def test_bench_writes_the_rows_with_the_papers_figures(tmp_path, capsys):
    out = tmp_path / "bench.json"
    plot = tmp_path / "bench.png"
    code = main(["bench", "--robots", "8,11", "--schemes", "one-by-one,fast", "--profile", "mrl-2020",
                 "--seconds", "0.3", "--json", str(out), "--plot", str(plot)])
    assert code == 0
    data = json.loads(out.read_text())
    assert data["profile"] == "mrl-2020"
    rows = {(r["scheme"], r["robots"]): r for r in data["rows"]}
    assert set(rows) == {("one-by-one", 8), ("one-by-one", 11), ("fast", 8), ("fast", 11)}
    assert rows[("one-by-one", 11)]["paper_hz"] == 84 and rows[("fast", 11)]["paper_hz"] is None
    assert rows[("fast", 11)]["rate_hz"] > rows[("one-by-one", 11)]["rate_hz"]
    assert plot.stat().st_size > 10_000
    assert "| one-by-one | 11 |" in capsys.readouterr().out


def test_run_on_the_simulator_prints_the_table_and_writes_json(tmp_path, capsys):
    out = tmp_path / "run.json"
    assert main(["run", "--robots", "3", "--duration", "0.3", "--loss", "bern:0.1", "--plain", "--json", str(out)]) == 0
    snap = json.loads(out.read_text())
    assert len(snap["robots"]) == 3 and snap["lost"] > 0
    assert "| robot | loss % |" in capsys.readouterr().out


def test_run_against_the_emulator_over_a_pty(tmp_path, capsys):
    path = tmp_path / "board"
    with Emulator(path, "fast", 3):
        assert main(["run", "--robots", "3", "--scheme", "fast", "--port", str(path), "--duration", "0.5",
                     "--plain"]) == 0
    out = capsys.readouterr().out
    assert "command sets: sent" in out and "dropped 0" in out


@pytest.mark.parametrize("argv", [
    ["run", "--robots", "17"],
    ["run", "--loss", "bern:2"],
    ["run", "--profile", "wifi"],
    ["bench", "--schemes", "smoke"],
    ["bench", "--robots", "8,x"],
    ["fly"],
])
def test_bad_arguments_are_one_line_and_exit_2(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("basestation: ")


def test_an_unreachable_port_is_one_line_naming_it_and_exit_1(tmp_path, capsys):
    missing = str(tmp_path / "no-board")
    assert main(["run", "--port", missing, "--duration", "0.2"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and missing in err[0]
