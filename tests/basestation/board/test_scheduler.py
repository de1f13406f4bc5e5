# portable: the wireless board's scheduler is tested under MicroPython too
"""The schedulers' state machines, driven by hand through fake hardware."""

from basestation.board.scheduler import (
    MAX_RT,
    RX_DR,
    TX_DS,
    CommandTable,
    PollPlan,
    SchedulerConfig,
    make_scheduler,
)
from protocol import portable as pp
from protocol.addresses import BROADCAST_ADDRESS, base_address, broadcast_address, robot_address
from protocol.messages import Command, Feedback
from tests.basestation.fakes import Events, FakeClock, FakeRadio, FakeTimer


def _setup(scheme, robots=3, **config):
    radio, clock, timer, events = FakeRadio(), FakeClock(), FakeTimer(), Events()
    config.setdefault("reply_window_us", 600)
    config.setdefault("ack_window_us", 700)
    table = CommandTable(range(robots) if isinstance(robots, int) else robots)
    scheduler = make_scheduler(scheme, radio, clock, timer, table, events, SchedulerConfig(**config))
    return scheduler, radio, clock, timer, events, table


def _feedback(robot_id, seq, battery_v=16.0):
    buf = bytearray(pp.FEEDBACK_LEN)
    pp.encode_feedback_into(buf, Feedback(robot_id=robot_id, seq=seq, battery_v=battery_v))
    return bytes(buf)


def _sent_command(radio, index=-1):
    return pp.decode_command_into(Command(), radio.sent[index][1])


def test_one_by_one_sends_to_the_robot_address_and_records_its_reply():
    scheduler, radio, clock, timer, events, table = _setup("one-by-one")
    table.set(Command(robot_id=0, vx_m_s=1.25))
    scheduler.start()
    address, payload, no_ack = radio.sent[0]
    assert address == robot_address(0) and no_ack
    cmd = _sent_command(radio)
    assert cmd.vx_m_s == 1.25 and cmd.seq == 1
    clock.now += 250
    radio.fire(TX_DS)
    assert radio.listening
    clock.now += 300
    radio.rx.append(_feedback(0, 1, 15.5))
    radio.fire(RX_DR)
    assert events.calls[-1] == ("reply", 0, 1, 550, 15.5)
    assert len(radio.sent) == 1  # the slot lasts until the window ends
    timer.fire(clock)
    assert _sent_command(radio).robot_id == 1


def test_one_by_one_window_end_without_reply_is_a_timeout():
    scheduler, radio, clock, timer, events, _ = _setup("one-by-one")
    scheduler.start()
    radio.fire(TX_DS)
    timer.fire(clock)
    assert events.calls[1] == ("lost", 0, 1, "timeout")


def test_one_by_one_corrupted_reply_is_a_crc_loss_and_a_stale_one_a_gap():
    scheduler, radio, clock, timer, events, _ = _setup("one-by-one")
    scheduler.start()
    radio.fire(TX_DS)
    bad = bytearray(_feedback(0, 1))
    bad[3] ^= 0x10
    radio.rx.append(bytes(bad))
    radio.fire(RX_DR)
    timer.fire(clock)
    radio.fire(TX_DS)
    radio.rx.append(_feedback(1, 99))
    radio.fire(RX_DR)
    timer.fire(clock)
    losses = [call for call in events.calls if call[0] == "lost"]
    assert losses == [("lost", 0, 1, "crc"), ("lost", 1, 1, "gap")]


def test_every_cycle_polls_each_robot_once_with_its_own_sequence():
    scheduler, radio, clock, timer, events, _ = _setup("one-by-one", robots=3, retry_unacked=False)
    scheduler.start()
    for _ in range(6):
        radio.fire(TX_DS)
        timer.fire(clock)
    ids = [_sent_command(radio, i).robot_id for i in range(7)]
    seqs = [_sent_command(radio, i).seq for i in range(7)]
    assert ids == [0, 1, 2, 0, 1, 2, 0]
    assert seqs == [1, 1, 1, 2, 2, 2, 3]
    assert events.kinds().count("cycle") == 2


