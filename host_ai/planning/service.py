"""The planner service: asyncio TCP on 127.0.0.1, newline-delimited JSON, many clients at once.

`PlannerService` owns one `HybridPlanner` (so each robot's ERRT waypoint cache lives across
frames and clients) and counts requests, errors, methods, events and latencies for the "stats"
op. A bad request gets an error reply and the connection stays open; one client's garbage never
touches another client. `main()` is the `host-ai-planner` console script (also
`python -m host_ai.planning`); its first line of output is `listening on 127.0.0.1:PORT`.
A `PlannerService` changes nothing outside itself: `close()` ends its own connections only, and
the process-wide tuning (`gc.freeze()` of the start-up objects) is `main()`'s, the process owner's.

Limits, so that it can face a team's network: lines of at most MAX_LINE_BYTES, every number in
a request bounded (messages.MAX_*), at most `max_path_points` points per path and
`max_reply_bytes` per reply, `budget_s` of planning per request (`over_budget` past it), at
most `max_clients` connections (one more is told `busy` and closed), and a connection that sends
nothing for `idle_timeout_s` is closed. Each kind of event (busy, idle, an error of the event
loop) is logged once, the first time, and counted in stats "events" after that.

Requests are parsed on the event loop (bounded work: the lists are capped before they are
read) and planned on one worker thread, one at a time in arrival order (the planner is not
thread-safe), so a ping or a refusal is answered while another client's plan is being made.
It does not authenticate.
"""

import argparse
import asyncio
import collections
import concurrent.futures
import gc
import logging
import os
import signal
import sys
import time

import numpy as np

from host_ai.planning.messages import (
    Request,
    RequestError,
    encode,
    encode_plans,
    error_reply,
    ok_reply,
    parse_request,
)
from host_ai.planning.planner import HybridPlanner, PlannerSettings, PlanningTimeout

DEFAULT_PORT = 10_400
# The largest request the bounds allow is ~10 kB; a line is parsed on the event loop.
MAX_LINE_BYTES = 1 << 16
MAX_REPLY_BYTES = 1 << 20
MAX_PATH_POINTS = 4_000  # 200 m at 0.05 m; the longest straight path on the largest field is ~570
DEFAULT_BUDGET_S = 0.25  # the worst bounded batch (16 robots, 128 obstacles) measured ~0.2 s
DEFAULT_MAX_CLIENTS = 64
DEFAULT_IDLE_TIMEOUT_S = 300.0
LATENCY_WINDOW = 10_000
READ_CHUNK_BYTES = 65_536

log = logging.getLogger(__name__)


