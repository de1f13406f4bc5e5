"""A small synchronous client for the planner service, and two ways to start a server for it.

    from host_ai.field import Field
    from host_ai.planning.client import PlannerClient, start_in_thread
    with start_in_thread() as server, PlannerClient(server.host, server.port) as planner:
        # or spawn_subprocess(): either server is stopped on leaving the block
        plans = planner.plan_batch(
            Field(),
            [{"x": 0.5, "y": -1.0, "r": 0.18}],
            [{"id": 3, "pos": [-5.0, 0.0], "vel": [0.0, 0.0], "target": [5.0, 0.0]}],
            {"v_max": 3.0, "a_max": 3.0},
            0.016,
        )

The field goes on the wire whole (messages.field_message); obstacles, robots and limits are the
request's JSON objects as documented in docs/host_ai.md. One persistent TCP socket, one request
in flight at a time (requests carry an increasing id and the reply's id is checked). An error
reply raises `PlannerError` with the server's code. It does not reconnect by itself: after a
`ConnectionError`, make a new client.
"""

import asyncio
import json
import os
import socket
import subprocess
import sys
import threading
from collections.abc import Callable

from host_ai.field import Field
from host_ai.planning.messages import field_message
from host_ai.planning.service import PlannerService


class PlannerError(RuntimeError):
    """The service answered {"ok": false}; `code` is one of messages.ERROR_CODES."""

    def __init__(self, code: str, message: str) -> None:
        super().__init__(f"{code}: {message}")
        self.code = code


class PlannerClient:
    def __init__(self, host: str = "127.0.0.1", port: int = 10_400, timeout_s: float = 5.0) -> None:
        self.sock = socket.create_connection((host, port), timeout=timeout_s)
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.reader = self.sock.makefile("rb")
        self.next_id = 1

    def request(self, message: dict) -> dict:
        """Send one request (v and id are filled in) and return its successful reply."""
        request_id = self.next_id
        self.next_id += 1
        self.sock.sendall(json.dumps({"v": 1, "id": request_id, **message}).encode() + b"\n")
        line = self.reader.readline()
        if not line:
            raise ConnectionError("planner service closed the connection")
        reply = json.loads(line)
        if not reply.get("ok"):
            error = reply.get("error", {})
            raise PlannerError(error.get("code", "?"), error.get("message", ""))
        if reply.get("id") != request_id:
            raise ConnectionError(f"reply id {reply.get('id')!r} does not match {request_id}")
        return reply

    def plan_batch(
        self, field: Field, obstacles: list[dict], robots: list[dict], limits: dict, dt: float,
        zones: list[dict] | None = None,
    ) -> list[dict]:
        """Plans (dicts as in docs/host_ai.md) for every robot, in the order given, on `field`;
        `zones` are forbidden rectangles ({"xmin", "ymin", "xmax", "ymax"}) for the batch."""
        message = {
            "op": "plan_batch",
            "field": field_message(field),
            "obstacles": obstacles,
            "robots": robots,
            "limits": limits,
            "dt": dt,
        }
        if zones:
            message["zones"] = zones
        reply = self.request(message)
        return reply["plans"]

    def plan(
        self, field: Field, obstacles: list[dict], robot: dict, limits: dict, dt: float
    ) -> dict:
        """One robot's plan on `field`."""
        reply = self.request(
            {
                "op": "plan",
                "field": field_message(field),
                "obstacles": obstacles,
                "robot": robot,
                "limits": limits,
                "dt": dt,
            }
        )
        return reply["plan"]

    def ping(self) -> bool:
        return self.request({"op": "ping"}).get("op") == "pong"

    def stats(self) -> dict:
        return self.request({"op": "stats"})["stats"]

    def close(self) -> None:
        self.reader.close()
        self.sock.close()

    def __enter__(self) -> "PlannerClient":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class RunningServer:
    """A planner service this process started: where it listens, and how to end it.

    `stop()` ends the service and waits for it; calling it again does nothing. As a context
    manager it stops the service on leaving the block, by an exception too:

        with spawn_subprocess() as server:
            with PlannerClient(server.host, server.port) as planner:
                ...
    """

    def __init__(
        self, host: str, port: int, stop: Callable[[], None], process: subprocess.Popen | None = None
    ) -> None:
        self.host = host
        self.port = port
        self.process = process  # the child process, for a server from spawn_subprocess
        self.stopped = False
        self._stop = stop
        self._lock = threading.Lock()

    def stop(self) -> None:
        with self._lock:
            if self.stopped:
                return
            self.stopped = True
            self._stop()

    def __enter__(self) -> "RunningServer":
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def start_in_thread(host: str = "127.0.0.1", port: int = 0) -> RunningServer:
    """Run a PlannerService on its own event loop in a daemon thread; returns once it listens."""
    loop = asyncio.new_event_loop()
    service = PlannerService()
    bound = loop.run_until_complete(service.start(host, port))
    thread = threading.Thread(target=loop.run_forever, name="planner-service", daemon=True)
    thread.start()

    def stop() -> None:
        try:
            asyncio.run_coroutine_threadsafe(service.close(), loop).result(timeout=5)
        finally:
            loop.call_soon_threadsafe(loop.stop)
            thread.join(timeout=5)
            if not thread.is_alive():
                loop.close()

    return RunningServer(host, bound, stop)


def spawn_subprocess(host: str = "127.0.0.1", port: int = 0) -> RunningServer:
    """Start `python -m host_ai.planning` and wait for its `listening on HOST:PORT` line.

    The child's stdin is a pipe from this process and it runs with --stdin-watch, so it stops
    when this process ends in any way (SIGKILL too) and never outlives it listening. Use it as `with spawn_subprocess() as server:` so the child ends whatever happens in the
    block. If it does not start, or waiting for it is interrupted, the child is stopped before
    the error is raised.
    """
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "host_ai.planning",
            "--host",
            host,
            "--port",
            str(port),
            "--stdin-watch",
        ],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )

    def stop() -> None:
        if process.poll() is None:
            process.terminate()
            try:
                process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
        process.stdin.close()
        process.stdout.close()

    try:
        first = process.stdout.readline().strip()
        if not first.startswith("listening on "):
            raise RuntimeError(f"planner service did not start: {first!r}")
        bound = int(first.rsplit(":", 1)[1])
    except BaseException:
        stop()
        raise
    return RunningServer(host, bound, stop, process)
