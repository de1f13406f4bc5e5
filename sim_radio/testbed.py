"""A minimal one-by-one base and echoing robots written only against the radio interface: the
harness sim_radio's tests and its speed benchmark drive the engine with.

The base sends a 12-byte command with NO_ACK, arms its timer for one slot
(`one_by_one_exchange_us + reply_guard_us`), and moves to the next robot when the timer fires;
each robot answers every command with a 12-byte reply. It is not the board's scheduler (that is
basestation.board.scheduler) and measures nothing itself.
"""

from __future__ import annotations

from math import ceil

from basestation.profiles import Profile, get_profile, one_by_one_exchange_us
from protocol.compat import ticks_add
from protocol.radio import RX_DR, TX_DS
from sim_radio.engine import Simulator

COMMAND_LEN = 12
REPLY_LEN = 12
BASE_ADDRESS = b"BASE0"


def robot_address(index: int) -> bytes:
    return b"RB%03d" % index


def slot_us(profile: Profile) -> int:
    """One one-by-one slot: the expected exchange plus the profile's guard."""
    return ceil(one_by_one_exchange_us(profile, COMMAND_LEN, REPLY_LEN)) + profile.reply_guard_us


class OneByOneBase:
    """Polls each robot in turn, one slot each; counts the replies it reads."""

    def __init__(self, radio, clock, timer, robot_count: int, slot_len_us: int) -> None:
        self.radio = radio
        self.clock = clock
        self.timer = timer
        self.addresses = [robot_address(i) for i in range(robot_count)]
        self.slot_len_us = slot_len_us
        self.command = bytearray(COMMAND_LEN)
        self.replies = [0] * robot_count
        self.reply_times_us: list[int] = []
        self.slot_starts_us: list[int] = []
        self.sent = 0
        self.current = 0
        radio.open_rx_pipe(1, BASE_ADDRESS)
        radio.irq(self.on_irq)

    def start(self) -> None:
        self.timer.call_at(self.clock.ticks_us(), self.next_slot)

    def next_slot(self) -> None:
        start = self.clock.ticks_us()
        self.slot_starts_us.append(start)
        deadline = ticks_add(start, self.slot_len_us)
        index = self.sent % len(self.addresses)
        self.current = index
        self.command[0] = index
        self.command[1] = self.sent & 0xFF
        self.radio.stop_listening()
        self.radio.open_tx_pipe(self.addresses[index])
        self.radio.send_start(self.command, no_ack=True)
        self.sent += 1
        self.timer.call_at(deadline, self.next_slot)

    def on_irq(self, flags: int) -> None:
        if flags & TX_DS:
            self.radio.start_listening()
        if flags & RX_DR:
            self.reply_times_us.append(self.clock.ticks_us())
            while self.radio.any():
                reply = self.radio.recv()
                self.replies[reply[0] % len(self.replies)] += 1


class EchoRobot:
    """Answers every command with a 12-byte reply carrying its index and the command's seq."""

    def __init__(self, radio, index: int) -> None:
        self.radio = radio
        self.index = index
        self.reply = bytearray(REPLY_LEN)
        self.reply[0] = index
        self.commands = 0
        radio.open_rx_pipe(1, robot_address(index))
        radio.open_tx_pipe(BASE_ADDRESS)
        radio.irq(self.on_irq)
        radio.start_listening()

    def on_irq(self, flags: int) -> None:
        if flags & RX_DR:
            command = None
            while self.radio.any():
                command = self.radio.recv()
            if command is None:
                return
            self.commands += 1
            self.reply[1] = command[1]
            self.radio.stop_listening()
            self.radio.send_start(self.reply, no_ack=True)
        if flags & TX_DS:
            self.radio.start_listening()


def build_one_by_one(
    robot_count: int, profile: str | Profile = "nrf24-2mbps", seed: int = 0, **sim_options
) -> tuple[Simulator, OneByOneBase, list[EchoRobot]]:
    profile = get_profile(profile)
    sim = Simulator(profile, seed=seed, **sim_options)
    base_node = sim.add_node("base")
    robots = [EchoRobot(sim.add_node(f"robot{i}").radio, i) for i in range(robot_count)]
    base = OneByOneBase(
        base_node.radio, base_node.clock, base_node.timer, robot_count, slot_us(profile)
    )
    sim.run_for(profile.power_up_us + 200)  # the chips' start-up, then the robots settle in RX
    base.start()
    return sim, base, robots
