"""How good a spot is for our offense: the open angle to the opponent goal past the robots in
the way, the open regions attackers can reach before any opponent, whether a pass lane is free,
and the paper's offense intensity (open goal angle + attackers able to reach open regions).

Static geometry on one WorldState: no prediction of opponents' reactions.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from host_ai.field import Field
from host_ai.geometry import Vec, norm
from host_ai.skills.motion import MotionLimits, rest_to_rest_time
from host_ai.world.state import WorldState


@dataclass(frozen=True)
class OpenShot:
    target_m: Vec
    """Middle of the widest free part of the goal mouth."""
    open_angle_rad: float
    """Angular width of that part, seen from the shooting point."""


def open_shot(point_m: Vec, blockers_m: Iterable[Vec], field: Field, ours: bool = False) -> OpenShot:
    """The widest free interval of a goal mouth seen from point_m, robots (radius from field)
    and the ball radius shrinking what they shadow."""
    targets, angles = open_shots(np.asarray(point_m, dtype=float).reshape(1, 2), _rows(blockers_m), field, ours)
    return OpenShot(targets[0], float(angles[0]))


def open_shots(points_m: np.ndarray, blockers_m: np.ndarray, field: Field,
               ours: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """`open_shot` for every row of points_m (N x 2) against the same blockers (M x 2) at once:
    the targets (N x 2) and the open angles (N).

    Per point, each blocker nearer than the goal shadows an interval of directions; the free
    intervals are the goal mouth's minus their union, found in one sweep of the shadows sorted
    by their low ends (a gap lies between the highest end so far and the next low end); the
    widest gap wins, the lowest of equal ones, as the interval subtraction it replaces."""
    points = np.asarray(points_m, dtype=float).reshape(-1, 2)
    blockers = np.asarray(blockers_m, dtype=float).reshape(-1, 2)
    low_post, high_post = field.goal_posts_m(ours)
    mid_goal = 0.5 * (low_post + high_post)
    centre = np.arctan2(mid_goal[1] - points[:, 1], mid_goal[0] - points[:, 0])
    a_low = _wrap(np.arctan2(low_post[1] - points[:, 1], low_post[0] - points[:, 0]) - centre)
    a_high = _wrap(np.arctan2(high_post[1] - points[:, 1], high_post[0] - points[:, 0]) - centre)
    lo, hi = np.minimum(a_low, a_high), np.maximum(a_low, a_high)
    goal_distance = np.hypot(mid_goal[0] - points[:, 0], mid_goal[1] - points[:, 1])
    n = len(points)
    if len(blockers):
        offset = blockers[None, :, :] - points[:, None, :]
        d = np.hypot(offset[..., 0], offset[..., 1])
        shading = (d >= 1e-6) & (d <= goal_distance[:, None] + field.robot_radius_m)
        with np.errstate(divide="ignore"):
            half = np.arcsin(np.minimum(1.0, (field.robot_radius_m + field.ball_radius_m) / np.where(shading, d, 1.0)))
        mid = _wrap(np.arctan2(offset[..., 1], offset[..., 0]) - centre[:, None])
        s_lo = np.where(shading, mid - half, -np.inf)
        s_hi = np.where(shading, mid + half, -np.inf)
        order = np.argsort(s_lo, axis=1, kind="stable")
        s_lo = np.take_along_axis(s_lo, order, axis=1)
        s_hi = np.take_along_axis(s_hi, order, axis=1)
        covered = np.maximum(np.maximum.accumulate(s_hi, axis=1), lo[:, None])
        starts = np.concatenate([lo[:, None], covered], axis=1)
        ends = np.concatenate([np.minimum(s_lo, hi[:, None]), hi[:, None]], axis=1)
    else:
        starts, ends = lo[:, None], hi[:, None]
    widths = ends - starts
    best = np.argmax(np.where(widths > 0.0, widths, -np.inf), axis=1)
    rows = np.arange(n)
    width = widths[rows, best]
    open_ = width > 0.0
    direction = centre + 0.5 * (starts[rows, best] + ends[rows, best])
    dx = float(low_post[0]) - points[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):  # a closed mouth's direction is not finite
        c = np.cos(direction)
        ahead = (np.abs(c) >= 1e-9) & (dx / np.where(c == 0.0, 1.0, c) > 0.0)
        y = points[:, 1] + dx * np.tan(direction)
    ok = open_ & ahead
    targets = np.where(ok[:, None], np.stack([np.full(n, float(low_post[0])), y], axis=1), mid_goal[None, :])
    return targets, np.where(ok, width, 0.0)


def _wrap(angles: np.ndarray) -> np.ndarray:
    """host_ai.geometry.wrap_angle over an array."""
    return (angles + math.pi) % (2.0 * math.pi) - math.pi


def _rows(points: Iterable[Vec]) -> np.ndarray:
    rows = [np.asarray(p, dtype=float) for p in points]
    return np.array(rows, dtype=float).reshape(-1, 2) if rows else np.zeros((0, 2))


def lane_is_free(start_m: Vec, end_m: Vec, blockers_m: Iterable[Vec], field: Field, margin_m: float = 0.1) -> bool:
    """No robot within its radius + the ball's + margin_m of the straight lane."""
    return bool(lanes_free(start_m, np.asarray(end_m, dtype=float).reshape(1, 2), _rows(blockers_m), field,
                           margin_m=margin_m)[0])


