"""The main job over the league's protocols: `mrl-sim match --vision udp://127.0.0.1:P
--simulator ssl-sim://127.0.0.1:B` against our own protocol server in another process, on
loopback. Get Ball completes and a shot is taken, as on the internal path."""

import json
import subprocess
import sys
import time

from sim.match import main as match_main
from tests.host_ai.ssl.helpers import free_udp_port

SERVER_WALL_LIMIT_S = 60


def test_get_ball_and_a_shot_through_the_protocols_against_our_server_in_another_process(tmp_path, capsys):
    base = free_udp_port()
    while base > 65530:
        base = free_udp_port()
    vision_port = free_udp_port()
    served = tmp_path / "server.json"
    run = tmp_path / "run.json"
    server = subprocess.Popen(
        [sys.executable, "-m", "sim", "serve", "--base-port", str(base), "--vision", f"udp://127.0.0.1:{vision_port}",
         "--yellow", "2", "--blue", "0", "--ball=-1.0,0.5", "--duration", str(SERVER_WALL_LIMIT_S),
         "--json", str(served)],
        stdout=subprocess.PIPE, text=True)
    try:
        assert "serving the simulation protocol" in server.stdout.readline()
        started = time.monotonic()
        code = match_main(["--vision", f"udp://127.0.0.1:{vision_port}", "--simulator",
                           f"ssl-sim://127.0.0.1:{base}", "--duration", "30", "--json", str(run)])
        wall_s = time.monotonic() - started
    finally:
        server.terminate()
        server.communicate(timeout=20)
    assert code == 0 and server.returncode == 0
    live = json.loads(run.read_text())
    world = json.loads(served.read_text())
    print(f"AI: {live['outcome']}; planner {live['planner']}; vision {live['vision']['cameras']}")
    print(f"server: simulated {world['simulated_s']} s, real-time factor {world['real_time_factor']:.2f}, "
          f"events {world['events']}; the AI's run took {wall_s:.1f} s of wall time")
    captures = [e for e in world["events"] if e["event"] == "capture" and e["team"] == "yellow"]
    shots = [e for e in world["events"] if e["event"] == "kick" and e["team"] == "yellow" and e["on_goal"]]
    assert captures, "no yellow robot took the ball"
    assert shots and shots[0]["t_s"] > captures[0]["t_s"], "no shot at their goal after the capture"
    assert live["outcome"]["ball_held_s"] is not None and live["outcome"]["kick_commanded_s"] is not None
    assert live["planner"]["errors"] == 0
    assert world["counters"]["bad_packets"] == 0 and world["counters"]["errors_sent"] == 0
    assert "ball held (simulator's contact): at" in capsys.readouterr().out


def test_settings_of_the_other_kind_of_simulator_are_usage_errors(capsys):
    assert match_main(["--simulator", "ssl-sim://127.0.0.1", "--loss", "bern:0.1"]) == 2
    assert "--loss is a setting of the internal simulator" in capsys.readouterr().err
    assert match_main(["--vision", "udp://127.0.0.1:10020"]) == 2
    assert "give --simulator ssl-sim://" in capsys.readouterr().err
    assert match_main(["--simulator", "ssl-sim://"]) == 2
    assert capsys.readouterr().err.count("\n") == 1
