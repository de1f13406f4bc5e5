"""The simulated match under a scripted referee: packets over 127.0.0.1 into the production
receiver, the AI playing each state, the foul meter judging it, the CLI's refusals."""

import pytest

from sim.match import Match, MatchConfig, main, render_summary
from sim.referee import parse_script

SCRIPT = """\
+0 HALT
+0.4 STOP ball=0,0
+2.4 PREPARE_KICKOFF_OURS
+1.2 HALT
"""


@pytest.fixture(scope="module")
def scripted_run():
    match = Match(MatchConfig(robots=4, opponents=4, referee_script=parse_script(SCRIPT), duration_s=30.0,
                              script_tail_s=0.8))
    return match, match.run()


def test_every_step_arrives_over_udp_once_as_a_new_command(scripted_run):
    match, summary = scripted_run
    assert [step["command"] for step in summary["referee"]["steps"]] == [
        "HALT", "STOP", "PREPARE_KICKOFF_YELLOW", "HALT"]
    assert summary["referee"]["finished"]
    packets = summary["referee"]["packets"]
    assert packets["new_commands"] == 4 and packets["malformed"] == 0 and packets["packets"] > 30
    assert [c for _, c in match.referee.commands] == ["HALT", "STOP", "PREPARE_KICKOFF_YELLOW", "HALT"]


def test_the_ai_played_each_state_the_referee_gave(scripted_run):
    match, _ = scripted_run
    phases = [phase for _, phase, _ in match.game.transitions]
    assert phases == ["halt", "stop", "prepare_kickoff", "halt"]


def test_the_foul_meter_judged_each_state_and_found_no_violation(scripted_run):
    _, summary = scripted_run
    fouls = summary["fouls"]
    assert {"halt", "stop", "prepare_kickoff_ours"} <= set(fouls)
    assert fouls["violations"] == 0, fouls
    assert fouls["stop"]["worst"]["closest_to_ball_m"] >= 0.5
    assert fouls["stop"]["worst"]["top_speed_m_s"] <= 1.5
    assert fouls["halt"]["worst"]["at_rest_after_s"] <= 2.0
    assert "fouls (ground truth" in render_summary(summary)


def test_the_scene_ends_with_its_script_and_closes_its_sockets(scripted_run):
    match, summary = scripted_run
    last = summary["referee"]["steps"][-1]["sent_s"]
    assert last + 0.8 <= summary["simulated_s"] < last + 1.5
    assert match.referee_rx is None and match.referee_tx is None


@pytest.mark.parametrize("argv, words", [
    (["--adversarial"], "needs --referee-script"),
    (["--referee-script", "/nonexistent/script.txt"], "cannot read"),
])
def test_referee_usage_errors_are_one_line_and_exit_2(argv, words, capsys):
    assert main(argv + ["--plain"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0]


def test_a_bad_script_line_is_named(tmp_path, capsys):
    script = tmp_path / "bad.txt"
    script.write_text("+0 HALT\nlater STOP\n")
    assert main(["--referee-script", str(script), "--plain"]) == 2
    assert "line 2" in capsys.readouterr().err
