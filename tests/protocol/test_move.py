# portable: the move notice's struct-only codec, under CPython and MicroPython alike
"""protocol.move against its golden vectors, and every way a 12-byte frame can fail to be one."""

from protocol.errors import CrcError, FieldRangeError, LengthError, UnknownTypeError
from protocol.golden import COMMANDS, MOVES
from protocol.move import Move, decode_move_into, encode_move_into
from protocol.portable import crc8_short


def _raises(error, fn, *args):
    try:
        fn(*args)
    except error:
        return
    raise AssertionError("expected " + error.__name__)


def _with_crc(frame):
    frame[11] = crc8_short(frame)
    return frame


def test_moves_encode_to_golden_bytes():
    for name, move, hex_text in MOVES:
        assert bytes(encode_move_into(bytearray(12), move)) == bytes.fromhex(hex_text), name


def test_moves_decode_from_golden_bytes():
    for name, move, hex_text in MOVES:
        assert decode_move_into(Move(), bytes.fromhex(hex_text)) == move, name


def test_a_flipped_bit_is_a_crc_error_and_leaves_the_move_as_it_was():
    frame = bytearray(bytes.fromhex(MOVES[0][2]))
    frame[2] ^= 0x01
    move = Move(1, 2, 3)
    _raises(CrcError, decode_move_into, move, frame)
    assert move == Move(1, 2, 3)


def test_a_command_is_not_a_move():
    _raises(UnknownTypeError, decode_move_into, Move(), bytes.fromhex(COMMANDS[0][2]))


def test_a_short_frame_is_a_length_error():
    _raises(LengthError, decode_move_into, Move(), bytes.fromhex(MOVES[0][2])[:11])


def test_a_channel_past_125_is_refused_both_ways():
    frame = bytearray(bytes.fromhex(MOVES[0][2]))
    frame[2] = 126
    _raises(FieldRangeError, decode_move_into, Move(), _with_crc(frame))
    _raises(FieldRangeError, encode_move_into, bytearray(12), Move(0, 126, 0))


def test_reserved_bits_are_refused():
    frame = bytearray(bytes.fromhex(MOVES[0][2]))
    frame[0] |= 0x01
    _raises(FieldRangeError, decode_move_into, Move(), _with_crc(frame))
    frame = bytearray(bytes.fromhex(MOVES[0][2]))
    frame[7] = 1
    _raises(FieldRangeError, decode_move_into, Move(), _with_crc(frame))


def test_the_notice_counter_takes_any_byte():
    frame = bytearray(bytes.fromhex(MOVES[0][2]))
    frame[5] = 0xA5
    assert decode_move_into(Move(), _with_crc(frame)).count == 0xA5


def test_a_countdown_past_16_bits_a_negative_epoch_or_a_counter_past_a_byte_is_refused():
    _raises(FieldRangeError, encode_move_into, bytearray(12), Move(0, 5, 0x10000))
    _raises(FieldRangeError, encode_move_into, bytearray(12), Move(-1, 5, 0))
    _raises(FieldRangeError, encode_move_into, bytearray(12), Move(0, 5, 0, 256))
