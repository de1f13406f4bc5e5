# portable: the image heap runs; this script runs under `micropython -X heapsize=...`
"""Run a device image on register-level chips inside a microcontroller-sized heap and watch it.

    micropython -X heapsize=192K -m heap_run SETTINGS.json

tools/heap.py (`make heap`) builds the images with mpy-cross, compiles this script and the
simulated parts beside them (sim_radio.chip, .bus, .air and sim.hal) into build/heap/ and writes
the settings from the radio profile; it is the way to run this. Two runs:

- `robot`: one robot's firmware (firmware.robot.Robot on sim.hal's peripherals) ticked at its
  control rate, its radio our driver on a chip; the board image's scheduler on a second chip
  sends it commands as the board does (its table's command changes every 100 ms).
- `board`: the board image's scheduler serving `robots` robots, each answering through the
  robot image's radio handler (firmware.radio_link.RadioLink, all sharing one RobotConfig) on
  its own chip, with a feedback filled from the last command.

After `warmup_ms` of simulated time, every `sample_ms` it collects and reads `gc.mem_alloc()`.
It prints a line `heap key=value ...` (bytes after collect once the radios are up, after the
warm-up, at the end, the peak and lowest sample, the peak of the first and of the second half,
simulated and wall time), a line `share ...` (what the heap was built from: the image's code
and objects, its peers', the simulation's) and a line `counts ...` (what the radios did). It
exits 1 when the second half's peak exceeds the first half's by more than `tolerance_bytes`
(the heap grew), 2 on an exception. It does not model loss, the plant or the PC link.
"""

import gc
import json
import sys
from time import ticks_diff, ticks_ms

COMMAND_CHANGE_US = 100_000  # the robot run's board gets a new command for its robot this often


class Counts:
    """The scheduler's listener: counts only (a log would grow)."""

    def __init__(self):
        self.sent = 0
        self.replies = 0
        self.lost = 0
        self.cycles = 0

    def on_sent(self, robot_id, seq, t):
        self.sent += 1

    def on_reply(self, robot_id, seq, latency_us, fb):
        self.replies += 1

    def on_lost(self, robot_id, seq, cause):
        self.lost += 1

    def on_cycle(self, t, polled):
        self.cycles += 1


class Steering:
    """Changes the board's command for one robot every call: forward, sideways, turning."""

    def __init__(self, table, robot_id, command_class):
        self.table = table
        self.command = command_class(robot_id=robot_id)
        self.step = 0

    def __call__(self):
        self.step += 1
        phase = self.step % 4
        cmd = self.command
        cmd.vx_m_s = 1.0 if phase == 0 else -1.0 if phase == 2 else 0.0
        cmd.vy_m_s = 0.5 if phase == 1 else 0.0
        cmd.omega_rad_s = 2.0 if phase == 3 else 0.0
        cmd.dribbler = 0.5 if phase == 1 else 0.0
        self.table.set(cmd)


class EchoRobot:
    """A robot's radio side without the rest of the firmware: its feedback echoes the last
    command's velocity (what sim.board.SimRobotRadio does on the CPython simulator)."""

    def __init__(self):
        self.link = None
        self.obeyed = 0

    def on_command(self, cmd):
        self.obeyed += 1

    def fill_feedback(self, fb):
        last = self.link.command
        fb.battery_v = 16.4
        fb.vx_m_s = last.vx_m_s
        fb.vy_m_s = last.vy_m_s


class Shares:
    """Where the heap went while a run was built: bytes after collect, by what was added."""

    def __init__(self):
        self.parts = {}
        self._last = _heap()

    def add(self, part):
        used = _heap()
        self.parts[part] = self.parts.get(part, 0) + used - self._last
        self._last = used


def _board(air, settings, robot_ids, listener, shares, part):
    from basestation.board.scheduler import CommandTable, SchedulerConfig, make_scheduler
    from sim_radio.air import AirNode

    shares.add(part + "_code")
    node = AirNode(air, "base", **settings["node"])
    shares.add("sim_objects")
    radio = node.driver(**settings["radio"])
    table = CommandTable(robot_ids)
    scheduler = make_scheduler(settings["scheme"], radio, node.clock, node.timer, table, listener,
                               SchedulerConfig(**settings["scheduler"]))
    shares.add(part + "_objects")
    return table, scheduler


def _robot_config(settings):
    from firmware.config import RobotConfig

    return RobotConfig(**settings["robot_config"])


