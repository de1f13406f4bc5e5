"""LinkStats and channel agility: the current channel, the moves and the loss on each channel."""

from hypothesis import given
from hypothesis import strategies as st

from basestation.stats import LinkStats, summary_line
from protocol.messages import Feedback


class _Clock:
    def __init__(self):
        self.now_s = 0.0

    def __call__(self):
        return self.now_s


def _exchange(stats, robot_id, received):
    stats.on_sent(robot_id, 1, 0)
    if received:
        stats.on_reply(robot_id, 1, 500, Feedback(robot_id=robot_id))
    else:
        stats.on_lost(robot_id, 1, "timeout")


def test_a_move_changes_the_channel_and_is_timed():
    clock = _Clock()
    stats = LinkStats([0], clock=clock, channel=100)
    _exchange(stats, 0, True)
    clock.now_s = 2.5
    stats.on_channel(0, 21, 1)
    channel = stats.snapshot()["channel"]
    assert channel["current"] == 21 and channel["moves"] == 1 and channel["epoch"] == 1
    assert channel["last_move_s"] == 2.5


def test_the_loss_before_and_after_a_move_is_kept_apart():
    stats = LinkStats([0, 1], clock=_Clock(), channel=100)
    for received in (False, False, False, True):
        _exchange(stats, 0, received)
    stats.on_channel(0, 21, 1)
    for _ in range(4):
        _exchange(stats, 1, True)
    loss = {c["channel"]: c["loss_pct"] for c in stats.snapshot()["channel"]["per_channel"]}
    assert loss == {100: 75.0, 21: 0.0}


def test_the_summary_names_the_channel_and_its_moves():
    stats = LinkStats([0], clock=_Clock(), channel=100)
    _exchange(stats, 0, False)
    stats.on_channel(0, 21, 1)
    _exchange(stats, 0, True)
    line = summary_line(stats.snapshot())
    assert "channel 21 (1 move, last at 0.00 s; loss 100.0 % on 100, 0.0 % on 21)" in line


def test_a_board_whose_channel_is_unknown_says_nothing_of_it_until_it_moves():
    stats = LinkStats([0], clock=_Clock())
    _exchange(stats, 0, True)
    assert "channel" not in summary_line(stats.snapshot())
    stats.on_channel(0, 68, 1)
    assert "channel 68 (1 move" in summary_line(stats.snapshot())


@given(st.lists(st.one_of(st.booleans(), st.integers(0, 125)), max_size=60))
def test_the_per_channel_counts_add_up_to_the_totals(script):
    stats = LinkStats([0], clock=_Clock(), channel=100)
    epoch = 0
    for step in script:
        if isinstance(step, bool):
            _exchange(stats, 0, step)
        else:
            epoch += 1
            stats.on_channel(0, step, epoch)
    snap = stats.snapshot()
    per = snap["channel"]["per_channel"]
    assert sum(c["received"] for c in per) == snap["received"]
    assert sum(c["lost"] for c in per) == snap["lost"]
    assert snap["channel"]["moves"] == epoch
