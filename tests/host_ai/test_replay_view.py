"""`host-ai replay FILE --view`: a checked record served as a replay, the command serving until
SIGINT, and its usage errors."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import urllib.request
from pathlib import Path

import pytest

from host_ai.cli import ReplayError, load_frames, main
from host_ai.replay_view import replay_source


def _record(tmp_path: Path, times: list[float]) -> Path:
    path = tmp_path / "run.jsonl"
    path.write_text("".join(json.dumps({"t": t, "ball": [0.0, 0.0], "ours": {"1": [t, 0.0, 0.0]},
                                        "theirs": {"0": [1.0, 1.0]}}) + "\n" for t in times))
    return path


def test_a_record_becomes_a_replay_in_time_order(tmp_path):
    source = replay_source(load_frames(_record(tmp_path, [0.5, 0.0, 1.0])), "test")
    assert source.hello["replay"] == {"t0": 0.0, "t1": 1.0, "count": 3}
    assert [s["ours"][0]["x"] for s in source.states] == [0.0, 0.5, 1.0]


def test_replay_needs_png_or_view(tmp_path, capsys):
    assert main(["replay", str(_record(tmp_path, [0.0]))]) == 2
    assert "--png FILE, --view" in capsys.readouterr().err


def test_a_bad_view_address_is_one_line_and_exit_2(tmp_path, capsys):
    assert main(["replay", str(_record(tmp_path, [0.0])), "--view", "a:b"]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_the_command_serves_the_page_until_sigint(tmp_path):
    record = _record(tmp_path, [0.0, 1.0])
    process = subprocess.Popen([sys.executable, "-m", "host_ai.cli", "replay", str(record), "--view", "127.0.0.1:0"],
                               stdout=subprocess.PIPE, text=True)
    try:
        line = process.stdout.readline()
        assert line.startswith("view: http://127.0.0.1:")
        url = line.split()[1]
        with urllib.request.urlopen(url, timeout=10) as response:
            page = response.read().decode()
        process.send_signal(signal.SIGINT)
        assert process.wait(20) == 0
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert "view.js" in page


RADIO = {"cycle_hz": 300.0, "loss_pct": 0.5, "channel": 76, "robots": [
    {"id": 1, "loss_pct": 0.5, "rate_hz": 300.0, "latency_p95_ms": 0.5, "battery_v": 16.0, "fault": "ok"}]}


def test_the_replay_carries_the_last_radio_panel_forward(tmp_path):
    path = _record(tmp_path, [0.0, 0.5, 1.0])
    lines = path.read_text().splitlines()
    first = json.loads(lines[0])
    first["panels"] = {"radio": RADIO, "game": "stop", "active": None, "referee": None, "fouls": None}
    path.write_text("\n".join([json.dumps(first), *lines[1:]]) + "\n")
    states = replay_source(load_frames(path), "test").states
    assert [s["radio"] for s in states] == [RADIO] * 3
    assert [s["game"] for s in states] == ["stop", None, None]


@pytest.mark.parametrize(("panels", "error"), [
    ({"weather": 1}, "not a panel of the view"),
    ({"radio": {"cycle_hz": 1.0, "loss_pct": None, "robots": 3}}, "panels.radio.robots must be a list"),
    ({"radio": {**RADIO, "robots": [{**RADIO["robots"][0], "fault": 7}]}}, "panels.radio.robots[0].fault"),
    ({"referee": {"stage": "S", "command": "HALT", "score": [1]}}, "panels.referee.score"),
    ({"active": {"id": 1, "kind": "shoot", "target": [1.0, "x"]}}, "panels.active.target[1]"),
    ({"fouls": True}, "panels.fouls must be an integer"),
    ([], "panels must be an object"),
])
def test_a_frame_with_a_bad_panel_is_a_replay_error_naming_it(tmp_path, panels, error):
    line = {"t": 0.0, "ball": [0.0, 0.0], "ours": {}, "theirs": {}, "panels": panels}
    path = tmp_path / "bad.jsonl"
    path.write_text(json.dumps(line) + "\n")
    with pytest.raises(ReplayError, match=re.escape(error)):
        load_frames(path)