class PlannerService:
    def __init__(
        self,
        planner: HybridPlanner | None = None,
        budget_s: float = DEFAULT_BUDGET_S,
        max_clients: int = DEFAULT_MAX_CLIENTS,
        idle_timeout_s: float = DEFAULT_IDLE_TIMEOUT_S,
        max_path_points: int = MAX_PATH_POINTS,
        max_reply_bytes: int = MAX_REPLY_BYTES,
    ) -> None:
        self.planner = planner or HybridPlanner()
        self.budget_s = budget_s
        self.max_clients = max_clients
        self.idle_timeout_s = idle_timeout_s
        self.max_path_points = max_path_points
        self.max_reply_bytes = max_reply_bytes
        self.requests: collections.Counter[str] = collections.Counter()
        self.errors: collections.Counter[str] = collections.Counter()
        self.methods: collections.Counter[str] = collections.Counter()
        self.events: collections.Counter[str] = collections.Counter()
        self.latencies_ms: collections.deque[float] = collections.deque(maxlen=LATENCY_WINDOW)
        self.clients = 0
        self.server: asyncio.Server | None = None
        # Each open connection's task and writer: close() ends these and nothing else.
        self._connections: dict[asyncio.Task, asyncio.StreamWriter] = {}
        self._closing = False
        # The planner's one thread: created on the first plan, ended by close().
        self._worker: concurrent.futures.ThreadPoolExecutor | None = None

    def event(self, kind: str, message: str) -> None:
        """Count an event; log it only the first time its kind happens."""
        self.events[kind] += 1
        if self.events[kind] == 1:
            log.warning("%s (%s: logged once, counted in stats.events)", message, kind)

    def loop_exception(self, loop: asyncio.AbstractEventLoop, context: dict) -> None:
        """An exception handler for the service's event loop: asyncio's own complaints (a failed
        accept when file descriptors run out, say) become one log line per kind."""
        exc = context.get("exception")
        kind = type(exc).__name__ if exc is not None else context.get("message", "loop")
        self.event(f"loop:{kind}", f"event loop: {context.get('message')}: {exc}")

    def _parsed(self, line: bytes) -> Request | bytes:
        """The request, or the encoded reply when there is nothing to plan (ping, stats, an
        error): every exception is answered."""
        try:
            request = parse_request(line)
        except RequestError as exc:
            self.errors[exc.code] += 1
            return encode(error_reply(exc.code, exc.message, exc.request_id))
        except Exception as exc:  # a parser bug must not take the connection down
            return self._internal(exc, None)
        self.requests[request.op] += 1
        if request.op == "ping":
            return encode(ok_reply(request.request_id, op="pong"))
        if request.op == "stats":
            try:
                return encode(ok_reply(request.request_id, stats=self.stats()))
            except Exception as exc:
                return self._internal(exc, request.request_id)
        return request

    def _internal(self, exc: BaseException, request_id: object) -> bytes:
        self.errors["internal"] += 1
        return encode(error_reply("internal", _described(exc), request_id))

    def _plan(self, request: Request, started: float) -> tuple[bytes, tuple]:
        """Plan and encode one request (on the worker thread): the reply and what to count (on
        the loop's thread, so that stats never reads a counter being written)."""
        request_id = request.request_id
        deadline = started + self.budget_s
        try:
            plans = self.planner.plan_batch(
                request.field,
                request.obstacles,
                request.robots,
                request.limits,
                request.dt_s,
                expired=lambda: time.perf_counter() > deadline,
                zones=request.zones,
            )
            longest = max((len(plan.path) for plan in plans), default=0)
            if longest > self.max_path_points:
                message = f"a path of {longest} points; at most {self.max_path_points}"
                return encode(error_reply("too_large", message, request_id)), ("too_large",)
            elapsed_ms = (time.perf_counter() - started) * 1e3
            reply = encode_plans(request_id, plans, elapsed_ms, request.op)
        except PlanningTimeout:
            message = f"planning took over the budget of {self.budget_s * 1e3:g} ms"
            return encode(error_reply("over_budget", message, request_id)), ("over_budget",)
        except Exception as exc:  # a planner or encoder bug must not take the connection down
            return encode(error_reply("internal", _described(exc), request_id)), ("internal",)
        if len(reply) > self.max_reply_bytes:
            message = f"the reply is {len(reply)} bytes; at most {self.max_reply_bytes}"
            return encode(error_reply("too_large", message, request_id)), ("too_large",)
        return reply, ("ok", [plan.method for plan in plans], elapsed_ms)

    def _count(self, outcome: tuple) -> None:
        if outcome[0] == "ok":
            self.methods.update(outcome[1])
            self.latencies_ms.append(outcome[2])
        else:
            self.errors[outcome[0]] += 1

    async def _answer(self, line: bytes) -> bytes:
        parsed = self._parsed(line)
        if isinstance(parsed, bytes):
            return parsed
        if self._worker is None:
            self._worker = concurrent.futures.ThreadPoolExecutor(1, "planner")
        loop = asyncio.get_running_loop()
        # The budget counts from when the worker takes the request, not from its arrival.
        reply, outcome = await loop.run_in_executor(
            self._worker, lambda: self._plan(parsed, time.perf_counter())
        )
        self._count(outcome)
        return reply

    def stats(self) -> dict:
        latencies = np.array(self.latencies_ms) if self.latencies_ms else np.zeros(1)
        p50, p90, p99 = np.percentile(latencies, [50, 90, 99])
        return {
            "requests": dict(self.requests),
            "errors": dict(self.errors),
            "methods": dict(self.methods),
            "events": dict(self.events),
            "clients": self.clients,
            "latency_ms": {
                "count": len(self.latencies_ms),
                "p50": round(float(p50), 3),
                "p90": round(float(p90), 3),
                "p99": round(float(p99), 3),
                "max": round(float(latencies.max()), 3),
            },
        }

    async def serve_client(
        self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter
    ) -> None:
        if self._closing:  # accepted just before close(): not served
            writer.close()
            return
        if len(self._connections) >= self.max_clients:
            self.event("busy", f"refused a connection: {self.max_clients} are open")
            self.errors["busy"] += 1
            message = f"the server takes {self.max_clients} connections at once"
            writer.write(encode(error_reply("busy", message)))
            writer.close()
            return
        task = asyncio.current_task()
        self._connections[task] = writer
        self.clients += 1
        buffer = bytearray()
        discarding = False
        try:
            while chunk := await self._read(reader):
                buffer += chunk
                while (end := buffer.find(b"\n")) >= 0:
                    line = bytes(buffer[:end])
                    del buffer[: end + 1]
                    if discarding:
                        discarding = False
                    elif len(line) > MAX_LINE_BYTES:
                        writer.write(self._too_large())
                    elif line.strip():
                        writer.write(await self._answer(line))
                if len(buffer) > MAX_LINE_BYTES:
                    if not discarding:
                        writer.write(self._too_large())
                    buffer.clear()
                    discarding = True
                await writer.drain()
        except (ConnectionError, asyncio.IncompleteReadError):
            pass
        except asyncio.CancelledError:
            # close() cancelled the plan this connection waited for: end quietly (a cancelled
            # stream task would make asyncio log it). Any other cancellation goes on up.
            if not self._closing:
                raise
        finally:
            self.clients -= 1
            del self._connections[task]
            writer.close()

    async def _read(self, reader: asyncio.StreamReader) -> bytes:
        """The next chunk; b"" at the end, and after `idle_timeout_s` without a byte."""
        try:
            return await asyncio.wait_for(reader.read(READ_CHUNK_BYTES), self.idle_timeout_s)
        except TimeoutError:
            self.event("idle", f"closed a connection idle for {self.idle_timeout_s:g} s")
            return b""

    def _too_large(self) -> bytes:
        self.errors["too_large"] += 1
        return encode(error_reply("too_large", f"a line is limited to {MAX_LINE_BYTES} bytes"))

    async def start(self, host: str = "127.0.0.1", port: int = DEFAULT_PORT) -> int:
        """Listen; returns the bound port (useful with port 0)."""
        self.server = await asyncio.start_server(self.serve_client, host, port)
        return self.server.sockets[0].getsockname()[1]

    async def close(self) -> None:
        """Stop listening and end this service's open connections; other tasks on the loop
        keep running."""
        self._closing = True
        if self.server is not None:
            self.server.close()
        # Aborting the transport ends a connection's read (or drain) and so its task, normally;
        # cancelling the task instead makes Python 3.11's stream callback log a CancelledError.
        tasks = list(self._connections)
        for writer in self._connections.values():
            writer.transport.abort()
        if self._worker is not None:
            # A plan already running finishes within its budget; the queued ones are dropped.
            self._worker.shutdown(wait=False, cancel_futures=True)
        await asyncio.gather(*tasks, return_exceptions=True)
        if self.server is not None:
            await self.server.wait_closed()


