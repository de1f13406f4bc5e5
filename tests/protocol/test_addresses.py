# portable: the address plan is checked under MicroPython too
"""The team-keyed address plan: every key's addresses obey the pipe rule, no two stations of any
two keys share an address, bad keys are refused."""

from protocol.addresses import (
    ADDRESS_WIDTH,
    BASE_ADDRESS,
    BROADCAST_ADDRESS,
    DEFAULT_TEAM_KEY,
    TEAM_KEY_MAX,
    base_address,
    broadcast_address,
    check_team_key,
    parse_team_key,
    robot_address,
    team_prefix,
)
from protocol.portable import ROBOT_ID_MAX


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
