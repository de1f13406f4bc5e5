import json
import socket
import threading

import numpy as np
import pytest

from host_ai.field import Field
from host_ai.planning.client import PlannerClient, PlannerError, spawn_subprocess, start_in_thread
from host_ai.planning.service import MAX_LINE_BYTES

FIELD = Field()
LIMITS = {"v_max": 3.0, "a_max": 3.0}
OBSTACLES = [{"x": 0.5, "y": -1.0, "r": 0.18}, {"x": 0.0, "y": 0.0, "r": 0.18}]


def _robots(count):
    return [
        {"id": k, "pos": [-5.0, -4.0 + 0.8 * k], "vel": [0.0, 0.0], "target": [3.0, -4.0 + 0.8 * k]}
        for k in range(count)
    ]


@pytest.fixture(scope="module")
def server():
    running = start_in_thread()
    yield running
    running.stop()


def _raw(server):
    sock = socket.create_connection((server.host, server.port), timeout=5)
    return sock, sock.makefile("rb")


def test_plan_batch_answers_every_robot_with_a_dense_path(server):
    with PlannerClient(server.host, server.port) as client:
        plans = client.plan_batch(FIELD, OBSTACLES, _robots(11), LIMITS, 0.016)
    assert [plan["id"] for plan in plans] == list(range(11))
    for plan in plans:
        assert plan["method"] in ("straight", "parabola", "errt")
        path = np.array(plan["path"])
        assert np.hypot(*np.diff(path, axis=0).T).max() <= 0.05 + 1e-6
        assert plan["length_m"] > 0 and plan["eta_s"] > 0 and len(plan["cmd_vel"]) == 2


def test_issue_example_is_answered_with_its_id_and_timing(server):
    sock, reader = _raw(server)
    request = {
        "v": 1,
        "id": 7,
        "op": "plan_batch",
        "field": {"length": 12.0, "width": 9.0},
        "obstacles": [{"x": 0.5, "y": -1.0, "r": 0.18}],
        "robots": [{"id": 3, "pos": [-5.0, 0.0], "vel": [0.0, 0.0], "target": [5.0, 0.0]}],
        "limits": LIMITS,
        "dt": 0.016,
    }
    sock.sendall(json.dumps(request).encode() + b"\n")
    reply = json.loads(reader.readline())
    sock.close()
    assert reply["v"] == 1 and reply["id"] == 7 and reply["ok"] is True
    assert reply["elapsed_ms"] >= 0
    # (5, 0) is inside the positive defense area: the plan stops at its edge and says so.
    assert reply["plans"][0]["target_blocked"] is True


def test_bad_lines_get_errors_and_the_connection_keeps_serving(server):
    sock, reader = _raw(server)
    sock.sendall(
        b"{oops\n" + b'{"v": 1, "id": 2, "op": "warp"}\n' + b'{"v": 1, "id": 3, "op": "ping"}\n'
    )
    replies = [json.loads(reader.readline()) for _ in range(3)]
    sock.close()
    assert [r["ok"] for r in replies] == [False, False, True]
    assert replies[0]["error"]["code"] == "bad_json"
    assert replies[1]["error"]["code"] == "unknown_op" and replies[1]["id"] == 2


def test_a_request_split_over_many_writes_is_read_whole(server):
    sock, reader = _raw(server)
    for byte in b'{"v": 1, "id": 9, "op": "ping"}\n':
        sock.sendall(bytes([byte]))
    reply = json.loads(reader.readline())
    sock.close()
    assert reply["ok"] and reply["id"] == 9


def test_an_oversized_line_is_refused_without_closing(server):
    sock, reader = _raw(server)
    sock.sendall(b"x" * (MAX_LINE_BYTES + 10) + b"\n" + b'{"v": 1, "id": 4, "op": "ping"}\n')
    first, second = json.loads(reader.readline()), json.loads(reader.readline())
    sock.close()
    assert first["error"]["code"] == "too_large"
    assert second["ok"] and second["id"] == 4


