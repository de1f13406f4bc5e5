"""Channel agility end to end on sim_radio: the board's move, the robots following or searching,
the accounting and the statistics across a move."""

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from protocol.addresses import channel_plan
from sim.board import SimSystem

PLAN = channel_plan()  # the default key's: 100, 21, 68, ...


def _jammed(scheme="fast", robots=4, channels=(PLAN[0],), **config):
    system = SimSystem(scheme, robots, **config)
    for channel in channels:
        system.sim.add_interferer(f"base:ch={channel}")
    return system


def test_a_jammed_channel_moves_the_team_to_the_next_channel_of_its_plan():
    system = _jammed()
    snap = system.run_for(0.3)
    assert system.scheduler.channel == PLAN[1]
    assert all(robot.link.channel == PLAN[1] for robot in system.robots.values())
    assert snap["channel"]["current"] == PLAN[1] and snap["channel"]["moves"] == 1


def test_the_loss_shows_on_the_jammed_channel_and_not_on_the_new_one():
    snap = _jammed().run_for(0.5)
    loss = {c["channel"]: c["loss_pct"] for c in snap["channel"]["per_channel"]}
    assert loss[PLAN[0]] > 40.0 and loss[PLAN[1]] < 1.0


def test_a_busy_next_channel_is_skipped():
    system = _jammed(channels=(PLAN[0], PLAN[1]))
    system.run_for(0.3)
    assert system.scheduler.channel == PLAN[2]


def test_a_clean_channel_keeps_the_team():
    system = SimSystem("slotted", 11)
    snap = system.run_for(1.0)
    assert system.scheduler.channel == PLAN[0] and snap["channel"]["moves"] == 0


def test_bernoulli_loss_of_ten_percent_moves_nobody():
    for scheme in ("one-by-one", "fast", "slotted"):
        system = SimSystem(scheme, 11, loss="bern:0.1", seed=2)
        assert system.run_for(2.0)["channel"]["moves"] == 0, scheme


def test_with_agility_off_the_team_stays_on_the_jammed_channel():
    system = _jammed(agility=False)
    system.run_for(0.3)
    assert system.scheduler.channel == PLAN[0]


def test_a_robot_that_was_off_during_the_move_searches_and_rejoins():
    system = _jammed()
    system.start()
    system.set_powered(2, False)
    system.run_for(0.3)
    assert system.scheduler.channel == PLAN[1]
    system.set_powered(2, True)  # it boots on the configured channel, the jammed one
    before = system.snapshot()["robots"][2]["received"]
    system.run_for(0.3)
    link = system.robots[2].link
    assert link.channel == PLAN[1] and link.stats.searches >= 1 and link.stats.rejoins >= 1
    assert system.snapshot()["robots"][2]["received"] > before


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scheme=st.sampled_from(["one-by-one", "fast", "slotted"]), robots=st.integers(1, 16),
       seed=st.integers(0, 2**16))
def test_every_command_is_received_or_lost_exactly_once_across_a_move(scheme, robots, seed):
    system = SimSystem(scheme, robots, loss="bern:0.05", seed=seed)
    system.sim.add_interferer(f"wifi:mhz={2400 + PLAN[0]},duty=0.5,on=0.05")
    snap = system.run_for(0.3)
    assert snap["sent"] == snap["received"] + snap["lost"] + sum(r["pending"] for r in snap["robots"])
    assert sum(c["received"] + c["lost"] for c in snap["channel"]["per_channel"]) == snap["received"] + snap["lost"]
