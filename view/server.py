"""The view's web server: the page (view/static/) over HTTP and the state over a WebSocket at /ws,
bound to 127.0.0.1 by default, on its own asyncio loop in a daemon thread so the producer (the
simulated match's loop, a venue tool) never waits for it.

An observer that never slows the loop:
- the producer asks `wants_sample()` (someone is watching and a sample period has passed: at most
  `rate_hz`, 30 by default, 60 at most) before it builds a state, and `publish(state)` only hands
  the dict over (one call_soon_threadsafe); encoding happens once per state on the server's loop;
- each client has one slot, the newest state, and a window of WINDOW states it has not yet
  acknowledged (each state carries "seq"; the page answers {"cmd": "ack", "seq": N} once it has
  drawn it): a client that is slow or stops reading is sent nothing more until it acks, the
  states in between are dropped (counted), so no more than WINDOW states are ever in flight to
  it (in any buffer, the kernel's included) and it is sent the newest as soon as it reads again;
  nothing else is held per client but a few pending replies;
- clients come and go at any time (the page reconnects by itself), any number at once.

Replay (`ReplaySource`): each client has its own playhead over the recorded states; it may seek,
play, pause and set the speed.

Client -> server: one JSON object per text message, {"cmd": NAME, ...} (`parse_command`). Bad
input is answered with {"type": "error", "error": "..."} and the client keeps being served; a
message over MESSAGE_BYTES_MAX is closed with 1009 (message too big), and a client that sent
ERRORS_MAX bad messages is closed with 1008 (policy violation). Other clients never notice.

Not here: authentication (it is bound to loopback unless told otherwise), TLS, a history for
live clients (a live client sees the newest state, never a backlog).
"""

from __future__ import annotations

import asyncio
import bisect
import json
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from aiohttp import WSCloseCode, WSMsgType, web

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 10500
DEFAULT_RATE_HZ = 30.0
RATE_HZ_MAX = 60.0
MESSAGE_BYTES_MAX = 4096
"""The largest message a client may send (commands are a few tens of bytes)."""
ERRORS_MAX = 16
"""Bad messages a client may send before it is closed."""
REPLIES_MAX = 8
"""Replies held for a client that does not read; older ones are dropped."""
HEARTBEAT_S = 30.0
"""WebSocket pings this often; a client that answers none within half of it is closed."""
CLOSE_S = 2.0
"""How long a closing handshake may take: a client that does not read is not waited for longer."""
SPEED_MIN, SPEED_MAX = 0.05, 16.0
STATIC = Path(__file__).with_name("static")

WINDOW = 2
"""States a client may have unacknowledged ({"cmd": "ack", "seq": N}); the next waits for an ack."""
COMMANDS = {"live": {"ping", "ack"}, "replay": {"ping", "ack", "seek", "play", "pause", "speed"}}


class ViewError(ValueError):
    """A client's message that is not a command of this mode."""


def parse_command(text: str, mode: str) -> dict[str, Any]:
    """A client's message as a checked command, {"cmd": NAME, ...}; ViewError says what is wrong."""
    try:
        message = json.loads(text)
    except (ValueError, RecursionError):
        raise ViewError("not JSON") from None
    if not isinstance(message, dict) or not isinstance(message.get("cmd"), str):
        raise ViewError('a command is an object {"cmd": NAME, ...}')
    name = message["cmd"]
    if name not in COMMANDS[mode]:
        raise ViewError(f"unknown command {name[:40]!r} (have {', '.join(sorted(COMMANDS[mode]))})")
    if name == "seek":
        return {"cmd": name, "t": _finite(message, "t")}
    if name == "ack":
        seq = message.get("seq")
        if isinstance(seq, bool) or not isinstance(seq, int) or seq < 0:
            raise ViewError("ack needs the state's seq, an integer >= 0")
        return {"cmd": name, "seq": seq}
    if name == "speed":
        x = _finite(message, "x")
        if not SPEED_MIN <= x <= SPEED_MAX:
            raise ViewError(f"speed must be {SPEED_MIN:g}..{SPEED_MAX:g}, got {x:g}")
        return {"cmd": name, "x": x}
    return {"cmd": name}


