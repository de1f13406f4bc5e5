"""`mrl-sim` (`python -m sim`): the simulation's commands.

    mrl-sim match   [--robots N] [--scheme S] [--loss SPEC] [--seed N] ...   the simulated match (`make run`)
    mrl-sim bench   [--robots 8,11,14,16] [--schemes ...] [--profile P] [--loss SPEC]
                    [--seconds S] [--json FILE] [--plot FILE.png]             update rate vs the paper
    mrl-sim delivery [--schemes ...] [--robots 11,16] [--condition SPEC ...] [--seconds S]
                     [--agility on|off|both] [--bin S] [--json FILE] [--plot FILE.png]
                     [--plot-window START,END]                delivery of 60 Hz AI frames (sim.delivery)
    mrl-sim emulate [--path PATH] [--robots N] [--scheme S] [--team-key K] ...  a simulated board on a pty
    mrl-sim scan    [--interferers SPECS] [--sweeps N] [--dwell US] [--start S] [--team-key K]
                    [--recommend N] [--json FILE] [--plot FILE.png]   the channel survey (sim.scan)
    mrl-sim serve   [--host H] [--base-port P] [--vision URL] [--yellow N] [--blue N] ...
                                                   our world over the SSL simulation protocol

Bad arguments print one line and exit 2; a file that cannot be written is one line and exit 1.
The production tools (`basestation run`, `host-ai`) reach the simulator only through `sim://`
ports; nothing here is imported by them.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from basestation.board.scan import DWELL_MIN_US, DWELL_US, SWEEPS
from basestation.cli_args import (
    Interrupted,
    OneLineParser,
    UsageError,
    bounded_int,
    finite_float,
    image_path,
    output_path,
    positive_float,
    robot_count,
    robot_counts,
    stop_on_signals,
    team_key_arg,
)
from basestation.profiles import PROFILES, get_profile
from basestation.scan import RECOMMEND, as_json, plot, recommend, render_bars
from basestation.timing import SCHEMES
from protocol.addresses import DEFAULT_TEAM_KEY, PLAN_LENGTH, channel_plan
from sim.board import SimSystem
from sim.delivery import (
    AGILITY_MODES,
    BIN_S,
    DEFAULT_CONDITIONS,
    DEFAULT_ROBOTS,
    DEFAULT_SCHEMES,
    MAX_SECONDS,
    delivery_markdown,
    delivery_plot,
    delivery_rows,
    parse_condition,
)
from sim_radio.interference import GRAMMAR, parse_interferers
from sim_radio.loss import parse_loss_spec

# The paper's Table 1 (MRL 2020, section 3.2): update frame rate, frames per second.
PAPER_TABLE_1 = {
    "broadcast": {8: 58, 11: 45, 14: 35, 16: 29},
    "one-by-one": {8: 115, 11: 84, 14: 70, 16: 57},
}


def scheme_list(text: str) -> list[str]:
    names = [part.strip() for part in text.split(",") if part.strip()]
    if not names:
        raise argparse.ArgumentTypeError(f"schemes must be a comma-separated list of {', '.join(SCHEMES)}")
    for name in names:
        if name not in SCHEMES:
            raise argparse.ArgumentTypeError(f"unknown scheme {name!r} (have {', '.join(SCHEMES)})")
    return names


def checked_by(validate: Callable[[str], object]) -> Callable[[str], str]:
    """An argparse type: the text itself once `validate(text)` accepts it; its ValueError is the
    usage error."""

    def check(text: str) -> str:
        try:
            validate(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
        return text

    return check


def emulator_path(text: str) -> Path:
    """Where the emulator links its pty: in a directory that exists (what is already there is
    checked by the emulator, which replaces only its own kind of link)."""
    path = Path(text)
    if not text or path.is_dir() or not path.parent.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} must name a file in a directory that exists")
    return path


def start_seconds(text: str) -> float:
    value = finite_float(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0 s, got {text}")
    return value


loss_spec = checked_by(parse_loss_spec)


def delivery_seconds(text: str) -> float:
    value = positive_float(text)
    if value > MAX_SECONDS:
        raise argparse.ArgumentTypeError(f"at most {MAX_SECONDS:g} simulated seconds, got {text}")
    return value


def time_window(text: str) -> tuple[float, float]:
    """START,END in seconds, START < END."""
    start, comma, end = text.partition(",")
    if not comma:
        raise argparse.ArgumentTypeError(f"must be START,END in s, got {text!r}")
    low, high = finite_float(start), finite_float(end)
    if not low < high:
        raise argparse.ArgumentTypeError(f"START must be below END, got {text!r}")
    return low, high


interferer_specs = checked_by(parse_interferers)
profile_name = checked_by(get_profile)


def build_parser() -> OneLineParser:
    parser = OneLineParser(prog="mrl-sim", description="the simulated board, robots and match")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=OneLineParser)

    sub.add_parser("match", help="the simulated match (make run); mrl-sim match --help", add_help=False)
    sub.add_parser("serve", help="our world over the SSL simulation protocol; mrl-sim serve --help", add_help=False)

    bench = sub.add_parser("bench", help="update rate per scheme and robot count, beside the paper")
    bench.add_argument("--robots", type=robot_counts, default=[8, 11, 14, 16])
    bench.add_argument("--schemes", type=scheme_list, default=list(SCHEMES))
    bench.add_argument("--profile", type=profile_name, default="mrl-2020", help=f"one of {', '.join(PROFILES)}")
    bench.add_argument("--loss", type=loss_spec, default="none")
    bench.add_argument("--interferers", type=interferer_specs, default="none", help=GRAMMAR)
    bench.add_argument("--seconds", type=positive_float, default=2.0, help="simulated seconds per row")
    bench.add_argument("--seed", type=int, default=0)
    bench.add_argument("--json", type=output_path)
    bench.add_argument("--plot", type=image_path, help="an image (.png, .svg, .pdf, ...)")

    scan = sub.add_parser("scan", help="the channel survey on a simulated board, with interferers")
    scan.add_argument("--interferers", type=interferer_specs, default="none", help=GRAMMAR)
    scan.add_argument("--sweeps", type=bounded_int("--sweeps", 1, 0xFFFF), default=SWEEPS)
    scan.add_argument("--dwell", type=bounded_int("--dwell", DWELL_MIN_US, 0xFFFF), default=DWELL_US,
                      help="microseconds listened per channel after the 130 us settling")
    scan.add_argument("--start", type=start_seconds, default=0.0, help="simulated second the survey starts at")
    scan.add_argument("--profile", type=profile_name, default="nrf24-2mbps", help=f"one of {', '.join(PROFILES)}")
    scan.add_argument("--seed", type=int, default=0)
    scan.add_argument("--team-key", type=team_key_arg, default=DEFAULT_TEAM_KEY, help="whose channel plan")
    scan.add_argument("--recommend", type=bounded_int("--recommend", 1, PLAN_LENGTH), default=RECOMMEND)
    scan.add_argument("--json", type=output_path)
    scan.add_argument("--plot", type=image_path, help="an image (.png, .svg, .pdf, ...)")

    delivery = sub.add_parser("delivery", help="delivery of 60 Hz AI frames per scheme, robot count and condition")
    delivery.add_argument("--robots", type=robot_counts, default=list(DEFAULT_ROBOTS))
    delivery.add_argument("--schemes", type=scheme_list, default=list(DEFAULT_SCHEMES))
    delivery.add_argument("--profile", type=profile_name, default="nrf24-2mbps", help=f"one of {', '.join(PROFILES)}")
    delivery.add_argument("--condition", type=checked_by(parse_condition), action="append", dest="conditions",
                          help="a row's channel: a loss spec, optionally +interferer specs joined by ';', "
                               f"passed to the simulator (repeat for more rows; default: {' '.join(DEFAULT_CONDITIONS)})")
    delivery.add_argument("--seconds", type=delivery_seconds, default=60.0,
                          help=f"simulated seconds per row (at most {MAX_SECONDS:g})")
    delivery.add_argument("--seed", type=int, default=0)
    delivery.add_argument("--agility", choices=sorted(AGILITY_MODES), default="on",
                          help="channel agility on the board (basestation.board.agility): on, off, or a row each")
    delivery.add_argument("--bin", type=positive_float, default=BIN_S, dest="bin_s",
                          help=f"the timeline's bins in s (default {BIN_S:g})")
    delivery.add_argument("--plot-window", type=time_window, help="START,END: the plot's time axis in s")
    delivery.add_argument("--json", type=output_path)
    delivery.add_argument("--plot", type=image_path, help="delivery within 5 ms against time (.png, ...)")

    emulate = sub.add_parser("emulate", help="a simulated board behind a pseudo-terminal")
    emulate.add_argument("--path", type=emulator_path, default=Path("/tmp/basestation-board"))
    emulate.add_argument("--robots", type=robot_count, default=11)
    emulate.add_argument("--scheme", choices=SCHEMES, default="one-by-one")
    emulate.add_argument("--profile", type=profile_name, default="nrf24-2mbps")
    emulate.add_argument("--loss", type=loss_spec, default="none")
    emulate.add_argument("--interferers", type=interferer_specs, default="none", help=GRAMMAR)
    emulate.add_argument("--seed", type=int, default=0)
    emulate.add_argument("--team-key", type=team_key_arg, default=DEFAULT_TEAM_KEY,
                         help="the board's and robots' address plan key, 0..255 (protocol.addresses)")
    emulate.add_argument("--duration", type=positive_float, help="seconds (default: until Ctrl-C)")
    return parser


def bench_rows(schemes: list[str], robots: list[int], profile: str, loss: str, seconds: float,
               seed: int = 0, interferers: str = "none") -> list[dict[str, Any]]:
    """One simulated run per (scheme, robot count), with `interferers` (sim_radio.interference
    specs) on the air; the figures `bench` prints and writes."""
    rows = []
    for scheme in schemes:
        for n in robots:
            system = SimSystem(scheme, n, profile, loss, seed)
            for interferer in parse_interferers(interferers):
                system.sim.add_interferer(interferer)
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
    rows = bench_rows(args.schemes, args.robots, args.profile, args.loss, args.seconds, args.seed, args.interferers)
    print(bench_markdown(rows))
    if args.json:
        args.json.write_text(json.dumps({"profile": args.profile, "loss": args.loss, "interferers": args.interferers,
                                         "seconds": args.seconds, "rows": rows}, indent=2) + "\n")
    if args.plot:
        bench_plot(rows, args.profile, args.plot)
    return 0


def cmd_delivery(args: argparse.Namespace) -> int:
    conditions = args.conditions or list(DEFAULT_CONDITIONS)
    rows = delivery_rows(args.schemes, args.robots, conditions, args.seconds, args.seed, args.profile,
                         AGILITY_MODES[args.agility], args.bin_s)
    print(delivery_markdown(rows))
    if args.json:
        args.json.write_text(json.dumps({"profile": args.profile, "seconds": args.seconds, "seed": args.seed,
                                         "rows": rows}, indent=2) + "\n")
    if args.plot:
        delivery_plot(rows, args.plot, args.plot_window)
    return 0


def cmd_scan(args: argparse.Namespace) -> int:
    from sim.scan import simulate_scan

    result = simulate_scan(args.interferers, args.sweeps, args.dwell, args.profile, args.seed, args.start)
    plan = channel_plan(args.team_key)
    recommended = recommend(result, plan, args.recommend)
    print(render_bars(result, plan, recommended))
    if args.json:
        args.json.write_text(json.dumps(as_json(result, plan, recommended, args.team_key), indent=2) + "\n")
    if args.plot:
        plot(result, plan, recommended, args.plot)
    return 0


def cmd_emulate(args: argparse.Namespace) -> int:
    from sim.emulator import Emulator

    emulator = Emulator(args.path, args.scheme, args.robots, args.profile, args.loss, args.seed,
                        team_key=args.team_key, interferers=args.interferers)
    stopped_by = "its duration"
    try:
        print(f"board emulator on {args.path} ({args.scheme}, {args.robots} robots, {args.profile}, "
              f"team key 0x{args.team_key:02x})", flush=True)
        emulator.run(args.duration)
    except Interrupted as exc:  # Ctrl-C or SIGTERM: its normal end when it runs without --duration
        stopped_by = str(exc)
    finally:
        emulator.vanish()
    link = emulator.board
    print(f"board emulator stopped by {stopped_by}: {link.command_sets} command sets from the PC, "
          f"{link.bad_frames} bad frames", flush=True)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args, rest = parser.parse_known_args(argv)
        if args.command not in ("match", "serve") and rest:
            parser.error(f"unrecognized arguments: {' '.join(rest)}")
    except UsageError as exc:
        print(f"mrl-sim: {exc}", file=sys.stderr)
        return 2
    if args.command == "match":
        from sim.match import main as match_main

        return match_main(rest)
    if args.command == "serve":
        from sim.ssl_server import main as serve_main

        return serve_main(rest)
    try:
        with stop_on_signals():
            commands = {"bench": cmd_bench, "delivery": cmd_delivery, "emulate": cmd_emulate, "scan": cmd_scan}
            return commands[args.command](args)
    except Interrupted as exc:
        print(f"mrl-sim: stopped by {exc}", file=sys.stderr)
        return exc.exit_status
    except OSError as exc:
        print(f"mrl-sim: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
