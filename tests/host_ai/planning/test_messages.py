import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from host_ai.field import Field
from host_ai.planning.evaluation import random_scene
from host_ai.planning.messages import (
    ERROR_CODES,
    FIELD_WIRE,
    RequestError,
    encode_plans,
    field_message,
    ok_reply,
    parse_request,
    polylines_json,
)
from host_ai.planning.planner import HybridPlanner, Limits, PlanRobot


def _request(**changes):
    message = {
        "v": 1,
        "id": 7,
        "op": "plan_batch",
        "field": {"length": 12.0, "width": 9.0},
        "obstacles": [{"x": 0.5, "y": -1.0, "r": 0.18}],
        "robots": [{"id": 3, "pos": [-5.0, 0.0], "vel": [0.0, 0.0], "target": [5.0, 0.0]}],
        "limits": {"v_max": 3.0, "a_max": 3.0},
        "dt": 0.016,
    }
    message.update(changes)
    return json.dumps(message)


def _code(line):
    with pytest.raises(RequestError) as caught:
        parse_request(line)
    return caught.value.code


def test_the_issue_example_parses():
    request = parse_request(_request())
    assert request.op == "plan_batch" and request.request_id == 7
    assert request.obstacles.tolist() == [[0.5, -1.0, 0.18]]
    assert request.robots[0].robot_id == 3 and request.limits.v_max_m_s == 3.0


def test_extra_fields_are_ignored():
    request = parse_request(
        _request(colour="blue", obstacles=[{"x": 0, "y": 0, "r": 0.1, "vel": [1, 0]}])
    )
    assert len(request.obstacles) == 1


@pytest.mark.parametrize(
    "line, code",
    [
        (b"{not json", "bad_json"),
        (b"[1, 2]", "bad_json"),
        (b"\xff\xfe", "bad_json"),
        (_request(v=2), "bad_version"),
        (_request(op="teleport"), "unknown_op"),
        (_request(dt="fast"), "bad_type"),
        (_request(dt=0.0), "bad_value"),
        (_request(limits={"v_max": 3.0}), "missing_field"),
        (_request(limits={"v_max": True, "a_max": 3.0}), "bad_type"),
        (_request(obstacles=[{"x": 0, "y": 0, "r": -1}]), "bad_value"),
        (_request(obstacles={"x": 0}), "bad_type"),
        (
            _request(robots=[{"id": 3, "pos": [9.0, 0.0], "vel": [0, 0], "target": [0, 0]}]),
            "out_of_field",
        ),
        (
            _request(robots=[{"id": 3, "pos": [0.0, 0.0], "vel": [0, 0], "target": [0, 5.0]}]),
            "out_of_field",
        ),
        (_request(robots=[{"id": 3, "pos": [0.0], "vel": [0, 0], "target": [0, 0]}]), "bad_type"),
        (
            _request(robots=[{"id": "three", "pos": [0, 0], "vel": [0, 0], "target": [0, 0]}]),
            "bad_type",
        ),
        (
            _request(robots=[{"id": 1, "pos": [0, 0], "vel": [0, 0], "target": [1, 1]}] * 2),
            "bad_value",
        ),
        (_request(id=[1]), "bad_type"),
        ('{"v": 1, "op": "plan_batch", "field": {"length": NaN, "width": 9}}', "bad_value"),
        ('{"v": 1, "op": "ping", "id": 1, "x": Infinity}', None),
    ],
)
def test_bad_requests_get_the_right_error_code(line, code):
    if code is None:
        assert parse_request(line).op == "ping"
    else:
        assert _code(line) == code


def test_nan_inside_a_robot_is_refused():
    line = _request().replace("[-5.0, 0.0]", "[NaN, 0.0]")
    assert _code(line) == "bad_value"


def test_error_carries_the_request_id():
    with pytest.raises(RequestError) as caught:
        parse_request(_request(id=41, op="dance"))
    assert caught.value.request_id == 41


json_value = st.recursive(
    st.none() | st.booleans() | st.floats(allow_nan=True) | st.integers() | st.text(max_size=5),
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4)
    ),
    max_leaves=20,
)


@settings(max_examples=300, deadline=None)
@given(
    st.dictionaries(
        st.sampled_from(["v", "id", "op", "field", "obstacles", "robots", "robot", "limits", "dt"]),
        json_value,
        max_size=9,
    )
)
def test_arbitrary_json_is_parsed_or_refused_with_a_known_code(message):
    message.setdefault("v", 1)
    try:
        request = parse_request(json.dumps(message))
    except RequestError as exc:
        assert exc.code in ERROR_CODES
    else:
        assert request.op in ("ping", "stats", "plan", "plan_batch")
        assert np.isfinite(request.obstacles).all()


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=200))
def test_arbitrary_bytes_never_raise_anything_else(data):
    try:
        parse_request(data)
    except RequestError as exc:
        assert exc.code in ERROR_CODES


def _with_ignore(ignore, op="plan_batch"):
    robot = {"id": 3, "pos": [-5.0, 0.0], "vel": [0.0, 0.0], "target": [5.0, 0.0]}
    robot["ignore"] = ignore
    obstacles = [{"x": 0.5, "y": -1.0, "r": 0.18}, {"x": -5.0, "y": 0.0, "r": 0.18}]
    if op == "plan":
        return _request(op="plan", robot=robot, obstacles=obstacles)
    return _request(robots=[robot], obstacles=obstacles)


@pytest.mark.parametrize("op", ["plan_batch", "plan"])
def test_ignore_lists_obstacle_indices_for_that_robot(op):
    assert parse_request(_with_ignore([1], op)).robots[0].ignore == (1,)
    assert parse_request(_with_ignore([], op)).robots[0].ignore == ()
    assert parse_request(_request()).robots[0].ignore == ()