def test_fast_takes_feedback_from_the_ack_payload_after_sending_the_next_command():
    scheduler, radio, clock, timer, events, _ = _setup("fast")
    scheduler.start()
    assert radio.retries == (250, 0)
    address, _, no_ack = radio.sent[0]
    assert address == robot_address(0) and not no_ack
    clock.now += 470
    radio.rx.append(_feedback(0, 0, 16.1))
    radio.fire(TX_DS | RX_DR)
    assert len(radio.sent) == 2  # robot 1's command went out first
    assert events.calls[-1] == ("reply", 0, 1, 470, 16.1)


def test_fast_max_rt_is_a_timeout_and_flushes_the_tx_fifo():
    scheduler, radio, clock, timer, events, _ = _setup("fast")
    scheduler.start()
    radio.fire(MAX_RT)
    assert radio.flushes == 1
    assert ("lost", 0, 1, "timeout") in events.calls
    assert _sent_command(radio).robot_id == 1


def test_fast_ack_without_payload_is_a_gap():
    scheduler, radio, clock, timer, events, _ = _setup("fast")
    scheduler.start()
    radio.fire(TX_DS)
    assert ("lost", 0, 1, "gap") in events.calls


def test_fast_missing_irq_ends_at_the_safety_deadline():
    scheduler, radio, clock, timer, events, _ = _setup("fast")
    scheduler.start()
    timer.fire(clock)
    assert ("lost", 0, 1, "timeout") in events.calls
    assert radio.flushes == 1


def test_broadcast_sends_four_chunks_per_robot_that_reassemble_into_the_frame():
    scheduler, radio, clock, timer, events, table = _setup("broadcast", robots=2, period_us=0)
    table.set(Command(robot_id=1, vy_m_s=-0.5))
    scheduler.start()
    for _ in range(7):
        radio.fire(TX_DS)
    assert len(radio.sent) == 8
    assembler = pp.BroadcastAssembler()
    done = [assembler.feed(payload) for _, payload, _ in radio.sent[:4]]
    assert done == [False, False, False, True]
    assert all(address == BROADCAST_ADDRESS and no_ack for address, _, no_ack in radio.sent)
    from protocol.messages import Broadcast

    frame = pp.decode_broadcast_into(Broadcast(), assembler.frame, Command)
    assert frame.records[1].vy_m_s == -0.5


def test_broadcast_waits_for_its_period_between_cycles():
    scheduler, radio, clock, timer, events, _ = _setup("broadcast", robots=1, period_us=15000)
    scheduler.start()
    for _ in range(4):
        radio.fire(TX_DS)
    assert events.kinds()[-1] == "cycle"
    assert timer.deadline == 1000 + 15000
    timer.fire(clock)
    assert len(radio.sent) == 5


def test_a_robot_that_keeps_missing_moves_to_the_probe_slot_and_returns():
    plan = PollPlan([0, 1, 2], offline_after=2, probe_every=3)
    plan.next_cycle()
    plan.missed(1)
    plan.missed(1)
    cycles = [list(plan.next_cycle()) for _ in range(4)]
    assert cycles == [[0, 2], [0, 2], [0, 1, 2], [0, 2]]
    plan.answered(1)
    assert list(plan.next_cycle()) == [0, 1, 2]


def test_when_every_robot_is_offline_the_next_cycle_is_a_probe():
    plan = PollPlan([0, 1], offline_after=1, probe_every=4)
    plan.next_cycle()
    plan.missed(0)
    plan.missed(1)
    assert list(plan.next_cycle()) == [0, 1]


def test_the_command_table_keeps_only_the_newest_command():
    table = CommandTable([0, 5])
    table.set(Command(robot_id=5, vx_m_s=1.0))
    table.set(Command(robot_id=5, vx_m_s=2.0))
    assert table.commands[5].vx_m_s == 2.0
    assert not table.set(Command(robot_id=7))


