# portable: the radio address plan is shared by the wireless board and every robot
"""Radio addresses and the default channel: who listens where on the air.

On the nRF24L01+ pipes 2..5 share bytes 1..4 with pipe 1 and differ only in byte 0, so every
address here shares the 4-byte prefix and differs in its first byte. This module assigns
addresses only; it does not configure a radio.
"""

from protocol.compat import const
from protocol.portable import check_id

ADDRESS_WIDTH = const(5)
PREFIX = b"MRL2"
DEFAULT_CHANNEL = const(100)  # 2500 MHz: above the 2.4 GHz Wi-Fi channels a venue is full of

BASE_ADDRESS = b"\xc0" + PREFIX  # the wireless board's RX address (one-by-one replies)
BROADCAST_ADDRESS = b"\xb0" + PREFIX  # every robot's pipe 2: broadcast chunks, NO_ACK


def robot_address(robot_id):
    """Robot `robot_id`'s own address (its pipe 1): 0xA0 | id, then the prefix."""
    return bytes((0xA0 | check_id(robot_id),)) + PREFIX
