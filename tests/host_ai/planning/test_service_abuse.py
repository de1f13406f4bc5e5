"""The planner service under hostile or careless clients (issue 15): every bad line is answered in
the documented error shape on a connection that stays open, the work per request is bounded
(numbers, counts, path points, reply bytes, time), one client's plan never holds up another's
ping, and connections are capped and timed out with one log line per kind of event.
"""

import asyncio
import json
import logging
import socket
import threading

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from host_ai.field import Field
from host_ai.planning.client import PlannerClient
from host_ai.planning.errt import WaypointCache
from host_ai.planning.messages import (
    ERROR_CODES,
    MAX_ACCEL_M_S2,
    MAX_DT_S,
    MAX_FIELD_SIDE_M,
    MAX_OBSTACLES,
    MAX_ROBOTS,
    MAX_SPEED_M_S,
    RequestError,
    encode,
    error_reply,
    parse_request,
)
from host_ai.planning.planner import HybridPlanner, Limits, Plan, PlannerSettings, PlanRobot
from host_ai.planning.service import PlannerService

PING = b'{"v": 1, "id": 99, "op": "ping"}\n'
ROBOT = {"id": 1, "pos": [0.0, 0.0], "vel": [0.0, 0.0], "target": [1.0, 1.0]}
LIMITS = {"v_max": 3.0, "a_max": 3.0}


def _plan(**changes) -> dict:
    message = {
        "v": 1,
        "id": 1,
        "op": "plan",
        "field": {"length": 12.0, "width": 9.0},
        "obstacles": [],
        "robot": ROBOT,
        "limits": LIMITS,
        "dt": 0.016,
    }
    message.update(changes)
    return message


def _line(message: dict) -> bytes:
    return json.dumps(message).encode()


class Running:
    """A PlannerService on its own loop in a thread, with the service object at hand."""

    def __init__(self, service: PlannerService) -> None:
        self.service = service
        self.loop = asyncio.new_event_loop()
        self.port = self.loop.run_until_complete(service.start("127.0.0.1", 0))
        self.thread = threading.Thread(target=self.loop.run_forever, daemon=True)
        self.thread.start()

    def connect(self) -> tuple[socket.socket, object]:
        sock = socket.create_connection(("127.0.0.1", self.port), timeout=10)
        return sock, sock.makefile("rb")

    def stop(self) -> None:
        asyncio.run_coroutine_threadsafe(self.service.close(), self.loop).result(timeout=10)
        self.loop.call_soon_threadsafe(self.loop.stop)
        self.thread.join(timeout=10)
        self.loop.close()


@pytest.fixture
def running():
    started = []

    def start(service: PlannerService | None = None) -> Running:
        started.append(Running(service or PlannerService()))
        return started[-1]

    yield start
    for one in started:
        one.stop()


def _is_error_shape(reply: dict) -> bool:
    return (
        set(reply) == {"v", "id", "ok", "error"}
        and reply["ok"] is False
        and set(reply["error"]) == {"code", "message"}
        and reply["error"]["code"] in ERROR_CODES
    )


HOSTILE = {
    "id NaN": (b'{"v": 1, "id": NaN, "op": "ping"}', "bad_type"),
    "id Infinity": (b'{"v": 1, "id": Infinity, "op": "ping"}', "bad_type"),
    "id beyond 2**53": (_line({"v": 1, "id": 10**30, "op": "ping"}), "bad_value"),
    "id a long string": (_line({"v": 1, "id": "x" * 10_000, "op": "ping"}), "bad_value"),
    "dt 1e308": (_line(_plan(dt=1e308)), "bad_value"),
    "vel 1e155": (_line(_plan(robot={**ROBOT, "vel": [1e155, 1e155]})), "bad_value"),
    "an integer above 1e308": (
        _line(_plan()).replace(b'"dt": 0.016', b'"dt": 1' + b"0" * 400),
        "bad_value",
    ),
    "30,000-deep nesting": (  # 100,000 deep is over the line limit (too_large)
        b'{"v": 1, "x": ' + b"[" * 30_000 + b"]" * 30_000 + b"}",
        "bad_json",
    ),
    "a 500 km field": (_line(_plan(field={"length": 5e5, "width": 5e5})), "bad_value"),
    "a robot id of 10**30": (_line(_plan(robot={**ROBOT, "id": 10**30})), "bad_value"),
    "10,000 obstacles": (
        _line(_plan(obstacles=[{"x": 0.0, "y": 0.0, "r": 0.1}] * 10_000)),
        "too_large",  # 321 kB: over the line limit, refused before it is parsed
    ),
    "more obstacles than allowed": (
        _line(_plan(obstacles=[{"x": 0.0, "y": 0.0, "r": 0.1}] * (MAX_OBSTACLES + 1))),
        "bad_value",
    ),
    "too many robots": (
        _line(
            _plan(
                op="plan_batch",
                robots=[{**ROBOT, "id": k % 16} for k in range(MAX_ROBOTS + 1)],
            )
        ),
        "bad_value",
    ),
    "a huge radius": (_line(_plan(obstacles=[{"x": 0, "y": 0, "r": 1e300}])), "bad_value"),
    "a_max 1e300": (_line(_plan(limits={"v_max": 3.0, "a_max": 1e300})), "bad_value"),
}


