"""The end-to-end simulation: every station wired together, on a short scene."""

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from host_ai.cli import main as host_ai_main
from sim.match import (
    BALL_START,
    BRAKE_M_S2,
    Match,
    MatchConfig,
    ball_start,
    render_summary,
    stoppable,
)


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    record = tmp_path_factory.mktemp("run") / "run.jsonl"
    match = Match(MatchConfig(robots=4, opponents=3, duration_s=2.0, loss="bern:0.05", record=record))
    return match, match.run(), record


def test_commands_reach_the_robots_and_move_them(short_run):
    match, summary, _ = short_run
    moved = [r for r in match.robots.values() if r.plant.time_s > 1.9 and abs(r.velocity[0]) + abs(r.velocity[1]) > 0]
    assert moved, "no robot moved"
    assert all(r.robot.link.stats.commands > 100 for r in match.robots.values())


def test_the_radio_accounts_for_every_command(short_run):
    _, summary, _ = short_run
    link = summary["link"]
    pending = sum(r["pending"] for r in link["robots"])
    assert link["sent"] == link["received"] + link["lost"] + pending
    assert 0 < link["loss_pct"] < 30


def test_the_ai_ran_every_camera_frame_through_the_planner(short_run):
    _, summary, _ = short_run
    assert summary["planner"]["frames"] >= 100
    assert summary["planner"]["errors"] == 0
    assert "radio (fast" in render_summary(summary)


def test_the_record_replays_into_a_picture(short_run, tmp_path):
    _, _, record = short_run
    lines = record.read_text().splitlines()
    assert len(lines) >= 100
    assert set(json.loads(lines[-1])) >= {"t", "ball", "ours", "theirs", "roles", "paths"}
    png = tmp_path / "field.png"
    assert host_ai_main(["replay", str(record), "--png", str(png)]) == 0
    assert png.stat().st_size > 10_000


def test_a_file_that_is_not_a_record_is_a_one_line_error(tmp_path, capsys):
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"t": 1}\n')
    assert host_ai_main(["replay", str(bad), "--png", str(tmp_path / "x.png")]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_bad_scene_settings_are_refused():
    with pytest.raises(ValueError, match="robots"):
        Match(MatchConfig(robots=12))
    with pytest.raises(ValueError, match="broadcast"):
        Match(MatchConfig(scheme="broadcast"))


def test_the_active_robot_collects_the_default_scenes_moving_ball_itself():
    # Before the fix robot 1 ran through its meeting point at 2.4 m/s, hit the ball with its side
    # and another robot got it only at about 9 s.
    match = Match(MatchConfig(duration_s=3.3))
    summary = match.run()
    assert summary["outcome"]["collected_by"] == 1
    assert summary["outcome"]["ball_collected_s"] < 3.3


@settings(max_examples=200, deadline=None)
@given(
    speed=st.floats(0.0, 4.0),
    angle=st.floats(-math.pi, math.pi),
    to_go=st.floats(0.0, 5.0),
    latency=st.floats(0.0, 0.1),
)
def test_a_capped_command_stops_within_the_distance_to_go(speed, angle, to_go, latency):
    vel = np.array([math.cos(angle), math.sin(angle)]) * speed
    capped = stoppable(vel, to_go, BRAKE_M_S2, latency)
    v = float(np.hypot(*capped))
    assert v <= speed + 1e-9
    assert v * latency + v * v / (2.0 * BRAKE_M_S2) <= to_go + 1e-9
    if v < float(np.hypot(*vel)) - 1e-9:  # capped: exactly the stopping speed, same direction
        assert math.isclose(v * latency + v * v / (2.0 * BRAKE_M_S2), to_go, rel_tol=1e-6, abs_tol=1e-9)
        assert float(capped @ vel) >= 0.0


def test_the_seeded_scenes_are_deterministic_and_seed_1_is_the_default():
    assert ball_start(1) == BALL_START
    assert ball_start(7) == ball_start(7) and ball_start(7) != ball_start(8)
    (x, y), (vx, _) = ball_start(5)
    assert abs(x) < 2.0 and abs(y) < 2.5 and vx < 0.0


@pytest.mark.parametrize("argv", [["--robots", "abc"], ["--robots", "12"], ["--profile", "wifi"], ["--loss", "ge:2"]])
def test_bad_run_arguments_are_one_line_and_exit_2(argv, capsys):
    from sim.match import main as system_main

    assert system_main(argv) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


@pytest.mark.parametrize("argv", [["replay"], ["fly"], ["replay", "x.jsonl", "--png", "x.png", "--bogus"]])
def test_bad_replay_arguments_are_one_line_and_exit_2(argv, capsys):
    assert host_ai_main(argv) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
