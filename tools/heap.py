"""The image heap runs: each device image in a microcontroller's heap, co-simulated over a pipe.

`python -m tools.heap [robot] [board] --seconds 600` (`make heap`) builds the robot and board
images (tools.images: mpy-cross, the same checks as `make images`), compiles the device end
(tools/heap_run.py, tools/heap_wire.py, sim/hal.py) into build/heap/, and runs each image under
`micropython -X heapsize=128K` (issue 11's heap: the 64-bit unix port's 128 KiB is about 64 KiB
on a 32-bit MCU) with nothing but the image and its hardware's stand-ins in that process. The
simulation runs here, in CPython: a sim_radio Simulator holds the device's node (a real Node
without a driver: its chip, SPI bus and pins, with their costs) and the peers (the board's
scheduler for the robot, 16 robots' firmware radio handlers for the board). Each SPI transfer,
pin write and timer request the image makes comes down the pipe (tools.heap_wire) and is done on
that node; each IRQ, timer deadline and control tick goes up it as an event the image handles.
Every simulated second it asks for `gc.mem_alloc()` after `gc.collect()`; a run has grown when
the second half's peak exceeds the first half's. It does not flash a device.
"""

import argparse
import ast
import json
import math
import os
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from basestation.board.scheduler import CommandTable, make_scheduler
from basestation.profiles import Profile, get_profile
from basestation.timing import SCHEMES, robot_radio_settings, scheduler_config
from firmware.config import RobotConfig
from firmware.radio_link import RadioLink
from protocol.compat import wrap_ticks
from protocol.messages import Command
from sim.board import SimRobotRadio, radios_ready_us, robot_radio_config
from sim_radio import Simulator
from sim_radio.engine import Node, driver_settings
from tools.heap_wire import (
    EV_BUILD,
    EV_GC,
    EV_IRQ,
    EV_REPORT,
    EV_START,
    EV_STOP,
    EV_TICK,
    EV_TIMER,
    HEADER_BYTES,
    PIN_CE,
    PIN_CSN,
    REPLY,
    RQ_CALL_AT,
    RQ_CANCEL,
    RQ_DONE,
    RQ_ERROR,
    RQ_IRQ_HANDLER,
    RQ_IRQ_READ,
    RQ_PIN,
    RQ_TIME,
    RQ_XFER,
    TIME_BYTES,
    Counts,
)
from tools.images import BUILD, IMAGES, MICROPYTHON, MPY_CROSS, ROOT, Entry, build, compile_image

ISSUE_HEAPSIZE = "128K"  # the target of issue 11: about 64 KiB on a 32-bit MCU
RUNS = ("robot", "board")
BOARD_ROBOTS = 16
# What the device end reads of a run's settings (tools/heap_run.py's build).
DEVICE_SETTINGS = {
    "robot": ("run", "robot_id", "radio", "robot_config"),
    "board": ("run", "scheme", "robots", "radio", "scheduler"),
}
COMMAND_CHANGE_US = 100_000  # the robot run's board gets a new command for its robot this often
# What the device's heap was built from: the interpreter and the device end's own code (runner),
# the image's modules and objects, and its stand-ins' (sim.hal's code; the pipe, the proxies of
# its SPI bus, pins, clock and timer and sim.hal's peripherals).
SHARES = ("runner_code", "image_code", "image_objects", "proxy_code", "proxy_objects")
# The device end besides the images, as (source, target in build/heap), compiled at mpy-cross's
# -O3: no line numbers (its tracebacks name functions only), so its bytecode takes less heap.
DEVICE_END_OPT = 3
HEAP_ENTRIES = (
    ("tools/heap_run.py", "heap_run.py"),
    ("tools/heap_wire.py", "tools/heap_wire.py"),
    ("sim/hal.py", "sim/hal.py"),
)
# What the device end leaves out of a module: sim.hal's stand-ins for the radio, clock and timer,
# which the co-simulation provides (their code would take ~4 KB of the robot's heap).
LEFT_OUT = {"sim/hal.py": ("ManualClock", "ManualTimer", "LoopbackRadio")}


