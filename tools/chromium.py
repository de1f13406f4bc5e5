"""Headless Chromium driven over the DevTools protocol (CDP) with aiohttp's WebSocket client: the
system's /usr/bin/chromium, nothing downloaded. Enough for the view's tests and its benchmark:
open pages, evaluate JavaScript, wait for a condition, take screenshots.

`CHROMIUM` is None on a machine without the browser; callers skip with `MISSING`.
"""

from __future__ import annotations

import asyncio
import base64
import json
import os
import shutil
import signal
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

import aiohttp

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
MISSING = "headless Chromium is not installed (apt-get install chromium; .ci/run installs it)"
# Without the background-networking flags it stalls on a closed network.
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-extensions", "--disable-dev-shm-usage", "--hide-scrollbars", "--mute-audio",
         "--disable-breakpad", "--disable-crash-reporter",
         "--remote-debugging-address=127.0.0.1", "--remote-debugging-port=0"]
START_S = 30.0


class CdpError(RuntimeError):
    pass


class Page:
    """One tab over its own DevTools WebSocket."""

    def __init__(self, ws: aiohttp.ClientWebSocketResponse, width: int, height: int) -> None:
        self.ws = ws
        self.width, self.height = width, height
        self._next = 0
        self._waiting: dict[int, asyncio.Future[Any]] = {}
        self.console: list[str] = []
        self._reader = asyncio.get_running_loop().create_task(self._read())

    async def _read(self) -> None:
        async for message in self.ws:
            if message.type != aiohttp.WSMsgType.TEXT:
                break
            data = json.loads(message.data)
            if "id" in data and data["id"] in self._waiting:
                future = self._waiting.pop(data["id"])
                if "error" in data:
                    future.set_exception(CdpError(str(data["error"])))
                else:
                    future.set_result(data.get("result", {}))
            elif data.get("method") == "Runtime.exceptionThrown":
                self.console.append(json.dumps(data["params"])[:500])
        for future in self._waiting.values():
            future.set_exception(CdpError("the page's DevTools socket closed"))

    async def send(self, method: str, **params: Any) -> Any:
        self._next += 1
        future = asyncio.get_running_loop().create_future()
        self._waiting[self._next] = future
        await self.ws.send_str(json.dumps({"id": self._next, "method": method, "params": params}))
        return await asyncio.wait_for(future, 30.0)

    async def evaluate(self, expression: str) -> Any:
        result = await self.send("Runtime.evaluate", expression=expression, returnByValue=True, awaitPromise=True)
        if "exceptionDetails" in result:
            raise CdpError(f"{expression}: {result['exceptionDetails']}")
        return result["result"].get("value")

    async def wait_for(self, expression: str, timeout_s: float = 20.0) -> Any:
        """Poll until the expression is truthy; its value."""
        deadline = time.monotonic() + timeout_s
        while True:
            value = await self.evaluate(expression)
            if value:
                return value
            if time.monotonic() > deadline:
                raise TimeoutError(f"not true within {timeout_s:g} s: {expression}")
            await asyncio.sleep(0.05)

    async def screenshot(self, path: Path) -> bytes:
        result = await self.send("Page.captureScreenshot", format="png")
        data = base64.b64decode(result["data"])
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
        return data

    async def close(self) -> None:
        self._reader.cancel()
        await self.ws.close()


class Chromium:
    """`async with Chromium() as browser: page = await browser.open(url)`; a fresh profile, and
    the browser in a process group of its own, all of which is ended and removed at the end. A
    process that may be stopped by a signal must turn it into leaving the `async with` (as
    benchmarks/bench_view.py does), or the browser outlives it."""

    def __init__(self, width: int = 1600, height: int = 1000) -> None:
        if CHROMIUM is None:
            raise RuntimeError(MISSING)
        self.width, self.height = width, height
        self.profile = Path(tempfile.mkdtemp(prefix="view-chromium-"))
        self.process: subprocess.Popen[bytes] | None = None
        self.session: aiohttp.ClientSession | None = None
        self.pages: list[Page] = []

    async def __aenter__(self) -> Chromium:
        self.process = subprocess.Popen(
            [CHROMIUM, *FLAGS, f"--user-data-dir={self.profile}", f"--window-size={self.width},{self.height}",
             "about:blank"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        active = self.profile / "DevToolsActivePort"
        deadline = time.monotonic() + START_S
        while not (active.exists() and active.read_text().count("\n") >= 1):
            if self.process.poll() is not None or time.monotonic() > deadline:
                await self.__aexit__()
                raise RuntimeError(f"chromium did not start within {START_S:g} s")
            await asyncio.sleep(0.05)
        self.port = int(active.read_text().split("\n")[0])
        self.session = aiohttp.ClientSession()
        return self

    async def open(self, url: str) -> Page:
        assert self.session is not None
        async with self.session.put(f"http://127.0.0.1:{self.port}/json/new?about:blank") as response:
            target = await response.json()
        ws = await self.session.ws_connect(target["webSocketDebuggerUrl"], max_msg_size=0)
        page = Page(ws, self.width, self.height)
        self.pages.append(page)
        await page.send("Runtime.enable")
        await page.send("Page.enable")
        await page.send("Emulation.setDeviceMetricsOverride", width=self.width, height=self.height,
                        deviceScaleFactor=1, mobile=False)
        await page.send("Page.navigate", url=url)
        return page

    async def __aexit__(self, *exc: object) -> None:
        for page in self.pages:
            await page.close()
        if self.session is not None:
            await self.session.close()
        if self.process is not None:
            self._signal_group(signal.SIGTERM)  # the browser and every process it started
            try:
                self.process.wait(10)
            except subprocess.TimeoutExpired:
                self._signal_group(signal.SIGKILL)
                self.process.wait()
            self._signal_group(signal.SIGKILL)  # a helper that outlived the browser
        shutil.rmtree(self.profile, ignore_errors=True)

    def _signal_group(self, signum: int) -> None:
        assert self.process is not None
        try:
            os.killpg(self.process.pid, signum)  # its own session: the group's id is its pid
        except ProcessLookupError:
            pass
