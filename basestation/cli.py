"""`basestation`: the tool a team runs at a competition to see every robot's loss and update rate.

    basestation run [--port URL] [--robots N] [--scheme S] [--team-key K] [--duration S] [--json FILE] [--plain]
                    [--view [HOST:PORT]]
    basestation scan [--port URL] [--sweeps N] [--dwell US] [--team-key K] [--recommend N] [--json FILE] [--plot PNG]

`run` opens the board only through pyserial's `serial_for_url`: a device (`/dev/ttyACM0`), a
`socket://host:port`, or, with the simulator installed, `sim://?robots=11&scheme=fast&loss=ge:0.05`
(a simulated board for this run; settings robots, scheme, profile, loss, seed, team). Without
--port it opens `sim://` with this command's --robots, --scheme and --team-key. A real board's
team key (the address plan its robots share, protocol.addresses) is set in its image
(SchedulerConfig.team_key), not over the serial link: --team-key with a device port is refused. It sends a command set at 60 Hz, shows
the live per-robot table (with --view also in the browser: view.server, the radio panel alone),
then the summary and the link's counters. Time and rates are the PC's
(its monotonic clock); the summary names each time the board was lost or reset, and the rates are
over the time it was there. Bad arguments (a --json path that cannot be written among them) print
one line and exit 2 before anything starts; a port that cannot be opened prints one line naming
it and exits 1, and so does a board that was lost at the end of the run. SIGINT or SIGTERM ends
the run early: the summary and --json are still written, exit status 128 + the signal.

`scan` asks the board for a channel survey (basestation.board.scan: every channel 0..125 listened
to --sweeps times, RPD read after settling and --dwell microseconds) and prints a bar per channel
with the fraction of sweeps that heard a carrier, the busy runs, and the cleanest channels of the
team's plan (protocol.addresses.channel_plan of --team-key); --json and --plot write the same.
The board's robots get no commands while it surveys. The simulated board takes interferers in
its URL: `sim://?interferers=wifi:ch=6,duty=0.5` (sim_radio.interference's grammar). A board
that refuses, or no result in time, is one line and exit 1.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import urllib.parse
from typing import Any

from basestation.board.scan import DWELL_MIN_US, DWELL_US, SWEEPS
from basestation.cli_args import (
    Interrupted,
    OneLineParser,
    UsageError,
    bounded_int,
    image_path,
    output_path,
    positive_float,
    robot_count,
    stop_on_signals,
    team_key_arg,
)
from basestation.link import BoardClient, LinkError
from basestation.scan import RECOMMEND, as_json, plot, recommend, render_bars, survey
from basestation.stats import LinkStats, LiveTable, board_line, render_markdown
from basestation.timing import SCHEMES
from protocol.addresses import (
    DEFAULT_CHANNEL,
    DEFAULT_TEAM_KEY,
    PLAN_LENGTH,
    channel_plan,
    parse_team_key,
)
from protocol.messages import Command
from view import state as vs
from view.server import DEFAULT_HOST as VIEW_HOST
from view.server import DEFAULT_PORT as VIEW_PORT
from view.server import DEFAULT_RATE_HZ, LiveSource, ViewServer, parse_address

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
    run.add_argument("--view", nargs="?", const=f"{VIEW_HOST}:{VIEW_PORT}", type=_view_address, metavar="HOST:PORT",
                     help=f"serve the radio panel to the browser too (default {VIEW_HOST}:{VIEW_PORT})")
    scan = sub.add_parser("scan", help="channel survey: the fraction of sweeps with a carrier per channel")
    scan.add_argument("--port", type=port_url, help="serial URL of the board (default: sim://)")
    scan.add_argument("--sweeps", type=bounded_int("--sweeps", 1, 0xFFFF), default=SWEEPS,
                      help=f"sweeps over the 126 channels (default {SWEEPS})")
    scan.add_argument("--dwell", type=bounded_int("--dwell", DWELL_MIN_US, 0xFFFF), default=DWELL_US,
                      help=f"microseconds listened per channel after the 130 us settling (default {DWELL_US})")
    scan.add_argument("--team-key", type=team_key_arg, help="whose channel plan to recommend from (default: the default key)")
    scan.add_argument("--recommend", type=bounded_int("--recommend", 1, PLAN_LENGTH), default=RECOMMEND,
                      help=f"how many of the plan's channels to recommend (default {RECOMMEND})")
    scan.add_argument("--timeout", type=positive_float, help="seconds to wait for the result (default: from the survey's length)")
    scan.add_argument("--json", type=output_path, help="write the survey here")
    scan.add_argument("--plot", type=image_path, help="draw the survey into this image (PNG)")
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


def _view_address(text: str) -> tuple[str, int]:
    try:
        return parse_address(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def run(url: str, robots: int, scheme: str, duration_s: float, view: LiveTable, title: str,
        browser: ViewServer | None = None) -> dict[str, Any]:
    """Command every robot at COMMAND_RATE_HZ for duration_s (or until SIGINT / SIGTERM: the
    snapshot's "interrupted" names the signal); the final statistics with the link's counters.
    `browser`: a live view to feed the radio panel, as often as it wants it."""
    broadcast = scheme == "broadcast"
    # a simulated board starts on the default channel; a real one's is in its image (unknown here
    # until it moves its team: the statistics then name the channels it moved to)
    start_channel = DEFAULT_CHANNEL if urllib.parse.urlsplit(url).scheme == "sim" else None
    stats = LinkStats(list(range(robots)), channel=start_channel)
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
            if browser is not None and browser.wants_sample():
                with client.events_lock:
                    snap = stats.snapshot(broadcast=broadcast)
                browser.publish(vs.state(now - started, [], [], None, radio=vs.radio_panel(snap)))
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
    title = f"{scheme}, {robots} robots, {url}"
    browser = None
    if args.view is not None:
        hello = vs.hello("live", f"basestation run: {title}", None, "yellow", DEFAULT_RATE_HZ)
        browser = ViewServer(LiveSource(hello), *args.view).start()  # OSError: main's one line, exit 1
        print(f"view: {browser.url}", flush=True)
    view = LiveTable(args.plain)
    try:
        snap = run(url, robots, scheme, args.duration, view, title, browser)
    finally:
        view.close()
        if browser is not None:
            browser.close()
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


def cmd_scan(args: argparse.Namespace) -> int:
    result = survey(args.port or "sim://", args.sweeps, args.dwell, args.timeout)
    team_key = DEFAULT_TEAM_KEY if args.team_key is None else args.team_key
    plan = channel_plan(team_key)
    recommended = recommend(result, plan, args.recommend)
    print(render_bars(result, plan, recommended))
    if args.json:
        args.json.write_text(json.dumps(as_json(result, plan, recommended, team_key), indent=2) + "\n")
    if args.plot:
        plot(result, plan, recommended, args.plot)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command == "run":
            board_url(args.port, args.robots, args.scheme, args.team_key)
    except UsageError as exc:
        print(f"basestation: {exc}", file=sys.stderr)
        return 2
    try:
        with stop_on_signals():
            return cmd_scan(args) if args.command == "scan" else cmd_run(args)
    except Interrupted as exc:  # a signal before the run began or after it ended
        print(f"basestation: stopped by {exc}", file=sys.stderr)
        return exc.exit_status
    except (LinkError, OSError) as exc:  # a port that cannot be opened, a file that cannot be written
        print(f"basestation: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
