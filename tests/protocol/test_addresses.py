# portable: the address plan is checked under MicroPython too
"""The team-keyed address plan: every key's addresses obey the pipe rule, no two stations of any
two keys share an address, bad keys are refused."""

from protocol.addresses import (
    ADDRESS_WIDTH,
    BASE_ADDRESS,
    BROADCAST_ADDRESS,
    DEFAULT_CHANNEL,
    DEFAULT_TEAM_KEY,
    PLAN_LENGTH,
    TEAM_KEY_MAX,
    base_address,
    broadcast_address,
    channel_plan,
    check_team_key,
    parse_team_key,
    robot_address,
    team_prefix,
)
from protocol.portable import ROBOT_ID_MAX
from protocol.radio import CHANNEL_MAX


def _raises(exc_type, fn, *args):
    try:
        fn(*args)
    except exc_type:
        return
    raise AssertionError(fn.__name__ + repr(args) + " did not raise " + exc_type.__name__)


def _team(team_key):
    return [robot_address(i, team_key) for i in range(ROBOT_ID_MAX + 1)] + [
        broadcast_address(team_key), base_address(team_key)]


def test_every_key_keeps_a_robots_own_and_broadcast_pipe_on_one_prefix():
    for team_key in range(TEAM_KEY_MAX + 1):
        broadcast = broadcast_address(team_key)
        assert len(broadcast) == ADDRESS_WIDTH and broadcast[1:] == team_prefix(team_key)
        for robot_id in range(ROBOT_ID_MAX + 1):
            own = robot_address(robot_id, team_key)
            assert len(own) == ADDRESS_WIDTH and own[1:] == broadcast[1:] and own[0] != broadcast[0]


def test_no_two_stations_of_any_keys_share_an_address():
    seen = set()
    for team_key in range(TEAM_KEY_MAX + 1):
        for address in _team(team_key):
            assert address not in seen, (team_key, address)
            seen.add(address)
    assert len(seen) == (TEAM_KEY_MAX + 1) * (ROBOT_ID_MAX + 3)


def test_the_default_key_is_the_plan_before_keys():
    assert DEFAULT_TEAM_KEY == 0x32
    assert BASE_ADDRESS == b"\xc0MRL2" == base_address()
    assert BROADCAST_ADDRESS == b"\xb0MRL2" == broadcast_address()
    assert robot_address(3) == b"\xa3MRL2" == robot_address(3, DEFAULT_TEAM_KEY)


def test_bad_keys_are_refused():
    for bad in (-1, TEAM_KEY_MAX + 1, True, 1.0, "5", None):
        _raises(ValueError, check_team_key, bad)
        _raises(ValueError, base_address, bad)
        _raises(ValueError, broadcast_address, bad)
        _raises(ValueError, robot_address, 0, bad)


def test_a_key_is_parsed_in_decimal_or_with_a_base_prefix():
    assert parse_team_key("50") == 50
    assert parse_team_key("0x32") == 0x32
    assert parse_team_key(" 7 ") == 7
    assert parse_team_key(str(TEAM_KEY_MAX)) == TEAM_KEY_MAX
    for bad in ("", "x", "1.5", "-1", str(TEAM_KEY_MAX + 1), "0x100"):
        _raises(ValueError, parse_team_key, bad)


def test_every_keys_channel_plan_is_distinct_channels_spread_over_the_band():
    for team_key in range(TEAM_KEY_MAX + 1):
        plan = channel_plan(team_key)
        assert len(plan) == PLAN_LENGTH == len(set(plan))
        assert all(0 <= channel <= CHANNEL_MAX for channel in plan)
        ordered = sorted(plan)
        assert min(ordered[i + 1] - ordered[i] for i in range(len(ordered) - 1)) >= 15
        assert ordered[-1] - ordered[0] >= 100


def test_successive_plan_channels_are_more_than_a_wifi_channel_apart():
    for team_key in range(TEAM_KEY_MAX + 1):
        plan = channel_plan(team_key)
        for i in range(len(plan) - 1):
            assert abs(plan[i + 1] - plan[i]) > 22


def test_the_default_keys_plan_starts_on_the_default_channel():
    assert channel_plan()[0] == DEFAULT_CHANNEL
    assert channel_plan(DEFAULT_TEAM_KEY) == channel_plan()


def test_neighbouring_keys_start_two_channels_apart():
    assert channel_plan(11)[0] - channel_plan(10)[0] == 2


def test_a_bad_key_has_no_plan():
    for bad in (-1, TEAM_KEY_MAX + 1, None):
        _raises(ValueError, channel_plan, bad)
