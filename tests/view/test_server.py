"""The view's server over real WebSockets on 127.0.0.1: what a client is sent, slow and stalled
clients, reconnects, several clients, and bad input (answered or closed, the others still served)."""

from __future__ import annotations

import asyncio
import json
import socket
from typing import Any

import aiohttp
import pytest

from view import state as vs
from view.server import (
    CLOSE_S,
    ERRORS_MAX,
    MESSAGE_BYTES_MAX,
    WINDOW,
    LiveSource,
    ReplaySource,
    ViewServer,
)

FIELD = type("F", (), {key: 1.0 for key in vs.FIELD_KEYS})()
RECEIVE_S = 10.0


def live_server(rate_hz: float = 60.0) -> ViewServer:
    return ViewServer(LiveSource(vs.hello("live", "test", FIELD, "yellow", rate_hz)), "127.0.0.1", 0, rate_hz)


def a_state(n: int) -> dict[str, Any]:
    return vs.state(n / 10, [vs.robot(1, (n / 100, 0.0), 0.0, "active")], [], (0.0, 0.0))


async def receive(ws: aiohttp.ClientWebSocketResponse, ack: bool = True) -> dict[str, Any]:
    """The next message; a state is acknowledged, as the page does, unless told not to."""
    message = await ws.receive(RECEIVE_S)
    assert message.type == aiohttp.WSMsgType.TEXT, message
    data = json.loads(message.data)
    if ack and data["type"] == "state":
        await ws.send_str(json.dumps({"cmd": "ack", "seq": data["seq"]}))
    return data


async def receive_until(ws: aiohttp.ClientWebSocketResponse, kind: str, **fields: Any) -> dict[str, Any]:
    while True:
        message = await receive(ws)
        if message["type"] == kind and all(message.get(k) == v for k, v in fields.items()):
            return message


async def published_until_seen(server: ViewServer, ws: aiohttp.ClientWebSocketResponse, n: int) -> dict[str, Any]:
    """Publish state n until the client has it (the first may go before the client is counted)."""
    while True:
        server.publish(a_state(n))
        try:
            return await asyncio.wait_for(receive_until(ws, "state", t=n / 10), 0.5)
        except TimeoutError:
            continue


def run(scenario: Any) -> Any:
    return asyncio.run(asyncio.wait_for(scenario, 60))


def test_a_client_is_sent_the_hello_with_the_field_first():
    async def scenario():
        with live_server() as server:
            async with aiohttp.ClientSession() as session, session.ws_connect(server.url + "ws") as ws:
                hello = await receive(ws)
        assert hello["type"] == "hello" and hello["mode"] == "live"
        assert hello["field"] == {key: 1.0 for key in vs.FIELD_KEYS}
    run(scenario())


def test_a_client_gets_the_newest_state_and_the_states_in_between_are_dropped():
    async def scenario():
        with live_server() as server:
            async with aiohttp.ClientSession() as session, session.ws_connect(server.url + "ws") as ws:
                await published_until_seen(server, ws, 0)
                for n in range(1, 301):
                    server.publish(a_state(n))
                newest = await receive_until(ws, "state", t=30.0)
                dropped = server.report()["clients"][0]["dropped"]
        assert newest["ours"][0]["x"] == 3.0
        assert dropped > 0
    run(scenario())


def test_a_stalled_client_holds_no_backlog_and_reads_the_newest_state_when_it_reads_again():
    async def scenario():
        with live_server() as server:
            connector = aiohttp.TCPConnector()
            async with aiohttp.ClientSession(connector=connector) as session, \
                    session.ws_connect(server.url + "ws", max_msg_size=0) as ws:
                await published_until_seen(server, ws, 0)
                big = [vs.robot(i, (0.0, 0.0), 0.0, "x" * 200, [[0.0, 0.0]] * 50) for i in range(11)]
                for n in range(1, 2001):  # ~50 MB in all if it were queued; the client reads nothing
                    state = a_state(n)
                    state["theirs"] = big
                    server.publish(state)
                    if n % 100 == 0:
                        await asyncio.sleep(0.02)
                await asyncio.sleep(0.5)
                held = server.report()["clients"][0]
                states = []
                while not states or states[-1]["t"] != 200.0:
                    states.append(await receive_until(ws, "state"))
                dropped = server.report()["clients"][0]["dropped"]
        assert dropped > 1900
        assert held["buffered_bytes"] < 1 << 16
        assert len(states) <= WINDOW + 1  # what was in flight, then the newest
    run(scenario())


def test_several_clients_are_each_sent_the_state():
    async def scenario():
        with live_server() as server:
            async with aiohttp.ClientSession() as session:
                sockets = [await session.ws_connect(server.url + "ws") for _ in range(3)]
                got = [await published_until_seen(server, ws, 7) for ws in sockets]
                for ws in sockets:
                    await ws.close()
        assert [g["t"] for g in got] == [0.7] * 3
    run(scenario())


