"""`mrl-sim match --view`: the match's states as the live view streams them, over a real WebSocket
during a short scene; nothing built while nobody watches; the option's usage errors."""

from __future__ import annotations

import asyncio
import json
import socket
import threading
from typing import Any

import aiohttp
import pytest

from host_ai.cli import load_frames
from host_ai.replay_view import replay_source
from sim.match import Match, MatchConfig
from sim.match import main as match_main
from sim.view_feed import serve_match

ROBOTS = 4


@pytest.fixture(scope="module")
def watched(tmp_path_factory) -> dict[str, Any]:
    """A short scene, recorded, with one WebSocket client reading every state it is sent."""
    record = tmp_path_factory.mktemp("view") / "run.jsonl"
    match = Match(MatchConfig(robots=ROBOTS, opponents=3, duration_s=1.5, record=record))
    server = serve_match(match, "127.0.0.1", 0)
    got: list[dict[str, Any]] = []
    connected = threading.Event()

    async def read() -> None:
        async with aiohttp.ClientSession() as session, session.ws_connect(server.url + "ws") as ws:
            connected.set()
            async for message in ws:
                got.append(json.loads(message.data))
                if got[-1]["type"] == "state":  # read: the next may come (the page does the same)
                    await ws.send_str(json.dumps({"cmd": "ack", "seq": got[-1]["seq"]}))

    reader = threading.Thread(target=lambda: asyncio.run(read()))
    reader.start()
    try:
        assert connected.wait(10)
        summary = match.run()
    finally:
        server.close()  # ends the reader's socket
        reader.join(10)
    return {"summary": summary, "states": [m for m in got if m["type"] == "state"], "hello": got[0],
            "report": server.report(), "record": record}


def test_the_view_is_sent_states_through_the_scene(watched):
    times = [s["t"] for s in watched["states"]]
    assert len(times) > 10 and times == sorted(times)
    assert times[-1] > 1.0


def test_each_state_has_every_robot_with_its_role_and_the_ball(watched):
    last = watched["states"][-1]
    assert [r["id"] for r in last["ours"]] == list(range(ROBOTS))
    assert all(r["role"] for r in last["ours"])
    assert [r["id"] for r in last["theirs"]] == [0, 1, 2]
    assert last["ball"]["vx"] is not None


def test_the_radio_panel_has_a_row_per_robot_and_the_ai_its_frame_time(watched):
    last = watched["states"][-1]
    assert [row["id"] for row in last["radio"]["robots"]] == list(range(ROBOTS))
    assert last["radio"]["cycle_hz"] > 0
    assert last["ai"]["frame_ms"] > 0 and last["ai"]["last_ms"] > 0 and last["ai"]["frames"] > 0


def test_the_hello_carries_the_one_field_and_our_colour(watched):
    assert watched["hello"]["field"]["length_m"] == 12.0
    assert watched["hello"]["colors"] == {"ours": "yellow", "theirs": "blue"}


def test_the_record_keeps_the_panels_and_the_replay_shows_the_radio_on_every_frame(watched):
    frames = load_frames(watched["record"])
    assert all(f["panels"]["game"] == "running" for f in frames)
    kept = [f for f in frames if "radio" in f["panels"]]
    assert 4 <= len(kept) < len(frames) / 4  # every 0.25 s of the 1.5 s, not every frame
    states = replay_source(frames, "test").states
    assert all([row["id"] for row in s["radio"]["robots"]] == list(range(ROBOTS)) for s in states)
    assert any(s["active"] is not None for s in states)


def test_nothing_is_built_while_nobody_watches():
    match = Match(MatchConfig(robots=2, opponents=0, duration_s=0.3))
    server = serve_match(match, "127.0.0.1", 0)
    try:
        match.run()
    finally:
        server.close()
    assert server.published == 0


def test_the_option_prints_the_url_and_the_scene_plays(capsys):
    assert match_main(["--robots", "2", "--opponents", "0", "--duration", "0.3", "--plain", "--view", "127.0.0.1:0"]) == 0
    out = capsys.readouterr().out
    assert "view: http://127.0.0.1:" in out


@pytest.mark.parametrize("address", ["nowhere", "127.0.0.1:70000"])
def test_a_bad_view_address_is_one_line_and_exit_2(address, capsys):
    assert match_main(["--view", address]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_a_view_address_in_use_is_one_line_and_exit_1(capsys):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert match_main(["--robots", "2", "--duration", "0.2", "--plain", "--view", f"127.0.0.1:{port}"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot serve the view" in err[0]
