"""The view in a real browser (headless Chromium over the DevTools protocol): the page during a
short simulated match and during a replay, checked as a person would look at it: robots drawn
where the state says (pixels of the screenshot at positions worked out from the field and the
canvas's box), every robot in the radio panel, the slider moving the replay. The screenshots are
kept under build/view/ (CI's artifacts). Skipped, saying so, where Chromium is not installed."""

from __future__ import annotations

import asyncio
import json
import threading
from pathlib import Path
from typing import Any

import aiohttp
import pytest

from host_ai.cli import load_frames
from host_ai.field import Field
from host_ai.replay_view import serve_replay
from sim.match import Match, MatchConfig
from sim.view_feed import serve_match
from tests.view import pixels
from tools.chromium import CHROMIUM, MISSING, Chromium
from view import state as vs
from view.server import WINDOW, LiveSource, ViewServer

pytestmark = pytest.mark.skipif(CHROMIUM is None, reason=MISSING)

BUILD = Path(__file__).resolve().parents[2] / "build" / "view"
BOX = ("(() => { const r = document.getElementById('field').getBoundingClientRect();"
       " return {x: r.x, y: r.y, width: r.width, height: r.height}; })()")
ROBOTS = 6


@pytest.fixture(scope="module")
def live() -> dict[str, Any]:
    """One short match with the page open: what the page showed (held still), its box, its radio
    panel's rows, the screenshot; then the page let go and the stream's next states."""
    match = Match(MatchConfig(robots=ROBOTS, opponents=ROBOTS, duration_s=4.0))
    server = serve_match(match, "127.0.0.1", 0)
    seen: dict[str, Any] = {"field": server.source.hello["field"]}
    runner = threading.Thread(target=lambda: seen.update(summary=match.run()))

    async def scenario() -> None:
        async with Chromium() as browser:
            page = await browser.open(server.url)
            await page.wait_for("window.view && view.hello !== null", 20)
            runner.start()
            await page.wait_for("view.shown && view.shown.t > 1.0 && view.shown.radio !== null", 120)
            await page.evaluate("document.getElementById('hold').click()")
            await page.wait_for("view.panelsShown === view.shown", 5)  # the tables are of the held state too
            seen["shown"] = json.loads(await page.evaluate("JSON.stringify(view.shown)"))
            seen["box"] = await page.evaluate(BOX)
            seen["radio_rows"] = await page.evaluate(
                "[...document.querySelectorAll('#radio-table tbody tr')].map(tr => Number(tr.dataset.robot))")
            seen["png"] = await page.screenshot(BUILD / "live.png")
            seen["held_t"] = await page.evaluate("view.shown.t")
            await page.evaluate("document.getElementById('hold').click()")
            seen["later_t"] = await page.wait_for(f"view.shown.t > {seen['held_t']} && view.shown.t", 60)
            seen["errors"] = page.console

    try:
        asyncio.run(scenario())
    finally:
        if runner.ident is not None:  # started
            runner.join(120)
        match.close()
        server.close()
    return seen


def test_the_live_page_draws_each_robot_where_the_state_says(live):
    img = pixels.image(live["png"])
    radius = pixels.pixels_per_m(live["field"], live["box"]) * live["field"]["robot_radius_m"]
    lone = pixels.lone_robots(live["shown"], 0.35)
    assert len(lone) >= ROBOTS  # most of the 12 stand apart
    for team, robot in lone:
        centre = pixels.to_pixel(live["field"], live["box"], robot["x"], robot["y"])
        colour = pixels.YELLOW if team == "ours" else pixels.BLUE
        assert pixels.disc_fraction(img, centre, 0.7 * radius, colour) > 0.6, (team, robot["id"], centre)


def test_the_live_page_lists_every_robot_in_the_radio_panel(live):
    assert live["radio_rows"] == list(range(ROBOTS))


def test_the_live_page_shows_the_roles_and_the_planned_paths(live):
    ours = live["shown"]["ours"]
    assert {r["role"] for r in ours} >= {"goalie", "active"}
    assert any(r["path"] for r in ours)


def test_the_live_page_goes_on_with_the_stream_after_a_hold(live):
    assert live["later_t"] > live["held_t"]
    assert live["errors"] == []


def test_the_match_with_a_page_open_plays_to_its_end(live):
    assert live["summary"]["simulated_s"] >= 3.9 or live["summary"]["outcome"]["goal"]
    assert live["summary"]["interrupted"] is None


# ----- the replay -----