def _finite(message: dict[str, Any], key: str) -> float:
    value = message.get(key)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ViewError(f"{message['cmd']} needs a finite number {key!r}")
    return float(value)


@dataclass
class ClientCounters:
    sent: int = 0
    dropped: int = 0
    """Live states that were replaced by a newer one before this client could be sent them."""
    errors: int = 0
    replies_dropped: int = 0


@dataclass(eq=False)
class _Client:
    ws: web.WebSocketResponse
    peer: str
    transport: Any
    counters: ClientCounters = field(default_factory=ClientCounters)
    wake: asyncio.Event = field(default_factory=asyncio.Event)
    replies: deque[str] = field(default_factory=lambda: deque(maxlen=REPLIES_MAX))
    version: int = 0
    seq: int = 0
    """The last state sent to this client (states carry it as "seq")."""
    acked: int = 0
    playhead: Playhead | None = None
    last_sent_s: float = -math.inf


@dataclass
class Playhead:
    index: int = 0
    t_s: float = 0.0
    playing: bool = False
    speed: float = 1.0
    at_wall_s: float = 0.0
    sent_index: int = -1


class LiveSource:
    """The newest state a producer published; every client is sent the newest."""

    mode = "live"

    def __init__(self, hello: dict[str, Any]) -> None:
        self.hello = hello
        self.text: str | None = None
        self.version = 0

    def take(self, state: dict[str, Any]) -> None:
        self.text = json.dumps(state, allow_nan=False, separators=(",", ":"))
        self.version += 1

    def attach(self, client: _Client, now_s: float) -> None:
        pass

    def next_text(self, client: _Client, now_s: float) -> str | None:
        if self.text is None or client.version == self.version:
            return None
        if client.version:
            client.counters.dropped += self.version - client.version - 1
        client.version = self.version
        return self.text

    def idle_s(self, client: _Client) -> float | None:
        return None  # woken by publish

    def handle(self, client: _Client, command: dict[str, Any], now_s: float) -> dict[str, Any]:
        return {"type": "pong"}


class ReplaySource:
    """Recorded states (time-ordered), each client with its own playhead."""

    mode = "replay"

    def __init__(self, hello: dict[str, Any], states: list[dict[str, Any]]) -> None:
        if not states:
            raise ValueError("a replay needs at least one state")
        self.states = states
        self.times = [s["t"] for s in states]
        if any(b < a for a, b in zip(self.times, self.times[1:], strict=False)):
            raise ValueError("a replay's states must be in time order")
        self.hello = {**hello, "replay": {"t0": self.times[0], "t1": self.times[-1], "count": len(states)}}

    def attach(self, client: _Client, now_s: float) -> None:
        client.playhead = Playhead(t_s=self.times[0], at_wall_s=now_s)

    def _advance(self, head: Playhead, now_s: float) -> None:
        if head.playing:
            head.t_s += (now_s - head.at_wall_s) * head.speed
            if head.t_s >= self.times[-1]:
                head.t_s, head.playing = self.times[-1], False
        head.at_wall_s = now_s
        head.index = max(0, bisect.bisect_right(self.times, head.t_s) - 1)

    def next_text(self, client: _Client, now_s: float) -> str | None:
        head = client.playhead
        assert head is not None
        self._advance(head, now_s)
        if head.index == head.sent_index:
            return None
        head.sent_index = head.index
        replay = {"index": head.index, "count": len(self.states), "t0": self.times[0], "t1": self.times[-1],
                  "playing": head.playing, "speed": head.speed}
        return json.dumps({**self.states[head.index], "replay": replay}, allow_nan=False, separators=(",", ":"))

    def idle_s(self, client: _Client) -> float | None:
        assert client.playhead is not None
        return 0.0 if client.playhead.playing else None

    def handle(self, client: _Client, command: dict[str, Any], now_s: float) -> dict[str, Any] | None:
        head = client.playhead
        assert head is not None
        self._advance(head, now_s)
        name = command["cmd"]
        if name == "ping":
            return {"type": "pong"}
        if name == "seek":
            head.t_s = min(max(command["t"], self.times[0]), self.times[-1])
        elif name == "play":
            head.playing = True
            if head.t_s >= self.times[-1]:
                head.t_s = self.times[0]  # play from the start again
        elif name == "pause":
            head.playing = False
        elif name == "speed":
            head.speed = command["x"]
        head.sent_index = -1  # the state is sent again with the new playhead
        self._advance(head, now_s)
        return None