def test_unknown_scheme_is_rejected():
    try:
        _setup("smoke-signals")
    except ValueError:
        return
    raise AssertionError("expected ValueError")


def _raises(error, func, *args, **kwargs):
    try:
        func(*args, **kwargs)
    except error:
        return
    raise AssertionError("expected " + error.__name__)


def test_a_misspelt_setting_is_rejected_not_defaulted():
    _raises(TypeError, SchedulerConfig, reply_windw_us=600)
    assert SchedulerConfig(probe_every=7).probe_every == 7


def test_a_scheduler_is_not_built_without_its_schemes_timing():
    table = CommandTable(range(2))
    for scheme, name in (("one-by-one", "reply_window_us"), ("fast", "ack_window_us"), ("slotted", "first_slot_us")):
        config = SchedulerConfig(reply_window_us=600, ack_window_us=700, first_slot_us=80, slot_lead_us=150,
                                 reply_slot_us=95, slot_guard_us=60)
        setattr(config, name, None)
        _raises(ValueError, make_scheduler, scheme, FakeRadio(), FakeClock(), FakeTimer(), table, Events(), config)


def test_a_config_dict_is_refused():
    _raises(TypeError, make_scheduler, "one-by-one", FakeRadio(), FakeClock(), FakeTimer(), CommandTable(range(2)),
            Events(), {"reply_window_us": 600})


def _slotted(robots, **config):
    return _setup("slotted", robots=robots, first_slot_us=80, slot_lead_us=150, reply_slot_us=95,
                  slot_guard_us=60, **config)


def _burst_sent(radio):
    """The burst the radio's chunks carry (they must assemble into one)."""
    from protocol.burst import Burst

    assembler = pp.BurstAssembler()
    done = [assembler.feed(payload) for _, payload, _ in radio.sent]
    assert done[-1] and not any(done[:-1])
    records = []
    for robot_id in range(pp.ROBOT_COUNT_MAX):
        cmd = Command()
        if pp.decode_burst_record_into(cmd, assembler.frame, robot_id) >= 0:
            records.append(cmd)
    return Burst(assembler.frame[1], records)


def test_slotted_sends_one_burst_then_listens_for_every_slot():
    scheduler, radio, clock, timer, events, _ = _slotted(3)
    scheduler.start()
    radio.fire(TX_DS)
    assert len(radio.sent) == 2  # 3 robots: 33 bytes, two chunks
    assert [r.robot_id for r in _burst_sent(radio).commands()] == [0, 1, 2]
    clock.now += 10
    radio.fire(TX_DS)
    assert radio.listening
    assert timer.deadline == clock.now + 80 + 150 + 3 * 95 + 60


def test_slotted_counts_replies_by_robot_and_the_silent_ones_as_lost():
    scheduler, radio, clock, timer, events, _ = _slotted(3, retry_unacked=False)
    scheduler.start()
    for _ in range(4):
        radio.fire(TX_DS)
    seq = scheduler.frame_seq
    radio.rx.append(_feedback(2, seq))
    radio.rx.append(_feedback(0, seq))
    radio.rx.append(_feedback(0, seq))  # a duplicate is not counted twice
    radio.rx.append(_feedback(1, (seq + 1) & 0xFF))  # another frame's seq: not this cycle's reply
    radio.fire(RX_DR)
    timer.fire(clock)
    replies = sorted(call[1] for call in events.calls if call[0] == "reply")
    assert replies == [0, 2]
    assert ("lost", 1, seq, "timeout") in events.calls
    assert events.kinds().count("cycle") == 1


def test_slotted_charges_a_corrupted_reply_to_the_slot_it_arrived_in():
    scheduler, radio, clock, timer, events, _ = _slotted(3)
    scheduler.start()
    for _ in range(4):
        radio.fire(TX_DS)
    seq = scheduler.frame_seq
    bad = bytearray(_feedback(1, seq))
    bad[4] ^= 0x01
    clock.now += 80 + 150 + 95 + 90  # slot 1 is on air
    radio.rx.append(bytes(bad))
    radio.fire(RX_DR)
    timer.fire(clock)
    assert ("lost", 1, seq, "crc") in events.calls
    assert ("lost", 0, seq, "timeout") in events.calls


