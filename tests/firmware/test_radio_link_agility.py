# portable: the robot's side of channel agility, on simulated peripherals (CPython and MicroPython)
"""Following a move notice, the search after a lost board, and the stale-command guard."""

from firmware.config import REPLY_ONE_BY_ONE, RobotConfig
from firmware.radio_link import LOST_US, SEARCH_DWELL_US, SEQ_FRESH_US
from protocol.addresses import channel_plan
from protocol.move import Move, encode_move_into
from tests.firmware.helpers import command_frame, make_robot, tick

PLAN = channel_plan()  # the default key's: 100, 21, 68, ...


def notice(epoch, channel, switch_in_us):
    return encode_move_into(bytearray(12), Move(epoch, channel, switch_in_us))


def one_by_one_robot():
    return make_robot(RobotConfig(reply_mode=REPLY_ONE_BY_ONE))


def test_a_move_notice_switches_the_channel_at_the_announced_instant():
    robot, hal, clock, radio = one_by_one_robot()
    radio.deliver(notice(1, PLAN[1], 5000))
    tick(robot, clock, 4)
    assert radio.channel == PLAN[0]
    tick(robot, clock, 1)
    assert radio.channel == PLAN[1] and robot.link.epoch == 1 and robot.link.stats.moves == 1


def test_a_beacon_names_the_epoch_and_moves_nothing():
    robot, hal, clock, radio = one_by_one_robot()
    radio.deliver(notice(3, PLAN[0], 0))
    tick(robot, clock, 10)
    assert radio.channel == PLAN[0] and robot.link.epoch == 3 and robot.link.stats.moves == 0


def test_a_robot_that_hears_nothing_searches_the_plan_alternating_with_its_own_channel():
    robot, hal, clock, radio = one_by_one_robot()
    tick(robot, clock, LOST_US // 1000)
    assert robot.link.searching and radio.channel == PLAN[1]
    seen = []
    for _ in range(4):
        tick(robot, clock, SEARCH_DWELL_US // 1000)
        seen.append(radio.channel)
    assert seen == [PLAN[0], PLAN[2], PLAN[0], PLAN[3]]


def test_the_search_ends_on_the_channel_where_the_board_is_heard():
    robot, hal, clock, radio = one_by_one_robot()
    tick(robot, clock, LOST_US // 1000)
    radio.deliver(notice(1, PLAN[1], 0))  # the board's beacon on the channel after ours
    tick(robot, clock, 3 * SEARCH_DWELL_US // 1000)
    assert not robot.link.searching and radio.channel == PLAN[1]
    assert robot.link.stats.searches == 1 and robot.link.stats.rejoins == 1


def test_a_command_older_than_the_last_applied_is_not_applied():
    robot, hal, clock, radio = one_by_one_robot()
    radio.deliver(command_frame(seq=10, vx_m_s=1.0))
    radio.deliver(command_frame(seq=9, vx_m_s=-1.0))
    assert robot.link.command.seq == 10 and robot.link.command.vx_m_s == 1.0
    assert robot.link.stats.stale == 1 and len(radio.sent) == 1  # the stale one is not answered


def test_seqs_wrap_forward():
    robot, hal, clock, radio = one_by_one_robot()
    radio.deliver(command_frame(seq=255))
    radio.deliver(command_frame(seq=0, vx_m_s=0.5))
    assert robot.link.command.seq == 0 and robot.link.stats.stale == 0


def test_after_a_switch_any_seq_is_taken():
    robot, hal, clock, radio = one_by_one_robot()
    radio.deliver(command_frame(seq=10))
    radio.deliver(notice(1, PLAN[1], 1000))
    tick(robot, clock, 1)
    radio.deliver(command_frame(seq=3, vx_m_s=0.25))  # a board's seqs after a move are its own
    assert robot.link.command.seq == 3 and robot.link.stats.stale == 0


def test_an_old_seq_is_taken_once_the_last_command_is_older_than_the_freshness_window():
    robot, hal, clock, radio = one_by_one_robot()
    radio.deliver(command_frame(seq=10))
    tick(robot, clock, SEQ_FRESH_US // 1000)
    radio.deliver(command_frame(seq=2, vx_m_s=0.25))  # a board that reset starts its seqs again
    assert robot.link.command.seq == 2 and robot.link.stats.stale == 0


def test_a_switch_drops_what_was_heard_on_the_old_channel():
    from firmware.robot import Robot
    from sim.hal import LoopbackRadio, ManualClock, ManualTimer, make_sim_hal

    class FlushingRadio(LoopbackRadio):
        def __init__(self):
            super().__init__()
            self.rx_flushes = 0

        def flush_rx(self):
            self.rx_flushes += 1
            del self.rx_fifo[:]

    clock = ManualClock()
    radio = FlushingRadio()
    robot = Robot(4, make_sim_hal(radio, clock, ManualTimer(clock)), RobotConfig(reply_mode=REPLY_ONE_BY_ONE))
    robot.start()
    radio.deliver(notice(1, PLAN[1], 1000))
    tick(robot, clock, 1)
    assert radio.channel == PLAN[1] and radio.rx_flushes == 1
