"""`basestation`: the tool a team runs at a competition to see every robot's loss and update rate.

    basestation run    [--robots N] [--scheme S] [--port URL] [--profile P] [--loss SPEC]
                       [--duration S] [--json FILE]           live per-robot table, then a summary
    basestation bench  [--robots 8,11,14,16] [--schemes ...] [--profile P] [--loss SPEC]
                       [--seconds S] [--json FILE] [--plot FILE.png]   update rate vs the paper
    basestation emulate [--path PATH] [--robots N] [--scheme S] ...    a simulated board on a pty

Without --port, `run` uses the in-process simulator (the same scheduler and firmware radio code
on sim_radio). Bad arguments print one line and exit 2; a port that cannot be opened prints one
line naming it and exits 1.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any, NoReturn

from basestation.profiles import PROFILES, get_profile
from basestation.stats import LinkStats, render_markdown, render_rich
from protocol.messages import Command
from protocol.portable import ROBOT_COUNT_MAX
from sim.board import SCHEMES, SimSystem
from sim_radio.loss import parse_loss_spec

# The paper's Table 1 (MRL 2020, section 3.2): update frame rate, frames per second.
PAPER_TABLE_1 = {
    "broadcast": {8: 58, 11: 45, 14: 35, 16: 29},
    "one-by-one": {8: 115, 11: 84, 14: 70, 16: 57},
}
REFRESH_S = 0.25
COMMAND_RATE_HZ = 60


class UsageError(Exception):
    pass


class OneLineParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr and exit status 2."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(message)


def robot_count(text: str) -> int:
    value = int(text)
    if not 1 <= value <= ROBOT_COUNT_MAX:
        raise argparse.ArgumentTypeError(f"robots must be 1..{ROBOT_COUNT_MAX}, got {value}")
    return value


def robot_counts(text: str) -> list[int]:
    try:
        return [robot_count(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"robots must be a comma-separated list of 1..{ROBOT_COUNT_MAX}, got {text!r}") from None


def scheme_list(text: str) -> list[str]:
    names = [part.strip() for part in text.split(",") if part.strip()]
    for name in names:
        if name not in SCHEMES:
            raise argparse.ArgumentTypeError(f"unknown scheme {name!r} (have {', '.join(SCHEMES)})")
    return names


def loss_spec(text: str) -> str:
    try:
        parse_loss_spec(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def profile_name(text: str) -> str:
    try:
        get_profile(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def positive_float(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


def build_parser() -> OneLineParser:
    parser = OneLineParser(prog="basestation", description="SSL wireless board: schedulers, loss, update rate")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=OneLineParser)

    run = sub.add_parser("run", help="live per-robot loss table")
    run.add_argument("--robots", type=robot_count, default=11)
    run.add_argument("--scheme", choices=SCHEMES, default="one-by-one")
    run.add_argument("--port", help="serial URL of the board (default: the in-process simulator)")
    run.add_argument("--profile", type=profile_name, default="nrf24-2mbps", help=f"one of {', '.join(PROFILES)}")
    run.add_argument("--loss", type=loss_spec, default="none", help="none, bern:P, ge:P or ge:pgb,pbg,lg,lb")
    run.add_argument("--duration", type=positive_float, default=10.0, help="seconds")
    run.add_argument("--seed", type=int, default=0)
    run.add_argument("--json", type=Path, help="write the final statistics here")
    run.add_argument("--plain", action="store_true", help="print Markdown snapshots, no live view")

    bench = sub.add_parser("bench", help="update rate per scheme and robot count, beside the paper")
    bench.add_argument("--robots", type=robot_counts, default=[8, 11, 14, 16])
    bench.add_argument("--schemes", type=scheme_list, default=list(SCHEMES))
    bench.add_argument("--profile", type=profile_name, default="mrl-2020")
    bench.add_argument("--loss", type=loss_spec, default="none")
    bench.add_argument("--seconds", type=positive_float, default=2.0, help="simulated seconds per row")
    bench.add_argument("--seed", type=int, default=0)
    bench.add_argument("--json", type=Path)
    bench.add_argument("--plot", type=Path)

    emulate = sub.add_parser("emulate", help="a simulated board behind a pseudo-terminal")
    emulate.add_argument("--path", type=Path, default=Path("/tmp/basestation-board"))
    emulate.add_argument("--robots", type=robot_count, default=11)
    emulate.add_argument("--scheme", choices=SCHEMES, default="one-by-one")
    emulate.add_argument("--profile", type=profile_name, default="nrf24-2mbps")
    emulate.add_argument("--loss", type=loss_spec, default="none")
    emulate.add_argument("--seed", type=int, default=0)
    emulate.add_argument("--duration", type=positive_float, help="seconds (default: until Ctrl-C)")
    return parser


# ----- bench -----

def bench_rows(schemes: list[str], robots: list[int], profile: str, loss: str, seconds: float,
               seed: int = 0) -> list[dict[str, Any]]:
    """One simulated run per (scheme, robot count); the figures `bench` prints and writes."""
    rows = []
    for scheme in schemes:
        for n in robots:
            system = SimSystem(scheme, n, profile, loss, seed)
            snap = system.run_for(seconds)
            paper = PAPER_TABLE_1.get(scheme, {}).get(n)
            rate = snap["cycle_hz"]
            per_robot = [r["rate_hz"] for r in snap["robots"]]
            rows.append({
                "scheme": scheme,
                "robots": n,
                "rate_hz": rate,
                "paper_hz": paper,
                "ratio": rate / paper if paper else None,
                "loss": None if snap["loss_pct"] is None else snap["loss_pct"] / 100.0,
                "min_robot_rate_hz": min(per_robot),
            })
    return rows


def bench_markdown(rows: list[dict[str, Any]]) -> str:
    lines = [
        "| scheme | robots | rate Hz | paper Hz | ratio | loss % | slowest robot Hz |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['scheme']} | {r['robots']} | {r['rate_hz']:.1f} | "
            f"{r['paper_hz'] if r['paper_hz'] else '-'} | "
            f"{format(r['ratio'], '.3f') if r['ratio'] else '-'} | "
            f"{'n/a' if r['loss'] is None else format(100 * r['loss'], '.2f')} | {r['min_robot_rate_hz']:.1f} |"
        )
    return "\n".join(lines)


def bench_plot(rows: list[dict[str, Any]], profile: str, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for scheme in dict.fromkeys(r["scheme"] for r in rows):
        mine = [r for r in rows if r["scheme"] == scheme]
        line = ax.plot([r["robots"] for r in mine], [r["rate_hz"] for r in mine], marker="o", label=f"{scheme} (simulated)")
        paper = [r for r in mine if r["paper_hz"]]
        if paper:
            ax.plot([r["robots"] for r in paper], [r["paper_hz"] for r in paper], linestyle="--", marker="x",
                    color=line[0].get_color(), label=f"{scheme} (paper Table 1)")
    ax.set_xlabel("robots")
    ax.set_ylabel("update rate (Hz)")
    ax.set_title(f"update rate per scheme, profile {profile}")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def cmd_bench(args: argparse.Namespace) -> int:
    rows = bench_rows(args.schemes, args.robots, args.profile, args.loss, args.seconds, args.seed)
    print(bench_markdown(rows))
    if args.json:
        args.json.write_text(json.dumps({"profile": args.profile, "loss": args.loss, "seconds": args.seconds,
                                         "rows": rows}, indent=2) + "\n")
    if args.plot:
        bench_plot(rows, args.profile, args.plot)
    return 0


# ----- run -----

class _View:
    """The live table (rich) or plain Markdown snapshots."""

    def __init__(self, plain: bool, title: str) -> None:
        self.plain = plain or not sys.stdout.isatty()
        self.title = title
        self.live: Any = None
        if not self.plain:
            from rich.live import Live

            self.live = Live(refresh_per_second=8, transient=False)
            self.live.start()

    def show(self, snapshot: dict[str, Any]) -> None:
        if self.live is not None:
            self.live.update(render_rich(snapshot, self.title))

    def close(self) -> None:
        if self.live is not None:
            self.live.stop()


def _run_simulated(args: argparse.Namespace, view: _View) -> dict[str, Any]:
    system = SimSystem(args.scheme, args.robots, args.profile, args.loss, args.seed)
    system.start()
    started = time.monotonic()
    simulated_s = 0.0
    while simulated_s < args.duration:
        time.sleep(REFRESH_S)
        target = min(args.duration, time.monotonic() - started)
        system.sim.run_for(round((target - simulated_s) * 1e6))
        simulated_s = target
        view.show(system.snapshot())
    return system.snapshot()


def _run_on_port(args: argparse.Namespace, view: _View) -> dict[str, Any]:
    from basestation.link import BoardClient

    stats = LinkStats(list(range(args.robots)))
    client = BoardClient(args.port, stats).open()
    try:
        started = time.monotonic()
        next_refresh = started
        while time.monotonic() - started < args.duration:
            client.send_commands([Command(robot_id=i) for i in range(args.robots)])
            now = time.monotonic()
            if now >= next_refresh:
                with client.events_lock:
                    snap = stats.snapshot(broadcast=args.scheme == "broadcast")
                view.show(snap)
                next_refresh = now + REFRESH_S
            time.sleep(1 / COMMAND_RATE_HZ)
        time.sleep(0.1)
    finally:
        client.close()
    snap = stats.snapshot(broadcast=args.scheme == "broadcast")
    snap["link"] = vars(client.counters)
    return snap


def cmd_run(args: argparse.Namespace) -> int:
    source = args.port or f"simulator ({args.profile}, loss {args.loss})"
    view = _View(args.plain, f"{args.scheme}, {args.robots} robots, {source}")
    try:
        snap = _run_on_port(args, view) if args.port else _run_simulated(args, view)
    finally:
        view.close()
    print(render_markdown(snap))
    if "link" in snap:
        link = snap["link"]
        print(f"command sets: sent {link['sets_sent']}, delivered {link['sets_delivered']}, "
              f"dropped {link['sets_dropped']}; reconnects {link['reconnects']}")
    if args.json:
        args.json.write_text(json.dumps(snap, indent=2) + "\n")
    return 0


def cmd_emulate(args: argparse.Namespace) -> int:
    from sim.emulator import Emulator

    emulator = Emulator(args.path, args.scheme, args.robots, args.profile, args.loss, args.seed)
    print(f"board emulator on {args.path} ({args.scheme}, {args.robots} robots, {args.profile})", flush=True)
    try:
        emulator.run(args.duration)
    except KeyboardInterrupt:
        pass
    finally:
        emulator.vanish()
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except UsageError as exc:
        print(f"basestation: {exc}", file=sys.stderr)
        return 2
    try:
        return {"run": cmd_run, "bench": cmd_bench, "emulate": cmd_emulate}[args.command](args)
    except KeyboardInterrupt:
        return 130
    except Exception as exc:  # a port that cannot be opened, a file that cannot be written
        from basestation.link import LinkError

        if isinstance(exc, (LinkError, OSError)):
            print(f"basestation: {exc}", file=sys.stderr)
            return 1
        raise


if __name__ == "__main__":
    sys.exit(main())