def test_a_client_that_reconnects_gets_the_hello_and_the_newest_state_again():
    async def scenario():
        with live_server() as server:
            async with aiohttp.ClientSession() as session:
                async with session.ws_connect(server.url + "ws") as ws:
                    await published_until_seen(server, ws, 1)
                server.publish(a_state(2))
                async with session.ws_connect(server.url + "ws") as ws:
                    hello = await receive(ws)
                    newest = await receive(ws)
        assert hello["type"] == "hello"
        assert newest["t"] == 0.2
    run(scenario())


@pytest.mark.parametrize(("message", "error"), [
    ("this is not json {", "not JSON"),
    ('{"cmd": "launch-missiles"}', "unknown command 'launch-missiles'"),
    ('[1, 2, 3]', "a command is an object"),
    ('{"cmd": "seek", "t": 1}', "unknown command 'seek'"),  # a live stream has no seek
])
def test_bad_input_is_answered_with_an_error_and_the_client_stays(message, error):
    async def scenario():
        with live_server() as server:
            async with aiohttp.ClientSession() as session, session.ws_connect(server.url + "ws") as ws:
                await ws.send_str(message)
                answer = await receive_until(ws, "error")
                after = await published_until_seen(server, ws, 3)
        assert error in answer["error"]
        assert after["t"] == 0.3
    run(scenario())


def test_a_binary_message_is_answered_with_an_error():
    async def scenario():
        with live_server() as server:
            async with aiohttp.ClientSession() as session, session.ws_connect(server.url + "ws") as ws:
                await ws.send_bytes(b"\x00\xff" * 10)
                return await receive_until(ws, "error")
    assert "binary" in run(scenario())["error"]


def test_a_huge_message_closes_that_client_and_the_others_are_still_served():
    async def scenario():
        with live_server() as server:
            async with aiohttp.ClientSession() as session, \
                    session.ws_connect(server.url + "ws") as other, session.ws_connect(server.url + "ws") as ws:
                await ws.send_str('{"cmd": "ping", "pad": "' + "x" * (4 * MESSAGE_BYTES_MAX) + '"}')
                while (await ws.receive(RECEIVE_S)).type == aiohttp.WSMsgType.TEXT:
                    pass
                after = await published_until_seen(server, other, 4)
                return ws.close_code, after, server.report()["closed_bad_input"]
    code, after, closed = run(scenario())
    assert code == aiohttp.WSCloseCode.MESSAGE_TOO_BIG
    assert after["t"] == 0.4
    assert closed == 1


def test_a_client_that_keeps_sending_garbage_is_closed_and_the_others_are_still_served():
    async def scenario():
        with live_server() as server:
            async with aiohttp.ClientSession() as session, \
                    session.ws_connect(server.url + "ws") as other, session.ws_connect(server.url + "ws") as ws:
                for _ in range(ERRORS_MAX):
                    await ws.send_str("garbage")
                while (await ws.receive(RECEIVE_S)).type == aiohttp.WSMsgType.TEXT:
                    pass
                after = await published_until_seen(server, other, 5)
                return ws.close_code, after
    code, after = run(scenario())
    assert code == aiohttp.WSCloseCode.POLICY_VIOLATION
    assert after["t"] == 0.5


def test_a_ping_is_answered():
    async def scenario():
        with live_server() as server:
            async with aiohttp.ClientSession() as session, session.ws_connect(server.url + "ws") as ws:
                await ws.send_str('{"cmd": "ping"}')
                return await receive_until(ws, "pong")
    assert run(scenario()) == {"type": "pong"}


def test_the_producer_builds_no_state_while_nobody_watches():
    with live_server() as server:
        assert not server.wants_sample()


def test_the_producer_samples_at_most_at_the_rate():
    now = [0.0]
    server = ViewServer(LiveSource({}), rate_hz=30.0, clock=lambda: now[0])
    server.clients.add(object())  # type: ignore[arg-type]  # someone is watching
    server.publish(a_state(1))
    now[0] = 1 / 30 - 1e-6
    early = server.wants_sample()
    now[0] = 1 / 30
    assert (early, server.wants_sample()) == (False, True)


def test_an_address_in_use_is_an_os_error():
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        with pytest.raises(OSError):
            ViewServer(LiveSource({}), "127.0.0.1", taken.getsockname()[1]).start()


def test_the_page_and_its_files_are_served():
    async def scenario():
        with live_server() as server:
            async with aiohttp.ClientSession() as session:
                pages = []
                for path in ("", "static/view.js", "static/view.css"):
                    async with session.get(server.url + path) as response:
                        pages.append((response.status, await response.text()))
        return pages
    pages = run(scenario())
    assert [status for status, _ in pages] == [200, 200, 200]
    assert "view.js" in pages[0][1] and "WebSocket" in pages[1][1]
    assert "http" not in pages[0][1].replace("http-equiv", "")  # nothing fetched from elsewhere