def _described(exc: BaseException) -> str:
    """An exception for an error reply: its type and message, at most 300 characters."""
    text = f"{type(exc).__name__}: {exc}"
    return text if len(text) <= 300 else text[:297] + "..."


async def _serve(service: PlannerService, host: str, port: int, stdin_watch: bool) -> None:
    """Serve until SIGINT or SIGTERM (or, with `stdin_watch`, the end of stdin: the parent that
    holds its other end has gone, however it ended), then close and print the summary."""
    loop = asyncio.get_running_loop()
    loop.set_exception_handler(service.loop_exception)
    stopped = asyncio.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(signum, stopped.set)
    if stdin_watch:
        stdin = sys.stdin.fileno()

        def on_stdin() -> None:
            if not os.read(stdin, 4096):
                loop.remove_reader(stdin)
                stopped.set()

        loop.add_reader(stdin, on_stdin)
    bound = await service.start(host, port)
    print(f"listening on {host}:{bound}", flush=True)
    try:
        await stopped.wait()
    finally:
        await service.close()
        try:
            print(_summary(service), flush=True)
        except BrokenPipeError:  # whoever read our stdout has gone (a parent that died)
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())


def _summary(service: PlannerService) -> str:
    served = sum(service.requests.values())
    errors = sum(service.errors.values())
    events = ", ".join(f"{kind} {n}" for kind, n in sorted(service.events.items())) or "none"
    return f"planner stopped: {served} requests, {errors} errors, events: {events}"


def _positive(text: str) -> float:
    value = float(text)
    if not 0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return value


def _count(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {text!r}")
    return value


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="host-ai-planner", description=__doc__.splitlines()[0])
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--port", type=int, default=DEFAULT_PORT, help="0 picks a free port")
    parser.add_argument("--seed", type=int, default=PlannerSettings.seed, help="ERRT random seed")
    parser.add_argument(
        "--budget-ms",
        type=_positive,
        default=DEFAULT_BUDGET_S * 1e3,
        help="planning time per request before it is refused (over_budget)",
    )
    parser.add_argument(
        "--max-clients", type=_count, default=DEFAULT_MAX_CLIENTS, help="connections at once"
    )
    parser.add_argument(
        "--idle-timeout",
        type=_positive,
        default=DEFAULT_IDLE_TIMEOUT_S,
        help="seconds without a byte before a connection is closed",
    )
    parser.add_argument(
        "--stdin-watch",
        action="store_true",
        help="stop when stdin ends (a parent passes a pipe, so its death stops the service)",
    )
    args = parser.parse_args(argv)
    logging.basicConfig(format="host-ai-planner: %(message)s", stream=sys.stderr)
    service = PlannerService(
        HybridPlanner(PlannerSettings(seed=args.seed)),
        budget_s=args.budget_ms / 1e3,
        max_clients=args.max_clients,
        idle_timeout_s=args.idle_timeout,
    )
    # This process is the planner's alone and everything alive now (modules, the planner) lives
    # as long as it does: keep it out of the collector's full passes, which would otherwise stall
    # a request for milliseconds now and then. A library call never does this to its caller.
    gc.collect()
    gc.freeze()
    try:
        asyncio.run(_serve(service, args.host, args.port, args.stdin_watch))
    except OSError as exc:
        print(f"host-ai-planner: cannot listen on {args.host}:{args.port}: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
