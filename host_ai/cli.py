"""`host-ai`: the AI's command line. `host-ai replay FILE --png OUT.png` draws a recorded run
(`mrl-sim match --record FILE`) as a picture of the field: every robot's and the ball's track,
the planned paths at a chosen moment, and the roles then (the paper's Visualizer in its
simplest useful form); `host-ai replay FILE --view [HOST:PORT]` serves it to the browser with a
time slider to scrub and play it (host_ai.replay_view, until Ctrl-C). `host-ai watch --vision URL [--referee URL] [--seconds S] [--json FILE]`
shows, live, what SSL-Vision and the game controller send (host_ai.watch). The simulated match
itself is the simulation's (`mrl-sim match`).

replay reads JSONL only; a line that is not a recorded frame (not UTF-8, not JSON, nested too
deep, a field of the wrong shape: each is checked before anything is drawn), like a bad argument
(--png not an image type matplotlib writes, or not writable; --at not finite), is a one-line
error (exit 2); a socket or file that cannot be opened is a one-line error (exit 1).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from basestation.cli_args import (
    Interrupted,
    OneLineParser,
    UsageError,
    finite_float,
    image_path,
    positive_float,
    stop_on_signals,
)
from host_ai.field import Field
from host_ai.ssl.referee import REFEREE_PORT
from host_ai.ssl.udp import UrlError, parse_udp_url
from host_ai.ssl.vision import VISION_GROUP, VISION_PORT
from view.server import DEFAULT_HOST as VIEW_HOST
from view.server import DEFAULT_PORT as VIEW_PORT
from view.server import parse_address


class ReplayError(Exception):
    pass


def load_frames(path: Path) -> list[dict[str, Any]]:
    """Every frame of a record, each checked to have the shape `draw` reads (ReplayError names
    the line and the field otherwise)."""
    frames = []
    with path.open("rb") as handle:
        for number, raw in enumerate(handle, 1):
            if not raw.strip():
                continue
            try:
                frames.append(_frame(json.loads(raw.decode("utf-8"))))
            except (ValueError, RecursionError) as exc:  # UnicodeDecodeError is a ValueError
                message = "nested too deep" if isinstance(exc, RecursionError) else exc
                raise ReplayError(f"{path}:{number}: not a recorded frame ({message})") from None
    if not frames:
        raise ReplayError(f"{path}: no frames")
    return frames


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{where} must be a finite number")
    return value


def _point(value: Any, where: str, sizes: tuple[int, ...] = (2,)) -> list[float]:
    if not isinstance(value, list) or len(value) not in sizes:
        raise ValueError(f"{where} must be a list of {' or '.join(map(str, sizes))} numbers")
    return [_number(v, f"{where}[{k}]") for k, v in enumerate(value)]


def _table(value: Any, where: str) -> dict[str, Any]:
    """An object keyed by robot id (JSON keys are strings: "3")."""
    if not isinstance(value, dict):
        raise ValueError(f"{where} must be an object")
    for key in value:
        try:
            int(key)
        except ValueError:
            raise ValueError(f"{where} has {key!r} where a robot id belongs") from None
    return value


def _frame(frame: Any) -> dict[str, Any]:
    """A recorded frame (sim.match's record): t, ball [x, y], ours {id: [x, y, heading]}, theirs
    {id: [x, y]}, optional roles {id: name}, paths {id: [[x, y], ...]} and panels (the live
    view's, view.state: active, game, referee, fouls, radio; `_panels`)."""
    if not isinstance(frame, dict):
        raise ValueError("a frame must be an object")
    for key in ("t", "ball", "ours", "theirs"):
        if key not in frame:
            raise ValueError(f"{key} is missing")
    _number(frame["t"], "t")
    _point(frame["ball"], "ball")
    for team in ("ours", "theirs"):
        for robot_id, pose in _table(frame[team], team).items():
            _point(pose, f"{team}[{robot_id}]", (2, 3))
    for robot_id, role in _table(frame.get("roles", {}), "roles").items():
        if not isinstance(role, str):
            raise ValueError(f"roles[{robot_id}] must be a string")
    for robot_id, path in _table(frame.get("paths", {}), "paths").items():
        if not isinstance(path, list):
            raise ValueError(f"paths[{robot_id}] must be a list of points")
        for k, point in enumerate(path):
            _point(point, f"paths[{robot_id}][{k}]")
    if "panels" in frame:
        _panels(frame["panels"])
    return frame


def _maybe(check: Any) -> Any:
    return lambda value, where: None if value is None else check(value, where)


def _integer(value: Any, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"{where} must be an integer")
    return value


def _text(value: Any, where: str) -> str:
    if not isinstance(value, str):
        raise ValueError(f"{where} must be a string")
    return value


def _fields(value: Any, where: str, checks: dict[str, Any]) -> None:
    """An object holding (at least) these keys, each passing its check."""
    if not isinstance(value, dict):
        raise ValueError(f"{where} must be an object")
    for key, check in checks.items():
        if key not in value:
            raise ValueError(f"{where}.{key} is missing")
        check(value[key], f"{where}.{key}")


def _radio(value: Any, where: str) -> None:
    _fields(value, where, {"cycle_hz": _maybe(_number), "loss_pct": _maybe(_number), "robots": _list})
    for k, row in enumerate(value["robots"]):
        _fields(row, f"{where}.robots[{k}]", {
            "id": _integer, "loss_pct": _maybe(_number), "rate_hz": _maybe(_number),
            "latency_p95_ms": _maybe(_number), "battery_v": _maybe(_number), "fault": _text})


def _list(value: Any, where: str) -> None:
    if not isinstance(value, list):
        raise ValueError(f"{where} must be a list")


def _score(value: Any, where: str) -> None:
    if not isinstance(value, list) or len(value) != 2:
        raise ValueError(f"{where} must be a list of 2 integers")
    for k, goals in enumerate(value):
        _integer(goals, f"{where}[{k}]")


PANELS = {
    "active": _maybe(lambda v, w: _fields(v, w, {"id": _maybe(_integer), "kind": _text, "target": _maybe(_point)})),
    "game": _maybe(_text),
    "referee": _maybe(lambda v, w: _fields(v, w, {"stage": _text, "command": _text, "score": _score})),
    "fouls": _maybe(_integer),
    "radio": _radio,
}
"""What a record's frame may keep of the live view's panels (sim.view_feed.RecordPanels), and
the shape each must have: the replay hands them to the page as they are."""


def _panels(value: Any) -> None:
    if not isinstance(value, dict):
        raise ValueError("panels must be an object")
    for key, item in value.items():
        if key not in PANELS:
            raise ValueError(f"panels has {key[:40]!r}, not a panel of the view")
        PANELS[key](item, f"panels.{key}")


def draw(frames: list[dict[str, Any]], out: Path, at_s: float | None = None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Rectangle

    field = Field()
    hl, hw = field.half_length_m, field.half_width_m
    fig, ax = plt.subplots(figsize=(12, 9.4))
    ax.add_patch(Rectangle((-hl - 0.3, -hw - 0.3), 2 * hl + 0.6, 2 * hw + 0.6, color="#2e7d32", zorder=0))
    ax.add_patch(Rectangle((-hl, -hw), 2 * hl, 2 * hw, fill=False, color="white", lw=1.5))
    ax.plot([0, 0], [-hw, hw], color="white", lw=1)
    ax.add_patch(Circle((0, 0), 0.5, fill=False, color="white", lw=1))
    depth, half = field.defense_depth_m, field.defense_width_m / 2
    for sign in (-1, 1):
        x0 = sign * hl - (depth if sign > 0 else 0)
        ax.add_patch(Rectangle((x0, -half), depth, 2 * half, fill=False, color="white", lw=1))
        gx = sign * hl + (0 if sign > 0 else -0.18)
        ax.add_patch(Rectangle((gx, -field.goal_width_m / 2), 0.18, field.goal_width_m, color="#cccccc"))
    snapshot = frames[-1] if at_s is None else min(frames, key=lambda f: abs(f["t"] - at_s))
    for team, color in (("ours", "#fdd835"), ("theirs", "#1e88e5")):
        ids = sorted({i for f in frames for i in f[team]}, key=int)
        for robot_id in ids:
            track = [f[team][robot_id] for f in frames if robot_id in f[team]]
            ax.plot([p[0] for p in track], [p[1] for p in track], color=color, lw=0.8, alpha=0.6)
            if robot_id in snapshot[team]:
                x, y = snapshot[team][robot_id][:2]
                ax.add_patch(Circle((x, y), field.robot_radius_m, color=color, ec="black", lw=0.8, zorder=3))
                role = snapshot.get("roles", {}).get(robot_id, "") if team == "ours" else ""
                ax.annotate(f"{robot_id} {role}".strip(), (x, y), xytext=(6, 6), textcoords="offset points",
                            fontsize=8, color="white", zorder=4)
    for path in snapshot.get("paths", {}).values():
        ax.plot([p[0] for p in path], [p[1] for p in path], color="white", lw=1.2, ls="--", zorder=2)
    ball = [f["ball"] for f in frames]
    ax.plot([p[0] for p in ball], [p[1] for p in ball], color="#ff6f00", lw=1.5, zorder=2)
    bx, by = snapshot["ball"]
    ax.add_patch(Circle((bx, by), 0.06, color="#ff6f00", ec="black", zorder=5))
    ax.set_xlim(-hl - 0.4, hl + 0.4)
    ax.set_ylim(-hw - 0.4, hw + 0.4)
    ax.set_aspect("equal")
    ax.set_title(f"recorded run, {frames[0]['t']:.2f}-{frames[-1]['t']:.2f} s; robots and paths at {snapshot['t']:.2f} s "
                 "(yellow: ours, blue: opponents, orange: ball, dashed: planned paths)")
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = OneLineParser(prog="host-ai", description="the AI's tools")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=OneLineParser)
    replay = sub.add_parser("replay", help="draw a recorded run")
    replay.add_argument("file", type=Path)
    replay.add_argument("--png", type=image_path, help="the picture (.png, .svg, ...)")
    replay.add_argument("--view", nargs="?", const=f"{VIEW_HOST}:{VIEW_PORT}", type=_view_address, metavar="HOST:PORT",
                        help=f"serve the run to the browser until Ctrl-C (default {VIEW_HOST}:{VIEW_PORT})")
    replay.add_argument("--at", type=finite_float, help="the moment (s) whose robots and paths are drawn (default: the last)")
    watch = sub.add_parser("watch", help="show what vision and the referee send")
    watch.add_argument("--vision", default=f"udp://{VISION_GROUP}:{VISION_PORT}",
                       help="udp://GROUP:PORT[?interface=ADDR] or udp://HOST:PORT (a simulator: port 10020)")
    watch.add_argument("--referee", help="udp://224.5.23.1:10003[?interface=ADDR]")
    watch.add_argument("--seconds", type=positive_float, help="how long to listen (default: until Ctrl-C)")
    watch.add_argument("--json", type=Path, help="write the last figures as JSON")
    watch.add_argument("--team", choices=("yellow", "blue"), default="yellow")
    watch.add_argument("--cameras", type=_camera_ids, help="only these cameras, e.g. 0,1")
    watch.add_argument("--quiet", action="store_true", help="no live lines, only the end")
    watch.add_argument("--view", nargs="?", const=f"{VIEW_HOST}:{VIEW_PORT}", type=_view_address, metavar="HOST:PORT",
                       help=f"serve the live view in the browser too (default {VIEW_HOST}:{VIEW_PORT})")
    try:
        args = parser.parse_args(argv)
        if args.command == "replay" and args.png is None and args.view is None:
            parser.error("replay needs --png FILE, --view [HOST:PORT] or both")
        if args.command == "watch":
            vision = parse_udp_url(args.vision, VISION_PORT)
            referee = parse_udp_url(args.referee, REFEREE_PORT) if args.referee else None
    except (UsageError, UrlError) as exc:
        print(f"host-ai: {exc}", file=sys.stderr)
        return 2
    if args.command == "watch":
        return watch_main(args, vision, referee)
    try:
        frames = load_frames(args.file)
        if args.png is not None:
            draw(frames, args.png, args.at)
    except (ReplayError, OSError) as exc:
        print(f"host-ai: {exc}", file=sys.stderr)
        return 2
    if args.png is not None:
        print(f"wrote {args.png}")
    return 0 if args.view is None else replay_view_main(frames, args.file, args.view)


def _view_address(text: str) -> tuple[str, int]:
    try:
        return parse_address(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def replay_view_main(frames: list[dict[str, Any]], path: Path, address: tuple[str, int]) -> int:
    """Serve the replay until SIGINT or SIGTERM (the normal end: exit 0)."""
    import time

    from host_ai.replay_view import serve_replay

    try:
        server = serve_replay(frames, path, *address)
    except OSError as exc:
        print(f"host-ai: cannot serve the view on {address[0]}:{address[1]}: {exc}", file=sys.stderr)
        return 1
    print(f"view: {server.url} ({len(frames)} frames, Ctrl-C to stop)", flush=True)
    try:
        with stop_on_signals():
            while True:
                time.sleep(3600)
    except Interrupted:
        pass
    finally:
        server.close()
    return 0


def _camera_ids(text: str) -> tuple[int, ...]:
    try:
        ids = tuple(int(part) for part in text.split(",") if part.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected camera ids like 0,1, got {text!r}") from None
    if not ids or min(ids) < 0:
        raise argparse.ArgumentTypeError(f"expected camera ids like 0,1, got {text!r}")
    return ids


def watch_main(args: argparse.Namespace, vision: Any, referee: Any) -> int:
    from host_ai.watch import Watch

    try:
        watcher = Watch(vision, referee, team=args.team, cameras=args.cameras)
    except OSError as exc:
        print(f"host-ai: cannot listen on {vision}: {exc}", file=sys.stderr)
        return 1
    server = None
    if args.view is not None:
        from host_ai.field import Field
        from view import state as vs
        from view.server import DEFAULT_RATE_HZ, LiveSource, ViewServer

        hello = vs.hello("live", f"host-ai watch: {args.vision}", Field(), args.team, DEFAULT_RATE_HZ)
        try:
            server = ViewServer(LiveSource(hello), *args.view).start()
        except OSError as exc:
            watcher.close()
            print(f"host-ai: cannot serve the view on {args.view[0]}:{args.view[1]}: {exc}", file=sys.stderr)
            return 1
        watcher.view = server
        print(f"view: {server.url}", flush=True)
    try:
        snapshot = watcher.run(args.seconds, None if args.quiet else lambda text: print(text + "\n", flush=True))
    finally:
        if server is not None:
            server.close()
    print(watcher.render())
    if args.json:
        try:
            args.json.write_text(json.dumps(snapshot, indent=2) + "\n")
        except OSError as exc:
            print(f"host-ai: {exc}", file=sys.stderr)
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