# ----- replay -----

def replay_server() -> ViewServer:
    states = [a_state(n) for n in range(50)]  # t = 0.0 .. 4.9 s
    return ViewServer(ReplaySource(vs.hello("replay", "test", FIELD, "yellow", 60.0), states),
                      "127.0.0.1", 0, 60.0)


def test_a_replay_client_starts_paused_at_the_first_state():
    async def scenario():
        with replay_server() as server:
            async with aiohttp.ClientSession() as session, session.ws_connect(server.url + "ws") as ws:
                hello, first = await receive(ws), await receive(ws)
        assert hello["replay"] == {"t0": 0.0, "t1": 4.9, "count": 50}
        assert (first["t"], first["replay"]["playing"]) == (0.0, False)
    run(scenario())


def test_seek_sends_the_state_at_that_time():
    async def scenario():
        with replay_server() as server:
            async with aiohttp.ClientSession() as session, session.ws_connect(server.url + "ws") as ws:
                await ws.send_str('{"cmd": "seek", "t": 2.34}')
                return await receive_until(ws, "state", t=2.3)
    assert run(scenario())["replay"]["index"] == 23


def test_play_advances_and_stops_at_the_end():
    async def scenario():
        with replay_server() as server:
            async with aiohttp.ClientSession() as session, session.ws_connect(server.url + "ws") as ws:
                await ws.send_str('{"cmd": "seek", "t": 4.5}')
                await ws.send_str('{"cmd": "speed", "x": 4}')
                await ws.send_str('{"cmd": "play"}')
                return await receive_until(ws, "state", t=4.9)
    assert run(scenario())["replay"]["playing"] is False


def test_each_replay_client_has_its_own_playhead():
    async def scenario():
        with replay_server() as server:
            async with aiohttp.ClientSession() as session, \
                    session.ws_connect(server.url + "ws") as one, session.ws_connect(server.url + "ws") as two:
                await receive_until(two, "state", t=0.0)
                await one.send_str('{"cmd": "seek", "t": 3}')
                await receive_until(one, "state", t=3.0)
                await two.send_str('{"cmd": "ping"}')
                seen = []
                while (message := await receive(two))["type"] != "pong":
                    seen.append(message)
                return seen
    assert [m["t"] for m in run(scenario()) if m["type"] == "state"] == []  # two stayed at 0.0, sent once


@pytest.mark.parametrize(("message", "error"), [
    ('{"cmd": "seek", "t": "soon"}', "seek needs a finite number 't'"),
    ('{"cmd": "seek"}', "seek needs a finite number 't'"),
    ('{"cmd": "speed", "x": 1000}', "speed must be"),
    ('{"cmd": "rewind"}', "unknown command 'rewind'"),
])
def test_a_bad_replay_command_is_answered_with_an_error(message, error):
    async def scenario():
        with replay_server() as server:
            async with aiohttp.ClientSession() as session, session.ws_connect(server.url + "ws") as ws:
                await ws.send_str(message)
                return await receive_until(ws, "error")
    assert error in run(scenario())["error"]


def test_a_replay_needs_states_in_time_order():
    with pytest.raises(ValueError, match="time order"):
        ReplaySource({}, [a_state(2), a_state(1)])


def test_a_client_that_does_not_acknowledge_is_sent_no_more_than_the_window():
    async def scenario():
        with live_server() as server:
            async with aiohttp.ClientSession() as session, session.ws_connect(server.url + "ws") as ws:
                await receive(ws)  # the hello
                got = []
                for n in range(1, 50):
                    server.publish(a_state(n))
                    await asyncio.sleep(0.02)
                while True:
                    try:
                        got.append(await asyncio.wait_for(receive(ws, ack=False), 0.5))
                    except TimeoutError:
                        break
        return got
    assert len(run(scenario())) == WINDOW


def test_an_ack_of_a_state_never_sent_is_an_error():
    async def scenario():
        with live_server() as server:
            async with aiohttp.ClientSession() as session, session.ws_connect(server.url + "ws") as ws:
                await ws.send_str('{"cmd": "ack", "seq": 5}')
                return await receive_until(ws, "error")
    assert "only 0 sent" in run(scenario())["error"]


def test_closing_does_not_wait_for_clients_that_do_not_read():
    async def scenario():
        server = live_server().start()
        async with aiohttp.ClientSession() as session:
            sockets = [await session.ws_connect(server.url + "ws") for _ in range(3)]  # never read
            started = asyncio.get_running_loop().time()
            await asyncio.to_thread(server.close)
            took = asyncio.get_running_loop().time() - started
            for ws in sockets:
                await ws.close()
        return took
    assert run(scenario()) < 3 * CLOSE_S
