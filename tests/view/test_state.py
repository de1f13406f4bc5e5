"""The view's messages: commands parsed or refused (never anything else), states that always
encode as strict JSON, a record's frame and the radio statistics carried over as they are."""

from __future__ import annotations

import json
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from basestation.stats import LinkStats
from host_ai.field import Field
from view import state as vs
from view.server import COMMANDS, SPEED_MAX, SPEED_MIN, ViewError, parse_address, parse_command

json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=20),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
    max_leaves=20,
)
commands = st.fixed_dictionaries(
    {"cmd": st.sampled_from(["ping", "seek", "play", "pause", "speed", "nope", ""])},
    optional={"t": json_values, "x": json_values},
)


@given(st.text(max_size=200), st.sampled_from(sorted(COMMANDS)))
def test_any_text_is_a_command_or_a_view_error(text, mode):
    try:
        command = parse_command(text, mode)
    except ViewError:
        return
    assert command["cmd"] in COMMANDS[mode]


@given(commands, st.sampled_from(sorted(COMMANDS)))
def test_a_parsed_command_has_checked_arguments(message, mode):
    try:
        command = parse_command(json.dumps(message), mode)
    except ViewError:
        return
    assert command["cmd"] in COMMANDS[mode]
    if command["cmd"] == "seek":
        assert math.isfinite(command["t"])
    if command["cmd"] == "speed":
        assert SPEED_MIN <= command["x"] <= SPEED_MAX


def test_deeply_nested_json_is_a_view_error():
    with pytest.raises(ViewError, match="not JSON"):
        parse_command("[" * 100_000 + "]" * 100_000, "live")


coordinate = st.floats(allow_nan=True, allow_infinity=True, width=32)
poses = st.lists(coordinate, min_size=2, max_size=3)
frames = st.fixed_dictionaries({
    "t": st.floats(0, 1e4),
    "ball": st.lists(st.floats(-10, 10), min_size=2, max_size=2),
    "ours": st.dictionaries(st.integers(0, 15).map(str), poses, max_size=6),
    "theirs": st.dictionaries(st.integers(0, 15).map(str), poses, max_size=6),
}, optional={"roles": st.dictionaries(st.integers(0, 15).map(str), st.text(max_size=10), max_size=4),
             "paths": st.dictionaries(st.integers(0, 15).map(str),
                                      st.lists(st.lists(coordinate, min_size=2, max_size=2), min_size=1, max_size=80),
                                      max_size=4)})


@given(frames)
def test_a_state_always_encodes_as_strict_json(frame):
    json.dumps(vs.record_state(frame), allow_nan=False)


@given(frames)
def test_a_recorded_frame_keeps_every_robot_where_it_was(frame):
    message = vs.record_state(frame)
    for team in ("ours", "theirs"):
        assert [r["id"] for r in message[team]] == sorted(int(i) for i in frame[team])
        for r in message[team]:
            x = frame[team][str(r["id"])][0]
            assert r["x"] == (round(x, 4) if math.isfinite(x) else None)


def test_the_field_geometry_is_the_one_field():
    field = Field()
    assert vs.field_geometry(field)["length_m"] == field.length_m
    assert set(vs.field_geometry(field)) == set(vs.FIELD_KEYS)


def test_the_radio_panel_has_a_row_per_robot_with_the_statistics_figures():
    stats = LinkStats([0, 3, 7], clock=lambda: 1.0)
    panel = vs.radio_panel(stats.snapshot())
    assert [row["id"] for row in panel["robots"]] == [0, 3, 7]
    assert set(panel["robots"][0]) == {"id", "loss_pct", "rate_hz", "latency_p95_ms", "battery_v", "fault"}
    json.dumps(panel, allow_nan=False)


def test_a_state_refuses_a_panel_it_does_not_know():
    with pytest.raises(TypeError, match="weather"):
        vs.state(0.0, [], [], None, weather="sunny")


def test_an_address_is_host_and_port_or_a_port():
    assert parse_address("0") == ("127.0.0.1", 0)
    assert parse_address(":8000") == ("127.0.0.1", 8000)
    assert parse_address("0.0.0.0:10500") == ("0.0.0.0", 10500)



@pytest.mark.parametrize("text", ["localhost", "1:99999", "x:y", ""])
def test_a_bad_address_is_a_value_error(text):
    with pytest.raises(ValueError):
        parse_address(text)


@given(st.lists(st.lists(st.floats(-10, 10), min_size=2, max_size=2), min_size=1, max_size=400))
def test_a_path_is_sent_as_at_most_its_bound_of_points_with_its_ends(points):
    sent = vs.path_points(points)
    assert len(sent) == min(len(points), vs.PATH_POINTS_MAX)
    for shown, point in ((sent[0], points[0]), (sent[-1], points[-1])):
        assert all(abs(a - b) <= 0.0005 + 1e-12 for a, b in zip(shown, point, strict=True))  # rounded to mm
