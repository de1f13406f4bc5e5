"""`host-ai watch --view`: what the venue's streams show in the live view, against our protocol
server's vision and a referee on loopback multicast, read by a WebSocket client."""

import asyncio
import json
import threading

import aiohttp

from host_ai.field import Field
from host_ai.ssl.udp import parse_udp_url
from host_ai.ssl.vision import VISION_PORT
from host_ai.watch import Watch
from sim.ssl_server import ServerConfig, SslSimServer
from tests.host_ai.ssl.helpers import LoopbackSender, free_udp_port, loopback_group
from tests.host_ai.ssl.test_referee import referee_packet
from view import state as vs
from view.server import LiveSource, ViewServer


def test_watch_streams_the_tracked_field_the_cameras_and_the_referee_to_the_view():
    vision, referee = loopback_group("224.5.23.2"), loopback_group("224.5.23.1")
    base = free_udp_port()
    while base > 65530:
        base = free_udp_port()
    world = SslSimServer(ServerConfig(base_port=base, vision=str(vision), yellow=2, blue=1, ball=(1.0, -0.5),
                                      vision_noise_m=0.0))
    sender = LoopbackSender(referee)
    stop = threading.Event()
    states: list[dict] = []
    server = ViewServer(LiveSource(vs.hello("live", "watch", Field(), "yellow", 30.0)), "127.0.0.1", 0).start()

    def referee_loop():
        while not stop.wait(0.1):
            sender.send(referee_packet("STOP", 4, stage="NORMAL_FIRST_HALF", blue_positive=True))

    async def read():
        async with aiohttp.ClientSession() as session, session.ws_connect(server.url + "ws") as ws:
            async for message in ws:
                data = json.loads(message.data)
                if data["type"] == "state":
                    states.append(data)
                    await ws.send_str(json.dumps({"cmd": "ack", "seq": data["seq"]}))

    feeder = threading.Thread(target=referee_loop, daemon=True)
    reader = threading.Thread(target=lambda: asyncio.run(read()), daemon=True)
    watcher = Watch(parse_udp_url(str(vision), VISION_PORT), parse_udp_url(str(referee), 10003))
    watcher.view = server
    with world:
        world.start()
        feeder.start()
        reader.start()
        try:
            watcher.run(2.5, None)
        finally:
            stop.set()
            feeder.join(timeout=2)
            sender.close()
            server.close()
            reader.join(timeout=10)
    last = states[-1]
    assert len(states) > 10
    assert abs(last["ball"]["x"] - 1.0) < 0.02 and abs(last["ball"]["y"] + 0.5) < 0.02
    assert [r["id"] for r in last["ours"]] == [0, 1] and [r["id"] for r in last["theirs"]] == [0]
    assert last["cameras"][0]["camera_id"] == 0 and last["cameras"][0]["rate_hz"] > 10
    assert last["referee"]["stage"] == "NORMAL_FIRST_HALF" and last["referee"]["command"] == "STOP"
