"""The planner service under abuse (issue 15), against a `python -m host_ai.planning` child.

Prints: how long the 500 km `plan` request (the 230-byte line that once made a 200 MB reply)
takes to be refused, and the child's peak RSS (VmHWM) after it; then the round-trip time of pings
sent by one client every 5 ms while another client's 10,000-obstacle `plan_batch` is refused,
and while the heaviest batch the bounds allow (16 robots, 128 obstacles, 20 x 20 m field) is
planned: count, median, p99 and max of the pings, and each batch's own round trip. Last, a child
with only 128 file descriptors flooded with connections (until 10 fail): its stderr lines, and
whether a fresh client's ping is answered after the flood.

Run: `.venv/bin/python -m benchmarks planner_service` (part of `make bench`).
"""

import json
import resource
import socket
import subprocess
import sys
import threading
import time

import numpy as np

from host_ai.planning.client import PlannerClient, spawn_subprocess
from host_ai.planning.messages import MAX_FIELD_SIDE_M, MAX_OBSTACLES, MAX_ROBOTS

PING_PERIOD_S = 0.005


def _peak_rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status") as status:
        for line in status:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def _line(message: dict) -> bytes:
    return json.dumps({"v": 1, "id": 1, **message}).encode() + b"\n"


def _request(client: PlannerClient, line: bytes) -> tuple[float, str]:
    """Round trip in ms of one encoded request and the reply's outcome ("ok" or the error
    code). The reply is decoded after the clock stops: in the pinging process a big reply's
    decoding would otherwise hold the GIL and be counted as the server's delay."""
    started = time.perf_counter()
    client.sock.sendall(line)
    reply = client.reader.readline()
    elapsed_ms = (time.perf_counter() - started) * 1e3
    if reply.startswith(b'{"v":1,"id":1,"ok":true'):
        return elapsed_ms, "ok"
    return elapsed_ms, json.loads(reply)["error"]["code"]


def huge_field(port: int, pid: int) -> None:
    message = {
        "op": "plan",
        "field": {"length": 5e5, "width": 5e5},
        "obstacles": [],
        "robot": {"id": 1, "pos": [-2e5, -2e5], "vel": [0, 0], "target": [2e5, 2e5]},
        "limits": {"v_max": 3.0, "a_max": 3.0},
        "dt": 0.016,
    }
    print(f"500 km request: {len(json.dumps(message))} bytes")
    with PlannerClient("127.0.0.1", port) as client:
        times = [_request(client, _line(message)) for _ in range(20)]
    outcomes = {outcome for _, outcome in times}
    ms = np.array([t for t, _ in times])
    print(
        f"  refused as {', '.join(sorted(outcomes))}: median {np.median(ms):.3f} ms, "
        f"max {ms.max():.3f} ms over 20; server peak RSS {_peak_rss_mb(pid):.1f} MB"
    )


def _heaviest_batch() -> dict:
    rng = np.random.default_rng(15)
    side = MAX_FIELD_SIDE_M
    half = side / 2 - 1.0
    obstacles = [
        {"x": float(x), "y": float(y), "r": 0.5}
        for x, y in rng.uniform(-half, half, (MAX_OBSTACLES, 2))
    ]
    robots = [
        {
            "id": k,
            "pos": [-side / 2 + 0.1, -half + k],
            "vel": [10.0, 10.0],
            "target": [side / 2 - 0.1, half - k],
        }
        for k in range(MAX_ROBOTS)
    ]
    return {
        "op": "plan_batch",
        "field": {"length": side, "width": side},
        "obstacles": obstacles,
        "robots": robots,
        "limits": {"v_max": 10.0, "a_max": 50.0},
        "dt": 1.0,
    }


def _ten_thousand_obstacles() -> dict:
    batch = _heaviest_batch()
    return {**batch, "obstacles": [{"x": 0.0, "y": 0.0, "r": 0.1}] * 10_000}


def pings_during(port: int, name: str, message: dict, rounds: int) -> None:
    heavy_ms, outcomes, pings_ms = [], [], []
    done = threading.Event()
    line, ping = _line(message), _line({"op": "ping"})

    def heavy() -> None:
        with PlannerClient("127.0.0.1", port, timeout_s=30) as client:
            for _ in range(rounds):
                elapsed, outcome = _request(client, line)
                heavy_ms.append(elapsed)
                outcomes.append(outcome)
        done.set()

    with PlannerClient("127.0.0.1", port) as pinger:
        worker = threading.Thread(target=heavy)
        worker.start()
        while not done.is_set():
            pings_ms.append(_request(pinger, ping)[0])
            time.sleep(PING_PERIOD_S)
        worker.join()
    ms = np.array(pings_ms)
    print(
        f"{name} ({len(line) / 1e3:.0f} kB, {rounds} times: "
        f"{', '.join(sorted(set(outcomes)))}, round trip median {np.median(heavy_ms):.1f} ms, "
        f"max {max(heavy_ms):.1f} ms)\n  pings meanwhile: {len(ms)}, median {np.median(ms):.2f} ms, "
        f"p99 {np.percentile(ms, 99):.2f} ms, max {ms.max():.2f} ms"
    )


def fd_flood(extra: list[str]) -> None:
    def few_descriptors() -> None:
        resource.setrlimit(resource.RLIMIT_NOFILE, (128, 128))

    child = subprocess.Popen(
        [sys.executable, "-m", "host_ai.planning", "--port", "0", *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=few_descriptors,
    )
    try:
        port = int(child.stdout.readline().rsplit(":", 1)[1])
        held, failed = [], 0
        while failed < 10 and len(held) < 400:
            try:
                held.append(socket.create_connection(("127.0.0.1", port), timeout=0.5))
            except OSError:
                failed += 1
        time.sleep(1.0)
        for sock in held:
            sock.close()
        time.sleep(1.0)
        try:
            with PlannerClient("127.0.0.1", port, timeout_s=5) as client:
                answered = client.ping()
        except OSError:
            answered = False
    finally:
        child.terminate()
        _, err = child.communicate(timeout=10)
    print(
        f"fd limit 128, {' '.join(extra) or 'default cap'}: {len(held)} connections held, "
        f"{len(err.splitlines())} stderr lines, ping after the flood "
        f"{'answered' if answered else 'not answered'}"
    )


def main() -> None:
    with spawn_subprocess() as server:
        huge_field(server.port, server.process.pid)
        pings_during(server.port, "10,000-obstacle plan_batch", _ten_thousand_obstacles(), 200)
        pings_during(server.port, "heaviest allowed plan_batch", _heaviest_batch(), 5)
        print(f"server peak RSS at the end {_peak_rss_mb(server.process.pid):.1f} MB")
    fd_flood(["--max-clients", "1000"])
    fd_flood([])


if __name__ == "__main__":
    main()
