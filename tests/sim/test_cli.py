"""The `mrl-sim` command: the rate benchmark beside the paper's Table 1, and its one-line errors."""

import json
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import sim.cli
import sim.match
from protocol.addresses import TEAM_KEY_MAX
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
    # issue 15: each of these was a traceback, a run that ended in one, or an empty run
    ["bench", "--seconds", "inf"],
    ["bench", "--plot", "x.xyz"],
    ["bench", "--robots", ""],
    ["bench", "--schemes", ""],
    ["bench", "--json", "/nonexistent/dir/x.json"],
    ["match", "--duration", "nan"],
    ["match", "--duration", "inf"],
    ["match", "--duration", "-1"],
    ["match", "--record", "/nonexistent/dir/x.jsonl"],
    ["match", "--json", "/nonexistent/dir/x.json"],
    ["emulate", "--path", "/nonexistent/dir/board"],
    ["emulate", "--duration", "-1"],
    ["emulate", "--team-key", "256"],
    ["emulate", "--team-key", "-1"],
    ["match", "--team-key", "x"],
    ["match", "--team-key", "7", "--simulator", "grsim://127.0.0.1:20011"],
])
def test_bad_arguments_are_one_line_and_exit_2(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("mrl-sim")


HOSTILE_VALUES = st.sampled_from([
    "", " ", "0", "-1", "1", "2", "8", "16", "17", "1e308", "inf", "-inf", "nan", "0.05", "x", "8,11",
    "8,,", ",", "fast", "smoke", "fast,slotted", "bern:0.1", "bern:2", "ge:0.05", "mrl-2020", "wifi",
    "/nonexistent/dir/f", "{tmp}", "{tmp}/out.json", "{tmp}/out.png", "{tmp}/out.xyz", "\x00", "é",
])
OPTIONS = {
    "bench": ["--robots", "--schemes", "--profile", "--loss", "--seconds", "--seed", "--json", "--plot"],
    "emulate": ["--path", "--robots", "--scheme", "--profile", "--loss", "--seed", "--duration", "--team-key"],
    "match": ["--robots", "--opponents", "--scheme", "--profile", "--loss", "--seed", "--duration",
              "--record", "--json", "--team-key"],
}


@settings(max_examples=150, deadline=None)
@given(st.sampled_from(sorted(OPTIONS)).flatmap(lambda command: st.tuples(
    st.just(command), st.lists(st.tuples(st.sampled_from(OPTIONS[command]), HOSTILE_VALUES), max_size=4))))
def test_any_arguments_are_either_one_line_and_exit_2_or_checked_values(tmp_path_factory, drawn):
    command, pairs = drawn
    tmp = tmp_path_factory.mktemp("args")
    argv = [command] + [part.replace("{tmp}", str(tmp)) for pair in pairs for part in pair]
    started = []
    patch = pytest.MonkeyPatch()
    # What would run is replaced by a recorder: this is about the arguments, not the runs.
    patch.setattr(sim.cli, "cmd_bench", lambda args: started.append(args) or 0)
    patch.setattr(sim.cli, "cmd_emulate", lambda args: started.append(args) or 0)
    patch.setattr(sim.match, "_play", lambda args: started.append(args) or 0)
    try:
        with pytest.MonkeyPatch.context() as streams:
            errors = []
            streams.setattr("sys.stderr", type("Err", (), {"write": lambda self, t: errors.append(t),
                                                            "flush": lambda self: None})())
            status = main(argv)
    finally:
        patch.undo()
    if status != 0:
        lines = "".join(errors).strip().splitlines()
        assert status == 2 and len(lines) == 1 and lines[0].startswith("mrl-sim"), (argv, lines)
        assert not started
        return
    (args,) = started
    for name in ("seconds", "duration"):
        value = getattr(args, name, None)
        assert value is None or (math.isfinite(value) and value > 0)
    for name in ("json", "plot", "record"):
        path = getattr(args, name, None)
        assert path is None or (path.parent.is_dir() and not path.is_dir())
    team_key = getattr(args, "team_key", 0)
    assert type(team_key) is int and 0 <= team_key <= TEAM_KEY_MAX


def test_an_output_path_that_cannot_be_written_is_refused_before_the_run(tmp_path, capsys):
    assert main(["bench", "--robots", "8", "--schemes", "fast", "--seconds", "0.05",
                 "--json", str(tmp_path / "no" / "dir.json")]) == 2
    captured = capsys.readouterr()
    assert len(captured.err.strip().splitlines()) == 1 and "| fast |" not in captured.out
