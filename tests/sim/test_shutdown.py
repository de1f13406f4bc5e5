"""Clean ends and files never destroyed (issue 15): the emulator replaces only its own kind of link
and leaves nothing behind; `mrl-sim emulate` and `mrl-sim match` stop on SIGINT and SIGTERM with
their summary and files written and no child left; a killed match takes its planner with it."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sim.emulator import Emulator, PtyPort


def _children(pid: int) -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid and fields[0] != "Z":
                found.append(int(entry.name))
    return found


def _alive(pid: int) -> bool:
    try:
        return (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _wait_gone(pids: list[int], timeout_s: float = 10.0) -> list[int]:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and any(_alive(pid) for pid in pids):
        time.sleep(0.05)
    return [pid for pid in pids if _alive(pid)]


def test_the_emulator_refuses_a_regular_file_and_leaves_it_as_it_was(tmp_path):
    path = tmp_path / "notes.txt"
    path.write_text("keep me")
    with pytest.raises(FileExistsError, match="not this emulator's link"):
        Emulator(path, "fast", 2)
    assert path.read_text() == "keep me" and not path.is_symlink()


def test_the_emulator_refuses_a_directory_and_leaves_no_temporary_link(tmp_path):
    path = tmp_path / "boards"
    path.mkdir()
    with pytest.raises(FileExistsError):
        Emulator(path, "fast", 2)
    assert path.is_dir() and sorted(p.name for p in tmp_path.iterdir()) == ["boards"]


def test_the_emulator_refuses_a_live_link_that_is_not_its_own(tmp_path):
    other = PtyPort()  # another emulator's pty, say
    try:
        path = tmp_path / "board"
        path.symlink_to(other.slave_name)
        with pytest.raises(FileExistsError):
            Emulator(path, "fast", 2)
        assert os.readlink(path) == other.slave_name
    finally:
        other.close()


def test_the_emulator_replaces_a_dangling_pty_link_a_killed_emulator_left(tmp_path):
    path = tmp_path / "board"
    stale = PtyPort()
    path.symlink_to(stale.slave_name)
    stale.close()  # the emulator behind it is gone (its pty with it)
    if path.exists():  # the pty's number was taken again at once: not a dangling link after all
        pytest.skip("pty number reused")
    emulator = Emulator(path, "fast", 2)
    try:
        assert path.exists() and os.readlink(path) == emulator.uart.port.slave_name  # live, its own
    finally:
        emulator.stop()
    assert not path.is_symlink()


def test_vanishing_leaves_a_path_someone_else_has_taken(tmp_path):
    path = tmp_path / "board"
    emulator = Emulator(path, "fast", 2)
    path.unlink()
    path.write_text("someone else's")
    emulator.vanish()
    assert path.read_text() == "someone else's"


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_emulate_stops_on_a_signal_with_its_summary_and_removes_its_link(tmp_path, signum):
    path = tmp_path / "board"
    process = subprocess.Popen([sys.executable, "-m", "sim", "emulate", "--path", str(path), "--robots", "2"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert process.stdout.readline().startswith("board emulator on ")
        assert path.is_symlink()
        process.send_signal(signum)
        out, err = process.communicate(timeout=10)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    assert process.returncode == 0
    assert f"stopped by {signal.Signals(signum).name}" in out and "Traceback" not in err
    assert not path.is_symlink() and not path.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def _start_match(tmp_path: Path) -> tuple[subprocess.Popen, Path, Path]:
    record, summary = tmp_path / "match.jsonl", tmp_path / "summary.json"
    process = subprocess.Popen(
        [sys.executable, "-m", "sim", "match", "--duration", "600", "--plain", "--robots", "3",
         "--opponents", "3", "--record", str(record), "--json", str(summary)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not (record.exists() and record.stat().st_size > 10_000):
        if process.poll() is not None:
            break
        time.sleep(0.1)
    return process, record, summary


def test_a_match_stopped_by_sigterm_prints_its_summary_writes_its_files_and_stops_its_planner(tmp_path):
    process, record, summary = _start_match(tmp_path)
    try:
        children = _children(process.pid)
        assert children  # the planner service
        process.send_signal(signal.SIGTERM)
        out, err = process.communicate(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    assert process.returncode == 128 + signal.SIGTERM
    assert "simulated" in out and "Traceback" not in err
    assert err.strip().splitlines() == ["mrl-sim match: stopped by SIGTERM"]
    assert json.loads(summary.read_text())["interrupted"] == "SIGTERM"
    lines = record.read_text().splitlines()
    assert lines and all(json.loads(line) for line in lines)  # every line whole
    assert _wait_gone(children) == []


def test_a_killed_match_takes_its_planner_with_it(tmp_path):
    process, _, _ = _start_match(tmp_path)
    try:
        children = _children(process.pid)
        assert children
        process.kill()
        process.communicate(timeout=10)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    left = _wait_gone(children)
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    assert left == []
