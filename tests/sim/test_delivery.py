"""The delivery of AI frames (sim.delivery): the meter's rules, a short run, and `mrl-sim delivery`."""

import json

from hypothesis import given, settings
from hypothesis import strategies as st

from sim.cli import main
from sim.delivery import DeliveryMeter, delivery_rows, ideal_delivery, recovery, run_delivery


class _Forward:
    def __init__(self):
        self.calls = []

    def on_sent(self, *args):
        self.calls.append(("sent", *args))

    def on_channel(self, *args):
        self.calls.append(("channel", *args))


def _meter():
    return DeliveryMeter([0], _Forward())


def test_a_newer_frames_command_delivers_the_older_frame_at_that_time():
    meter = _meter()
    meter.enter(0, 1_000)
    meter.enter(1, 2_000)
    meter.on_sent(0, 7, 2_100)  # stamped while frame 1 was the newest
    meter.applied(0, 7, 2_500)
    assert meter.delay_us[0] == [1_500, 500]
    summary = meter.summary(2)
    assert summary["superseded"] == 1 and summary["never_delivered"] == 0


def test_a_frame_no_command_of_which_or_of_a_newer_one_was_applied_is_never_delivered():
    meter = _meter()
    meter.enter(0, 0)
    meter.on_sent(0, 1, 10)
    meter.applied(0, 1, 300)
    meter.enter(1, 16_667)
    meter.on_sent(0, 2, 16_700)  # sent, never applied
    summary = meter.summary(2)
    assert summary["never_delivered"] == 1
    assert summary["within_5ms_pct"] == 50.0


def test_commands_stamped_before_the_first_frame_deliver_nothing():
    meter = _meter()
    meter.on_sent(0, 1, 0)
    meter.enter(0, 100)
    meter.applied(0, 1, 200)
    assert meter.summary(1)["never_delivered"] == 1


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(["enter", "send", "apply"]), st.integers(0, 255),
                          st.integers(1, 3_000)), max_size=80))
def test_every_frame_is_delivered_at_the_first_application_of_it_or_a_newer_one(steps):
    meter = _meter()
    t = 0
    stamped = {}
    applications = []  # (t, frame)
    for kind, seq, dt in steps:
        t += dt
        if kind == "enter":
            meter.enter(len(meter.entered_us), t)
        elif kind == "send":
            meter.on_sent(0, seq, t)
            stamped[seq] = len(meter.entered_us) - 1
        else:
            meter.applied(0, seq, t)
            if stamped.get(seq, -1) >= 0:
                applications.append((t, stamped[seq]))
    frames = len(meter.entered_us)
    for k in range(frames):
        first = next((at for at, frame in applications if frame >= k), None)
        expected = None if first is None else first - meter.entered_us[k]
        assert meter.delay_us[0][k] == expected
    summary = meter.summary(frames)
    assert summary["never_delivered"] == sum(1 for d in meter.delay_us[0] if d is None)


def test_a_short_clean_slotted_run_delivers_every_frame_within_5_ms_with_exact_accounting():
    row = run_delivery("slotted", 11, "none", seconds=0.3)
    assert row["frames"] == 18 and row["robot_frames"] == 198
    assert row["within_5ms_pct"] == 100.0 and row["never_delivered"] == 0
    assert row["exact"]


def test_a_robot_switched_off_has_its_frames_counted_never_delivered():
    def switch_off(system, start_us):
        system.set_powered(3, False)

    row = run_delivery("fast", 4, "none", seconds=0.2, setup=switch_off)
    assert row["never_delivered"] == row["frames"]  # robot 3's, all of them
    assert row["within_10ms_pct"] == 75.0


def test_the_delivery_command_writes_the_table_and_the_plot(tmp_path, capsys):
    out = tmp_path / "delivery.json"
    plot = tmp_path / "delivery.png"
    code = main(["delivery", "--schemes", "fast", "--robots", "4", "--condition", "none",
                 "--condition", "ge-t:0.10,2", "--seconds", "0.2", "--json", str(out), "--plot", str(plot)])
    assert code == 0
    rows = json.loads(out.read_text())["rows"]
    assert [(r["scheme"], r["robots"], r["loss"]) for r in rows] == [("fast", 4, "none"), ("fast", 4, "ge-t:0.10,2")]
    assert all(r["exact"] for r in rows)
    assert plot.stat().st_size > 10_000
    assert "| ge-t:0.10,2 | fast | 4 |" in capsys.readouterr().out


