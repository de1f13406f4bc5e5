"""The live view is an observer: the simulated match's AI frame time and speed with browsers
watching, beside the same scene with none, and a browser that stops reading for 10 s.

Rows (the match as `make run` plays it: 11 v 11, seed 1, VIEW_MATCH_S simulated seconds each):
1. no view server at all;
2. the view served, nobody connected (the feed's one check per frame);
3. three WebSocket clients in a child process reading (and acknowledging) every state: the
   server's own cost; then three headless Chromium pages, the page drawing each state in the
   browser's processes, on the same shared cores (where the browser is installed); the same
   scene with none once more after them (the noise);
4. one browser that stops reading for STALL_S s from its start and then reads again (a Chromium
   page whose JavaScript is paused in the debugger; a WebSocket client without Chromium): this
   process's resident memory and the server's per-client figures (states dropped, bytes held in
   the socket's buffer) while it is stalled, the run's figures beside row 1's, and how many
   messages and how long after it reads again until it has the state that was newest then.

Beside the wall-clock figures, the match process's own CPU seconds per simulated second (the
view server's thread included, the planner's process and the browsers not): on shared cores the
browsers' drawing takes CPU from everything, the server's cost shows in this column.

`python -m benchmarks view`; the machine is shared, so state its load (`uptime`) with the figures.
Nothing is asserted: tests/view holds the behaviour.
"""

from __future__ import annotations

import asyncio
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import aiohttp

from sim.match import Match, MatchConfig
from sim.view_feed import serve_match
from tools.chromium import CHROMIUM, Chromium

VIEW_MATCH_S = float(os.environ.get("BENCH_VIEW_MATCH_S", "1.2"))
STALL_S = float(os.environ.get("BENCH_VIEW_STALL_S", "10"))
CLIENTS = 3
STALLERS = ("stalled", "paused")
ROOT = Path(__file__).resolve().parent.parent


def rss_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def play(duration_s: float, watchers: str | None = None, sampler: Any = None) -> dict[str, Any]:
    """One scene; `watchers`: None (no server), "none" (served, nobody), "chromium", "ws", "stalled"
    (a WebSocket client), "paused" (a Chromium page paused in the debugger)."""
    match = Match(MatchConfig(duration_s=duration_s))
    server = None if watchers is None else serve_match(match, "127.0.0.1", 0)
    extra: dict[str, Any] = {}
    helper = None
    try:
        if watchers in ("chromium", "ws", *STALLERS):
            assert server is not None
            helper = subprocess.Popen([sys.executable, "-m", "benchmarks.bench_view", watchers, server.url],
                                      cwd=ROOT, stdout=subprocess.PIPE, text=True)
            assert helper.stdout is not None
            assert helper.stdout.readline().strip() == "ready"
            deadline = time.monotonic() + 30
            while len(server.clients) < (1 if watchers in STALLERS else CLIENTS) and time.monotonic() < deadline:
                time.sleep(0.05)
        if watchers in STALLERS:
            assert server is not None
            published: list[tuple[float, float]] = []
            publish = server.publish

            def logged(state: dict[str, Any]) -> None:
                published.append((time.time(), state["t"]))
                publish(state)

            server.publish = logged  # type: ignore[method-assign]
            samples: list[dict[str, Any]] = []
            stop = threading.Event()

            def sample() -> None:
                while not stop.wait(0.25):
                    clients = server.report()["clients"]
                    samples.append({"wall": time.time(), "rss_mb": rss_mb(), **(clients[0] if clients else {})})

            sampler_thread = threading.Thread(target=sample, daemon=True)
            sampler_thread.start()
        cpu_started = time.process_time()
        summary = match.run()
        summary["cpu_s"] = time.process_time() - cpu_started
        if server is not None:
            extra["report"] = server.report()
        if watchers in STALLERS:
            stop.set()
            sampler_thread.join()
            assert helper is not None and helper.stdout is not None
            resumed = json.loads(helper.stdout.readline())
            extra.update(samples=samples, published=published, resumed=resumed)
    finally:
        match.close()
        if helper is not None:
            helper.terminate()
            helper.wait(30)
        if server is not None:
            server.close()
    return {**summary, **extra}


def row(name: str, s: dict[str, Any]) -> str:
    speed = s["simulated_s"] / s["wall_s"]
    return (f"| {name} | {s['ai_ms_per_frame']:.2f} | {s['ai_ms_p50']:.2f} | {s['ai_ms_p99']:.2f} | "
            f"{s['simulated_s']:.2f} | {s['wall_s']:.1f} | {speed:.2f}x | {s['cpu_s'] / s['simulated_s']:.2f} |")


