"""`host-ai replay` under hostile records and arguments (issue 15): every one is a one-line error
with exit 2, checked before anything is drawn; what passes the checks can be drawn."""

import json

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from host_ai.cli import ReplayError, draw, load_frames, main

FRAME = {"t": 1.0, "ball": [0.5, -0.2], "ours": {"1": [0.0, 0.0, 0.3]}, "theirs": {"2": [1.0, 1.0]},
         "roles": {"1": "Active"}, "paths": {"1": [[0.0, 0.0], [0.5, 0.5]]}}


def _record(tmp_path, content: bytes):
    path = tmp_path / "run.jsonl"
    path.write_bytes(content)
    return path


def _line(**changes) -> bytes:
    return json.dumps({**FRAME, **changes}).encode() + b"\n"


HOSTILE = {
    "not UTF-8": b"\xff\xfe\n",
    "deep nesting": b'{"t": ' + b"[" * 100_000 + b"]" * 100_000 + b"}\n",
    "a pose that is a number": _line(ours={"1": 5}),
    "t as a string": _line(t="1.5"),
    "t NaN": _line().replace(b'"t": 1.0', b'"t": NaN'),
    "a 3-element ball": _line(ball=[0, 0, 0]),
    "paths as a list": _line(paths=[[0, 0]]),
    "a path point of one number": _line(paths={"1": [[0.0]]}),
    "roles as a list": _line(roles=["Active"]),
    "a role that is a number": _line(roles={"1": 3}),
    "a frame that is a list": b"[1, 2]\n",
    "no frames": b"\n\n",
    "theirs missing": json.dumps({k: v for k, v in FRAME.items() if k != "theirs"}).encode() + b"\n",
}


@pytest.mark.parametrize("name", list(HOSTILE))
def test_a_hostile_record_is_one_line_and_exit_2(tmp_path, capsys, name):
    record = _record(tmp_path, HOSTILE[name])
    png = tmp_path / "out.png"
    assert main(["replay", str(record), "--png", str(png)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("host-ai: ")
    assert not png.exists()


@pytest.mark.parametrize("argv", [
    ["--png", "{tmp}/out.xyz"],
    ["--png", "/nonexistent/dir/out.png"],
    ["--png", "{tmp}"],
    ["--png", "{tmp}/out.png", "--at", "nan"],
    ["--png", "{tmp}/out.png", "--at", "inf"],
])
def test_bad_replay_arguments_are_refused_before_reading(tmp_path, capsys, argv):
    record = _record(tmp_path, _line())
    argv = [part.format(tmp=tmp_path) for part in argv]
    assert main(["replay", str(record), *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("host-ai: ")


def test_a_good_record_is_drawn(tmp_path):
    record = _record(tmp_path, _line() + _line(t=1.5))
    png = tmp_path / "out.png"
    assert main(["replay", str(record), "--png", str(png), "--at", "1.2"]) == 0
    assert png.stat().st_size > 10_000


json_value = st.recursive(
    st.none() | st.booleans() | st.floats(allow_nan=True) | st.integers() | st.text(max_size=4),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=3), inner, max_size=3),
    max_leaves=12,
)


@settings(max_examples=300, deadline=None)
@given(st.dictionaries(st.sampled_from(sorted(FRAME)), json_value, max_size=6), st.dictionaries(
    st.sampled_from(sorted(FRAME)), st.sampled_from([FRAME[k] for k in sorted(FRAME)]), max_size=6))
def test_any_frame_is_read_or_refused_with_a_replay_error(tmp_path_factory, hostile, good):
    frame = {**FRAME, **good, **hostile}
    record = _record(tmp_path_factory.mktemp("rec"), json.dumps(frame).encode() + b"\n")
    try:
        load_frames(record)
    except ReplayError:
        pass


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.fixed_dictionaries({
    "t": st.floats(-1e6, 1e6),
    "ball": st.lists(st.floats(-1e3, 1e3), min_size=2, max_size=2),
    "ours": st.dictionaries(st.integers(0, 15).map(str),
                            st.lists(st.floats(-1e3, 1e3), min_size=2, max_size=3), max_size=3),
    "theirs": st.dictionaries(st.integers(0, 15).map(str),
                              st.lists(st.floats(-1e3, 1e3), min_size=2, max_size=3), max_size=3),
    "paths": st.dictionaries(st.integers(0, 15).map(str), st.lists(
        st.lists(st.floats(-1e3, 1e3), min_size=2, max_size=2), max_size=5), max_size=2),
}))
def test_whatever_passes_the_checks_can_be_drawn(tmp_path, frame):
    record = _record(tmp_path, json.dumps(frame).encode() + b"\n")
    draw(load_frames(record), tmp_path / "out.png")
