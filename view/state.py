"""The view's messages as plain data: the field's geometry, a robot, the radio panel, a recorded
frame. The page (view/static/view.js) reads exactly these keys.

The builders take duck-typed inputs (a field with the attributes of host_ai.field.Field, the
plain dict of basestation.stats.LinkStats.snapshot(), a frame of `mrl-sim match --record` as
host_ai.cli.load_frames returns it), so this module imports nothing of ours and the layers above
it pass their own objects. Numbers are rounded and anything not finite becomes None (the page's
JSON.parse refuses NaN). It does not validate records: their reader does (host_ai.cli).

    hello:  {"type": "hello", "mode": "live"|"replay", "title", "field": {...} | None, "colors":
             {"ours", "theirs"}, "rate_hz", "replay": {"t0", "t1", "count"} (replay only)}
    state:  {"type": "state", "t", "ours": [robot...], "theirs": [robot...], "ball": {x, y, vx, vy}
             | None, "active": {"id", "kind", "target"} | None, "radio": {...} | None,
             "referee": {"stage", "command", "score": [ours, theirs]} | None, "game": str | None,
             "cameras": [...] | None, "ai": {"frame_ms" (mean), "last_ms", "frames", "late",
             "sim_speed"} | None,
             "fouls": int | None, "replay": {"index", "count", "t0", "t1", "playing", "speed"}}
    robot:  {"id", "x", "y", "heading" (None if unknown), "role", "path": [[x, y], ...] | None,
             "target": [x, y] | None}
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

FIELD_KEYS = ("length_m", "width_m", "goal_width_m", "goal_depth_m", "defense_width_m", "defense_depth_m",
              "boundary_m", "centre_circle_radius_m", "robot_radius_m", "ball_radius_m")
"""What the page draws the field from (host_ai.field.Field's attributes of the same names)."""
PATH_POINTS_MAX = 32
"""A planned path is sent as at most this many of its points, evenly spread, its ends kept: the
planner's are sampled densely in time (up to ~200 points), which cost 1.6 ms a state to round
point by point and 20 kB to send for 11 robots (measured), for no difference a person sees."""


def num(value: Any, digits: int = 4) -> float | None:
    """A finite number rounded, or None."""
    if value is None:
        return None
    value = float(value)
    return round(value, digits) if math.isfinite(value) else None


def point(values: Iterable[Any] | None, digits: int = 4) -> list[float | None] | None:
    return None if values is None else [num(v, digits) for v in values]


def path_points(points: Any) -> list[list[float | None] | None] | None:
    """A path's points for the page: at most PATH_POINTS_MAX, the first and the last kept."""
    if points is None:
        return None
    array = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(array) > PATH_POINTS_MAX:
        array = array[np.linspace(0, len(array) - 1, PATH_POINTS_MAX).round().astype(int)]
    if not np.isfinite(array).all():
        return [point(p, 3) for p in array]  # the rare path with a hole: each number on its own
    return np.round(array, 3).tolist()


def field_geometry(field: Any) -> dict[str, float]:
    return {key: float(getattr(field, key)) for key in FIELD_KEYS}


def hello(mode: str, title: str, field: Any, ours: str, rate_hz: float,
          replay: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The first message to a client; `field` None: a tool with no field to draw (the radio alone)."""
    theirs = "blue" if ours == "yellow" else "yellow"
    message = {"type": "hello", "mode": mode, "title": title,
               "field": None if field is None else field_geometry(field),
               "colors": {"ours": ours, "theirs": theirs}, "rate_hz": rate_hz}
    if replay is not None:
        message["replay"] = dict(replay)
    return message


def robot(robot_id: int, pos: Iterable[Any], heading: Any = None, role: str | None = None,
          path: Iterable[Iterable[Any]] | None = None, target: Iterable[Any] | None = None) -> dict[str, Any]:
    x, y = list(pos)[:2]
    return {"id": int(robot_id), "x": num(x), "y": num(y), "heading": num(heading, 3), "role": role,
            "path": path_points(path), "target": point(target, 3)}


def radio_panel(snapshot: Mapping[str, Any]) -> dict[str, Any]:
    """The live table's figures (basestation.stats) per robot: loss %, Hz, latency p95, battery,
    fault; and the board's cycle rate and the overall loss."""
    rows = []
    for row in snapshot["robots"]:
        p95_us = row["latency_us"]["p95"]
        rows.append({"id": row["robot"], "loss_pct": num(row["loss_pct"], 2), "rate_hz": num(row["rate_hz"], 1),
                     "latency_p95_ms": None if p95_us is None else num(p95_us / 1e3, 2),
                     "battery_v": num(row["battery_v"], 2), "fault": row["fault"]})
    return {"cycle_hz": num(snapshot["cycle_hz"], 1), "loss_pct": num(snapshot["loss_pct"], 2),
            "channel": snapshot.get("channel", {}).get("current"), "robots": rows}


def state(t_s: float, ours: list[dict[str, Any]], theirs: list[dict[str, Any]],
          ball: Iterable[Any] | None, ball_vel: Iterable[Any] | None = None, **panels: Any) -> dict[str, Any]:
    """One state message; `panels` are the optional keys (active, radio, referee, game, cameras,
    ai, fouls), None where that input does not exist."""
    message: dict[str, Any] = {"type": "state", "t": num(t_s, 3), "ours": ours, "theirs": theirs, "ball": None}
    if ball is not None:
        x, y = list(ball)[:2]
        vx, vy = (None, None) if ball_vel is None else list(ball_vel)[:2]
        message["ball"] = {"x": num(x), "y": num(y), "vx": num(vx, 3), "vy": num(vy, 3)}
    for key in ("active", "radio", "referee", "game", "cameras", "ai", "fouls"):
        message[key] = panels.pop(key, None)
    if panels:
        raise TypeError(f"unknown panels: {', '.join(sorted(panels))}")
    return message


def record_state(frame: Mapping[str, Any], radio: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """A recorded frame (`mrl-sim match --record`, checked by host_ai.cli.load_frames) as a state:
    what the record holds (positions, headings, roles, paths, and the panels it kept: active,
    game, referee, fouls, radio); `radio` stands in for a frame that kept no radio panel (the
    record keeps it every 0.25 s: the replay carries the last one forward). The rest is None."""
    roles, paths = frame.get("roles", {}), frame.get("paths", {})
    ours = [robot(int(i), pose[:2], pose[2] if len(pose) > 2 else None, roles.get(i), paths.get(i),
                  paths[i][-1] if paths.get(i) else None)
            for i, pose in sorted(frame["ours"].items(), key=lambda item: int(item[0]))]
    theirs = [robot(int(i), pose[:2], pose[2] if len(pose) > 2 else None)
              for i, pose in sorted(frame["theirs"].items(), key=lambda item: int(item[0]))]
    panels = dict(frame.get("panels", {}))
    panels.setdefault("radio", radio)
    return state(frame["t"], ours, theirs, frame["ball"], **panels)
