# portable: the radio address plan is shared by the wireless board and every robot
"""Radio addresses and the default channel: who listens where on the air, for one team.

Every address is derived from a team key (an integer 0..255, configured on the board as
SchedulerConfig.team_key and on each robot as RobotConfig.team_key), so two teams running this
stack on one channel never hear each other: the chip drops a packet whose address none of its
pipes has, before the firmware sees it. An address is one role byte (0xA0 | robot id, 0xB0 the
broadcast, 0xC0 the board) and the team's 4-byte prefix b"MRL" + the key; on the nRF24L01+ pipes
2..5 share bytes 1..4 with pipe 1 and differ only in byte 0, so a robot's own pipe and its
broadcast pipe must share the prefix, which they do because only the role byte differs. The
default key 0x32 (ASCII "2") gives the prefix b"MRL2" of the plan before keys existed. The key
also gives the team's channel plan (channel_plan), the channels it may use in the order it tries
them. This module assigns addresses and channels only; it does not configure a radio.
"""

from protocol.compat import const
from protocol.portable import check_id
from protocol.radio import CHANNEL_MAX

ADDRESS_WIDTH = const(5)
DEFAULT_CHANNEL = const(100)  # 2500 MHz: above the 2.4 GHz Wi-Fi channels a venue is full of

TEAM_KEY_MAX = const(255)  # keys are 0..TEAM_KEY_MAX: the prefix's last byte
DEFAULT_TEAM_KEY = const(0x32)
_PREFIX_STEM = b"MRL"
_ROBOT_ROLE = const(0xA0)  # | robot id (0..15)
_BROADCAST_ROLE = const(0xB0)
_BASE_ROLE = const(0xC0)
PLAN_LENGTH = const(8)  # channels in a team's plan (channel_plan)
PLAN_STRIDE = const(47)  # MHz between successive channels of a plan (coprime with the 126 channels)


def check_team_key(team_key):
    """`team_key` itself when it is an integer 0..TEAM_KEY_MAX; ValueError otherwise."""
    if type(team_key) is not int or team_key < 0 or team_key > TEAM_KEY_MAX:
        raise ValueError("team key must be an integer 0.." + str(TEAM_KEY_MAX) + ", got " + repr(team_key))
    return team_key


def parse_team_key(text):
    """A team key written in decimal or with a 0x / 0o / 0b prefix ("50", "0x32"); ValueError
    naming the text for anything else."""
    try:
        team_key = int(text.strip(), 0)
    except (ValueError, AttributeError):
        raise ValueError("team key must be an integer 0.." + str(TEAM_KEY_MAX) + ", got " + repr(text)) from None
    return check_team_key(team_key)


def team_prefix(team_key=DEFAULT_TEAM_KEY):
    """The 4 bytes (1..4) every address of the team shares."""
    return _PREFIX_STEM + bytes((check_team_key(team_key),))


def robot_address(robot_id, team_key=DEFAULT_TEAM_KEY):
    """Robot `robot_id`'s own address (its pipe 1): 0xA0 | id, then the team's prefix."""
    return bytes((_ROBOT_ROLE | check_id(robot_id),)) + team_prefix(team_key)


def broadcast_address(team_key=DEFAULT_TEAM_KEY):
    """Every robot's pipe 2 (broadcast chunks, NO_ACK): 0xB0, then the team's prefix."""
    return bytes((_BROADCAST_ROLE,)) + team_prefix(team_key)


def base_address(team_key=DEFAULT_TEAM_KEY):
    """The wireless board's RX address (one-by-one and slotted replies): 0xC0, then the prefix."""
    return bytes((_BASE_ROLE,)) + team_prefix(team_key)


def channel_plan(team_key=DEFAULT_TEAM_KEY):
    """The team's channel plan: PLAN_LENGTH distinct nRF24 channels spread over 0..CHANNEL_MAX,
    in the order the team tries them. Channel i is (2 * team_key + PLAN_STRIDE * i) mod 126: the
    default key's first is DEFAULT_CHANNEL, neighbouring keys start 2 MHz apart (what 2 Mbit/s
    needs), and successive channels of one plan lie 47 MHz apart, so a 22 MHz Wi-Fi channel that
    covers one of them does not cover the next; sorted, a plan's channels are at least 15 MHz
    apart. It avoids nothing in particular: which are clean at a venue is the scan's to say."""
    first = 2 * check_team_key(team_key)
    return [(first + PLAN_STRIDE * i) % (CHANNEL_MAX + 1) for i in range(PLAN_LENGTH)]


BASE_ADDRESS = base_address()  # the default team's; a station configured with a key uses base_address(key)
BROADCAST_ADDRESS = broadcast_address()
