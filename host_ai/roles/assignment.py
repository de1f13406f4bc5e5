"""Role assignment (MRL 2020, 2.2): the goalie keeps its robot; defenders come first, one slot per
threatening opponent in order of threat; the remaining robots take the offensive roles (Active,
Supporter, Attackers) by minimum total cost with scipy's linear_sum_assignment. A cost is the
straight-line rest-to-rest time to the role's spot (the moving ball's future spot for Active),
less a bonus for keeping last frame's role.

It decides who does what and where each positional role stands; it does not move anyone.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from host_ai.geometry import Vec, norm, unit
from host_ai.roles.evaluation import OffenseConfig, open_regions, open_shots
from host_ai.skills.motion import MotionLimits, rest_to_rest_times
from host_ai.world.state import WorldState

GOALIE = "goalie"
DEFENDER = "defender"
ACTIVE = "active"
SUPPORTER = "supporter"
ATTACKER = "attacker"


@dataclass(frozen=True)
class Role:
    name: str
    position_m: Vec
    """Where the role stands (the ball for Active)."""
    mark_id: int | None = None
    """The opponent a defender covers."""


@dataclass(frozen=True)
class AssignmentConfig:
    limits: MotionLimits = MotionLimits()
    min_defenders: int = 1
    max_defenders: int = 4
    threat_threshold: float = 0.35
    mark_distance_m: float = 0.5
    supporter_distance_m: float = 1.5
    keep_role_bonus_s: float = 0.3
    keep_mark_bonus: float = 0.1
    """Threat added to an opponent that was marked last frame (hysteresis on who is marked)."""
    offense: OffenseConfig = OffenseConfig()


def opponent_threats(
    world: WorldState, marked: Iterable[int] = (), keep_bonus: float = 0.0
) -> list[tuple[int, float]]:
    """Opponents by threat, highest first: nearness to our goal, its open angle, and the ball;
    opponents in `marked` (marked last frame) get keep_bonus so marks do not flicker."""
    marked = set(marked)
    field = world.field
    goal = field.our_goal_m
    ours = [r.pos_m for r in world.ours.values()]
    threats = []
    points = np.array([r.pos_m for r in world.theirs.values()], dtype=float).reshape(-1, 2)
    _, angles = open_shots(points, np.array(ours, dtype=float).reshape(-1, 2), field, ours=True)
    for (robot_id, robot), angle in zip(world.theirs.items(), angles, strict=True):
        nearness = max(0.0, 1.0 - norm(robot.pos_m - goal) / field.length_m)
        ball_term = 0.0
        if world.ball is not None:
            ball_term = math.exp(-norm(world.ball.pos_m - robot.pos_m) / 1.0)
        bonus = keep_bonus if robot_id in marked else 0.0
        threats.append((robot_id, 0.5 * nearness + float(angle) / math.radians(40.0) * 0.3 + 0.4 * ball_term + bonus))
    threats.sort(key=lambda item: (-item[1], item[0]))
    return threats


def defender_roles(
    world: WorldState, count: int, config: AssignmentConfig, threats: Sequence[tuple[int, float]] | None = None
) -> list[Role]:
    """One defender spot per threat, in threat order: between the opponent and our goal."""
    field = world.field
    goal = field.our_goal_m
    roles = []
    for robot_id, _ in (opponent_threats(world) if threats is None else threats)[:count]:
        opponent = world.theirs[robot_id].pos_m
        to_goal = goal - opponent
        spot = opponent + unit(to_goal) * min(config.mark_distance_m, 0.5 * norm(to_goal))
        spot = field.push_out_of_defense_area(spot, ours=True, margin_m=field.robot_radius_m)
        roles.append(Role(DEFENDER, spot, robot_id))
    return roles


def offensive_roles(world: WorldState, count: int, config: AssignmentConfig) -> list[Role]:
    """Active first, then Supporter, then Attackers on the open regions."""
    if count <= 0:
        return []
    field = world.field
    ball = world.ball.pos_m if world.ball is not None else np.zeros(2)
    roles = [Role(ACTIVE, ball.copy())]
    if count >= 2:
        back = unit(field.our_goal_m - ball) * config.supporter_distance_m
        roles.append(Role(SUPPORTER, field.clamp(ball + back, field.robot_radius_m)))
    regions = open_regions(world, config.offense)
    for i in range(count - len(roles)):
        if i < len(regions):
            spot = regions[i]
        else:
            spot = field.clamp(ball + np.array([1.0 + i, (-1.0) ** i * 1.5]), field.robot_radius_m)
        roles.append(Role(ATTACKER, spot))
    return roles


def min_cost_assignment(cost: np.ndarray) -> list[tuple[int, int]]:
    """Rows (robots) matched to columns (roles) with the least total cost; every row gets a
    column when there are at least as many columns, and vice versa."""
    rows, cols = linear_sum_assignment(np.asarray(cost, dtype=float))
    return [(int(r), int(c)) for r, c in zip(rows, cols, strict=True)]


def role_cost(world: WorldState, robot_id: int, role: Role, previous: Mapping[int, Role] | None, config: AssignmentConfig) -> float:
    """Seconds for robot_id to reach the role's spot (for Active, the ball where it will be when
    the robot gets there), minus the bonus for keeping its role."""
    return float(role_costs(world, [robot_id], [role], previous, config)[0, 0])


def role_costs(world: WorldState, robot_ids: Sequence[int], roles: Sequence[Role],
               previous: Mapping[int, Role] | None, config: AssignmentConfig) -> np.ndarray:
    """`role_cost` of every robot (rows) for every role (columns), in one pass per column kind."""
    limits = config.limits
    here = np.array([world.ours[r].pos_m for r in robot_ids], dtype=float).reshape(-1, 2)
    spots = np.array([role.position_m for role in roles], dtype=float).reshape(-1, 2)
    distance = np.hypot(here[:, None, 0] - spots[None, :, 0], here[:, None, 1] - spots[None, :, 1])
    cost = rest_to_rest_times(distance, limits)
    for j, role in enumerate(roles):
        if role.name == ACTIVE and world.ball is not None and len(robot_ids):
            spot = np.broadcast_to(spots[j], here.shape)
            for _ in range(2):  # the ball where it will be when each robot gets there
                reach = np.minimum(3.0, rest_to_rest_times(np.hypot(*(spot - here).T), limits))
                spot, _ = world.ball.predict(reach)
                spot = np.asarray(spot, dtype=float).reshape(here.shape)
            cost[:, j] = rest_to_rest_times(np.hypot(*(spot - here).T), limits)
        if previous is not None:
            for i, robot_id in enumerate(robot_ids):
                old = previous.get(robot_id)
                if old is not None and old.name == role.name and old.mark_id == role.mark_id:
                    cost[i, j] -= config.keep_role_bonus_s
    return cost


def _assign(world, robot_ids: Sequence[int], roles: Sequence[Role], previous, config) -> dict[int, Role]:
    if not robot_ids or not roles:
        return {}
    cost = role_costs(world, robot_ids, roles, previous, config)
    return {robot_ids[i]: roles[j] for i, j in min_cost_assignment(cost)}


def assign_roles(
    world: WorldState,
    goalie_id: int | None = None,
    previous: Mapping[int, Role] | None = None,
    config: AssignmentConfig | None = None,
) -> dict[int, Role]:
    """Every robot of ours in the world -> its Role for this frame."""
    c = config or AssignmentConfig()
    result: dict[int, Role] = {}
    field_ids = sorted(world.ours)
    if goalie_id is not None and goalie_id in world.ours:
        result[goalie_id] = Role(GOALIE, world.field.our_goal_m + np.array([world.field.robot_radius_m, 0.0]))
        field_ids.remove(goalie_id)
    if not field_ids:
        return result
    marked = [role.mark_id for role in (previous or {}).values() if role.mark_id is not None]
    threats = opponent_threats(world, marked, c.keep_mark_bonus)
    threatening = sum(1 for _, threat in threats if threat >= c.threat_threshold)
    n_defenders = max(c.min_defenders, min(c.max_defenders, threatening))
    n_defenders = min(n_defenders, len(world.theirs), len(field_ids) - 1)
    defenders = _assign(world, field_ids, defender_roles(world, n_defenders, c, threats), previous, c)
    result.update(defenders)
    rest = [r for r in field_ids if r not in defenders]
    result.update(_assign(world, rest, offensive_roles(world, len(rest), c), previous, c))
    return result