def test_several_clients_at_once_each_get_their_own_answers(server):
    results, errors = {}, []

    def worker(k):
        try:
            with PlannerClient(server.host, server.port) as client:
                for _ in range(5):
                    plans = client.plan_batch(FIELD, OBSTACLES, _robots(3), LIMITS, 0.016)
                    assert len(plans) == 3
                results[k] = True
        except Exception as exc:  # reported below
            errors.append(exc)

    bad, bad_reader = _raw(server)
    bad.sendall(b"garbage\n" * 50)
    threads = [threading.Thread(target=worker, args=(k,)) for k in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=30)
    replies = [json.loads(bad_reader.readline()) for _ in range(50)]
    bad.close()
    assert not errors and len(results) == 4
    assert all(r["error"]["code"] == "bad_json" for r in replies)


def test_client_raises_the_servers_error_code(server):
    with PlannerClient(server.host, server.port) as client:
        with pytest.raises(PlannerError) as caught:
            client.plan(
                FIELD,
                OBSTACLES,
                {"id": 1, "pos": [7.0, 0.0], "vel": [0, 0], "target": [0, 0]},
                LIMITS,
                0.016,
            )
        assert caught.value.code == "out_of_field"
        assert client.ping()  # still usable


def test_stats_count_requests_and_report_latency_percentiles(server):
    with PlannerClient(server.host, server.port) as client:
        before = client.stats()
        client.plan(FIELD, OBSTACLES, _robots(1)[0], LIMITS, 0.016)
        after = client.stats()
    assert after["requests"].get("plan", 0) == before["requests"].get("plan", 0) + 1
    latency = after["latency_ms"]
    assert 0 < latency["p50"] <= latency["p90"] <= latency["p99"] <= latency["max"]


def test_subprocess_prints_its_port_first_and_serves():
    running = spawn_subprocess()
    try:
        with PlannerClient(running.host, running.port) as client:
            assert client.ping()
    finally:
        running.stop()


def test_a_robot_ignoring_its_own_body_over_the_socket_is_not_escaped(server):
    robots = _robots(3)
    bodies = [{"x": r["pos"][0], "y": r["pos"][1], "r": 0.18} for r in robots]
    for k, robot in enumerate(robots):
        robot["ignore"] = [len(OBSTACLES) + k]
    with PlannerClient(server.host, server.port) as client:
        plans = client.plan_batch(FIELD, OBSTACLES + bodies, robots, LIMITS, 0.016)
        with pytest.raises(PlannerError) as caught:
            client.plan_batch(FIELD, OBSTACLES, robots, LIMITS, 0.016)  # indices out of range
        assert caught.value.code == "bad_value"
        assert client.ping()  # the connection stays open
    assert [plan.get("escaped", False) for plan in plans] == [False] * 3
    assert all(plan["method"] in ("straight", "parabola", "errt") for plan in plans)


def test_the_client_sends_the_whole_field_so_the_server_plans_on_its_defense_area(server):
    robot = {"id": 1, "pos": [2.0, 0.0], "vel": [0.0, 0.0], "target": [5.5, 0.0]}  # in the default area
    ends = {}
    with PlannerClient(server.host, server.port) as client:
        for depth_m in (1.8, 1.0, 0.0):
            field = Field(defense_depth_m=depth_m, defense_width_m=2 * depth_m)
            plan = client.plan(field, [], robot, LIMITS, 0.016)
            ends[depth_m] = (plan["path"][-1][0], plan.get("target_blocked", False))
    assert ends[1.8][1] and ends[1.0][1] and not ends[0.0][1]
    assert ends[1.8][0] < FIELD.half_length_m - 1.8 < ends[1.0][0] < FIELD.half_length_m - 1.0
    assert ends[0.0][0] == pytest.approx(5.5)


def test_the_client_takes_a_field_not_a_dict(server):
    with PlannerClient(server.host, server.port) as client:
        with pytest.raises(TypeError, match="Field"):
            client.plan_batch({"length": 12.0, "width": 9.0}, OBSTACLES, _robots(1), LIMITS, 0.016)
