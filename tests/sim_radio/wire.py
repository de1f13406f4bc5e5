"""Test-side access to a simulated nRF24L01+ at register level: CSN-framed SPI transactions and
CE writes through a node's own bus and pins (node.spi, node.csn_pin, node.ce_pin), the way the
lowest layer of any driver does them, so the chip's every reaction is seen from outside."""

from __future__ import annotations

from math import ceil

from sim_radio import Node, Simulator

# Register and command numbers from the Nordic nRF24L01+ Product Specification v1.0, sections
# 8.3.1 and 9.1, written here independently of sim_radio.chip so the tests check the model.
CONFIG, EN_AA, EN_RXADDR, SETUP_AW, SETUP_RETR, RF_CH, RF_SETUP, STATUS = range(8)
OBSERVE_TX, RPD, RX_ADDR_P0, RX_ADDR_P1, RX_ADDR_P2 = 0x08, 0x09, 0x0A, 0x0B, 0x0C
TX_ADDR, RX_PW_P0, FIFO_STATUS, DYNPD, FEATURE = 0x10, 0x11, 0x17, 0x1C, 0x1D

R_REGISTER, W_REGISTER = 0x00, 0x20
R_RX_PL_WID, R_RX_PAYLOAD, W_TX_PAYLOAD, W_ACK_PAYLOAD = 0x60, 0x61, 0xA0, 0xA8
W_TX_PAYLOAD_NOACK, FLUSH_TX, FLUSH_RX, REUSE_TX_PL = 0xB0, 0xE1, 0xE2, 0xE3
ACTIVATE, NOP = 0x50, 0xFF

MASK_RX_DR, MASK_TX_DS, MASK_MAX_RT = 0x40, 0x20, 0x10
EN_CRC, CRCO, PWR_UP, PRIM_RX = 0x08, 0x04, 0x02, 0x01
EN_DPL, EN_ACK_PAY, EN_DYN_ACK = 0x04, 0x02, 0x01
TX_REUSE, FIFO_TX_FULL, TX_EMPTY, RX_FULL, RX_EMPTY = 0x40, 0x20, 0x10, 0x02, 0x01
RF_2MBPS, RF_1MBPS, RF_250KBPS = 0x0E, 0x06, 0x26  # RF_SETUP with RF_PWR at 0 dBm

PTX_ADDRESS = b"PTX01"
PRX_ADDRESS = b"PRX01"


class Wire:
    """One node's SPI bus and pins, driven by hand."""

    def __init__(self, sim: Simulator, node: Node) -> None:
        self.sim = sim
        self.node = node

    def transaction(self, *mosi: int) -> bytes:
        """CSN low, clock `mosi` out, CSN high; the bytes that came back on MISO."""
        out = bytes(mosi)
        back = bytearray(len(out))
        self.node.csn_pin.value(0)
        self.node.spi.write_readinto(out, back)
        self.node.csn_pin.value(1)
        return bytes(back)

    def read(self, reg: int, n: int = 1) -> bytes:
        return self.transaction(R_REGISTER | reg, *([NOP] * n))[1:]

    def reg(self, reg: int) -> int:
        return self.read(reg)[0]

    def write(self, reg: int, *values: int) -> int:
        """W_REGISTER; the STATUS byte shifted out with the command."""
        return self.transaction(W_REGISTER | reg, *values)[0]

    def command(self, command: int, data: bytes = b"") -> int:
        return self.transaction(command, *data)[0]

    def status(self) -> int:
        return self.command(NOP)

    def read_payload(self, n: int | None = None) -> bytes:
        """R_RX_PAYLOAD of `n` bytes (the head's width, R_RX_PL_WID, if None)."""
        if n is None:
            n = self.transaction(R_RX_PL_WID, NOP)[1]
        return self.transaction(R_RX_PAYLOAD, *([NOP] * n))[1:]

    def ce(self, level: int) -> None:
        self.node.ce_pin.value(level)

    def now(self) -> int:
        """Run the simulator up to where this node's MCU has got to; that instant."""
        t = max(self.sim.now_us, ceil(self.node.cursor_us))
        self.sim.run_until(t)
        return t

    def pulse_ce(self, width_us: int) -> None:
        """CE high for `width_us` as the chip sees it (each write lands 1 us after the MCU's
        instant: the pin write's cost rounded up to the chip's whole microseconds)."""
        self.now()
        self.ce(1)
        self.sim.run_for(width_us)
        self.ce(0)

    # ----- common set-ups -----

    def power_up(self, config: int = EN_CRC | CRCO) -> None:
        """PWR_UP with `config`, then wait out Tpd2stby."""
        self.write(CONFIG, config | PWR_UP)
        self.sim.run_until(self.now() + self.sim.profile.power_up_us)

    def dynamic(self) -> None:
        """Dynamic payloads on every pipe, ACK payloads and NO_ACK allowed (what drivers do)."""
        self.write(FEATURE, EN_DPL | EN_ACK_PAY | EN_DYN_ACK)
        self.write(DYNPD, 0x3F)

    def as_ptx(self, address: bytes = PRX_ADDRESS, config: int = EN_CRC | CRCO) -> None:
        self.dynamic()
        self.write(TX_ADDR, *address)
        self.write(RX_ADDR_P0, *address)
        self.power_up(config)

    def as_prx(self, address: bytes = PRX_ADDRESS, config: int = EN_CRC | CRCO) -> None:
        """Pipe 1 at `address`, listening (CE high) and settled."""
        self.dynamic()
        self.write(RX_ADDR_P1, *address)
        self.power_up(config | PRIM_RX)
        self.ce(1)
        self.sim.run_until(self.now() + self.sim.profile.settling_us)

    def send(self, payload: bytes, command: int = W_TX_PAYLOAD) -> None:
        """One payload, then a CE pulse long enough to start it."""
        self.command(command, payload)
        self.pulse_ce(15)


def bare_pair(sim: Simulator | None = None) -> tuple[Simulator, Wire, Wire]:
    """A PTX and a listening PRX (pipe 1) with dynamic payloads, both driven by hand."""
    sim = sim or Simulator()
    ptx = Wire(sim, sim.add_node("ptx", driver=False))
    prx = Wire(sim, sim.add_node("prx", driver=False))
    ptx.as_ptx()
    prx.as_prx()
    return sim, ptx, prx


def events_of(sim: Simulator, kinds: set[str]) -> list:
    seen: list = []
    sim.subscribe(lambda event: seen.append(event) if event.kind in kinds else None)
    return seen
