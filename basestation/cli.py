"""`basestation`: the tool a team runs at a competition to see every robot's loss and update rate.

    basestation run [--port URL] [--robots N] [--scheme S] [--team-key K] [--duration S] [--json FILE] [--plain]

`run` opens the board only through pyserial's `serial_for_url`: a device (`/dev/ttyACM0`), a
`socket://host:port`, or, with the simulator installed, `sim://?robots=11&scheme=fast&loss=ge:0.05`
(a simulated board for this run; settings robots, scheme, profile, loss, seed, team). Without
--port it opens `sim://` with this command's --robots, --scheme and --team-key. A real board's
team key (the address plan its robots share, protocol.addresses) is set in its image
(SchedulerConfig.team_key), not over the serial link: --team-key with a device port is refused. It sends a command set at 60 Hz, shows
the live per-robot table, then the summary and the link's counters. Time and rates are the PC's
(its monotonic clock); the summary names each time the board was lost or reset, and the rates are
over the time it was there. Bad arguments (a --json path that cannot be written among them) print
one line and exit 2 before anything starts; a port that cannot be opened prints one line naming
it and exits 1, and so does a board that was lost at the end of the run. SIGINT or SIGTERM ends
the run early: the summary and --json are still written, exit status 128 + the signal.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import urllib.parse
from typing import Any

from basestation.cli_args import (
    Interrupted,
    OneLineParser,
    UsageError,
    output_path,
    positive_float,
    robot_count,
    stop_on_signals,
    team_key_arg,
)
from basestation.link import BoardClient, LinkError
from basestation.stats import LinkStats, LiveTable, board_line, render_markdown
from basestation.timing import SCHEMES
from protocol.addresses import parse_team_key
from protocol.messages import Command

REFRESH_S = 0.25
COMMAND_RATE_HZ = 60


def build_parser() -> OneLineParser:
    parser = OneLineParser(prog="basestation", description="SSL wireless board: loss and update rate per robot")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=OneLineParser)
    run = sub.add_parser("run", help="live per-robot loss table")
    run.add_argument("--port", type=port_url,
                     help="serial URL of the board (default: sim:// with --robots and --scheme)")
    run.add_argument("--robots", type=robot_count, default=11)
    run.add_argument("--scheme", choices=SCHEMES, default="one-by-one", help="what the board runs")
    run.add_argument("--team-key", type=team_key_arg,
                     help="a simulated board's address plan key, 0..255 (default: the sim:// default)")
    run.add_argument("--duration", type=positive_float, default=10.0, help="seconds")
    run.add_argument("--json", type=output_path, help="write the final statistics here")
    run.add_argument("--plain", action="store_true", help="print Markdown snapshots, no live view")
    return parser


def port_url(text: str) -> str:
    if not text.strip():
        raise argparse.ArgumentTypeError("--port must name a port (leave it out for the simulator)")
    return text


def board_url(port: str | None, robots: int, scheme: str, team_key: int | None = None) -> tuple[str, int, str]:
    """The URL to open and the robots and scheme to command and tabulate: --port as given with
    this command's; a sim:// URL gains this command's robots, scheme and team key (when given)
    where it does not set them and, where it does, they are the URL's (one board, one count); no
    --port is sim://. A team key for a port that is not sim:// is a UsageError."""
    url = port or "sim://"
    parts = urllib.parse.urlsplit(url)
    if parts.scheme != "sim":
        if team_key is not None:
            raise UsageError(f"--team-key sets a simulated board's key; the board at {url} has its own "
                             "in its image (SchedulerConfig.team_key)")
        return url, robots, scheme
    query = dict(urllib.parse.parse_qsl(parts.query, keep_blank_values=True))
    query.setdefault("robots", str(robots))
    query.setdefault("scheme", scheme)
    if team_key is not None:
        query.setdefault("team", str(team_key))
    if "team" in query:
        try:
            parse_team_key(query["team"])
        except ValueError as exc:
            raise UsageError(f"{url}: {exc}") from None
    try:
        robots = robot_count(query["robots"])
    except (ValueError, argparse.ArgumentTypeError) as exc:
        raise UsageError(f"{url}: {exc}") from None
    if query["scheme"] not in SCHEMES:
        raise UsageError(f"{url}: unknown scheme {query['scheme']!r} (have {', '.join(SCHEMES)})")
    return f"sim://{parts.netloc}{parts.path}?{urllib.parse.urlencode(query, safe=':,')}", robots, query["scheme"]


def run(url: str, robots: int, scheme: str, duration_s: float, view: LiveTable, title: str) -> dict[str, Any]:
    """Command every robot at COMMAND_RATE_HZ for duration_s (or until SIGINT / SIGTERM: the
    snapshot's "interrupted" names the signal); the final statistics with the link's counters."""
    broadcast = scheme == "broadcast"
    stats = LinkStats(list(range(robots)))
    client = BoardClient(url, stats)
    interrupted = None
    try:
        client.open()
        started = time.monotonic()
        next_refresh = started
        while time.monotonic() - started < duration_s:
            client.send_commands([Command(robot_id=i) for i in range(robots)])
            now = time.monotonic()
            if now >= next_refresh:
                with client.events_lock:
                    snap = stats.snapshot(broadcast=broadcast)
                view.show(snap, title)
                next_refresh = now + REFRESH_S
            time.sleep(1 / COMMAND_RATE_HZ)
        time.sleep(0.1)  # the events of the last sets
    except Interrupted as exc:  # within main's stop_on_signals: end the run, keep its figures
        interrupted = exc
    finally:
        with client.events_lock:
            stats.finish()
        client.close()
    snap = stats.snapshot(broadcast=broadcast)
    snap["link"] = vars(client.counters)
    snap["interrupted"] = None if interrupted is None else str(interrupted)
    snap["exit_status"] = interrupted.exit_status if interrupted is not None else 0
    return snap


def render_link(link: dict[str, int]) -> str:
    return (f"command sets: sent {link['sets_sent']}, delivered {link['sets_delivered']}, "
            f"dropped {link['sets_dropped']}; frames from the board {link['frames_in']}, "
            f"bad {link['bad_frames']}; reconnects {link['reconnects']}, board resets {link['board_resets']}")


def cmd_run(args: argparse.Namespace) -> int:
    url, robots, scheme = board_url(args.port, args.robots, args.scheme, args.team_key)
    view = LiveTable(args.plain)
    try:
        snap = run(url, robots, scheme, args.duration, view, f"{scheme}, {robots} robots, {url}")
    finally:
        view.close()
    print(render_markdown(snap))
    print(render_link(snap["link"]))
    if args.json:
        args.json.write_text(json.dumps(snap, indent=2) + "\n")
    if snap["interrupted"]:
        print(f"basestation: stopped by {snap['interrupted']}", file=sys.stderr)
        return snap["exit_status"]
    if snap["board"]["lost_since_s"] is not None:
        print(f"basestation: {board_line(snap)}", file=sys.stderr)
        return 1
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        board_url(args.port, args.robots, args.scheme, args.team_key)
    except UsageError as exc:
        print(f"basestation: {exc}", file=sys.stderr)
        return 2
    try:
        with stop_on_signals():
            return cmd_run(args)
    except Interrupted as exc:  # a signal before the run began or after it ended
        print(f"basestation: stopped by {exc}", file=sys.stderr)
        return exc.exit_status
    except (LinkError, OSError) as exc:  # a port that cannot be opened, a file that cannot be written
        print(f"basestation: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
