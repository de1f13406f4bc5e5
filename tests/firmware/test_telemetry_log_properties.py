"""Property tests of the local log's round trip over lossy feedback (CPython, hypothesis)."""

from hypothesis import given, settings
from hypothesis import strategies as st

from firmware.telemetry_log import LocalLog, LogPager
from protocol.telemetry import LogAssembler

records = st.lists(
    st.tuples(
        st.integers(0, 0xFFFF), st.integers(0, 255), st.integers(0, 255), st.integers(0, 255), st.integers(0, 255)
    ),
    min_size=1,
    max_size=20,
)


@settings(max_examples=60, deadline=None)
@given(records)
def test_every_record_arrives_once_and_intact_without_loss(entries):
    log = LocalLog(32)
    for e in entries:
        log.append(*e)
    assembler = LogAssembler()
    pager = LogPager(log, repeats=2)
    got = []
    for _ in range(8 * 2 * (len(entries) + 1)):
        record = assembler.feed(*pager.next_byte())
        if record is not None:
            got.append(record)
    assert [(r.time_ms, round(r.battery_v * 10), r.cap_v, r.flags) for r in got] == [
        (t, b, (c >> 1) * 2, f) for t, b, c, f, _ in entries
    ]
    assert assembler.lost == 0 and assembler.bad_crc == 0


@settings(max_examples=60, deadline=None)
@given(records, st.sets(st.integers(0, 400), max_size=40))
def test_loss_never_yields_a_wrong_record_and_is_accounted(entries, dropped):
    log = LocalLog(32)
    for position, e in enumerate(entries):
        log.append(position, *e[1:])  # the time field numbers the records
    assembler = LogAssembler()
    pager = LogPager(log, repeats=2)
    received = []
    for k in range(8 * 2 * (len(entries) + 1)):
        index, value = pager.next_byte()
        if k in dropped:
            continue
        record = assembler.feed(index, value)
        if record is not None:
            received.append(record.time_ms)
            assert record.flags == entries[record.time_ms][3]
    # What arrives is in order, without duplicates, and every gap between the first and the
    # last record received is counted as lost.
    assert received == sorted(set(received))
    if received:
        assert assembler.lost == (received[-1] - received[0] + 1) - len(received)