def _record(path: Path) -> None:
    """A record in `mrl-sim match --record`'s format whose robots move on known lines: our robot
    k at (-4 + 2 t, 2 - 1.5 k), theirs standing at (3, +-2), the ball rolling along y = -3."""
    lines = []
    radio = {"cycle_hz": 300.0, "loss_pct": 1.0, "channel": 76, "robots": [
        {"id": k, "loss_pct": 1.0, "rate_hz": 300.0, "latency_p95_ms": 0.5, "battery_v": 16.0, "fault": "ok"}
        for k in range(3)]}
    for step in range(241):
        t = step / 60
        ours = {str(k): [round(-4 + 2 * t, 4), 2 - 1.5 * k, 0.0] for k in range(3)}
        lines.append(json.dumps({
            "t": round(t, 4), "ball": [round(0.5 * t, 4), -3.0], "ours": ours,
            "theirs": {"0": [3.0, 2.0], "1": [3.0, -2.0]},
            "roles": {"0": "active", "1": "attacker", "2": "defender"},
            "paths": {"0": [[round(-4 + 2 * t, 4), 2.0], [4.0, 2.0]]},
            "panels": {"game": "running", **({"radio": radio} if step % 15 == 0 else {})},
        }))
    path.write_text("\n".join(lines) + "\n")


def _at(t: float, k: int) -> tuple[float, float]:
    return -4 + 2 * t, 2 - 1.5 * k


@pytest.fixture(scope="module")
def replay(tmp_path_factory) -> dict[str, Any]:
    path = tmp_path_factory.mktemp("replay") / "run.jsonl"
    _record(path)
    server = serve_replay(load_frames(path), path, "127.0.0.1", 0)
    seen: dict[str, Any] = {"field": server.source.hello["field"]}

    async def scenario() -> None:
        async with Chromium() as browser:
            page = await browser.open(server.url)
            seen["first_t"] = await page.wait_for("window.view && view.shown && String(view.shown.t)", 20)
            await page.evaluate("(() => { const s = document.getElementById('slider'); s.value = 2.5;"
                                " s.dispatchEvent(new Event('input')); })()")
            await page.wait_for("Math.abs(view.shown.t - 2.5) < 0.02 && view.panelsShown === view.shown", 20)
            seen["shown"] = json.loads(await page.evaluate("JSON.stringify(view.shown)"))
            seen["box"] = await page.evaluate(BOX)
            seen["radio_rows"] = await page.evaluate(
                "[...document.querySelectorAll('#radio-table tbody tr')].map(tr => Number(tr.dataset.robot))")
            seen["png"] = await page.screenshot(BUILD / "replay.png")
            await page.evaluate("document.getElementById('play').click()")
            seen["played_to"] = await page.wait_for("view.shown.t > 2.8 && view.shown.t", 20)
            seen["slider_when_playing"] = float(await page.evaluate("document.getElementById('slider').value"))
            seen["shown_when_playing"] = await page.evaluate("view.shown.t")
            await page.evaluate("document.getElementById('play').click()")
            await page.wait_for("view.shown.replay.playing === false", 10)
            paused_t = await page.evaluate("view.shown.t")
            await asyncio.sleep(0.5)
            seen["paused"] = (paused_t, await page.evaluate("view.shown.t"))
            seen["errors"] = page.console

    try:
        asyncio.run(scenario())
    finally:
        server.close()
    return seen


def test_the_replay_starts_at_the_first_frame(replay):
    assert float(replay["first_t"]) == 0.0


def test_the_slider_moves_the_replay_and_the_robots_with_it(replay):
    img = pixels.image(replay["png"])
    field, box = replay["field"], replay["box"]
    radius = pixels.pixels_per_m(field, box) * field["robot_radius_m"]
    for k in range(3):
        now = pixels.to_pixel(field, box, *_at(2.5, k))
        before = pixels.to_pixel(field, box, *_at(0.0, k))
        assert pixels.disc_fraction(img, now, 0.7 * radius, pixels.YELLOW) > 0.6, k
        assert pixels.disc_fraction(img, before, 0.7 * radius, pixels.YELLOW) == 0.0, k
    for y in (2.0, -2.0):
        assert pixels.disc_fraction(img, pixels.to_pixel(field, box, 3.0, y), 0.7 * radius, pixels.BLUE) > 0.6


def test_the_replay_lists_the_recorded_radio_panel(replay):
    assert replay["radio_rows"] == [0, 1, 2]


def test_play_advances_the_replay_and_the_slider_follows(replay):
    assert replay["played_to"] > 2.8
    assert abs(replay["slider_when_playing"] - replay["shown_when_playing"]) < 0.05


def test_pause_holds_the_replay_still(replay):
    before, after = replay["paused"]
    assert before == after
    assert replay["errors"] == []


