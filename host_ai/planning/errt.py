"""ERRT (Bruce & Veloso 2002): an RRT with goal bias and a per-robot waypoint cache, then
shortcut smoothing. The planner's fallback when no straight line or parabola is clear.

Each extension is checked exactly as a segment (`Scene.segment_free`); a new node that is
nearer the target than any before (and every fourth node) also tries the straight segment to the
target, so the tree usually stops soon after the target comes in sight. `WaypointCache` keeps the
nodes of a robot's recent paths across frames; sampling one of them (probability
`waypoint_bias`) is what makes the next frame's tree grow along the last path. With a small goal
bias, no cache, no goal connection and no smoothing, the same code is the plain RRT the
benchmark compares against (`PLAIN_RRT`).

It does not optimise (no RRT*), and it does not plan in time: obstacles are a snapshot.
"""

import math
from dataclasses import dataclass

import numpy as np

from host_ai.planning.geometry import Scene, polyline_length, resample_polyline


@dataclass(frozen=True)
class ERRTSettings:
    step_m: float = 0.8
    node_limit: int = 400
    goal_bias: float = 0.15
    waypoint_bias: float = 0.4
    cache_size: int = 100  # nodes per robot
    cache_robots: int = 32  # robots the cache remembers (the least recently planned drops out)
    connect_goal: bool = True  # try the segment to the target from nodes that gain on it
    smooth: bool = True
    smooth_spacing_m: float = 0.25  # subdivision for the second shortcut pass


PLAIN_RRT = ERRTSettings(
    step_m=0.2, goal_bias=0.05, waypoint_bias=0.0, cache_size=0, connect_goal=False, smooth=False
)


_NEAREST_BLOCK = 16  # draws whose nearest nodes are found in one numpy call


class WaypointCache:
    """The newest `size` path nodes per robot id (older ones drop out first), for at most
    `robots` ids: adding to one more forgets the id added to longest ago."""

    def __init__(self, size: int, robots: int = ERRTSettings.cache_robots) -> None:
        self.size = size
        self.robots = robots
        self._points: dict[int, np.ndarray] = {}  # insertion order = least recently added first

    def __len__(self) -> int:
        return len(self._points)

    def points(self, robot_id: int) -> np.ndarray:
        return self._points.get(robot_id, np.zeros((0, 2)))

    def add(self, robot_id: int, nodes: np.ndarray) -> None:
        if self.size <= 0 or self.robots <= 0 or not len(nodes):
            return
        held = np.vstack([self.points(robot_id), np.asarray(nodes, dtype=float).reshape(-1, 2)])
        self._points.pop(robot_id, None)
        self._points[robot_id] = held[-self.size :]
        while len(self._points) > self.robots:
            del self._points[next(iter(self._points))]