@dataclass(frozen=True)
class HeapRun:
    """One run's figures."""

    heap: dict[str, str]
    share: dict[str, str]
    counts: dict[str, str]
    grew: bool

    @property
    def image_bytes(self) -> int:
        """The heap the image under test holds itself: its modules and its objects."""
        return int(self.share["image_code"]) + int(self.share["image_objects"])

    def line(self) -> str:
        h = self.heap
        return (
            f"{h['run']} ({h['scheme']}, {h['robots']} robot(s), heapsize={h['heapsize']}): "
            f"{h['sim_s']} s simulated after {h['warmup_ms']} ms of warm-up in {h['wall_s']} s wall; "
            f"bytes after gc.collect(): boot {h['boot_bytes']}, start {h['start_bytes']}, "
            f"end {h['end_bytes']}, peak {h['peak_bytes']} (first half {h['first_half_peak']}, "
            f"second half {h['second_half_peak']}, {h['samples']} samples); "
            f"{'GREW' if self.grew else 'no growth'}\n  the image itself holds {self.image_bytes} "
            f"bytes; built from: "
            + ", ".join(f"{part} {self.share[part]}" for part in SHARES if part in self.share)
            + f"\n  pipe: {h['events']} events, {h['requests']} requests, {h['round_trips']} round trips"
        )


class HeapRunError(RuntimeError):
    """A run that did not finish (what the device printed is in the message)."""


def heapsize_bytes(size: str) -> int:
    """micropython's -X heapsize value (`128K`, `1M`, or bytes) in bytes."""
    scale = {"K": 1024, "M": 1024 * 1024}.get(size[-1:].upper(), 1)
    return int(size[:-1] if scale > 1 else size) * scale


def settings(run: str, profile: str | Profile, scheme: str, seconds: int, sample_ms: int,
             warmup_ms: int, robots: int, out_root: Path, heapsize: str | None = None,
             tolerance_bytes: int = 0) -> dict:
    """The run's settings on `profile` (JSON-ready; the device end reads them too); `out_root`
    holds the built images and the device end (`prepare`)."""
    p = get_profile(profile)
    config = scheduler_config(scheme, p)
    return {
        "run": run,
        "profile": p.name,
        "scheme": scheme,
        "seconds": seconds,
        "sample_ms": sample_ms,
        "warmup_ms": warmup_ms,
        "tolerance_bytes": tolerance_bytes,
        "robots": robots if run == "board" else 1,
        "robot_id": 3,
        "heapsize": heapsize or ISSUE_HEAPSIZE,
        "path": [str(out_root / "heap"), str(out_root / run)],  # the device's modules: its end, its image
        "radio": driver_settings(p),
        "scheduler": dict(vars(config)),
        "robot_config": robot_radio_settings(scheme, p),
    }


def without(source: str, names: tuple[str, ...]) -> str:
    """`source` without its top-level classes and functions called `names` (ValueError if one
    is missing: the list would be stale)."""
    tree = ast.parse(source)
    kept = [node for node in tree.body
            if not (isinstance(node, ast.ClassDef | ast.FunctionDef) and node.name in names)]
    missing = set(names) - {node.name for node in tree.body if hasattr(node, "name")}
    if missing:
        raise ValueError(f"nothing called {', '.join(sorted(missing))} to leave out")
    tree.body = kept
    return ast.unparse(tree) + "\n"


def build_heap_dir(out_root: Path, mpy_cross: Path) -> Path:
    """Compile the device end into out_root/heap (LEFT_OUT left out, from out_root/heap_src);
    the directory."""
    out_dir = out_root / "heap"
    entries = []
    for source, target in HEAP_ENTRIES:
        path = ROOT / source
        if source in LEFT_OUT:
            path = out_root / "heap_src" / target
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(without((ROOT / source).read_text(encoding="utf-8"), LEFT_OUT[source]),
                            encoding="utf-8")
        entries.append(Entry(path, target, DEVICE_END_OPT))
    compile_image(entries, out_dir, mpy_cross)
    return out_dir


def prepare(out_root: Path, mpy_cross: Path, micropython: Path) -> Path:
    """Build both images and the device end under out_root (returned)."""
    for image in IMAGES.values():
        build(image, out_root, mpy_cross, micropython)
    build_heap_dir(out_root, mpy_cross)
    return out_root


def _words(text: str) -> dict[str, str]:
    return dict(item.split("=", 1) for item in text.split())