def test_slotted_serves_sixteen_robots_with_one_burst_of_five_chunks():
    scheduler, radio, clock, timer, events, _ = _slotted(16, retry_unacked=False)
    scheduler.start()
    for _ in range(4):
        radio.fire(TX_DS)
    assert len(radio.sent) == 5
    assert [r.robot_id for r in _burst_sent(radio).commands()] == list(range(16))
    radio.fire(TX_DS)
    assert radio.listening
    timer.fire(clock)
    assert events.kinds().count("lost") == 16
    assert events.kinds().count("cycle") == 1


def test_slotted_puts_the_records_in_increasing_robot_id_whatever_the_tables_order():
    scheduler, radio, clock, timer, events, table = _setup(
        "slotted", robots=[5, 2, 9], first_slot_us=80, slot_lead_us=150, reply_slot_us=95, slot_guard_us=60)
    scheduler.start()
    radio.fire(TX_DS)
    assert [r.robot_id for r in _burst_sent(radio).commands()] == [2, 5, 9]


def test_every_scheme_sends_and_listens_on_its_team_keys_addresses():
    key = 9
    for scheme in ("one-by-one", "fast", "broadcast", "slotted"):
        scheduler, radio, clock, timer, events, table = _setup(
            scheme, team_key=key, first_slot_us=80, reply_slot_us=95, slot_lead_us=60, slot_guard_us=20)
        scheduler.start()
        expected = broadcast_address(key) if scheme in ("broadcast", "slotted") else robot_address(0, key)
        assert radio.sent[0][0] == expected, scheme
        if scheme in ("one-by-one", "slotted"):
            assert radio.pipes[1] == base_address(key), scheme


def test_a_bad_team_key_is_refused_when_the_scheduler_is_built():
    for bad in (-1, 256, "50"):
        try:
            _setup("one-by-one", team_key=bad)
        except ValueError:
            continue
        raise AssertionError("team_key=" + repr(bad) + " accepted")


def _settled(events):
    """Every on_sent answered by exactly one on_reply or on_lost, in order (no call pending)."""
    sent = [(c[1], c[2]) for c in events.calls if c[0] == "sent"]
    settled = [(c[1], c[2]) for c in events.calls if c[0] in ("reply", "lost")]
    return sorted(sent) == sorted(settled)


def test_one_by_one_gives_the_robots_lost_in_the_round_a_second_round_then_ends_the_cycle():
    scheduler, radio, clock, timer, events, table = _setup("one-by-one", robots=3)
    scheduler.start()
    for robot_id in range(3):
        radio.fire(TX_DS)
        if robot_id != 1:
            radio.rx.append(_feedback(robot_id, 1))
            radio.fire(RX_DR)
        timer.fire(clock)
    retried = _sent_command(radio)
    assert (retried.robot_id, retried.seq) == (1, 2)
    assert events.kinds().count("cycle") == 0
    radio.fire(TX_DS)
    radio.rx.append(_feedback(1, 2))
    radio.fire(RX_DR)
    timer.fire(clock)
    assert events.kinds().count("cycle") == 1
    assert _sent_command(radio).robot_id == 0 and _sent_command(radio).seq == 2  # the next cycle
    assert ("reply", 1, 2) in [c[:3] for c in events.calls]


def test_the_second_round_runs_once_a_cycle():
    scheduler, radio, clock, timer, events, _ = _setup("one-by-one", robots=2)
    scheduler.start()
    for _ in range(4):  # nobody answers: two in the round, two in the second round
        radio.fire(TX_DS)
        timer.fire(clock)
    assert events.kinds().count("cycle") == 1
    assert [_sent_command(radio, i).robot_id for i in range(5)] == [0, 1, 0, 1, 0]
    events.calls.pop()  # the next cycle's first send is still pending
    assert _settled(events)


