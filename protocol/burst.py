# portable: the wireless board builds the slotted scheme's burst on its microcontroller
"""The slotted scheme's burst as the board builds it (docs/protocol.md, "Burst frame"): the
`Burst` message, `encode_burst_into` and `burst_chunk_into`. The robot only decodes bursts
(protocol.portable: `BurstAssembler`, `decode_burst_record_into`), so these stay out of its
image; the PC's construct codec (protocol.frames) reads and writes the same bytes.
"""

from struct import pack_into

from protocol.errors import FieldRangeError
from protocol.portable import (
    BROADCAST_CHUNK_LEN,
    BURST_CHUNK_BODY,
    BURST_HEADER_LEN,
    BURST_RECORD_LEN,
    ROBOT_COUNT_MAX,
    ROBOT_ID_MAX,
    TYPE_BURST,
    _pack_motion_into,
    burst_chunks,
    check_id,
    check_int,
    crc16,
)


class Burst:
    """The slotted scheme's burst: the commands of up to 16 robots in increasing robot id, each
    robot answering in the reply slot of its record's place. `records` is a fixed list of 16
    (so the board fills one in place): `records[0:count]` hold the Commands, the rest None.
    The records' own `seq` is not on the air: every record carries the burst's `seq`."""

    def __init__(self, seq=0, records=None):
        self.seq = seq
        slots = [None] * ROBOT_COUNT_MAX
        count = 0
        if records is not None:
            if len(records) > ROBOT_COUNT_MAX:
                raise FieldRangeError("a burst holds at most " + str(ROBOT_COUNT_MAX) + " records")
            for record in records:
                slots[count] = record
                count += 1
        self.records = slots
        self.count = count

    def commands(self):
        """The records, in order."""
        return self.records[: self.count]

    def __eq__(self, other):
        return (
            type(other) is Burst and self.seq == other.seq and self.count == other.count
            and self.records == other.records
        )

    def __repr__(self):
        return "Burst(seq=" + repr(self.seq) + ", records=" + repr(self.commands()) + ")"


def encode_burst_into(buf, burst):
    """Pack a Burst into `buf` (BURST_BUFFER_LEN long), zero padding to its last chunk's end;
    returns the frame's length. Its records must be in increasing robot id."""
    seq = check_int(burst.seq, 0, 255, "seq")
    count = burst.count
    if count < 1 or count > ROBOT_COUNT_MAX:
        raise FieldRangeError("a burst holds 1.." + str(ROBOT_COUNT_MAX) + " records, got " + str(count))
    records = burst.records
    mask = 0
    last = -1
    offset = BURST_HEADER_LEN
    for i in range(count):
        record = records[i]
        robot_id = record.robot_id
        if type(robot_id) is not int or robot_id < 0 or robot_id > ROBOT_ID_MAX:
            check_id(robot_id)
        if robot_id <= last:
            raise FieldRangeError("burst records must be in increasing robot id")
        last = robot_id
        mask |= 1 << robot_id
        _pack_motion_into(buf, offset, record)
        offset += BURST_RECORD_LEN
    buf[0] = TYPE_BURST << 4
    pack_into("<BH", buf, 1, seq, mask)
    pack_into("<H", buf, offset, crc16(buf, offset))
    length = offset + 2
    for i in range(length, 1 + burst_chunks(length) * BURST_CHUNK_BODY):
        buf[i] = 0
    return length




def burst_chunk_into(out, frame, index):
    """Chunk `index` of the burst frame in `frame` into the 32-byte `out`: 0x40 | index, then the
    frame's bytes 1 + 31 index .. 31 (index + 1) (the padding after the frame is zero)."""
    out[0] = TYPE_BURST << 4 | index
    start = index * BURST_CHUNK_BODY
    for i in range(1, BROADCAST_CHUNK_LEN):
        out[i] = frame[start + i]
    return out
