"""Starting and stopping the planner service leaves the caller's process as it was.

`PlannerService.close()` ends its own connections and nothing else on the loop; a server from
`start_in_thread` or `spawn_subprocess` stops on leaving its `with` block, by an exception too,
and `stop()` may be called again; no library call freezes the caller's garbage collector.
"""

import asyncio
import gc
import json
import os
import signal
import socket
import subprocess
import sys
import time

import pytest

from host_ai.planning.client import PlannerClient, spawn_subprocess, start_in_thread
from host_ai.planning.service import PlannerService

PING = b'{"v": 1, "id": 1, "op": "ping"}\n'


def test_close_ends_the_services_connections_and_leaves_other_tasks_running():
    async def scene():
        service = PlannerService()
        port = await service.start("127.0.0.1", 0)
        bystander = asyncio.create_task(asyncio.sleep(3600))
        reader, writer = await asyncio.open_connection("127.0.0.1", port)
        writer.write(PING)
        await writer.drain()
        pong = json.loads(await reader.readline())
        await service.close()
        after_close = await asyncio.wait_for(reader.read(), timeout=5)
        bystander_running = not bystander.done()
        bystander.cancel()
        writer.close()
        return pong, after_close, bystander_running, service.clients

    pong, after_close, bystander_running, clients = asyncio.run(scene())
    assert pong["ok"] and pong["op"] == "pong"
    assert after_close == b""  # the service's connection is closed ...
    assert bystander_running  # ... and the task that is not the service's still runs
    assert clients == 0


def test_a_server_in_a_thread_stops_once_however_often_stop_is_called():
    freeze_count = gc.get_freeze_count()
    with start_in_thread() as running:
        with PlannerClient(running.host, running.port) as client:
            assert client.ping()
    assert running.stopped
    running.stop()  # again: nothing to do, no error
    with pytest.raises(ConnectionRefusedError):
        socket.create_connection((running.host, running.port), timeout=2)
    assert gc.get_freeze_count() == freeze_count  # the caller's collector is the caller's


def test_leaving_the_with_block_by_an_exception_stops_the_child_process():
    with pytest.raises(RuntimeError, match="the body failed"):
        with spawn_subprocess() as running:
            with PlannerClient(running.host, running.port) as client:
                assert client.ping()
            raise RuntimeError("the body failed")
    assert running.process.poll() is not None  # ended and reaped
    assert running.stopped
    running.stop()  # idempotent
    with pytest.raises(ConnectionRefusedError):
        socket.create_connection((running.host, running.port), timeout=2)


def test_a_child_that_cannot_listen_is_stopped_and_reported():
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(RuntimeError, match="did not start"):
            spawn_subprocess(port=port)


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_stops_the_service_with_its_summary_and_no_traceback(signum):
    process = subprocess.Popen(
        [sys.executable, "-m", "host_ai.planning", "--port", "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        port = int(process.stdout.readline().rsplit(":", 1)[1])
        with PlannerClient("127.0.0.1", port) as client:
            assert client.ping()
        process.send_signal(signum)
        out, err = process.communicate(timeout=10)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    assert process.returncode == 0
    assert out.startswith("planner stopped: 1 requests, 0 errors")
    assert "Traceback" not in err


PARENT = """
import sys, time
from host_ai.planning.client import spawn_subprocess
server = spawn_subprocess()
print(server.process.pid, server.port, flush=True)
time.sleep(60)
"""


def test_a_spawned_service_stops_when_its_parent_is_killed():
    parent = subprocess.Popen([sys.executable, "-c", PARENT], stdout=subprocess.PIPE, text=True)
    try:
        child_pid, port = map(int, parent.stdout.readline().split())
        parent.kill()
        parent.wait(timeout=10)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and _alive(child_pid):
            time.sleep(0.05)
        alive = _alive(child_pid)
    finally:
        parent.stdout.close()
        if parent.poll() is None:
            parent.kill()
            parent.wait()
    if alive:
        os.kill(child_pid, signal.SIGKILL)
    assert not alive
    with pytest.raises(ConnectionRefusedError):
        socket.create_connection(("127.0.0.1", port), timeout=2)


def _alive(pid: int) -> bool:
    """Whether `pid` still runs (an orphan is reaped by init, so a zombie does not linger)."""
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False