def test_an_offline_robot_is_not_sent_a_second_round():
    scheduler, radio, clock, timer, events, _ = _setup("one-by-one", robots=1, offline_after=1)
    scheduler.start()
    radio.fire(TX_DS)
    timer.fire(clock)  # its one miss takes it offline: the cycle ends, the next is a probe
    assert events.kinds().count("cycle") == 1


def test_fast_sends_again_only_what_no_ack_acknowledged():
    scheduler, radio, clock, timer, events, _ = _setup("fast", robots=2)
    scheduler.start()
    radio.fire(MAX_RT)  # robot 0: no ACK
    radio.fire(TX_DS)  # robot 1: an ACK without a payload (a gap): its command arrived
    assert _sent_command(radio).robot_id == 0 and _sent_command(radio).seq == 2
    radio.rx.append(_feedback(0, 2))
    radio.fire(TX_DS)
    assert events.kinds().count("cycle") == 1
    assert ("lost", 0, 1, "timeout") in events.calls and ("lost", 1, 1, "gap") in events.calls


def test_slotted_sends_the_unanswered_robots_a_second_burst_of_their_own():
    scheduler, radio, clock, timer, events, _ = _slotted(5)
    scheduler.start()
    radio.fire(TX_DS)
    radio.fire(TX_DS)  # 5 robots: two chunks
    seq = scheduler.frame_seq
    for robot_id in (0, 2, 4):
        radio.rx.append(_feedback(robot_id, seq))
    radio.fire(RX_DR)
    del radio.sent[:]
    timer.fire(clock)
    second = _burst_sent(radio)  # one chunk: two robots
    assert [r.robot_id for r in second.commands()] == [1, 3] and second.seq == (seq + 1) & 0xFF
    radio.fire(TX_DS)
    assert radio.listening
    timer.fire(clock)
    assert events.kinds().count("cycle") == 1
    assert [c[1] for c in events.calls if c[0] == "lost"] == [1, 3, 1, 3]


def test_a_robot_whose_newest_command_was_acknowledged_is_not_sent_it_again():
    scheduler, radio, clock, timer, events, table = _setup("one-by-one", robots=2)
    scheduler.start()
    for robot_id in (0, 1):  # cycle 1: both answer
        radio.fire(TX_DS)
        radio.rx.append(_feedback(robot_id, 1))
        radio.fire(RX_DR)
        timer.fire(clock)
    for _ in (0, 1):  # cycle 2: nobody answers, but both already have their newest command
        radio.fire(TX_DS)
        timer.fire(clock)
    assert events.kinds().count("cycle") == 2
    table.set(Command(robot_id=1, vy_m_s=0.5))  # robot 1's newest is now unacknowledged
    for _ in (0, 1):  # cycle 3: nobody answers; only robot 1 gets a second round
        radio.fire(TX_DS)
        timer.fire(clock)
    assert events.kinds().count("cycle") == 2
    assert _sent_command(radio).robot_id == 1 and _sent_command(radio).vy_m_s == 0.5


def test_the_table_counts_each_slots_writes():
    table = CommandTable([3, 4])
    table.set(Command(robot_id=3))
    table.set(Command(robot_id=3))
    assert not table.set(Command(robot_id=5))
    assert table.versions == {3: 2, 4: 0}


def test_no_second_round_when_a_newer_frame_came_during_the_first():
    scheduler, radio, clock, timer, events, table = _setup("one-by-one", robots=2)
    scheduler.start()
    radio.fire(TX_DS)
    timer.fire(clock)  # robot 0 lost
    table.set(Command(robot_id=0, vx_m_s=1.0))
    table.set(Command(robot_id=1, vx_m_s=1.0))  # a new frame: the next cycle takes it to both
    radio.fire(TX_DS)
    timer.fire(clock)
    assert events.kinds().count("cycle") == 1
    assert _sent_command(radio).robot_id == 0 and _sent_command(radio).vx_m_s == 1.0
