"""The `mrl-sim` command: the rate benchmark beside the paper's Table 1, and its one-line errors."""

import json

import pytest

from sim.cli import main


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


@pytest.mark.parametrize("argv", [
    ["bench", "--schemes", "smoke"],
    ["bench", "--robots", "8,x"],
    ["bench", "--robots", "17"],
    ["bench", "--loss", "bern:2"],
    ["bench", "--profile", "wifi"],
    ["emulate", "--seed", "x"],
    ["match", "--robots", "12"],
    ["fly"],
])
def test_bad_arguments_are_one_line_and_exit_2(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("mrl-sim")


def test_a_plot_that_cannot_be_written_is_one_line_and_exit_1(tmp_path, capsys):
    assert main(["bench", "--robots", "8", "--schemes", "fast", "--seconds", "0.05",
                 "--json", str(tmp_path / "no" / "dir.json")]) == 1
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