def build_robot_run(settings, listener, shares):
    """One robot's whole firmware on its chip, and the board's scheduler talking to it."""
    from drivers.nrf24l01 import NRF24L01  # noqa: F401 (the image's, counted as its code)
    from firmware.robot import Robot
    from protocol.messages import Command

    shares.add("image_code")
    from sim.hal import make_sim_hal
    from sim_radio.air import Air, AirNode

    shares.add("sim_code")
    air = Air()
    robot_id = settings["robot_id"]
    node = AirNode(air, "robot", **settings["node"])
    hal = make_sim_hal(None, node.clock, node.timer)
    shares.add("sim_objects")
    hal.radio = node.driver(**settings["radio"])
    robot = Robot(robot_id, hal, _robot_config(settings))
    robot.start()
    shares.add("image_objects")
    table, scheduler = _board(air, settings, [robot_id], listener, shares, "peer")
    steering = Steering(table, robot_id, Command)
    steering()

    def report():
        link = robot.link
        return {"ticks": robot.ticks, "accepted": link.accepted, "bad_frames": link.stats.bad_frames,
                "failsafe_trips": robot.failsafe_trips, "failsafe": robot.failsafe}

    def start(t_us):
        scheduler.start()
        period = robot.config.control_period_us
        air.every(period, robot.control_tick, (t_us // period + 1) * period)
        air.every(COMMAND_CHANGE_US, steering, t_us + COMMAND_CHANGE_US)

    return air, start, report


def build_board_run(settings, listener, shares):
    """The board's scheduler and `robots` robots answering through the firmware's radio handler."""
    from drivers.nrf24l01 import NRF24L01  # noqa: F401 (the image's, counted as its code)
    from protocol.messages import Command  # noqa: F401

    shares.add("image_code")
    from firmware.radio_link import RadioLink

    shares.add("peer_code")
    from sim_radio.air import Air, AirNode

    shares.add("sim_code")
    air = Air()
    robot_ids = list(range(settings["robots"]))
    config = _robot_config(settings)
    robots = []
    for robot_id in robot_ids:
        node = AirNode(air, "robot" + str(robot_id), **settings["node"])
        shares.add("sim_objects")
        radio = node.driver(**settings["radio"])
        robot = EchoRobot()
        robot.link = RadioLink(robot_id, radio, node.clock, config, robot.on_command,
                               robot.fill_feedback, node.timer)
        robot.link.start()
        robots.append(robot)
        shares.add("peer_objects")
    _, scheduler = _board(air, settings, robot_ids, listener, shares, "image")

    def report():
        accepted = 0
        bad = 0
        for robot in robots:
            accepted += robot.link.accepted
            bad += robot.link.stats.bad_frames
        return {"accepted": accepted, "bad_frames": bad}

    def start(t_us):
        scheduler.start()

    return air, start, report


def _heap():
    gc.collect()
    return gc.mem_alloc()


def _line(tag, values):
    return tag + " " + " ".join(str(key) + "=" + str(values[key]) for key in values)


def run(settings):
    """Build the run, warm it up, sample it; True when the heap did not grow."""
    wall_start = ticks_ms()
    shares = Shares()
    listener = Counts()
    builder = build_robot_run if settings["run"] == "robot" else build_board_run
    try:
        air, start, report = builder(settings, listener, shares)
    except MemoryError:
        shares.parts["failed_at_bytes"] = shares._last
        print(_line("share", shares.parts))  # how far it got
        raise
    ready_us = settings["ready_us"]
    air.run_until(ready_us)
    start(ready_us)
    boot = _heap()
    sample_us = settings["sample_ms"] * 1000
    warm_us = ready_us + settings["warmup_ms"] * 1000
    end_us = warm_us + settings["seconds"] * 1_000_000
    half_us = warm_us + (end_us - warm_us) // 2
    air.run_until(warm_us)
    first = _heap()
    peaks = [first, 0]
    low = first
    used = first
    samples = 1
    t = warm_us
    while t < end_us:
        t = min(t + sample_us, end_us)
        air.run_until(t)
        used = _heap()
        samples += 1
        half = 0 if t <= half_us else 1
        if used > peaks[half]:
            peaks[half] = used
        if used < low:
            low = used
    wall_ms = ticks_diff(ticks_ms(), wall_start)
    heap = {
        "run": settings["run"], "scheme": settings["scheme"],
        "robots": settings["robots"], "heapsize": settings["heapsize"],
        "sim_s": (end_us - warm_us) // 1_000_000, "warmup_ms": settings["warmup_ms"],
        "wall_s": wall_ms / 1000, "boot_bytes": boot,
        "start_bytes": first, "end_bytes": used, "peak_bytes": max(peaks), "low_bytes": low,
        "first_half_peak": peaks[0], "second_half_peak": peaks[1], "samples": samples,
        "free_bytes": gc.mem_free(), "events": air.events_processed,
    }
    counts = {"sent": listener.sent, "replies": listener.replies, "lost": listener.lost,
              "cycles": listener.cycles}
    counts.update(report())
    for key in sorted(air.counts):
        counts[key] = air.counts[key]
    print(_line("heap", heap))
    print(_line("share", shares.parts))
    print(_line("counts", counts))
    return peaks[1] <= peaks[0] + settings["tolerance_bytes"]


def main():
    with open(sys.argv[1]) as handle:
        settings = json.load(handle)
    sys.path[:] = settings["path"]
    try:
        grew = not run(settings)
    except Exception as exc:  # printed here: under -m an uncaught one is only "uncaught NLR"
        sys.print_exception(exc)
        sys.exit(2)
    if grew:
        sys.exit(1)


main()
