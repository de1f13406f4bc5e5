"""The end-to-end simulation: every station wired together, on a short scene."""

import json

import pytest

from host_ai.cli import main as host_ai_main
from sim.match import (
    BALL_START,
    Match,
    MatchConfig,
    ball_start,
    render_summary,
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


def test_every_command_set_crossed_the_serial_link_and_was_acknowledged(short_run):
    match, summary, _ = short_run
    serial = summary["serial"]
    assert match.ai_frames - 1 <= serial["sets_sent"] <= match.ai_frames and serial["sets_sent"] >= 100
    assert serial["board_sets"] == serial["sets_sent"]
    # the last set may still be on the line when the scene ends
    assert serial["sets_delivered"] >= serial["sets_sent"] - 1 and serial["sets_dropped"] == 0
    assert serial["bad_frames"] == 0 and serial["board_bad_frames"] == 0
    assert serial["frames_in"] > summary["link"]["sent"]  # a SENT and a REPLY or LOST per exchange
    assert "serial link (PC <-> board)" in render_summary(summary)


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



def test_a_scene_that_fails_half_built_stops_its_planner_process(monkeypatch):
    import sim.match as match_module

    spawned = []
    real_spawn = match_module.spawn_subprocess

    def spawn():
        spawned.append(real_spawn())
        return spawned[-1]

    def refuse(name, link):
        raise ValueError("the test refuses the sim:// name")

    monkeypatch.setattr(match_module, "spawn_subprocess", spawn)
    monkeypatch.setattr(match_module.serial_link, "register", refuse)
    with pytest.raises(ValueError, match="refuses"):
        Match(MatchConfig(robots=2, opponents=0))
    assert len(spawned) == 1 and spawned[0].process.wait(timeout=5) is not None


def test_a_record_that_cannot_be_opened_fails_before_anything_starts(tmp_path):
    with pytest.raises(FileNotFoundError):
        Match(MatchConfig(robots=2, record=tmp_path / "no" / "dir" / "run.jsonl"))


def test_the_scene_can_make_us_the_blue_team():
    match = Match(MatchConfig(robots=2, opponents=1, duration_s=0.5, team="blue"))
    frames = []
    real = match._on_frame
    match._on_frame = lambda frame: (frames.append(frame), real(frame))
    match.run()
    assert frames and {d.robot_id for f in frames for d in f.robots_blue} == {0, 1}
    assert {d.robot_id for f in frames for d in f.robots_yellow} == {0}
    assert sorted(match.tracker.state().ours) == [0, 1]
