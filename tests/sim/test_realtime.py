"""sim.realtime: the pacer sleeps the discrete-event clock into step with a wall clock (a fake one
here, so nothing is timed), counts when the world falls behind, and the late-frame book-keeping
accounts for every frame; `mrl-sim match --realtime` reports them."""

import pytest
from hypothesis import given
from hypothesis import strategies as st

from basestation.profiles import get_profile
from sim.match import Match, MatchConfig, main, render_summary
from sim.realtime import FrameDeadlines, WallPacer
from sim_radio import Simulator


class FakeWall:
    """A wall clock that moves only when slept on or when the world 'works' (`spend`)."""

    def __init__(self) -> None:
        self.now_s = 100.0
        self.sleeps: list[float] = []

    def clock(self) -> float:
        return self.now_s

    def sleep(self, seconds: float) -> None:
        self.sleeps.append(seconds)
        self.now_s += seconds

    def spend(self, seconds: float) -> None:
        self.now_s += seconds


def _paced(work_s_per_event: float, every_us: int = 500) -> tuple[Simulator, WallPacer, FakeWall]:
    sim = Simulator(get_profile("nrf24-2mbps"), seed=1)
    wall = FakeWall()
    sim.every(every_us, lambda: wall.spend(work_s_per_event))
    pacer = WallPacer(sim, clock=wall.clock, sleep=wall.sleep)
    pacer.start()
    return sim, pacer, wall


def test_a_fast_world_is_slept_to_the_wall_clock_at_every_pace_event():
    sim, pacer, wall = _paced(work_s_per_event=0.0001)  # 0.2 ms of work per simulated ms
    sim.run_for(100_000)
    assert wall.now_s == pytest.approx(100.0 + 0.1, abs=0.00011)  # as simulated time did (+ one event's work)
    assert len(wall.sleeps) == 100 and pacer.behind_events == 0
    assert all(s == pytest.approx(0.0008) for s in wall.sleeps[1:])


def test_a_slow_world_is_not_slept_and_how_far_behind_it_fell_is_kept():
    sim, pacer, wall = _paced(work_s_per_event=0.001)  # 2 ms of work per simulated ms
    sim.run_for(50_000)
    assert wall.sleeps == []
    assert pacer.behind_events == pacer.paced_events == 50
    assert pacer.behind_s_max == pytest.approx(0.05, abs=0.002)


def test_wall_and_simulated_time_convert_both_ways_from_the_start():
    sim, pacer, wall = _paced(work_s_per_event=0.0)
    assert pacer.wall_at(sim.now_us + 250_000) == pytest.approx(wall.now_s + 0.25)
    assert pacer.sim_us_at(wall.now_s + 0.25) == sim.now_us + 250_000


def test_a_pacer_starts_once():
    sim, pacer, _ = _paced(work_s_per_event=0.0)
    with pytest.raises(RuntimeError):
        pacer.start()


@given(responses_ms=st.lists(st.floats(0.0, 100.0), max_size=200))
def test_every_frame_is_in_time_or_late_by_its_response_beyond_the_period(responses_ms):
    deadlines = FrameDeadlines(1 / 60)
    for k, response_ms in enumerate(responses_ms):
        deadlines.record(float(k), k + response_ms / 1e3)
    report = deadlines.report()
    late = sorted(r - 1e3 / 60 for r in responses_ms if r > 1e3 / 60)
    assert report["frames"] == len(responses_ms)
    assert report["late"] == len(late)
    assert report["late_ms_max"] == pytest.approx(late[-1] if late else 0.0, abs=1e-6)
    assert report["late_fraction"] == (len(late) / len(responses_ms) if responses_ms else 0.0)


def test_a_realtime_scene_reports_its_late_frames_in_the_summary():
    match = Match(MatchConfig(robots=2, opponents=0, duration_s=0.5, realtime=True))
    summary = match.run()
    rt = summary["realtime"]
    assert 25 <= rt["frames"] <= 31  # 60 Hz over 0.5 s, less the first frames' vision latency
    assert rt["late"] == round(rt["late_fraction"] * rt["frames"])
    assert rt["paced_events"] >= 490
    assert "AI frames late" in render_summary(summary)


def test_a_scene_without_realtime_has_no_realtime_report():
    match = Match(MatchConfig(robots=1, opponents=0, duration_s=0.1))
    assert "realtime" not in match.run()


def test_realtime_against_an_external_simulator_is_a_usage_error(capsys):
    assert main(["--simulator", "grsim://127.0.0.1:20011", "--realtime"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--realtime" in err
