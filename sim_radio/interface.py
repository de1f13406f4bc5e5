"""Constants of the radio interface (docs/radio_interface.md) as the simulator implements it.

The STATUS bits an IRQ handler receives, the `send_done()` results and the nRF24L01+ limits the
simulated radio enforces. Portable code declares the same numbers itself with `const`; this module
is CPython-only and holds no behaviour.
"""

RX_DR = 0x40
TX_DS = 0x20
MAX_RT = 0x10

SEND_OK = 1
SEND_FAILED = 2

MAX_PAYLOAD_BYTES = 32
FIFO_DEPTH = 3
CHANNEL_MAX = 125
PIPE_COUNT = 6
RESET_CHANNEL = 2