def test_a_bad_condition_is_one_line_and_exit_2(capsys):
    assert main(["delivery", "--condition", "bern:2"]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


@settings(max_examples=10, deadline=None)
@given(st.sampled_from(["one-by-one", "fast", "slotted"]), st.integers(1, 16), st.floats(0.0, 0.5),
       st.integers(0, 2**16))
def test_accounting_stays_exact_with_the_second_rounds_under_frames_and_loss(scheme, robots, p, seed):
    systems = []
    row = run_delivery(scheme, robots, f"bern:{p}", seconds=0.15, seed=seed,
                       setup=lambda system, start_us: systems.append(system))
    assert row["exact"]
    for r in systems[0].stats.snapshot()["robots"]:
        assert r["sent"] == r["received"] + r["lost"] + r["pending"]
        assert r["pending"] in (0, 1)


def test_the_ideal_bound_needs_a_time_based_channel_and_falls_as_the_commands_take_longer():
    short = ideal_delivery("ge-t:0.10,2", 400, frames=4000)
    long = ideal_delivery("ge-t:0.10,2", 3000, frames=4000)
    assert long["within_5ms_pct"] < short["within_5ms_pct"] <= 100.0
    for spec in ("bern:0.1", "ge-t:0.10,2,0.01,0.9"):
        try:
            ideal_delivery(spec, 400)
        except ValueError:
            continue
        raise AssertionError(spec)


def test_a_wifi_station_switched_on_over_our_channel_shows_in_the_timeline():
    row = run_delivery("slotted", 6, "none+wifi:mhz=2500,duty=0.5,on=0.2", seconds=0.4, bin_s=0.2, agility=False)
    before, after = row["timeline"][0]["within_5ms_pct"], row["timeline"][1]["within_5ms_pct"]
    assert before == 100.0 and after < 90.0
    assert row["exact"]


def test_a_bad_interferer_in_a_condition_is_one_line_and_exit_2(capsys):
    for condition in ("none+wifi:ch=99", "none+", "bogus+base:ch=100"):
        assert main(["delivery", "--condition", condition]) == 2
        assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_a_run_longer_than_one_ticks_period_is_refused(capsys):
    assert main(["delivery", "--seconds", "5000"]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_a_command_of_an_older_frame_than_one_applied_counts_as_stale():
    meter = _meter()
    meter.enter(0, 1_000)
    meter.on_sent(0, 1, 1_100)
    meter.enter(1, 2_000)
    meter.on_sent(0, 2, 2_100)
    meter.applied(0, 2, 2_500)
    meter.applied(0, 1, 2_600)  # frame 0's command after frame 1's
    assert meter.summary(2)["stale_applied"] == 1


def test_a_command_stamped_before_a_move_and_applied_after_it_counts_as_stale():
    meter = _meter()
    meter.enter(0, 1_000)
    meter.on_sent(0, 1, 1_100)
    meter.on_channel(1_200, 21, 1)
    meter.applied(0, 1, 1_300)
    assert meter.summary(1)["stale_applied"] == 1 and meter.moves == [(1_200, 21, 1)]


def test_the_same_command_applied_twice_is_not_stale():
    meter = _meter()
    meter.enter(0, 1_000)
    meter.on_sent(0, 1, 1_100)
    meter.applied(0, 1, 1_200)
    meter.applied(0, 1, 1_300)  # the broadcast scheme sends a frame once per robot slot
    assert meter.summary(1)["stale_applied"] == 0


def test_rows_come_both_ways_and_only_the_agile_one_leaves_the_jammed_channel():
    on, off = delivery_rows(["slotted"], [4], ["none+base:ch=100"], seconds=0.3, agility=(True, False))
    assert (on["agility"], off["agility"]) == (True, False)
    assert len(on["moves"]) == 1 and off["moves"] == []
    assert on["within_5ms_pct"] > off["within_5ms_pct"] and on["stale_applied"] == 0


def test_recovery_is_the_first_move_and_the_start_of_the_last_good_run_of_bins():
    row = {"moves": [{"at_s": 1.04, "channel": 21}],
           "timeline": [{"t_s": t, "within_5ms_pct": pct} for t, pct in
                        ((0.99, 100.0), (1.0, 0.0), (1.02, 99.5), (1.03, 50.0), (1.05, 100.0), (1.07, 100.0))]}
    rec = recovery(row, 1.0)
    assert abs(rec["first_move_s"] - 0.04) < 1e-9 and abs(rec["back_s"] - 0.05) < 1e-9