@pytest.mark.parametrize(
    "ignore, code, words",
    [
        (1, "bad_type", "robots[0].ignore must be a list"),
        (["1"], "bad_type", "robots[0].ignore[0] must be an integer"),
        ([True], "bad_type", "robots[0].ignore[0] must be an integer"),
        ([1.0], "bad_type", "robots[0].ignore[0] must be an integer"),
        ([0, 2], "bad_value", "robots[0].ignore[1] = 2 is not an index"),
        ([-1], "bad_value", "robots[0].ignore[0] = -1 is not an index"),
        ([1, 0, 1], "bad_value", "robots[0].ignore lists an index twice"),
    ],
)
def test_bad_ignore_lists_are_refused_naming_the_entry(ignore, code, words):
    with pytest.raises(RequestError) as caught:
        parse_request(_with_ignore(ignore))
    assert caught.value.code == code and words in caught.value.message


@settings(max_examples=100, deadline=None)
@given(st.lists(st.integers(-3, 5), max_size=6))
def test_an_ignore_list_is_accepted_exactly_when_it_names_distinct_obstacles(ignore):
    valid = all(0 <= i < 2 for i in ignore) and len(set(ignore)) == len(ignore)
    try:
        parsed = parse_request(_with_ignore(ignore)).robots[0].ignore
    except RequestError as exc:
        assert not valid and exc.code == "bad_value"
    else:
        assert valid and parsed == tuple(ignore)


coordinates = st.floats(-1e4, 1e4, allow_nan=False) | st.sampled_from(
    [0.0, -0.0, 5e-7, -5e-7, 4.9999995, -1e-6, 999.9999996, 1000.0, 0.1 + 0.2]
)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.lists(st.tuples(coordinates, coordinates), min_size=1, max_size=6), max_size=4))
def test_paths_are_written_as_the_json_of_their_rounded_coordinates(paths):
    arrays = [np.array(path, dtype=float).reshape(-1, 2) for path in paths]
    texts = polylines_json(arrays)
    assert [json.loads(text) for text in texts] == [np.round(a, 6).tolist() for a in arrays]


def test_a_plan_reply_is_the_json_of_the_plans_dicts():
    planner = HybridPlanner()
    scene = random_scene(11)
    robots = [
        PlanRobot(k, s, np.zeros(2), t)
        for k, (s, t) in enumerate(zip(scene.starts, scene.targets, strict=True))
    ]
    plans = planner.plan_batch(Field(), scene.obstacles, robots, Limits(3.0, 3.0), 0.016)
    batch = encode_plans(7, plans, 1.23456, "plan_batch")
    single = encode_plans("a", plans[:1], 0.5, "plan")
    assert batch.endswith(b"\n") and batch.count(b"\n") == 1
    expected = ok_reply(7, plans=[p.to_dict() for p in plans], elapsed_ms=1.235)
    assert json.loads(batch) == expected
    assert json.loads(single) == ok_reply("a", plan=plans[0].to_dict(), elapsed_ms=0.5)


def test_field_message_carries_every_dimension_the_request_reads():
    field = Field(length_m=14.0, width_m=10.5, defense_depth_m=1.0, defense_width_m=2.0, boundary_m=0.3)
    request = parse_request(_request(field=field_message(field)))
    for _wire, name in FIELD_WIRE:
        assert getattr(request.field, name) == getattr(field, name)
    assert set(field_message(field)) == {wire for wire, _name in FIELD_WIRE}


def test_field_message_refuses_anything_but_a_field():
    with pytest.raises(TypeError):
        field_message({"length": 12.0, "width": 9.0})


def test_zones_are_read_as_rectangles_and_ignore_zones_indexes_them():
    robot = {"id": 3, "pos": [-5.0, 0.0], "vel": [0.0, 0.0], "target": [5.0, 0.0], "ignore_zones": [0]}
    request = parse_request(_request(zones=[{"xmin": -1, "ymin": -2, "xmax": 1, "ymax": 2}], robots=[robot]))
    assert request.zones.tolist() == [[-1.0, -2.0, 1.0, 2.0]]
    assert request.robots[0].ignore_zones == (0,)
    assert parse_request(_request()).zones.shape == (0, 4)


@pytest.mark.parametrize(
    "zones, words",
    [
        ({"xmin": 0}, "zones must be a list"),
        ([{"xmin": 0, "ymin": 0, "xmax": 1}], "zones[0].ymax"),
        ([{"xmin": 2, "ymin": 0, "xmax": 1, "ymax": 1}], "xmin > xmax"),
        ([{"xmin": float("nan"), "ymin": 0, "xmax": 1, "ymax": 1}], "zones[0].xmin"),
        ([{"xmin": 0, "ymin": 0, "xmax": 1, "ymax": 1}] * 17, "zones"),
    ],
)
def test_bad_zones_are_refused_naming_the_field(zones, words):
    with pytest.raises(RequestError) as caught:
        parse_request(_request(zones=zones))
    assert words in caught.value.message


def test_an_ignore_zones_index_beyond_the_zones_is_refused():
    robot = {"id": 3, "pos": [-5.0, 0.0], "vel": [0.0, 0.0], "target": [5.0, 0.0], "ignore_zones": [1]}
    with pytest.raises(RequestError) as caught:
        parse_request(_request(zones=[{"xmin": -1, "ymin": -2, "xmax": 1, "ymax": 2}], robots=[robot]))
    assert caught.value.code == "bad_value" and "ignore_zones[0] = 1" in caught.value.message
