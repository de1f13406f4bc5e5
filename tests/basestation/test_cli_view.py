"""`basestation run --view`: the radio panel in the live view, from the same statistics the table
shows, over a real WebSocket while the run goes on; the hello says there is no field to draw."""

import asyncio
import json
import threading

import aiohttp

from basestation.cli import main, run
from basestation.stats import LiveTable
from view import state as vs
from view.server import LiveSource, ViewServer


def test_run_streams_every_robots_radio_figures_to_the_view():
    hello = vs.hello("live", "basestation run", None, "yellow", 30.0)
    server = ViewServer(LiveSource(hello), "127.0.0.1", 0).start()
    got: list[dict] = []
    connected = threading.Event()

    async def read():
        async with aiohttp.ClientSession() as session, session.ws_connect(server.url + "ws") as ws:
            connected.set()
            async for message in ws:
                got.append(json.loads(message.data))
                if got[-1]["type"] == "state":
                    await ws.send_str(json.dumps({"cmd": "ack", "seq": got[-1]["seq"]}))

    reader = threading.Thread(target=lambda: asyncio.run(read()), daemon=True)
    reader.start()
    assert connected.wait(10)
    try:
        run("sim://?robots=3&scheme=fast", 3, "fast", 1.5, LiveTable(True), "test", server)
    finally:
        server.close()
        reader.join(10)
    assert got[0]["field"] is None
    states = [m for m in got if m["type"] == "state"]
    assert len(states) > 5
    assert [row["id"] for row in states[-1]["radio"]["robots"]] == [0, 1, 2]
    assert states[-1]["radio"]["robots"][0]["rate_hz"] > 0


def test_a_bad_view_address_is_one_line_and_exit_2(capsys):
    assert main(["run", "--view", "here"]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
