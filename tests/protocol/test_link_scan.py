# portable: the survey's link frames are checked under MicroPython too
"""The channel survey's frames on the PC <-> board link: SCAN (PC -> board) and SCAN_RESULT
(board -> PC) against golden wire bytes, and the malformed ones refused."""

from protocol.errors import LengthError, ProtocolError
from protocol.link import (
    MSG_SCAN,
    MSG_SCAN_RESULT,
    SCAN_BUSY,
    SCAN_CHUNK,
    SCAN_OK,
    Deframer,
    Framer,
    check_message,
    read_scan,
    read_scan_result,
)

# (name, wire bytes in hex, what they decode to); docs/protocol.md lists the same strings
GOLDEN = [
    ("scan_100_sweeps_128_us", "03026402800334dd00", (100, 128)),
    ("scan_result_ok_3_channels", "02870264040103030101050201c3e700", (SCAN_OK, 100, 1, [3, 0, 258])),
    ("scan_result_busy", "0387010101010320b800", (SCAN_BUSY, 0, 0, [])),
]


def _decoded(wire):
    frames = []
    Deframer(lambda buf, n: frames.append(bytes(buf[:n]))).feed(wire)
    assert len(frames) == 1
    return frames[0]


def test_scan_request_is_its_golden_bytes():
    assert bytes(Framer().scan(100, 128)).hex() == GOLDEN[0][1]


def test_scan_results_are_their_golden_bytes():
    hits = [0] * 126
    hits[1], hits[3] = 3, 258
    assert bytes(Framer().scan_result(SCAN_OK, 100, 1, hits, 3)).hex() == GOLDEN[1][1]
    assert bytes(Framer().scan_result(SCAN_BUSY, 0, 0, None, 0)).hex() == GOLDEN[2][1]


def test_golden_bytes_decode_to_their_values():
    frame = _decoded(bytes.fromhex(GOLDEN[0][1]))
    assert check_message(frame, len(frame)) == MSG_SCAN
    assert tuple(read_scan(frame, len(frame))) == GOLDEN[0][2]
    for _, wire, expected in GOLDEN[1:]:
        frame = _decoded(bytes.fromhex(wire))
        assert check_message(frame, len(frame)) == MSG_SCAN_RESULT
        assert tuple(read_scan_result(frame, len(frame))) == expected


def _raises(exc_type, fn, *args):
    try:
        fn(*args)
    except exc_type:
        return
    raise AssertionError(fn.__name__ + repr(args) + " did not raise " + exc_type.__name__)


def _result_frame(status, first, count, extra=0):
    return bytes([MSG_SCAN_RESULT, status, 1, 0, first, count]) + bytes(2 * count + extra)


def test_malformed_scan_results_are_refused():
    _raises(LengthError, check_message, _result_frame(SCAN_OK, 0, 3, extra=1), 13)
    _raises(LengthError, check_message, _result_frame(SCAN_OK, 0, SCAN_CHUNK + 1), 6 + 2 * (SCAN_CHUNK + 1))
    _raises(LengthError, check_message, _result_frame(SCAN_OK, 100, 30), 66)
    _raises(ProtocolError, check_message, _result_frame(9, 0, 0), 6)
    _raises(ProtocolError, check_message, _result_frame(SCAN_BUSY, 0, 2), 10)
    _raises(LengthError, check_message, bytes([MSG_SCAN, 1, 0, 1]), 4)


def test_a_frame_past_the_channels_or_the_chunk_is_not_built():
    hits = [0] * 126
    _raises(LengthError, Framer().scan_result, SCAN_OK, 1, 100, hits, 30)
    _raises(LengthError, Framer().scan_result, SCAN_OK, 1, 0, hits, SCAN_CHUNK + 1)
    _raises(ValueError, Framer().scan, 0, 128)
    _raises(ValueError, Framer().scan, 1, 0x10000)
