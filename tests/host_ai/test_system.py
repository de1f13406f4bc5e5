"""host_ai.system.LiveSystem: what it refuses, and the referee's word reaching the team (the
keeper) and the tracker (the side) over loopback multicast. The whole loop against a simulator
is tests/sim/test_match_protocols.py."""

import select
import time

import pytest

from host_ai.planning.client import start_in_thread
from host_ai.ssl.udp import UrlError
from host_ai.system import LiveConfig, LiveSystem
from tests.host_ai.ssl.helpers import LoopbackSender, free_udp_port, loopback_group
from tests.host_ai.ssl.test_referee import referee_packet


def test_the_live_loop_refuses_the_internal_simulator_and_a_bad_team():
    with pytest.raises(UrlError, match="external simulator"):
        LiveSystem(LiveConfig(simulator="internal"))
    with pytest.raises(ValueError, match="team"):
        LiveSystem(LiveConfig(team="green"))


def test_the_referee_names_our_keeper_and_our_side():
    vision = loopback_group("224.5.23.2")
    referee = loopback_group("224.5.23.1")
    with start_in_thread() as planner:
        system = LiveSystem(LiveConfig(vision=str(vision), referee=str(referee), team="blue",
                                       simulator=f"ssl-sim://127.0.0.1:{free_udp_port()}"), planner_port=planner.port)
        sender = LoopbackSender(referee)
        try:
            system.started_s = time.monotonic()
            system._last_decision_s = 0.0
            sender.send(referee_packet("STOP", 2, blue_positive=True))  # blue keeper is 5 in referee_packet
            deadline = time.monotonic() + 2.0
            while system.referee.state is None and time.monotonic() < deadline:
                select.select([system.referee_rx], [], [], 0.05)
                system.step(0.01)
        finally:
            sender.close()
            system.close()
    assert system.game.update(system.referee.state, system.tracker.state()).goalie_id == 5
    assert system.tracker.config.attack_positive_x is False  # blue defends the positive half


def test_the_vision_geometry_becomes_the_field_the_hub_plans_on():
    from tests.host_ai.ssl.test_vision import geometry_packet

    vision = loopback_group("224.5.23.2")
    with start_in_thread() as planner:
        system = LiveSystem(LiveConfig(vision=str(vision), simulator=f"ssl-sim://127.0.0.1:{free_udp_port()}"),
                            planner_port=planner.port)
        try:
            system.vision.feed(geometry_packet(length_mm=9000, width_mm=6000), 1.0)
        finally:
            system.close()
    assert (system.hub.field.length_m, system.hub.field.width_m) == (9.0, 6.0)
    assert system.tracker.field is system.hub.field is system.game.field


def test_without_a_referee_blue_attacks_minus_x_as_on_our_server():
    vision = loopback_group("224.5.23.2")
    with start_in_thread() as planner:
        for team, attack in (("yellow", True), ("blue", False)):
            system = LiveSystem(LiveConfig(vision=str(vision), team=team,
                                           simulator=f"ssl-sim://127.0.0.1:{free_udp_port()}"), planner_port=planner.port)
            system.close()
            assert system.tracker.config.attack_positive_x is attack
