"""The robot on the real radio simulator (sim_radio), through the same interface a board uses."""

from firmware.config import REPLY_AUTO, REPLY_FAST, REPLY_ONE_BY_ONE, RobotConfig
from protocol.addresses import BASE_ADDRESS, DEFAULT_CHANNEL, robot_address
from protocol.messages import Command, Feedback
from protocol.portable import COMMAND_LEN, decode_feedback_into, encode_command_into
from protocol.radio import RX_DR, TX_DS
from sim.robot import SimRobot
from sim_radio.engine import Simulator

ROBOT = 3


class TinyBase:
    """Just enough of a wireless board: send one command, listen for what comes back."""

    def __init__(self, node, no_ack):
        self.radio = node.radio
        self.clock = node.clock
        self.no_ack = no_ack
        self.received = []  # (t_us, payload)
        self.sent_at = []
        radio = self.radio
        radio.set_channel(DEFAULT_CHANNEL)
        radio.open_tx_pipe(robot_address(ROBOT))
        radio.open_rx_pipe(1, BASE_ADDRESS)
        radio.irq(self._irq)

    def send(self, sim, seq, vx_m_s=0.0):
        frame = bytearray(COMMAND_LEN)
        encode_command_into(frame, Command(robot_id=ROBOT, seq=seq, vx_m_s=vx_m_s))
        self.radio.stop_listening()
        self.sent_at.append(sim.now_us)
        self.radio.send_start(frame, no_ack=self.no_ack)

    def _irq(self, flags):
        if flags & TX_DS:
            while self.radio.any():  # an ACK payload lands in the RX FIFO
                self.received.append((self.clock.ticks_us(), self.radio.recv()))
            if self.no_ack:
                self.radio.start_listening()
        if flags & RX_DR:
            while self.radio.any():
                self.received.append((self.clock.ticks_us(), self.radio.recv()))


def setup(config=None, no_ack=True):
    sim = Simulator(seed=3)
    base = TinyBase(sim.add_node("base"), no_ack)
    node = sim.add_node("robot3")
    robot = SimRobot(ROBOT, radio=node.radio, clock=node.clock, timer=node.timer, config=config)
    robot.start()
    robot.schedule_on(sim)
    sim.run_for(2000)
    robot.node = node
    return sim, base, robot


def test_one_by_one_reply_comes_back_within_a_millisecond():
    sim, base, robot = setup()
    latencies = []
    for seq in range(20):
        before = len(base.received)
        base.send(sim, seq, vx_m_s=1.0)
        sim.run_for(3000)
        assert len(base.received) == before + 1, seq
        t_us, payload = base.received[-1]
        fb = decode_feedback_into(Feedback(), payload)
        assert fb.robot_id == ROBOT and fb.seq == seq
        latencies.append(t_us - base.sent_at[-1])
    assert max(latencies) < 1000, latencies
    assert robot.robot.link.stats.bad_frames == 0


def test_fast_mode_feedback_rides_on_the_ack():
    sim, base, robot = setup(RobotConfig(reply_mode=REPLY_FAST), no_ack=False)
    for seq in range(1, 6):
        base.send(sim, seq)
        sim.run_for(3000)
    assert robot.node.chip.state == "rx"
    seqs = [decode_feedback_into(Feedback(), p).seq for _, p in base.received]
    # Each ACK carries the feedback loaded after the previous command.
    assert seqs == [0, 1, 2, 3, 4]


def test_the_robot_drives_on_commands_over_the_air_and_stops_when_they_end():
    sim, base, robot = setup()
    for seq in range(60):
        base.send(sim, seq & 0xFF, vx_m_s=1.0)
        sim.run_for(10000)
    assert abs(robot.body_velocity[0] - 1.0) < 0.05
    sim.run_for(700000)
    assert robot.robot.failsafe
    assert abs(robot.body_velocity[0]) < 0.01


def test_auto_mode_answers_a_fast_base_in_the_ack_after_the_first_command():
    sim, base, robot = setup(RobotConfig(reply_mode=REPLY_AUTO), no_ack=False)
    for seq in range(1, 6):
        base.send(sim, seq)
        sim.run_for(3000)
    link = robot.robot.link
    assert link.mode == REPLY_FAST
    assert link.stats.replies == 1  # only the first command got a separate reply
    seqs = [decode_feedback_into(Feedback(), p).seq for _, p in base.received]
    assert seqs[-3:] == [2, 3, 4]


def test_auto_mode_answers_a_no_ack_base_one_by_one():
    sim, base, robot = setup(RobotConfig(reply_mode=REPLY_AUTO), no_ack=True)
    for seq in range(1, 6):
        base.send(sim, seq)
        sim.run_for(3000)
    assert robot.robot.link.mode == REPLY_ONE_BY_ONE
    seqs = [decode_feedback_into(Feedback(), p).seq for _, p in base.received]
    assert seqs == [1, 2, 3, 4, 5]
