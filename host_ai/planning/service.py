"""The planner service: asyncio TCP on 127.0.0.1, newline-delimited JSON, many clients at once.

`PlannerService` owns one `HybridPlanner` (so each robot's ERRT waypoint cache lives across
frames and clients) and counts requests, errors, methods and latencies for the "stats" op. A
bad request gets an error reply and the connection stays open; one client's garbage never
touches another client. `main()` is the `host-ai-planner` console script (also
`python -m host_ai.planning`); its first line of output is `listening on 127.0.0.1:PORT`.
A `PlannerService` changes nothing outside itself: `close()` ends its own connections only, and
the process-wide tuning (`gc.freeze()` of the start-up objects) is `main()`'s, the process owner's.

Planning runs on the event loop itself: requests take milliseconds and the planner is not
thread-safe, so they are served one at a time in arrival order. It does not authenticate.
"""

import argparse
import asyncio
import collections
import gc
import sys
import time

import numpy as np

from host_ai.planning.messages import (
    RequestError,
    encode,
    encode_plans,
    error_reply,
    ok_reply,
    parse_request,
)
from host_ai.planning.planner import HybridPlanner, PlannerSettings

DEFAULT_PORT = 10_400
MAX_LINE_BYTES = 1 << 20
LATENCY_WINDOW = 10_000


class PlannerService:
    def __init__(self, planner: HybridPlanner | None = None) -> None:
        self.planner = planner or HybridPlanner()
        self.requests: collections.Counter[str] = collections.Counter()
        self.errors: collections.Counter[str] = collections.Counter()
        self.methods: collections.Counter[str] = collections.Counter()
        self.latencies_ms: collections.deque[float] = collections.deque(maxlen=LATENCY_WINDOW)
        self.clients = 0
        self.server: asyncio.Server | None = None
        # Each open connection's task and writer: close() ends these and nothing else.
        self._connections: dict[asyncio.Task, asyncio.StreamWriter] = {}
        self._closing = False

    def handle_line(self, line: bytes) -> bytes:
        """One request line -> one encoded reply line (never raises for bad input)."""
        started = time.perf_counter()
        try:
            request = parse_request(line)
        except RequestError as exc:
            self.errors[exc.code] += 1
            return encode(error_reply(exc.code, exc.message, exc.request_id))
        self.requests[request.op] += 1
        if request.op == "ping":
            return encode(ok_reply(request.request_id, op="pong"))
        if request.op == "stats":
            return encode(ok_reply(request.request_id, stats=self.stats()))
        try:
            plans = self.planner.plan_batch(
                request.field, request.obstacles, request.robots, request.limits, request.dt_s
            )
        except Exception as exc:  # a planner bug must not take the connection down
            self.errors["internal"] += 1
            message = f"{type(exc).__name__}: {exc}"
            return encode(error_reply("internal", message, request.request_id))
        self.methods.update(plan.method for plan in plans)
        elapsed_ms = (time.perf_counter() - started) * 1e3
        self.latencies_ms.append(elapsed_ms)
        return encode_plans(request.request_id, plans, elapsed_ms, request.op)

    def stats(self) -> dict:
        latencies = np.array(self.latencies_ms) if self.latencies_ms else np.zeros(1)
        p50, p90, p99 = np.percentile(latencies, [50, 90, 99])
        return {
            "requests": dict(self.requests),
            "errors": dict(self.errors),
            "methods": dict(self.methods),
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
        task = asyncio.current_task()
        self._connections[task] = writer
        self.clients += 1
        buffer = bytearray()
        discarding = False
        try:
            while chunk := await reader.read(65_536):
                buffer += chunk
                while (end := buffer.find(b"\n")) >= 0:
                    line = bytes(buffer[:end])
                    del buffer[: end + 1]
                    if discarding:
                        discarding = False
                    elif len(line) > MAX_LINE_BYTES:
                        writer.write(self._too_large())
                    elif line.strip():
                        writer.write(self.handle_line(line))
                if len(buffer) > MAX_LINE_BYTES:
                    if not discarding:
                        writer.write(self._too_large())
                    buffer.clear()
                    discarding = True
                await writer.drain()
        except (ConnectionError, asyncio.IncompleteReadError):
            pass
        finally:
            self.clients -= 1
            del self._connections[task]
            writer.close()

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
        await asyncio.gather(*tasks, return_exceptions=True)
        if self.server is not None:
            await self.server.wait_closed()


async def _serve(service: PlannerService, host: str, port: int) -> None:
    bound = await service.start(host, port)
    print(f"listening on {host}:{bound}", flush=True)
    try:
        await service.server.serve_forever()
    finally:
        await service.close()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="host-ai-planner", description=__doc__.splitlines()[0])
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--port", type=int, default=DEFAULT_PORT, help="0 picks a free port")
    parser.add_argument("--seed", type=int, default=PlannerSettings.seed, help="ERRT random seed")
    args = parser.parse_args(argv)
    service = PlannerService(HybridPlanner(PlannerSettings(seed=args.seed)))
    # This process is the planner's alone and everything alive now (modules, the planner) lives
    # as long as it does: keep it out of the collector's full passes, which would otherwise stall
    # a request for milliseconds now and then. A library call never does this to its caller.
    gc.collect()
    gc.freeze()
    try:
        asyncio.run(_serve(service, args.host, args.port))
    except KeyboardInterrupt:
        pass
    except OSError as exc:
        print(f"host-ai-planner: cannot listen on {args.host}:{args.port}: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
