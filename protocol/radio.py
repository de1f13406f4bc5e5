# portable: the radio-interface constants every station codes against (board, robot, simulator)
"""The numbers of the radio interface (docs/radio_interface.md): the STATUS bits an IRQ handler
receives, the `send_done()` results, and the nRF24L01+ limits (payload size, FIFO depth,
channels, pipes) from its datasheet (Nordic nRF24L01+ Product Specification v1.0).

One definition for the robot's firmware, the wireless board's scheduler and the simulated radio;
it holds no behaviour.
"""

from protocol.compat import const

RX_DR = const(0x40)  # STATUS bit 6: a payload arrived
TX_DS = const(0x20)  # STATUS bit 5: a packet was sent (and acknowledged, with auto-ACK)
MAX_RT = const(0x10)  # STATUS bit 4: retransmits exhausted
IRQ_MASK = const(0x70)  # the three interrupt bits together

SEND_OK = const(1)
SEND_FAILED = const(2)

MAX_PAYLOAD_BYTES = const(32)
FIFO_DEPTH = const(3)
CHANNEL_MAX = const(125)
PIPE_COUNT = const(6)
RESET_CHANNEL = const(2)  # RF_CH reset value

# Data rates the chip offers (RF_SETUP.RF_DR_LOW / RF_DR_HIGH).
DATA_RATES_BPS = (250_000, 1_000_000, 2_000_000)


def air_bits(address_width, payload_len, crc_bytes):
    """Bits of one Enhanced ShockBurst packet: preamble 1 B, address, 9-bit packet control
    field, payload, CRC (datasheet section 7.3)."""
    return 8 * (1 + address_width + payload_len + crc_bytes) + 9


def air_time_us(address_width, payload_len, crc_bytes, rate_bps):
    """Whole microseconds the packet occupies the air (rounded up, as the simulator counts)."""
    bits = air_bits(address_width, payload_len, crc_bytes)
    return (bits * 1_000_000 + rate_bps - 1) // rate_bps
