"""Role assignment: optimality against brute force, defenders first by threat, hysteresis."""

import itertools

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from host_ai.geometry import vec
from host_ai.roles.assignment import (
    ACTIVE,
    DEFENDER,
    GOALIE,
    AssignmentConfig,
    assign_roles,
    defender_roles,
    min_cost_assignment,
    offensive_roles,
    opponent_threats,
    role_cost,
)
from host_ai.world.state import BallState, RobotState, WorldState

CONFIG = AssignmentConfig()


def _brute_force(cost: np.ndarray) -> float:
    rows, cols = cost.shape
    k = min(rows, cols)
    best = np.inf
    for chosen_rows in itertools.permutations(range(rows), k):
        for chosen_cols in itertools.combinations(range(cols), k):
            best = min(best, sum(cost[r, c] for r, c in zip(chosen_rows, chosen_cols, strict=True)))
    return best


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 5), st.integers(1, 5), st.integers(0, 2**31 - 1))
def test_min_cost_assignment_matches_brute_force(rows, cols, seed):
    cost = np.random.default_rng(seed).uniform(0.0, 10.0, (rows, cols))
    pairs = min_cost_assignment(cost)
    assert len(pairs) == min(rows, cols)
    assert len({r for r, _ in pairs}) == len(pairs) and len({c for _, c in pairs}) == len(pairs)
    assert np.isclose(sum(cost[r, c] for r, c in pairs), _brute_force(cost))


def _random_world(seed: int, n_ours: int, n_theirs: int) -> WorldState:
    rng = np.random.default_rng(seed)

    def spot():
        return vec(rng.uniform(-5.5, 5.5), rng.uniform(-4.0, 4.0))

    ours = {i: RobotState(i, spot(), 0.0) for i in range(n_ours)}
    theirs = {i: RobotState(i, spot(), 0.0) for i in range(n_theirs)}
    return WorldState(0.0, BallState(spot(), vec(0.0, 0.0)), ours, theirs)


def _stage_cost(world, assignment, ids, roles):
    return sum(role_cost(world, r, assignment[r], None, CONFIG) for r in ids if assignment[r] in roles)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(2, 5), st.integers(1, 4))
def test_each_stage_is_optimal_by_brute_force(seed, n_ours, n_theirs):
    world = _random_world(seed, n_ours, n_theirs)
    result = assign_roles(world, goalie_id=0)
    field_ids = [i for i in world.ours if i != 0]
    defenders = [r for r in field_ids if result[r].name == DEFENDER]
    slots = defender_roles(world, len(defenders), CONFIG)
    best_defence = min(
        (sum(role_cost(world, r, slots[j], None, CONFIG) for j, r in enumerate(chosen))
         for chosen in itertools.permutations(field_ids, len(slots))),
        default=0.0,
    )
    got_defence = sum(role_cost(world, r, result[r], None, CONFIG) for r in defenders)
    assert np.isclose(got_defence, best_defence)
    rest = [r for r in field_ids if r not in defenders]
    roles = offensive_roles(world, len(rest), CONFIG)
    best_offence = min(
        sum(role_cost(world, r, roles[j], None, CONFIG) for j, r in enumerate(order))
        for order in itertools.permutations(rest)
    )
    got_offence = sum(role_cost(world, r, result[r], None, CONFIG) for r in rest)
    assert np.isclose(got_offence, best_offence)


def test_every_robot_gets_one_role_and_the_goalie_keeps_its_own():
    world = _random_world(3, 11, 11)
    result = assign_roles(world, goalie_id=4)
    assert set(result) == set(world.ours)
    assert result[4].name == GOALIE
    assert sum(1 for role in result.values() if role.name == ACTIVE) == 1


def test_the_most_threatening_opponent_gets_the_only_defender():
    ball = BallState(vec(-4.0, 0.5), vec(0.0, 0.0))
    ours = {0: RobotState(0, vec(-5.8, 0.0), 0.0), 1: RobotState(1, vec(0.0, 0.0), 0.0),
            2: RobotState(2, vec(1.0, 0.0), 0.0)}
    theirs = {5: RobotState(5, vec(1.0, 3.0), 0.0), 6: RobotState(6, vec(-4.1, 0.5), 0.0),
              7: RobotState(7, vec(-2.0, -3.0), 0.0)}
    world = WorldState(0.0, ball, ours, theirs)
    assert opponent_threats(world)[0][0] == 6
    result = assign_roles(world, goalie_id=0)
    defenders = [role for role in result.values() if role.name == DEFENDER]
    assert len(defenders) == 1 and defenders[0].mark_id == 6
    assert not world.field.in_defense_area(defenders[0].position_m, ours=True)


def test_more_threats_bring_more_defenders():
    calm = _random_world(1, 6, 0)
    crowded = WorldState(
        0.0, BallState(vec(-3.0, 0.0), vec(0, 0)), calm.ours,
        {i: RobotState(i, vec(-3.5 + 0.3 * i, -2.0 + i), 0.0) for i in range(4)},
    )
    count = lambda result: sum(1 for role in result.values() if role.name == DEFENDER)  # noqa: E731
    assert count(assign_roles(calm, goalie_id=0)) == 0
    assert count(assign_roles(crowded, goalie_id=0)) >= 3


def test_a_near_tie_keeps_last_frames_roles():
    ball = BallState(vec(0.0, 0.0), vec(0.0, 0.0))
    ours = {1: RobotState(1, vec(-1.0, 0.0), 0.0), 2: RobotState(2, vec(-1.05, 0.0), 0.0)}
    world = WorldState(0.0, ball, ours, {})
    first = assign_roles(world)
    assert first[1].name == ACTIVE
    swapped = {1: first[2], 2: first[1]}
    assert assign_roles(world, previous=swapped)[2].name == ACTIVE


def test_active_goes_to_the_robot_the_rolling_ball_comes_to():
    ball = BallState(vec(0.0, 0.0), vec(2.5, 0.0), 0.64 * 2.5)
    ours = {1: RobotState(1, vec(-1.0, 0.0), 0.0), 2: RobotState(2, vec(3.0, 0.0), 0.0)}
    result = assign_roles(WorldState(0.0, ball, ours, {}))
    assert result[2].name == ACTIVE


def test_a_marked_opponent_stays_marked_against_a_slightly_bigger_threat():
    ball = BallState(vec(2.0, 0.0), vec(0.0, 0.0))
    ours = {1: RobotState(1, vec(0.0, 0.0), 0.0), 2: RobotState(2, vec(1.0, 0.0), 0.0)}
    theirs = {5: RobotState(5, vec(-3.0, 2.0), 0.0), 6: RobotState(6, vec(-3.05, -2.0), 0.0)}
    world = WorldState(0.0, ball, ours, theirs)
    first = [role for role in assign_roles(world).values() if role.name == DEFENDER]
    assert len(first) == 1
    other = 5 if first[0].mark_id == 6 else 6
    previous = {1: defender_roles(world, 2, CONFIG)[[r.mark_id for r in defender_roles(world, 2, CONFIG)].index(other)]}
    kept = [role for role in assign_roles(world, previous=previous).values() if role.name == DEFENDER]
    assert kept[0].mark_id == other


def test_no_ball_and_no_opponents_still_gives_every_robot_a_role():
    ours = {i: RobotState(i, vec(float(i), 0.0), 0.0) for i in range(4)}
    result = assign_roles(WorldState(0.0, None, ours, {}), goalie_id=3)
    assert set(result) == set(ours) and result[3].name == GOALIE