Source = LiveSource | ReplaySource


class ViewServer:
    """The web server on its own thread: `start()`, then `url`; `wants_sample()` / `publish(state)`
    from the producer's thread (live); `report()`; `close()`."""

    def __init__(self, source: Source, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT,
                 rate_hz: float = DEFAULT_RATE_HZ, clock: Callable[[], float] = time.monotonic) -> None:
        if not 0 < rate_hz <= RATE_HZ_MAX:
            raise ValueError(f"rate_hz must be in (0, {RATE_HZ_MAX:g}], got {rate_hz!r}")
        self.source = source
        self.host, self.port = host, port
        self.period_s = 1.0 / rate_hz
        self.clock = clock
        self.clients: set[_Client] = set()
        self.connections = 0
        self.closed_bad_input = 0
        self.published = 0
        self._last_publish_s = -math.inf
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._stop: asyncio.Event | None = None

    # ----- the producer's side (any thread) -----
    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}/"

    def wants_sample(self) -> bool:
        """Whether a state built now would be sent: someone is connected and a period has passed."""
        return bool(self.clients) and self.clock() - self._last_publish_s >= self.period_s

    def publish(self, state: dict[str, Any]) -> None:
        """Hand the newest state over (never blocks; the dict must not change afterwards)."""
        self._last_publish_s = self.clock()
        if self._loop is not None:
            self._loop.call_soon_threadsafe(self._take, state)

    def report(self) -> dict[str, Any]:
        clients = []
        for client in list(self.clients):
            transport = client.transport
            clients.append({"peer": client.peer, **vars(client.counters), "replies_held": len(client.replies),
                            "in_flight": client.seq - client.acked,
                            "behind": self.source.version - client.version if isinstance(self.source, LiveSource) else 0,
                            "buffered_bytes": transport.get_write_buffer_size() if transport else 0})
        return {"connections": self.connections, "clients": clients, "published": self.published,
                "closed_bad_input": self.closed_bad_input}

    # ----- life -----
    def start(self) -> ViewServer:
        """Bind and serve; OSError if the address cannot be bound."""
        started = threading.Event()
        failure: list[BaseException] = []

        def serve() -> None:
            loop = self._loop = asyncio.new_event_loop()
            try:
                runner = loop.run_until_complete(self._open())
            except BaseException as exc:  # noqa: BLE001 - handed to start()
                failure.append(exc)
                started.set()
                loop.close()
                return
            started.set()
            assert self._stop is not None
            loop.run_until_complete(self._stop.wait())
            loop.run_until_complete(self._shut(runner))
            loop.close()

        self._thread = threading.Thread(target=serve, name="view-server", daemon=True)
        self._thread.start()
        started.wait()
        if failure:
            self._loop = None
            raise failure[0]
        return self

    def close(self) -> None:
        if self._loop is not None and self._stop is not None and self._thread is not None:
            self._loop.call_soon_threadsafe(self._stop.set)
            self._thread.join(10.0)
        self._loop = None

    def __enter__(self) -> ViewServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    async def _open(self) -> web.AppRunner:
        self._stop = asyncio.Event()
        app = web.Application()
        app.router.add_get("/", self._index)
        app.router.add_get("/ws", self._ws)
        app.router.add_static("/static/", STATIC)
        runner = web.AppRunner(app, access_log=None, handle_signals=False, shutdown_timeout=CLOSE_S)
        await runner.setup()
        site = web.TCPSite(runner, self.host, self.port)
        await site.start()
        if self.port == 0:
            self.port = site._server.sockets[0].getsockname()[1]  # type: ignore[union-attr]  # noqa: SLF001
        return runner

    async def _shut(self, runner: web.AppRunner) -> None:
        await asyncio.gather(*(client.ws.close(code=WSCloseCode.GOING_AWAY, message=b"server closing")
                               for client in list(self.clients)), return_exceptions=True)
        await runner.cleanup()

    # ----- the server's loop -----
    def _take(self, state: dict[str, Any]) -> None:
        assert isinstance(self.source, LiveSource)
        self.source.take(state)
        self.published += 1
        for client in self.clients:
            client.wake.set()

    async def _index(self, request: web.Request) -> web.FileResponse:
        return web.FileResponse(STATIC / "index.html")

    async def _ws(self, request: web.Request) -> web.WebSocketResponse:
        ws = web.WebSocketResponse(max_msg_size=MESSAGE_BYTES_MAX, heartbeat=HEARTBEAT_S, compress=False,
                                   timeout=CLOSE_S)
        await ws.prepare(request)
        client = _Client(ws, str(request.remote), request.transport)
        self.source.attach(client, self.clock())
        await ws.send_str(json.dumps(self.source.hello, allow_nan=False))  # first, before its sender runs
        client.wake.set()
        self.clients.add(client)
        self.connections += 1
        sender = asyncio.get_running_loop().create_task(self._send(client))
        try:
            async for message in ws:
                if message.type == WSMsgType.TEXT:
                    await self._command(client, message.data)
                elif message.type == WSMsgType.BINARY:
                    await self._bad(client, "binary messages are not commands")
                else:  # an error frame: a message too big (aiohttp closes with 1009), a broken frame
                    self.closed_bad_input += 1
                    break
        finally:
            self.clients.discard(client)
            sender.cancel()
            await asyncio.gather(sender, return_exceptions=True)
        return ws

    async def _command(self, client: _Client, text: str) -> None:
        try:
            command = parse_command(text, self.source.mode)
        except ViewError as exc:
            await self._bad(client, str(exc))
            return
        if command["cmd"] == "ack":
            if command["seq"] > client.seq:
                await self._bad(client, f"ack of state {command['seq']}, only {client.seq} sent")
                return
            client.acked = max(client.acked, command["seq"])
            client.wake.set()
            return
        reply = self.source.handle(client, command, self.clock())
        if reply is not None:
            self._reply(client, reply)
        client.wake.set()

    async def _bad(self, client: _Client, error: str) -> None:
        client.counters.errors += 1
        if client.counters.errors >= ERRORS_MAX:
            self.closed_bad_input += 1
            await client.ws.close(code=WSCloseCode.POLICY_VIOLATION, message=b"too many bad messages")
            return
        self._reply(client, {"type": "error", "error": error})
        client.wake.set()

    def _reply(self, client: _Client, reply: dict[str, Any]) -> None:
        if len(client.replies) == client.replies.maxlen:
            client.counters.replies_dropped += 1
        client.replies.append(json.dumps(reply))

    async def _send(self, client: _Client) -> None:
        """The client's one sender: replies first, then the newest state, at most once a period."""
        ws = client.ws
        try:
            while not ws.closed:
                idle = self.source.idle_s(client)
                if idle is None:
                    await client.wake.wait()
                else:
                    try:
                        await asyncio.wait_for(client.wake.wait(), idle + self.period_s)
                    except TimeoutError:
                        pass
                client.wake.clear()
                while client.replies:
                    await ws.send_str(client.replies.popleft())
                if client.seq - client.acked >= WINDOW:
                    continue  # the client has not read what it was sent: its ack wakes this
                wait_s = client.last_sent_s + self.period_s - self.clock()
                if wait_s > 0:
                    await asyncio.sleep(wait_s)
                text = self.source.next_text(client, self.clock())
                if text is not None:
                    client.seq += 1
                    await ws.send_str(f'{{"seq":{client.seq},{text[1:]}')
                    client.counters.sent += 1
                    client.last_sent_s = self.clock()
        except (ConnectionError, RuntimeError):
            pass  # the client went; its handler ends it


def parse_address(text: str) -> tuple[str, int]:
    """HOST:PORT, :PORT or PORT (host 127.0.0.1) -> (host, port); ValueError otherwise."""
    host, colon, port_text = text.rpartition(":")
    if not colon:
        host = ""
    host = host.strip("[]") or DEFAULT_HOST
    try:
        port = int(port_text)
    except ValueError:
        raise ValueError(f"expected HOST:PORT or PORT, got {text!r}") from None
    if not 0 <= port <= 0xFFFF:
        raise ValueError(f"port must be 0..65535, got {port}")
    return host, port
