"""`host-ai watch` against our protocol server's vision and a referee on loopback multicast: the
live lines and the JSON hold every camera's figures, the tracked ball, every robot, the referee."""

import json
import threading

from host_ai.cli import main as host_ai_main
from sim.ssl_server import ServerConfig, SslSimServer
from tests.host_ai.ssl.helpers import LoopbackSender, free_udp_port, loopback_group
from tests.host_ai.ssl.test_referee import referee_packet


def test_watch_shows_vision_and_the_referee_and_writes_them_as_json(tmp_path, capsys):
    vision = loopback_group("224.5.23.2")
    referee = loopback_group("224.5.23.1")
    base = free_udp_port()
    while base > 65530:
        base = free_udp_port()
    server = SslSimServer(ServerConfig(base_port=base, vision=str(vision), yellow=2, blue=1, ball=(1.0, -0.5),
                                       vision_noise_m=0.0))
    sender = LoopbackSender(referee)
    stop = threading.Event()

    def referee_loop():
        while not stop.wait(0.1):
            sender.send(referee_packet("STOP", 4, stage="NORMAL_FIRST_HALF", blue_positive=True))

    feeder = threading.Thread(target=referee_loop, daemon=True)
    out = tmp_path / "watch.json"
    with server:
        server.start()
        feeder.start()
        try:
            code = host_ai_main(["watch", "--vision", str(vision), "--referee", str(referee), "--seconds", "3",
                                 "--json", str(out)])
        finally:
            stop.set()
            feeder.join(timeout=2)
            sender.close()
    assert code == 0
    shown = capsys.readouterr().out
    assert "camera 0:" in shown and "referee: NORMAL_FIRST_HALF STOP (#4)" in shown
    snap = json.loads(out.read_text())
    camera = snap["cameras"][0]
    assert camera["frames"] > 20 and camera["rate_hz"] > 10
    assert abs(camera["latency_ms"] - 1e3 * ServerConfig.vision_processing_s) < 1.0
    assert (camera["balls"], camera["robots_yellow"], camera["robots_blue"]) == (1, 2, 1)
    assert abs(snap["ball"]["pos_m"][0] - 1.0) < 0.02 and abs(snap["ball"]["pos_m"][1] + 0.5) < 0.02
    assert [r["id"] for r in snap["robots"]["ours"]] == [0, 1] and [r["id"] for r in snap["robots"]["theirs"]] == [0]
    assert snap["field_m"] == [12.0, 9.0]
    assert snap["referee"]["command"] == "STOP" and snap["referee"]["ours"]["name"] == "MRL"


def test_watch_refuses_a_bad_url_in_one_line(capsys):
    assert host_ai_main(["watch", "--vision", "udp://nowhere:10006"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "IPv4" in err


def test_watch_reports_a_port_it_cannot_listen_on_in_one_line(capsys):
    assert host_ai_main(["watch", "--vision", "udp://10.255.255.1:10006", "--seconds", "0.1"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("host-ai: cannot listen on")