def main() -> None:
    print(f"load {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} on {os.cpu_count()} cores; "
          f"{VIEW_MATCH_S:g} s simulated per scene")
    print("| view | AI ms/frame | p50 | p99 | simulated s | wall s | speed | match CPU s per simulated s |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    base = play(VIEW_MATCH_S)
    print(row("no server", base), flush=True)
    print(row("served, nobody watching", play(VIEW_MATCH_S, "none")), flush=True)
    for watchers in ("ws", *(() if CHROMIUM is None else ("chromium",))):
        watched = play(VIEW_MATCH_S, watchers)
        sent = [c["sent"] for c in watched["report"]["clients"]]
        print(row(f"{CLIENTS} {watchers} clients (states sent {sent})", watched), flush=True)
    print(row("no server, again", play(VIEW_MATCH_S)), flush=True)
    # long enough to go on for a few seconds after the client reads again (at the speed just seen)
    speed = base["simulated_s"] / base["wall_s"]
    kind = "stalled" if CHROMIUM is None else "paused"
    stalled = play(max(VIEW_MATCH_S, round(speed * (STALL_S + 3.0), 1)), kind)
    who = "WebSocket client" if kind == "stalled" else "Chromium page (its JavaScript paused in the debugger)"
    print(row(f"1 {who} stalled {STALL_S:g} s", stalled))
    resumed = stalled["resumed"]
    held = stalled["samples"]
    during = [s for s in held if "sent" in s and s["wall"] < resumed["resumed_wall"]]
    if during:
        print(f"\nwhile stalled ({len(during)} samples): this process's rss {min(s['rss_mb'] for s in during):.1f}.."
              f"{max(s['rss_mb'] for s in during):.1f} MB; states in flight to it at most "
              f"{max(s['in_flight'] for s in during)}; bytes in the server's buffer for it at most "
              f"{max(s['buffered_bytes'] for s in during)}; states published and not sent to it at the end "
              f"of the stall {during[-1]['behind']} (sent {during[-1]['sent']})")
    newest_then = max((t for wall, t in stalled["published"] if wall <= resumed["resumed_wall"]), default=None)
    caught = next((m for m in resumed["messages"] if newest_then is not None and m["t"] >= newest_then), None)
    print(f"it read again at {resumed['resumed_wall'] - resumed['connected_wall']:.1f} s; newest state then "
          f"t = {newest_then}; first read t = {resumed['messages'][0]['t'] if resumed['messages'] else None}; "
          + ("never caught up" if caught is None else
             f"caught up after {caught['received'] - resumed['received_at_resume']} states, "
             f"{1e3 * (caught['wall'] - resumed['resumed_wall']):.0f} ms"))


# ----- the helpers' side (a child process) -----

async def _ws_clients(url: str) -> None:
    async with aiohttp.ClientSession() as session:
        sockets = [await session.ws_connect(url + "ws") for _ in range(CLIENTS)]
        print("ready", flush=True)

        async def drain(ws: aiohttp.ClientWebSocketResponse) -> None:
            async for message in ws:
                data = json.loads(message.data)
                if data["type"] == "state":
                    await ws.send_str(json.dumps({"cmd": "ack", "seq": data["seq"]}))

        await asyncio.gather(*(drain(ws) for ws in sockets))


async def _chromium(url: str) -> None:
    async with Chromium() as browser:
        for _ in range(CLIENTS):
            await browser.open(url)
        print("ready", flush=True)
        await asyncio.sleep(3600)


async def _stalled(url: str) -> None:
    async with aiohttp.ClientSession() as session, session.ws_connect(url + "ws", max_msg_size=0) as ws:
        connected = time.time()
        print("ready", flush=True)
        await ws.receive()  # the hello
        await asyncio.sleep(STALL_S)
        resumed = time.time()
        messages: list[dict[str, Any]] = []
        while len(messages) < 400:
            try:
                message = await ws.receive(2.0)
            except TimeoutError:
                break
            if message.type != aiohttp.WSMsgType.TEXT:
                break
            data = json.loads(message.data)
            if data.get("type") == "state":
                messages.append({"wall": time.time(), "t": data["t"], "received": len(messages) + 1})
                await ws.send_str(json.dumps({"cmd": "ack", "seq": data["seq"]}))
        print(json.dumps({"connected_wall": connected, "resumed_wall": resumed, "received_at_resume": 0,
                          "messages": messages}), flush=True)


async def _paused(url: str) -> None:
    """A Chromium page whose JavaScript is paused in the debugger for STALL_S, then run again;
    what it shows after, polled every 10 ms for 2 s."""
    async with Chromium() as browser:
        page = await browser.open(url)
        await page.wait_for("window.view && view.hello !== null", 30)
        await page.send("Debugger.enable")
        await page.send("Debugger.pause")  # from the next state's handler on
        connected = time.time()
        print("ready", flush=True)
        await asyncio.sleep(STALL_S)
        await page.send("Debugger.resume")
        resumed = time.time()
        at_resume = await page.evaluate("view.received")
        messages: list[dict[str, Any]] = []
        while time.time() < resumed + 2.0:
            shown = await page.evaluate("view.shown ? [view.shown.t, view.received] : null")
            if shown and (not messages or shown[0] != messages[-1]["t"]):
                messages.append({"wall": time.time(), "t": shown[0], "received": shown[1]})
            await asyncio.sleep(0.01)
        print(json.dumps({"connected_wall": connected, "resumed_wall": resumed, "received_at_resume": at_resume,
                          "messages": messages}), flush=True)


async def _helper(kind: str, url: str) -> None:
    """One helper until the benchmark terminates it: SIGTERM cancels it, so it leaves its
    `async with` blocks (the browser is ended with it)."""
    task = asyncio.current_task()
    assert task is not None
    asyncio.get_running_loop().add_signal_handler(signal.SIGTERM, task.cancel)
    try:
        await {"ws": _ws_clients, "chromium": _chromium, "stalled": _stalled, "paused": _paused}[kind](url)
    except asyncio.CancelledError:
        pass


if __name__ == "__main__":
    asyncio.run(_helper(sys.argv[1], sys.argv[2]))
