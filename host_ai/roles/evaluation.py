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
from host_ai.geometry import Vec, angle_of, norm, point_segment_distance, vec, wrap_angle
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
    low_post, high_post = field.goal_posts_m(ours)
    a_low = angle_of(low_post - point_m)
    a_high = angle_of(high_post - point_m)
    centre = angle_of(0.5 * (low_post + high_post) - point_m)
    lo, hi = sorted((wrap_angle(a_low - centre), wrap_angle(a_high - centre)))
    goal_distance = norm(0.5 * (low_post + high_post) - point_m)
    shadows = []
    for b in blockers_m:
        d = norm(b - point_m)
        if d < 1e-6 or d > goal_distance + field.robot_radius_m:
            continue
        half = math.asin(min(1.0, (field.robot_radius_m + field.ball_radius_m) / d))
        mid = wrap_angle(angle_of(b - point_m) - centre)
        shadows.append((mid - half, mid + half))
    free = [(lo, hi)]
    for s_lo, s_hi in shadows:
        nxt = []
        for f_lo, f_hi in free:
            if s_hi <= f_lo or s_lo >= f_hi:
                nxt.append((f_lo, f_hi))
                continue
            if s_lo > f_lo:
                nxt.append((f_lo, s_lo))
            if s_hi < f_hi:
                nxt.append((s_hi, f_hi))
        free = nxt
    if not free:
        return OpenShot(0.5 * (low_post + high_post), 0.0)
    best_lo, best_hi = max(free, key=lambda f: f[1] - f[0])
    direction = centre + 0.5 * (best_lo + best_hi)
    goal_x = float(low_post[0])
    dx = goal_x - float(point_m[0])
    c = math.cos(direction)
    if abs(c) < 1e-9 or dx / c <= 0.0:
        return OpenShot(0.5 * (low_post + high_post), 0.0)
    y = float(point_m[1]) + dx * math.tan(direction)
    return OpenShot(vec(goal_x, y), best_hi - best_lo)


def lane_is_free(start_m: Vec, end_m: Vec, blockers_m: Iterable[Vec], field: Field, margin_m: float = 0.1) -> bool:
    """No robot within its radius + the ball's + margin_m of the straight lane."""
    clearance = field.robot_radius_m + field.ball_radius_m + margin_m
    return all(point_segment_distance(b, start_m, end_m) > clearance for b in blockers_m)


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
    opponents = [r.pos_m for r in world.theirs.values()]
    candidates = []
    for x in np.arange(c.region_step_m / 2.0, field.half_length_m - field.defense_depth_m, c.region_step_m):
        for y in np.arange(-field.half_width_m + c.region_step_m / 2.0, field.half_width_m, c.region_step_m):
            p = vec(x, y)
            if any(norm(p - o) < c.region_opponent_clearance_m for o in opponents):
                continue
            candidates.append((open_shot(p, opponents, field).open_angle_rad, p))
    candidates.sort(key=lambda item: -item[0])
    chosen: list[Vec] = []
    for angle, p in candidates:
        if angle <= 0.0:
            break
        if all(norm(p - q) >= c.region_separation_m for q in chosen):
            chosen.append(p)
        if len(chosen) == c.region_count:
            break
    return chosen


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
    c = config or OffenseConfig()
    opponents = [r.pos_m for r in world.theirs.values()]
    angle = open_shot(ball_point_m, opponents, world.field).open_angle_rad
    view = offense_view(world, c) if view is None else view
    return angle / c.angle_scale_rad + c.attacker_weight * available_attackers(view, attacker_ids)