def lanes_free(start_m: Vec, ends_m: np.ndarray, blockers_m: np.ndarray, field: Field,
               ignored: np.ndarray | None = None, margin_m: float = 0.1) -> np.ndarray:
    """`lane_is_free` from start_m to each row of ends_m (N x 2) past the blockers (M x 2) at
    once; `ignored` (N x M, True: that blocker does not count for that lane) lets each lane
    leave out its own receiver."""
    ends = np.asarray(ends_m, dtype=float).reshape(-1, 2)
    blockers = np.asarray(blockers_m, dtype=float).reshape(-1, 2)
    if not len(blockers):
        return np.ones(len(ends), dtype=bool)
    a = np.asarray(start_m, dtype=float)
    ab = ends - a  # N x 2
    length_sq = np.einsum("ij,ij->i", ab, ab)
    ap = blockers - a  # M x 2
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.clip((ab @ ap.T) / length_sq[:, None], 0.0, 1.0)  # N x M
    s = np.where(length_sq[:, None] < 1e-18, 0.0, s)
    gap = ap[None, :, :] - s[..., None] * ab[:, None, :]
    blocked = np.hypot(gap[..., 0], gap[..., 1]) <= field.robot_radius_m + field.ball_radius_m + margin_m
    if ignored is not None:
        blocked &= ~ignored
    return ~blocked.any(axis=1)


@dataclass(frozen=True)
class OffenseConfig:
    limits: MotionLimits = MotionLimits()
    region_step_m: float = 1.0
    region_count: int = 4
    region_separation_m: float = 1.5
    region_opponent_clearance_m: float = 0.6
    angle_scale_rad: float = math.radians(20.0)
    """An open goal angle of this size scores 1."""
    attacker_weight: float = 0.5
    """Score of each attacker that can reach an open region before every opponent."""


def open_regions(world: WorldState, config: OffenseConfig | None = None) -> list[Vec]:
    """Up to region_count spots in the opponent half, clear of opponents, with the widest open
    goal angles, at least region_separation_m apart (best first)."""
    c = config or OffenseConfig()
    field = world.field
    opponents = _rows(r.pos_m for r in world.theirs.values())
    grid = _region_grid(field, c.region_step_m)
    if len(opponents):
        near = np.hypot(grid[:, None, 0] - opponents[None, :, 0], grid[:, None, 1] - opponents[None, :, 1])
        grid = grid[~(near < c.region_opponent_clearance_m).any(axis=1)]
    _, angles = open_shots(grid, opponents, field)
    chosen: list[Vec] = []
    for k in np.argsort(-angles, kind="stable"):  # widest first; equal ones in grid order
        if angles[k] <= 0.0:
            break
        p = grid[k].copy()
        if all(norm(p - q) >= c.region_separation_m for q in chosen):
            chosen.append(p)
        if len(chosen) == c.region_count:
            break
    return chosen


_GRIDS: dict[tuple[Field, float], np.ndarray] = {}


def _region_grid(field: Field, step_m: float) -> np.ndarray:
    """The candidate spots of `open_regions`, x-major (computed once per field and step)."""
    key = (field, step_m)
    if key not in _GRIDS:
        xs = np.arange(step_m / 2.0, field.half_length_m - field.defense_depth_m, step_m)
        ys = np.arange(-field.half_width_m + step_m / 2.0, field.half_width_m, step_m)
        _GRIDS[key] = np.array([(x, y) for x in xs for y in ys], dtype=float).reshape(-1, 2)
    return _GRIDS[key]


@dataclass(frozen=True)
class OffenseView:
    """What one frame's offense scores share: the open regions, and for each of our robots the
    regions it reaches (rest-to-rest) before every opponent."""

    regions: list[Vec]
    first_reach: dict[int, list[int]]


def offense_view(world: WorldState, config: OffenseConfig | None = None) -> OffenseView:
    c = config or OffenseConfig()
    regions = open_regions(world, c)
    theirs = [
        min((rest_to_rest_time(norm(region - o.pos_m), c.limits) for o in world.theirs.values()), default=math.inf)
        for region in regions
    ]
    first_reach = {
        robot_id: [
            i for i, region in enumerate(regions)
            if rest_to_rest_time(norm(region - robot.pos_m), c.limits) < theirs[i]
        ]
        for robot_id, robot in world.ours.items()
    }
    return OffenseView(regions, first_reach)


def available_attackers(view: OffenseView, attacker_ids: Sequence[int]) -> int:
    """How many of attacker_ids can each take a different open region before every opponent
    (maximum matching, small enough for augmenting paths)."""
    owner: dict[int, int] = {}

    def place(robot_id: int, seen: set[int]) -> bool:
        for region in view.first_reach.get(robot_id, []):
            if region in seen:
                continue
            seen.add(region)
            if region not in owner or place(owner[region], seen):
                owner[region] = robot_id
                return True
        return False

    return sum(1 for robot_id in attacker_ids if place(robot_id, set()))


def offense_intensity(
    world: WorldState,
    ball_point_m: Vec,
    attacker_ids: Sequence[int],
    view: OffenseView | None = None,
    config: OffenseConfig | None = None,
) -> float:
    """The paper's intensity score for having the ball at ball_point_m: open goal angle (scaled)
    plus attacker_weight for each attacker that can reach an open region first."""
    return offense_intensities(world, [ball_point_m], [attacker_ids], view, config)[0]


def offense_intensities(
    world: WorldState,
    ball_points_m: Sequence[Vec],
    attacker_sets: Sequence[Sequence[int]],
    view: OffenseView | None = None,
    config: OffenseConfig | None = None,
) -> list[float]:
    """`offense_intensity` for each ball point with its attackers, the open angles in one pass."""
    c = config or OffenseConfig()
    if not ball_points_m:
        return []
    opponents = _rows(r.pos_m for r in world.theirs.values())
    _, angles = open_shots(_rows(ball_points_m), opponents, world.field)
    view = offense_view(world, c) if view is None else view
    return [float(angle) / c.angle_scale_rad + c.attacker_weight * available_attackers(view, attackers)
            for angle, attackers in zip(angles, attacker_sets, strict=True)]
