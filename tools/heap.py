"""The image heap runs: each device image on register-level chips in a microcontroller's heap.

`python -m tools.heap [robot] [board] --seconds 600` (`make heap`) builds the robot and board
images (tools.images: mpy-cross, the same checks as `make images`), compiles the simulated
parts the runs need (sim_radio.chip, .bus, .air, sim.hal) and the runner (tools/heap_run.py)
into build/heap/, fills the runner's settings from a radio profile (the node's SPI and MCU
costs, the driver's settings, the scheduler's timing and the robots' matching radio settings,
each from its one owner), and runs `micropython -X heapsize=...` once per run. It prints the
runner's figures and fails when a run's heap grew (the second half's peak of `gc.mem_alloc()`
after `gc.collect()` above the first half's) or the run did not finish.

Issue 11 asks for 128 KiB (the 64-bit unix port's 128 KiB is about 64 KiB on a 32-bit MCU). The
images fit it (the runner reports the image's own code and objects apart from the rest), but the
simulated chips, the air and the peers share the process's one heap, so each run gets the
smallest multiple of 16 KiB it was measured to run in (HEAPSIZES). It does not flash a device.
"""

import argparse
import json
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from basestation.profiles import Profile, get_profile
from basestation.timing import SCHEMES, robot_radio_settings, scheduler_config
from sim.board import radios_ready_us
from tools.images import BUILD, IMAGES, MICROPYTHON, MPY_CROSS, ROOT, Entry, build, compile_image

ISSUE_HEAPSIZE = "128K"  # the target of issue 11: about 64 KiB on a 32-bit MCU
# Each run's heap: the smallest multiple of 16 KiB it runs in (measured; docs/sim_radio.md). The
# image alone stays under ISSUE_HEAPSIZE; the simulated chips and peers in the same heap do not.
HEAPSIZES = {"robot": "192K", "board": "304K"}
RUNS = tuple(HEAPSIZES)
BOARD_ROBOTS = 16
# What the runner reports the heap was built from: the image under test, the peers it talks to
# (the board's scheduler for the robot, the robots' radio handlers for the board), the simulation.
SHARES = ("image_code", "image_objects", "peer_code", "peer_objects", "sim_code", "sim_objects")
# The runner and the simulated parts it imports besides the images, as (source, target in build/heap).
HEAP_ENTRIES = (
    ("tools/heap_run.py", "heap_run.py"),
    ("sim_radio/chip.py", "sim_radio/chip.py"),
    ("sim_radio/bus.py", "sim_radio/bus.py"),
    ("sim_radio/air.py", "sim_radio/air.py"),
    ("sim/hal.py", "sim/hal.py"),
)


@dataclass(frozen=True)
class HeapRun:
    """One run's figures, as the runner printed them."""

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
            f"bytes (issue 11's heap: {ISSUE_HEAPSIZE}); built from: "
            + ", ".join(f"{part} {self.share[part]}" for part in SHARES if part in self.share)
        )


class HeapRunError(RuntimeError):
    """A run that did not finish (its output is in the message)."""


def node_settings(profile: str | Profile) -> dict:
    """sim_radio.air.AirNode's costs from a profile (the numbers sim_radio.engine's Node reads)."""
    p = get_profile(profile)
    return {
        "spi_clock_hz": p.spi_clock_hz,
        "spi_transaction_us": p.spi_transaction_overhead_us,
        "gpio_write_us": p.gpio_write_us,
        "mcu_rx_us": p.mcu_processing_us,
        "mcu_tx_us": p.mcu_tx_us,
        "irq_latency_us": p.irq_latency_us,
        "power_up_us": p.power_up_us,
    }


def radio_settings(profile: str | Profile) -> dict:
    """The driver's (drivers.nrf24l01.NRF24L01) settings from a profile, as the engine boots it."""
    p = get_profile(profile)
    return {
        "data_rate_bps": p.data_rate_bps,
        "address_width": p.address_width_bytes,
        "crc_bytes": p.crc_bytes,
        "ard_us": p.ard_us,
        "arc": p.arc,
    }