class Device:
    """The MicroPython process running an image, and the node its hardware requests act on.

    `event(kind)` sends an event with the node's time and does what the image asks (on
    `node.spi`, `node.ce_pin`, `node.csn_pin`, `node.irq_pin`, `node.timer`, so the costs and the
    chip's behaviour are the in-process ones) until it answers `RQ_DONE`; its payload is returned.
    The image's IRQ handler and timer callback become events when the node's fire."""

    def __init__(self, command: list[str], path: list[str], sim: Simulator, node: Node,
                 timeout_s: float) -> None:
        self.sim = sim
        self.node = node
        self.events = 0
        self.requests = 0
        self.round_trips = 0
        self._stderr = tempfile.TemporaryFile()
        # MICROPYPATH is the device's whole module path, relative to the working directory (also
        # on it: no source file of the tree may be found there), so each module's __file__, kept
        # in the heap, is as short wherever the build is
        cwd = Path(os.path.commonpath(path))
        relative = [os.path.relpath(entry, cwd) for entry in path]
        self._proc = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                      stderr=self._stderr, env={"MICROPYPATH": ":".join(relative)},
                                      cwd=cwd, bufsize=0)
        self._write = self._proc.stdin.write
        self._reader = open(self._proc.stdout.fileno(), "rb", closefd=False)  # buffered: read(n) is whole
        self._pins = {PIN_CE: node.ce_pin.value, PIN_CSN: node.csn_pin.value}
        self.timed_out = False
        self._watchdog = threading.Timer(timeout_s, self._expire)
        self._watchdog.daemon = True
        self._watchdog.start()

    def _expire(self) -> None:
        self.timed_out = True
        self._proc.kill()

    def _time(self) -> bytes:
        """The node's time, unwrapped: the simulator's plus what the node's MCU has spent."""
        now = self.sim.now_us
        cursor = self.node.cursor_us
        return (math.ceil(cursor) if cursor > now else now).to_bytes(TIME_BYTES, "little")

    def _send(self, kind: int, payload: bytes) -> None:
        self._write((len(payload) + 1).to_bytes(2, "little") + bytes((kind,)) + payload)

    def _read(self) -> tuple[int, bytes]:
        header = self._reader.read(HEADER_BYTES)
        if len(header) < HEADER_BYTES:
            raise self.failure("closed the pipe")
        n = int.from_bytes(header[:2], "little") - 1
        payload = self._reader.read(n) if n else b""
        if len(payload) < n:
            raise self.failure("closed the pipe mid-frame")
        return header[2], payload

    def failure(self, what: str) -> HeapRunError:
        """The device's end as an error: its stderr (the traceback) and exit status."""
        if self.timed_out:
            return HeapRunError(f"no result within {self._watchdog.interval:.0f} s")
        try:
            status = self._proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            status = self._proc.wait()
        self._stderr.seek(0)
        printed = self._stderr.read().decode(errors="replace").strip()
        return HeapRunError(f"the device {what} (exit status {status}):\n{printed}")

    def event(self, kind: int) -> bytes:
        self.events += 1
        self._send(kind, self._time())
        while True:
            request, payload = self._read()
            self.requests += 1
            done = self._do(request, payload)
            if done is not None:
                return done

    def _do(self, request: int, payload: bytes) -> bytes | None:
        """Do one request on the node; the event's result once the device says DONE."""
        node = self.node
        if request == RQ_XFER:
            miso = bytearray(len(payload))
            node.spi.write_readinto(payload, miso)
            self._reply(miso)
        elif request == RQ_PIN:
            if len(payload) != 2 or payload[0] not in self._pins:
                raise self.failure(f"sent a malformed pin write {payload.hex()}")
            self._pins[payload[0]](payload[1])
        elif request == RQ_TIME:
            self._reply(b"")
        elif request == RQ_IRQ_READ:
            self._reply(bytes((node.irq_pin.value(),)))
        elif request == RQ_CALL_AT:
            node.timer.call_at(wrap_ticks(int.from_bytes(payload, "little")), self._timer_fired)
        elif request == RQ_CANCEL:
            node.timer.cancel()
        elif request == RQ_IRQ_HANDLER:
            node.irq_pin.irq(self._irq_fell if payload[:1] != b"\x00" else None)
        elif request == RQ_DONE:
            return payload
        elif request == RQ_ERROR:
            raise self.failure("raised")
        else:
            raise self.failure(f"sent an unknown request {request:#x}")
        return None

    def _reply(self, data: bytes) -> None:
        self.round_trips += 1
        self._send(REPLY, self._time() + data)

    def _irq_fell(self, pin: object) -> None:
        self.event(EV_IRQ)

    def _timer_fired(self) -> None:
        self.event(EV_TIMER)

    def heap_bytes(self) -> int:
        """gc.mem_alloc() after gc.collect() in the device."""
        return int.from_bytes(self.event(EV_GC), "little")

    def close(self) -> None:
        self._watchdog.cancel()
        if self._proc.poll() is None:
            try:
                self._send(EV_STOP, self._time())
                self._proc.wait(timeout=10)
            except (OSError, subprocess.TimeoutExpired):
                self._proc.kill()
                self._proc.wait()
        self._reader.close()
        self._proc.stdin.close()
        self._proc.stdout.close()
        self._stderr.close()