@pytest.mark.parametrize("name", list(HOSTILE))
def test_a_hostile_line_gets_an_error_reply_and_the_connection_keeps_serving(running, name):
    line, code = HOSTILE[name]
    server = running()
    sock, reader = server.connect()
    sock.sendall(line + b"\n" + PING)
    reply, pong = json.loads(reader.readline()), json.loads(reader.readline())
    sock.close()
    assert _is_error_shape(reply) and reply["error"]["code"] == code
    assert pong == {"v": 1, "id": 99, "ok": True, "op": "pong"}


def test_the_largest_field_and_most_obstacles_allowed_are_served(running):
    server = running()
    obstacles = [{"x": -8.0 + 0.125 * k, "y": 3.0, "r": 0.05} for k in range(MAX_OBSTACLES)]
    message = _plan(
        field={"length": 20.0, "width": 20.0},
        robot={**ROBOT, "pos": [-9.9, -9.9], "target": [9.9, 9.9]},
        obstacles=obstacles,
    )
    with PlannerClient("127.0.0.1", server.port) as client:
        plan = client.request(message)["plan"]
    assert plan["method"] != "none" and len(plan["path"]) > 500


class BlockingPlanner(HybridPlanner):
    """A planner whose plan_batch waits until the test lets it go."""

    def __init__(self) -> None:
        super().__init__()
        self.entered = threading.Event()
        self.release = threading.Event()

    def plan_batch(self, *args, **kwargs):
        self.entered.set()
        assert self.release.wait(timeout=20)
        return super().plan_batch(*args, **kwargs)


def test_a_ping_is_answered_while_another_clients_plan_is_in_flight(running):
    planner = BlockingPlanner()
    server = running(PlannerService(planner))
    heavy, heavy_reader = server.connect()
    heavy.sendall(_line(_plan()) + b"\n")
    assert planner.entered.wait(timeout=10)
    try:
        with PlannerClient("127.0.0.1", server.port, timeout_s=5) as other:
            answered = other.ping()
    finally:
        planner.release.set()
    plan = json.loads(heavy_reader.readline())
    heavy.close()
    assert answered and plan["ok"] and plan["id"] == 1


class NaNPlanner(HybridPlanner):
    """A planner with a bug: its commands are NaN, which JSON cannot carry."""

    def plan_batch(self, *args, **kwargs):
        plans = super().plan_batch(*args, **kwargs)
        return [
            Plan(
                p.robot_id,
                p.method,
                p.path,
                p.length_m,
                p.eta_s,
                np.full(2, np.nan),
                False,
                False,
                p.phase,
            )
            for p in plans
        ]


def test_a_reply_that_cannot_be_encoded_is_answered_as_internal(running):
    server = running(PlannerService(NaNPlanner()))
    sock, reader = server.connect()
    sock.sendall(_line(_plan(id=5)) + b"\n" + PING)
    reply, pong = json.loads(reader.readline()), json.loads(reader.readline())
    sock.close()
    assert _is_error_shape(reply) and reply["error"]["code"] == "internal" and reply["id"] == 5
    assert pong["ok"]


def test_planning_past_the_budget_is_refused_as_over_budget(running):
    # An obstacle on the straight line makes the planner go on to the parabolas: past a budget
    # of a nanosecond by then.
    server = running(PlannerService(budget_s=1e-9))
    sock, reader = server.connect()
    sock.sendall(_line(_plan(obstacles=[{"x": 0.5, "y": 0.5, "r": 0.2}])) + b"\n" + PING)
    reply, pong = json.loads(reader.readline()), json.loads(reader.readline())
    sock.close()
    assert _is_error_shape(reply) and reply["error"]["code"] == "over_budget"
    assert pong["ok"]


@pytest.mark.parametrize("limit", [{"max_path_points": 10}, {"max_reply_bytes": 200}])
def test_a_path_or_reply_over_its_cap_is_refused_as_too_large(running, limit):
    server = running(PlannerService(**limit))
    long_way = _plan(robot={**ROBOT, "pos": [-5.0, -4.0], "target": [3.0, 4.0]})
    with PlannerClient("127.0.0.1", server.port) as client:
        with pytest.raises(Exception) as caught:
            client.request(long_way)
        assert getattr(caught.value, "code", None) == "too_large"
        assert client.ping()


def test_connections_over_the_cap_are_told_busy_and_logged_once(running, caplog):
    server = running(PlannerService(max_clients=2))
    held = [server.connect() for _ in range(2)]
    for sock, reader in held:  # both are being served before more come
        sock.sendall(PING)
        assert json.loads(reader.readline())["ok"]
    refused = []
    with caplog.at_level(logging.WARNING, logger="host_ai.planning.service"):
        for _ in range(5):
            sock, reader = server.connect()
            refused.append(json.loads(reader.readline()))
            assert reader.read() == b""  # then closed
            sock.close()
    for sock, _ in held:
        sock.close()
    assert all(_is_error_shape(r) and r["error"]["code"] == "busy" for r in refused)
    assert server.service.events["busy"] == 5
    assert len([r for r in caplog.records if "busy" in r.getMessage()]) == 1