def settings(run: str, profile: str | Profile, scheme: str, seconds: int, sample_ms: int,
             warmup_ms: int, robots: int, path: list[str], heapsize: str | None = None,
             tolerance_bytes: int = 0) -> dict:
    """The runner's settings for `run` on `profile` (JSON-ready)."""
    p = get_profile(profile)
    config = scheduler_config(scheme, p)
    return {
        "run": run,
        "scheme": scheme,
        "seconds": seconds,
        "sample_ms": sample_ms,
        "warmup_ms": warmup_ms,
        "tolerance_bytes": tolerance_bytes,
        "robots": robots if run == "board" else 1,
        "robot_id": 3,
        "heapsize": heapsize or HEAPSIZES[run],
        "ready_us": radios_ready_us(p),
        "path": path,
        "node": node_settings(p),
        "radio": radio_settings(p),
        "scheduler": dict(vars(config)),
        "robot_config": robot_radio_settings(scheme, p),
    }


def build_heap_dir(out_root: Path, mpy_cross: Path) -> Path:
    """Compile the runner and the simulated parts into out_root/heap; the directory."""
    out_dir = out_root / "heap"
    compile_image([Entry(ROOT / source, target) for source, target in HEAP_ENTRIES], out_dir, mpy_cross)
    return out_dir


_TAGS = ("heap", "share", "counts")


def parse(output: str) -> dict[str, dict[str, str]]:
    """The runner's `heap`, `share` and `counts` lines, each as a dict of its key=value items."""
    found: dict[str, dict[str, str]] = {}
    for line in output.splitlines():
        tag, _, rest = line.partition(" ")
        if tag in _TAGS:
            found[tag] = dict(item.split("=", 1) for item in rest.split())
    if set(found) != set(_TAGS):
        raise HeapRunError(f"the runner printed no figures:\n{output.strip()}")
    return found


def run_once(run_settings: dict, micropython: Path, timeout_s: float) -> HeapRun:
    """One run under `micropython -X heapsize=<its heapsize>`, from the heap directory first on
    the settings' path (where its settings file goes); HeapRunError if it did not finish."""
    heap_dir = Path(run_settings["path"][0])
    settings_path = heap_dir / f"{run_settings['run']}.json"
    settings_path.write_text(json.dumps(run_settings), encoding="utf-8")
    command = [str(micropython.absolute()), "-X", f"heapsize={run_settings['heapsize']}", "-m", "heap_run",
               str(settings_path)]
    try:
        result = subprocess.run(command, capture_output=True, text=True, timeout=timeout_s,
                                env={"MICROPYPATH": str(heap_dir)})
    except subprocess.TimeoutExpired:
        raise HeapRunError(f"{run_settings['run']}: no result within {timeout_s:.0f} s") from None
    output = result.stdout + result.stderr
    if result.returncode not in (0, 1):  # 1: it ran and the heap grew
        raise HeapRunError(f"{run_settings['run']}: exit status {result.returncode}:\n{output.strip()}")
    found = parse(output)
    return HeapRun(found["heap"], found["share"], found["counts"], grew=result.returncode == 1)


def prepare(out_root: Path, mpy_cross: Path, micropython: Path) -> list[str]:
    """Build both images and the heap directory under out_root; the runner's sys.path."""
    for image in IMAGES.values():
        build(image, out_root, mpy_cross, micropython)
    heap_dir = build_heap_dir(out_root, mpy_cross)
    return [str(heap_dir), str(out_root / "robot"), str(out_root / "board")]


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
    parser.add_argument("--heapsize", help="micropython's -X heapsize for every run (default: "
                        + ", ".join(f"{run} {size}" for run, size in HEAPSIZES.items()) + ")")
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