class Steering:
    """Changes the board's command for one robot every call: forward, sideways, turning."""

    def __init__(self, table: CommandTable, robot_id: int) -> None:
        self.table = table
        self.command = Command(robot_id=robot_id)
        self.step = 0

    def __call__(self) -> None:
        self.step += 1
        phase = self.step % 4
        cmd = self.command
        cmd.vx_m_s = 1.0 if phase == 0 else -1.0 if phase == 2 else 0.0
        cmd.vy_m_s = 0.5 if phase == 1 else 0.0
        cmd.omega_rad_s = 2.0 if phase == 3 else 0.0
        cmd.dribbler = 0.5 if phase == 1 else 0.0
        self.table.set(cmd)


def _robot_peers(run: dict, sim: Simulator, device: Device) -> tuple[Callable[[int], None], Callable[[], dict]]:
    """The board that commands the robot image: the real scheduler on a driver-booted node."""
    robot_id = run["robot_id"]
    scheme = run["scheme"]
    board = sim.add_node("base")
    table = CommandTable([robot_id])
    counts = Counts()
    scheduler = make_scheduler(scheme, board.radio, board.clock, board.timer, table, counts,
                               scheduler_config(scheme, sim.profile))
    steering = Steering(table, robot_id)
    steering()
    period_us = RobotConfig(**run["robot_config"]).control_period_us

    def start(t_us: int) -> None:
        scheduler.start()
        sim.every(period_us, lambda: device.event(EV_TICK), (t_us // period_us + 1) * period_us)
        sim.every(COMMAND_CHANGE_US, steering, t_us + COMMAND_CHANGE_US)

    return start, counts.as_dict


def _board_peers(run: dict, sim: Simulator, device: Device) -> tuple[Callable[[int], None], Callable[[], dict]]:
    """The robots the board image serves: each the firmware's radio handler on its own node."""
    robots = []
    for robot_id in range(run["robots"]):
        node = sim.add_node(f"robot{robot_id}")
        robot = SimRobotRadio(robot_id, node)
        robot.link = RadioLink(robot_id, node.radio, node.clock, robot_radio_config(run["scheme"], sim.profile),
                               robot.on_command, robot.fill_feedback, node.timer)
        robot.link.start()
        robots.append(robot)

    def report() -> dict:
        return {"accepted": sum(r.link.accepted for r in robots),
                "bad_frames": sum(r.link.stats.bad_frames for r in robots)}

    return lambda t_us: device.event(EV_START), report


def run_once(run: dict, micropython: Path, timeout_s: float) -> HeapRun:
    """One run: the image under `micropython -X heapsize=<its heapsize>` from the module path
    in its settings (the first entry, build/heap, gets the settings file), the simulation here;
    HeapRunError if it did not finish."""
    wall_start = time.monotonic()
    heap_dir = Path(run["path"][0])
    settings_path = heap_dir / f"{run['run']}.json"
    device_settings = {key: run[key] for key in DEVICE_SETTINGS[run["run"]]}  # it reads them in its heap
    settings_path.write_text(json.dumps(device_settings), encoding="utf-8")
    command = [str(micropython.absolute()), "-X", f"heapsize={run['heapsize']}", "-m", "heap_run",
               run["run"], str(settings_path)]
    sim = Simulator(run["profile"])
    node = sim.add_node("robot" if run["run"] == "robot" else "base", driver=False)
    device = Device(command, run["path"], sim, node, timeout_s)
    try:
        share = _words(device.event(EV_BUILD).decode())
        start, peer_counts = (_robot_peers if run["run"] == "robot" else _board_peers)(run, sim, device)
        ready_us = radios_ready_us(sim.profile)
        sim.run_until(ready_us)
        start(ready_us)
        boot = device.heap_bytes()
        sample_us = run["sample_ms"] * 1000
        warm_us = ready_us + run["warmup_ms"] * 1000
        end_us = warm_us + run["seconds"] * 1_000_000
        half_us = warm_us + (end_us - warm_us) // 2
        sim.run_until(warm_us)
        first = used = low = device.heap_bytes()
        peaks = [first, 0]
        samples = 1
        t = warm_us
        while t < end_us:
            t = min(t + sample_us, end_us)
            sim.run_until(t)
            used = device.heap_bytes()
            samples += 1
            half = 0 if t <= half_us else 1
            peaks[half] = max(peaks[half], used)
            low = min(low, used)
        counts = {**peer_counts(), **_words(device.event(EV_REPORT).decode())}
    finally:
        device.close()
    counts.update(sorted(sim.counts.items()))
    heap = {
        "run": run["run"], "scheme": run["scheme"], "robots": run["robots"], "heapsize": run["heapsize"],
        "sim_s": (end_us - warm_us) // 1_000_000, "warmup_ms": run["warmup_ms"],
        "wall_s": round(time.monotonic() - wall_start, 1), "boot_bytes": boot,
        "start_bytes": first, "end_bytes": used, "peak_bytes": max(peaks), "low_bytes": low,
        "first_half_peak": peaks[0], "second_half_peak": peaks[1], "samples": samples,
        "events": device.events, "requests": device.requests, "round_trips": device.round_trips,
    }
    grew = peaks[1] > peaks[0] + run["tolerance_bytes"]
    return HeapRun({k: str(v) for k, v in heap.items()}, share, {k: str(v) for k, v in counts.items()}, grew)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tools.heap", description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="*", metavar="RUN", help=f"any of {', '.join(RUNS)} (default: both)")
    parser.add_argument("--seconds", type=int, default=600, help="simulated seconds (default: 600)")
    parser.add_argument("--sample-ms", type=int, default=1000, help="simulated ms between samples")
    parser.add_argument("--warmup-ms", type=int, default=2000,
                        help="simulated ms run before the first sample (one-time allocations)")
    parser.add_argument("--scheme", default="fast", choices=SCHEMES)
    parser.add_argument("--profile", default="nrf24-2mbps")
    parser.add_argument("--robots", type=int, default=BOARD_ROBOTS, help="robots the board serves")
    parser.add_argument("--tolerance", type=int, default=0,
                        help="bytes the second half's peak may exceed the first half's (default: 0)")
    parser.add_argument("--heapsize", default=ISSUE_HEAPSIZE,
                        help=f"micropython's -X heapsize for every run (default: {ISSUE_HEAPSIZE})")
    parser.add_argument("--timeout", type=float, default=7200.0, help="wall seconds per run")
    parser.add_argument("--out", type=Path, default=BUILD)
    parser.add_argument("--mpy-cross", type=Path, default=MPY_CROSS)
    parser.add_argument("--micropython", type=Path, default=MICROPYTHON)
    parser.add_argument("-v", "--verbose", action="store_true", help="also print what the radios did")
    args = parser.parse_args(argv)
    unknown = [name for name in args.runs if name not in RUNS]
    if unknown:
        parser.error(f"unknown run {', '.join(unknown)} (have: {', '.join(RUNS)})")
    if args.seconds < 1 or args.sample_ms < 1 or args.warmup_ms < 0:
        parser.error("--seconds and --sample-ms must be at least 1, --warmup-ms at least 0")
    try:
        get_profile(args.profile)
        path = prepare(args.out, args.mpy_cross, args.micropython)
    except FileNotFoundError as exc:
        print(f"heap: no {exc.filename} (`make install` provides it)", file=sys.stderr)
        return 1
    except (ValueError, RuntimeError) as exc:
        print(f"heap: {exc}", file=sys.stderr)
        return 1
    failed = 0
    for name in args.runs or RUNS:
        run_settings = settings(name, args.profile, args.scheme, args.seconds, args.sample_ms,
                                args.warmup_ms, args.robots, path, args.heapsize, args.tolerance)
        try:
            result = run_once(run_settings, args.micropython, args.timeout)
        except HeapRunError as exc:
            failed += 1
            print(f"heap: {exc}", file=sys.stderr)
            continue
        print(result.line())
        if args.verbose:
            print("  " + " ".join(f"{k}={v}" for k, v in result.counts.items()))
        failed += result.grew
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