def test_an_idle_connection_is_closed_and_logged_once(running, caplog):
    server = running(PlannerService(idle_timeout_s=0.2))
    with caplog.at_level(logging.WARNING, logger="host_ai.planning.service"):
        ends = []
        for _ in range(3):
            sock, reader = server.connect()
            sock.sendall(PING)
            assert json.loads(reader.readline())["ok"]
            ends.append(reader.read())  # nothing more sent: the server closes it
            sock.close()
    assert ends == [b""] * 3
    assert server.service.events["idle"] == 3
    assert len([r for r in caplog.records if "idle" in r.getMessage()]) == 1


def test_event_loop_complaints_are_logged_once_per_kind(caplog):
    service = PlannerService()
    context = {"message": "socket.accept() out of system resource", "exception": OSError(24)}
    with caplog.at_level(logging.WARNING, logger="host_ai.planning.service"):
        for _ in range(100):
            service.loop_exception(None, context)
    assert len(caplog.records) == 1 and service.events["loop:OSError"] == 100


def test_the_waypoint_cache_forgets_the_least_recently_planned_robot():
    cache = WaypointCache(4, robots=2)
    for robot_id in (1, 2, 1, 3):
        cache.add(robot_id, np.ones((1, 2)) * robot_id)
    assert len(cache) == 2
    assert len(cache.points(2)) == 0  # 2 was added to longest ago
    assert cache.points(1).tolist() == [[1.0, 1.0], [1.0, 1.0]]


def test_the_planners_cache_stays_bounded_however_many_ids_it_sees():
    planner = HybridPlanner(PlannerSettings())
    field = Field()
    wall = np.array([[0.0, y, 0.2] for y in np.arange(-4.0, 4.01, 0.3)])
    for robot_id in range(200):
        robot = PlanRobot(robot_id, np.array([-3.0, 0.0]), np.zeros(2), np.array([3.0, 0.0]))
        planner.plan(field, wall, robot, Limits(3.0, 3.0), 0.016)
    assert 0 < len(planner.cache) <= planner.settings.errt.cache_robots


NUMBER_SLOTS = [
    ("dt",), ("limits", "v_max"), ("limits", "a_max"), ("field", "length"), ("field", "width"),
    ("field", "defense_depth"), ("field", "defense_width"), ("robot", "pos", 0), ("robot", "vel", 1),
    ("robot", "target", 0), ("robot", "id"), ("obstacles", 0, "x"), ("obstacles", 0, "r"), ("id",),
]
HOSTILE_NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**400), 10**400),
    st.sampled_from([0, -0.0, 1e308, -1e308, 2**53 + 1, 10**30, 5e-324]),
)


@settings(max_examples=400, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(NUMBER_SLOTS), HOSTILE_NUMBERS), min_size=1, max_size=4))
def test_any_number_anywhere_is_refused_with_a_known_code_or_within_its_bounds(changes):
    message = _plan(obstacles=[{"x": 0.5, "y": 0.5, "r": 0.2}])
    message["robot"] = {**ROBOT, "pos": list(ROBOT["pos"]), "vel": list(ROBOT["vel"]),
                        "target": list(ROBOT["target"])}
    message["field"], message["limits"] = dict(message["field"]), dict(message["limits"])
    for slot, value in changes:
        holder = message
        for key in slot[:-1]:
            holder = holder[key]
        holder[slot[-1]] = value
    # Python's json writes NaN, Infinity and any int; the service must answer each.
    line = json.dumps(message).encode()
    try:
        request = parse_request(line)
    except RequestError as exc:
        assert exc.code in ERROR_CODES
        reply = json.loads(encode(error_reply(exc.code, exc.message, exc.request_id)))
        assert _is_error_shape(reply)
        return
    assert 0 < request.dt_s <= MAX_DT_S
    assert 0 < request.field.length_m <= MAX_FIELD_SIDE_M and 0 < request.field.width_m <= MAX_FIELD_SIDE_M
    assert 0 < request.limits.v_max_m_s <= MAX_SPEED_M_S and 0 < request.limits.a_max_m_s2 <= MAX_ACCEL_M_S2
    assert np.isfinite(request.obstacles).all() and np.isfinite(request.robots[0].vel).all()
    assert 0 <= request.robots[0].robot_id <= 15


def test_a_batch_of_no_robots_is_answered_with_no_plans(running):
    server = running()
    sock, reader = server.connect()
    sock.sendall(_line(_plan(op="plan_batch", robots=[])) + b"\n")
    reply = json.loads(reader.readline())
    sock.close()
    assert reply["ok"] and reply["plans"] == []