# ----- the page's connection -----

def test_the_page_reconnects_by_itself_and_is_served_while_another_client_sends_garbage():
    """A page open on a server that goes away and comes back on the same port shows the new
    server's states; a client sending garbage, unknown commands and a huge message beside it is
    answered or closed while the page keeps being served."""
    def a_state(n: int) -> dict[str, Any]:
        return vs.state(n / 10, [vs.robot(1, (n / 10, 0.0), 0.0, "active")], [], (0.0, 0.0))

    hello = vs.hello("live", "reconnect", Field(), "yellow", 30.0)
    first = ViewServer(LiveSource(hello), "127.0.0.1", 0).start()
    port = first.port

    async def misbehave(url: str) -> list[Any]:
        answers = []
        async with aiohttp.ClientSession() as session, session.ws_connect(url + "ws") as ws:
            await ws.receive(10)  # the hello
            for text in ("garbage {", '{"cmd": "self-destruct"}'):
                await ws.send_str(text)
                answers.append(json.loads((await ws.receive(10)).data)["type"])
            await ws.send_str("x" * 10_000)
            while (await ws.receive(10)).type == aiohttp.WSMsgType.TEXT:
                pass
            answers.append(ws.close_code)
        return answers

    async def scenario() -> dict[str, Any]:
        seen: dict[str, Any] = {}
        async with Chromium() as browser:
            page = await browser.open(first.url)
            await page.wait_for("window.view && view.hello !== null", 20)
            first.publish(a_state(1))
            await page.wait_for("view.shown && view.shown.t === 0.1", 20)
            first.close()
            seen["lost"] = await page.wait_for("document.getElementById('status').textContent.includes('lost')"
                                               " && document.getElementById('status').textContent", 20)
            second = ViewServer(LiveSource(hello), "127.0.0.1", port).start()
            try:
                await page.wait_for("document.getElementById('status').textContent === 'connected'", 30)
                seen["bad"] = await misbehave(second.url)
                for n in range(2, 40):  # publish until the page has the newest
                    second.publish(a_state(n))
                    await asyncio.sleep(0.05)
                seen["after"] = await page.wait_for("view.shown.t === 3.9 && view.shown.t", 20)
            finally:
                second.close()
            seen["errors"] = page.console
        return seen

    seen = asyncio.run(scenario())
    assert "lost" in seen["lost"]
    assert seen["bad"] == ["error", "error", aiohttp.WSCloseCode.MESSAGE_TOO_BIG]
    assert seen["after"] == 3.9
    assert seen["errors"] == []


def test_a_paused_page_is_sent_no_more_than_the_window_and_shows_the_newest_state_when_it_runs_again():
    """The page's JavaScript paused (the DevTools debugger) while states keep coming: it reads
    nothing, so the server sends it at most the window; resumed, it shows the newest state after
    reading what was in flight."""
    hello = vs.hello("live", "pause", Field(), "yellow", 30.0)
    server = ViewServer(LiveSource(hello), "127.0.0.1", 0).start()
    newest = [0]

    async def produce(stop: asyncio.Event) -> None:
        while not stop.is_set():
            newest[0] += 1
            server.publish(vs.state(newest[0] / 100, [vs.robot(1, (0.0, 0.0), 0.0, "active")], [], None))
            await asyncio.sleep(0.02)

    async def scenario() -> dict[str, Any]:
        seen: dict[str, Any] = {}
        stop = asyncio.Event()
        async with Chromium() as browser:
            page = await browser.open(server.url)
            await page.wait_for("window.view && view.hello !== null", 20)
            producer = asyncio.get_running_loop().create_task(produce(stop))
            await page.wait_for("view.shown !== null", 20)
            await page.send("Debugger.enable")
            await page.send("Debugger.pause")
            await asyncio.sleep(0.5)  # the next message's handler stops in the debugger
            sent_before = server.report()["clients"][0]["sent"]
            await asyncio.sleep(2.0)
            seen["sent_while_paused"] = server.report()["clients"][0]["sent"] - sent_before
            await page.send("Debugger.resume")
            newest_then = newest[0] / 100
            received = await page.evaluate("view.received")
            seen["caught_up"] = await page.wait_for(f"view.shown.t >= {newest_then} && view.received", 10) - received
            stop.set()
            await producer
            seen["errors"] = page.console
        return seen

    try:
        seen = asyncio.run(scenario())
    finally:
        server.close()
    assert seen["sent_while_paused"] == 0
    assert seen["caught_up"] <= WINDOW + 3  # what was in flight, then the newest (a few more at 50 Hz)
    assert seen["errors"] == []
