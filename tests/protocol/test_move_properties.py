"""Property tests of the move notice: construct and the portable codec agree, both round-trip,
and no 12-byte input makes either raise anything but a ProtocolError."""

from hypothesis import given
from hypothesis import strategies as st

import protocol
from protocol.errors import ProtocolError
from protocol.move import SWITCH_IN_MAX_US, Move, decode_move_into, encode_move_into
from protocol.radio import CHANNEL_MAX

moves = st.builds(
    Move, epoch=st.integers(0, 255), channel=st.integers(0, CHANNEL_MAX),
    switch_in_us=st.integers(0, SWITCH_IN_MAX_US), count=st.integers(0, 255),
)


@given(moves)
def test_both_codecs_write_the_same_bytes_and_read_them_back(move):
    frame = protocol.encode(move)
    assert bytes(encode_move_into(bytearray(12), move)) == frame
    assert protocol.decode(frame) == move
    assert decode_move_into(Move(), frame) == move


@given(st.binary(min_size=12, max_size=12))
def test_any_twelve_bytes_decode_the_same_or_fail_with_a_protocol_error(data):
    try:
        expected = decode_move_into(Move(), data)
    except ProtocolError:
        expected = None
    try:
        got = protocol.decode(data)
    except ProtocolError:
        got = None
    if expected is not None:
        assert got == expected
    elif isinstance(got, Move):
        raise AssertionError(f"construct took {data.hex()} as {got}")
