# portable: the local log ring, its pager and the base-side assembler
from firmware.telemetry_log import LocalLog, LogPager
from protocol.telemetry import LOG_BALL, LOG_FAILSAFE, LogAssembler


def send_all(pager, assembler, n, drop=()):
    got = []
    for k in range(n):
        index, value = pager.next_byte()
        if k in drop:
            continue
        record = assembler.feed(index, value)
        if record is not None:
            got.append(record)
    return got


def test_ring_overwrites_the_oldest_when_full():
    log = LocalLog(3)
    for t in range(5):
        log.append(t, 150, 100, 0, 10)
    assert log.count == 3 and log.overwritten == 2
    buf = bytearray(8)
    assert log.pop_into(buf, 1)
    assert buf[1] == 2  # records 0 and 1 were overwritten


def test_records_cross_the_air_intact():
    log = LocalLog(8)
    log.append(1234, 158, 200, LOG_BALL | LOG_FAILSAFE, 37)
    log.append(1334, 157, 180, 0, 12)
    got = send_all(LogPager(log, repeats=1), LogAssembler(), 40)
    assert len(got) == 2
    first = got[0]
    assert first.time_ms == 1234 and abs(first.battery_v - 15.8) < 1e-9 and first.cap_v == 200
    assert first.flag_names() == ["ball", "failsafe"] and abs(first.peak_current_a - 3.7) < 1e-9
    assert got[1].time_ms == 1334


def test_nothing_logged_sends_nothing_acceptable():
    assembler = LogAssembler()
    assert send_all(LogPager(LocalLog(4)), assembler, 64) == []
    assert assembler.records == 0 and assembler.idle == 8 and assembler.bad_crc == 0


def test_repeats_survive_a_lost_feedback():
    log = LocalLog(8)
    log.append(10, 150, 0, 0, 0)
    assembler = LogAssembler()
    got = send_all(LogPager(log, repeats=2), assembler, 16, drop=(3,))
    assert len(got) == 1 and assembler.broken == 1


def test_duplicates_are_dropped_and_gaps_counted():
    log = LocalLog(8)
    for t in range(3):
        log.append(t, 150, 0, 0, 0)
    assembler = LogAssembler()
    # repeats=1, a byte of the second page lost: record 1 is lost for good, 0 and 2 arrive.
    got = send_all(LogPager(log, repeats=1), assembler, 40, drop=(10,))
    assert [r.time_ms for r in got] == [0, 2]
    assert assembler.lost == 1
    assert assembler.duplicates > 0  # the idle pager repeats its last page


def test_a_corrupted_page_fails_its_crc():
    log = LocalLog(2)
    log.append(5, 150, 0, 0, 0)
    pager = LogPager(log, repeats=1)
    assembler = LogAssembler()
    for _ in range(8):
        index, value = pager.next_byte()
        if index == 4:
            value ^= 0x10
        assert assembler.feed(index, value) is None
    assert assembler.bad_crc == 1
