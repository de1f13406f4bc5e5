"""The `basestation` command: one code path over a serial URL, its outputs, its one-line errors."""

import json
import math
import signal
import subprocess
import sys
import threading
import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import basestation.cli
from basestation.cli import board_url, main
from basestation.cli_args import UsageError
from basestation.timing import SCHEMES
from protocol.addresses import TEAM_KEY_MAX
from sim.emulator import Emulator


def test_without_a_port_run_opens_the_simulator_with_its_robots_and_scheme():
    assert board_url(None, 3, "fast") == ("sim://?robots=3&scheme=fast", 3, "fast")
    assert board_url("sim://?loss=bern:0.1", 5, "one-by-one") == (
        "sim://?loss=bern:0.1&robots=5&scheme=one-by-one", 5, "one-by-one")
    # the URL's own settings win: one board, one robot count for the commands and the table
    assert board_url("sim://?robots=4&scheme=slotted", 5, "fast") == ("sim://?robots=4&scheme=slotted", 4, "slotted")
    assert board_url("/dev/ttyACM0", 5, "fast") == ("/dev/ttyACM0", 5, "fast")


def test_a_team_key_goes_into_the_simulated_boards_url_and_is_refused_for_a_device():
    assert board_url(None, 3, "fast", 0x41) == ("sim://?robots=3&scheme=fast&team=65", 3, "fast")
    assert board_url("sim://?team=7", 3, "fast", 9)[0] == "sim://?team=7&robots=3&scheme=fast"  # the URL's wins
    with pytest.raises(UsageError, match="its image"):
        board_url("/dev/ttyACM0", 5, "fast", 7)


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


def test_a_board_killed_mid_run_is_named_in_the_summary_and_the_exit_status_is_1(tmp_path, capsys):
    path = tmp_path / "board"
    out = tmp_path / "run.json"
    emulator = Emulator(path, "fast", 3).start()
    killer = threading.Timer(0.8, emulator.stop)
    killer.start()
    try:
        status = main(["run", "--robots", "3", "--scheme", "fast", "--port", str(path), "--duration", "2.5",
                       "--plain", "--json", str(out)])
    finally:
        killer.join()
        emulator.stop()
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert status == 1
    assert len(err) == 1 and "not back" in err[0]
    snap = json.loads(out.read_text())
    assert snap["board"]["lost_since_s"] is not None
    assert snap["present_s"] < snap["elapsed_s"] - 1.0  # rates over the time the board was there
    assert "board lost at" in captured.out


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_ends_the_run_with_its_summary_and_json(tmp_path, signum):
    out = tmp_path / "run.json"
    process = subprocess.Popen(
        [sys.executable, "-m", "basestation", "run", "--robots", "2", "--duration", "60", "--plain",
         "--json", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        time.sleep(2.0)
        process.send_signal(signum)
        stdout, stderr = process.communicate(timeout=15)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    assert process.returncode == 128 + signum
    assert "command sets: sent" in stdout and "Traceback" not in stderr
    assert stderr.strip().splitlines() == [f"basestation: stopped by {signal.Signals(signum).name}"]
    assert json.loads(out.read_text())["interrupted"] == signal.Signals(signum).name


@pytest.mark.parametrize("argv", [
    ["run", "--json", "/nonexistent/dir/x.json"],
    ["run", "--json", "{tmp}"],  # a directory
    ["run", "--port", ""],
    ["run", "--port", "   "],
    ["run", "--duration", "inf"],
    ["run", "--duration", "-1"],
    ["run", "--duration", "0"],
    ["run", "--robots", "0"],
    ["run", "--robots", ""],
    ["run", "--robots", "x"],
    ["run", "--team-key", "256"],
    ["run", "--team-key", "x"],
    ["run", "--team-key", "7", "--port", "/dev/ttyACM0"],
    ["run", "--port", "sim://?team=-1"],
])
def test_bad_arguments_are_refused_in_one_line_before_anything_starts(tmp_path, capsys, argv):
    argv = [arg.format(tmp=tmp_path) for arg in argv]
    started = time.monotonic()
    assert main(argv) == 2
    assert time.monotonic() - started < 1.0  # refused before the run, not after it
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("basestation: ")


VALUES = st.sampled_from([
    "", " ", "0", "-1", "1", "3", "16", "17", "1e308", "inf", "nan", "0.2", "x", "fast", "smoke",
    "one-by-one", "broadcast", "sim://", "sim://?robots=40", "sim://?robots=3&scheme=slotted",
    "sim://?scheme=smoke", "/nonexistent/dir/f", "{tmp}", "{tmp}/out.json", "é", "0x32", "255", "256",
    "sim://?team=0x10", "sim://?team=300",
])
OPTIONS = ["--port", "--robots", "--scheme", "--duration", "--json", "--team-key"]


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(OPTIONS), VALUES), max_size=4), st.booleans())
def test_any_run_arguments_are_one_line_and_exit_2_or_checked_values(tmp_path_factory, pairs, plain):
    tmp = tmp_path_factory.mktemp("args")
    argv = ["run"] + [part.replace("{tmp}", str(tmp)) for pair in pairs for part in pair]
    argv += ["--plain"] if plain else []
    started, errors = [], []
    with pytest.MonkeyPatch.context() as patch:
        # What would run is replaced by a recorder: this is about the arguments, not the run.
        patch.setattr(basestation.cli, "cmd_run", lambda args: started.append(args) or 0)
        patch.setattr("sys.stderr", type("Err", (), {"write": lambda self, t: errors.append(t),
                                                     "flush": lambda self: None})())
        status = main(argv)
    if status != 0:
        lines = "".join(errors).strip().splitlines()
        assert status == 2 and len(lines) == 1 and lines[0].startswith("basestation: "), (argv, lines)
        assert not started
        return
    (args,) = started
    assert math.isfinite(args.duration) and args.duration > 0
    assert args.port is None or args.port.strip()
    assert args.json is None or (args.json.parent.is_dir() and not args.json.is_dir())
    url, robots, scheme = board_url(args.port, args.robots, args.scheme, args.team_key)
    assert 1 <= robots <= 16 and scheme in SCHEMES
    assert args.team_key is None or 0 <= args.team_key <= TEAM_KEY_MAX