def grow_tree(
    start: np.ndarray,
    target: np.ndarray,
    scene: Scene,
    rng: np.random.Generator,
    settings: ERRTSettings,
    waypoints: np.ndarray,
) -> np.ndarray | None:
    """Raw tree path start -> target (P, 2), or None when the node limit is reached first."""
    limit = settings.node_limit
    nodes = np.empty((limit + 1, 2))
    parent = np.zeros(limit + 1, dtype=int)
    nodes[0] = start
    nodes_list = [tuple(nodes[0].tolist())]
    count = 1
    lo, span = scene.bounds[:2].tolist(), (scene.bounds[2:] - scene.bounds[:2]).tolist()
    draws = rng.random((2 * limit, 3)).tolist()
    cached = waypoints.tolist()
    tx, ty = float(target[0]), float(target[1])
    step = settings.step_m
    nearest_goal_gap = math.inf
    found = -1
    # Where each draw samples does not depend on the tree, so a block of samples is measured
    # against the nodes grown before the block in one numpy call; the few nodes added within the
    # block are compared in Python. Same nearest node as one search per draw (ties: lowest index).
    for first in range(0, len(draws), _NEAREST_BLOCK):
        block = [
            _sample(r, p, q, settings, cached, tx, ty, lo, span)
            for r, p, q in draws[first : first + _NEAREST_BLOCK]
        ]
        grown = count
        points = np.array(block)
        gx = nodes[None, :grown, 0] - points[:, 0, None]
        gy = nodes[None, :grown, 1] - points[:, 1, None]
        gap2 = gx * gx + gy * gy
        nearest = np.argmin(gap2, axis=1)
        nearest_gap2 = gap2[np.arange(len(block)), nearest].tolist()
        for (sx, sy), near, best in zip(block, nearest.tolist(), nearest_gap2, strict=True):
            for k in range(grown, count):
                kx, ky = nodes_list[k]
                gap = (kx - sx) * (kx - sx) + (ky - sy) * (ky - sy)
                if gap < best:
                    near, best = k, gap
            px, py = nodes_list[near]
            dist = math.hypot(sx - px, sy - py)
            if dist < 1e-9:
                continue
            scale = min(1.0, step / dist)
            nx, ny = px + (sx - px) * scale, py + (sy - py) * scale
            if not scene.segment_free(px, py, nx, ny):
                continue
            nodes[count] = nx, ny
            nodes_list.append((nx, ny))
            parent[count] = near
            count += 1
            goal_gap = math.hypot(tx - nx, ty - ny)
            # Try the straight run to the target from nodes that come nearer to it than any
            # before, and from every fourth node.
            tries = settings.connect_goal and (goal_gap < nearest_goal_gap or count % 4 == 0)
            if goal_gap <= step or tries:
                nearest_goal_gap = min(nearest_goal_gap, goal_gap)
                if scene.segment_free(nx, ny, tx, ty):
                    found = count - 1
                    break
            if count > limit:
                break
        if found >= 0 or count > limit:
            break
    if found < 0:
        return None
    chain = [found]
    while chain[-1] != 0:
        chain.append(parent[chain[-1]])
    return np.vstack([nodes[chain[::-1]], target])


def _sample(
    r: float,
    p: float,
    q: float,
    settings: ERRTSettings,
    cached: list,
    tx: float,
    ty: float,
    lo: list[float],
    span: list[float],
) -> tuple[float, float]:
    """Where one draw (r, p, q) samples: the target, a cached waypoint or uniform on the field."""
    if r < settings.goal_bias:
        return tx, ty
    if cached and r < settings.goal_bias + settings.waypoint_bias:
        x, y = cached[int(p * len(cached)) % len(cached)]
        return x, y
    return lo[0] + p * span[0], lo[1] + q * span[1]


def shortcut(path: np.ndarray, scene: Scene) -> np.ndarray:
    """Greedy shortcut: from each kept point, jump to the farthest later point in straight sight."""
    kept = [0]
    last = len(path) - 1
    while kept[-1] < last:
        i = kept[-1]
        later = np.arange(i + 1, last + 1)
        free = scene.segments_free(np.broadcast_to(path[i], (len(later), 2)), path[later])
        free[0] = True  # the path's own edge (clear by construction)
        kept.append(int(later[np.flatnonzero(free)[-1]]))
    return path[kept]


def smooth_path(path: np.ndarray, scene: Scene, spacing_m: float) -> np.ndarray:
    """Shortcut the tree path, then subdivide it and shortcut again to pull corners taut."""
    path = shortcut(path, scene)
    if len(path) > 2:
        # At most ~32 subdivision points, so the second pass stays cheap on long paths.
        spacing = max(spacing_m, polyline_length(path) / 32)
        path = shortcut(resample_polyline(path, spacing), scene)
    return path


def errt_path(
    start: np.ndarray,
    target: np.ndarray,
    scene: Scene,
    rng: np.random.Generator,
    settings: ERRTSettings,
    waypoints: np.ndarray,
) -> tuple[np.ndarray, np.ndarray] | None:
    """(smoothed path, raw tree path) from start to target, or None."""
    raw = grow_tree(start, target, scene, rng, settings, waypoints)
    if raw is None:
        return None
    path = smooth_path(raw, scene, settings.smooth_spacing_m) if settings.smooth else raw
    return path, raw
