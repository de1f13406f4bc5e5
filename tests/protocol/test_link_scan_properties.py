"""The survey's link frames: whatever the counts, what is framed is what is read; the docs list the goldens."""

from pathlib import Path

from hypothesis import given
from hypothesis import strategies as st

from protocol.link import (
    MSG_SCAN,
    MSG_SCAN_RESULT,
    SCAN_CHUNK,
    SCAN_OK,
    Deframer,
    Framer,
    check_message,
    read_scan,
    read_scan_result,
)
from protocol.radio import CHANNEL_MAX
from tests.protocol.test_link_scan import GOLDEN


def decoded(wire: bytes) -> bytes:
    frames: list[bytes] = []
    Deframer(lambda buf, n: frames.append(bytes(buf[:n]))).feed(wire)
    assert len(frames) == 1
    return frames[0]


@given(sweeps=st.integers(1, 0xFFFF), dwell_us=st.integers(1, 0xFFFF))
def test_scan_requests_round_trip(sweeps, dwell_us):
    frame = decoded(bytes(Framer().scan(sweeps, dwell_us)))
    assert check_message(frame, len(frame)) == MSG_SCAN
    assert read_scan(frame, len(frame)) == (sweeps, dwell_us)


@given(
    hits=st.lists(st.integers(0, 0xFFFF), min_size=CHANNEL_MAX + 1, max_size=CHANNEL_MAX + 1),
    sweeps=st.integers(0, 0xFFFF),
    first=st.integers(0, CHANNEL_MAX),
    count=st.integers(0, SCAN_CHUNK),
)
def test_scan_results_round_trip(hits, sweeps, first, count):
    count = min(count, CHANNEL_MAX + 1 - first)
    frame = decoded(bytes(Framer().scan_result(SCAN_OK, sweeps, first, hits, count)))
    assert check_message(frame, len(frame)) == MSG_SCAN_RESULT
    assert read_scan_result(frame, len(frame)) == (SCAN_OK, sweeps, first, hits[first:first + count])


def test_docs_list_the_survey_frames_golden_bytes():
    docs = (Path(__file__).resolve().parents[2] / "docs" / "protocol.md").read_text(encoding="utf-8")
    for name, wire, _ in GOLDEN:
        assert f"| {name} | `{wire}` |" in docs
