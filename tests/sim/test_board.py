"""The schedulers on sim_radio with the firmware's radio handler: rates, accounting, dead robots."""

import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from basestation.profiles import PROFILES
from protocol import portable as pp
from protocol.messages import Command
from sim.board import SimSystem


def settled(row: dict) -> int:
    return row["received"] + row["lost"]


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    scheme=st.sampled_from(["one-by-one", "fast", "slotted"]),
    robots=st.integers(1, 16),
    p=st.floats(0.0, 0.6),
    seed=st.integers(0, 2**16),
)
def test_every_command_is_received_or_lost_exactly_once(scheme, robots, p, seed):
    system = SimSystem(scheme, robots, loss=f"bern:{p}", seed=seed)
    snap = system.run_for(0.2)
    for row in snap["robots"]:
        assert row["sent"] == row["received"] + row["lost"] + row["pending"]
        assert row["pending"] in (0, 1)
        assert sum(row["lost_by_cause"].values()) == row["lost"]
    assert snap["sent"] == snap["received"] + snap["lost"] + sum(r["pending"] for r in snap["robots"])


def test_received_counts_match_what_the_robots_answered():
    system = SimSystem("one-by-one", 6, loss="bern:0.2", seed=3)
    snap = system.run_for(0.5)
    for row in snap["robots"]:
        link_stats = system.robots[row["robot"]].link.stats
        # every reply the base counted was sent by the robot; the robot answered every command it got
        assert row["received"] <= link_stats.replies
        assert link_stats.commands <= row["sent"]


# an exchange needs all its packets to get through: command and reply (or ACK); in the slotted
# scheme the burst's chunks (two for four robots) and the reply
@pytest.mark.parametrize("scheme, packets", [
    ("one-by-one", 2), ("fast", 2), ("slotted", pp.burst_chunks(pp.burst_len(4)) + 1),
])
def test_measured_loss_is_within_three_sigma_of_bernoulli_p(scheme, packets):
    p_link = 0.1
    system = SimSystem(scheme, 4, loss=f"bern:{p_link}", seed=11, offline_after=1000)
    snap = system.run_for(3.0)
    p_exchange = 1 - (1 - p_link) ** packets
    n = sum(settled(r) for r in snap["robots"])
    lost = sum(r["lost"] for r in snap["robots"])
    sigma = math.sqrt(p_exchange * (1 - p_exchange) / n)
    assert abs(lost / n - p_exchange) < 3 * sigma, (lost / n, p_exchange, sigma)


@pytest.mark.parametrize("scheme", ["one-by-one", "fast", "slotted"])
def test_a_robot_switched_off_costs_the_others_little_and_is_polled_again_within_100_ms(scheme):
    system = SimSystem(scheme, 11, seed=5)
    before = system.run_for(1.0)
    rate_before = {r["robot"]: r["received"] for r in before["robots"]}
    system.set_powered(4, False)
    mid = system.run_for(1.5)  # the last second of the 1-second window is all "off"
    off = next(r for r in mid["robots"] if r["robot"] == 4)
    assert off["window_loss_pct"] == 100.0
    assert off["received"] <= rate_before[4] + 1  # at most the reply already on air
    assert off["pending"] <= 1
    for row in mid["robots"]:
        if row["robot"] != 4:
            assert row["window_rate_hz"] >= 0.9 * rate_before[row["robot"]], row
    received_when_off = off["received"]
    system.set_powered(4, True)
    system.run_for(0.1)
    back = next(r for r in system.snapshot()["robots"] if r["robot"] == 4)
    assert back["received"] > received_when_off


def test_the_newest_command_wins():
    system = SimSystem("one-by-one", 2, seed=1)
    system.start()
    for i in range(5):
        system.set_command(Command(robot_id=1, vx_m_s=0.1 * i))
    system.sim.run_for(20_000)
    obeyed = system.robots[1].link.command
    assert obeyed.vx_m_s == pytest.approx(0.4)


def test_broadcast_reaches_every_robot_and_reports_no_loss_figure():
    system = SimSystem("broadcast", 14, seed=2)
    snap = system.run_for(0.5)
    assert snap["loss_pct"] is None
    assert all(r["received"] is None for r in snap["robots"])
    for robot in system.robots.values():
        # 14 robots take two frames; each robot finds its record in one of them
        assert robot.link.stats.broadcasts > robot.link.stats.not_in_broadcast > 0
        assert robot.link.command.robot_id == robot.robot_id


def test_unknown_scheme_is_a_clear_error():
    with pytest.raises(ValueError, match="unknown scheme"):
        SimSystem("telepathy", 3)


@pytest.mark.parametrize("profile", sorted(PROFILES))
def test_slotted_robots_configured_for_the_profile_answer_in_every_slot(profile):
    system = SimSystem("slotted", 12, profile=profile, seed=4)
    snap = system.run_for(0.1)
    assert snap["lost"] == 0 and snap["received"] > 12 * 10
