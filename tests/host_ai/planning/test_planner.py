import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from host_ai.field import ROBOT_RADIUS_M, Field
from host_ai.planning.evaluation import VisibilityGraph, random_scene
from host_ai.planning.geometry import Scene
from host_ai.planning.planner import HybridPlanner, Limits, PlanRobot

from .exact import path_violations

FIELD = Field()
LIMITS = Limits(3.0, 3.0)
DT = 0.016


def _robot(pos, target, vel=(0.0, 0.0), robot_id=1, allow=False):
    return PlanRobot(
        robot_id, np.array(pos, float), np.array(vel, float), np.array(target, float), allow
    )


def _check(plan, obstacles, allow=False):
    """Exact violations of the returned path; an escape is checked from where it is out."""
    rects = [] if allow else FIELD.defense_areas(ROBOT_RADIUS_M)
    path = plan.path
    if plan.escaped:
        scene = Scene.build(FIELD, obstacles[:, :2], obstacles[:, 2], None if allow else rects)
        path = path[np.argmax(scene.points_free(path)) :]
    rects = [] if allow else rects.tolist()
    return path_violations(path.tolist(), obstacles.tolist(), rects, FIELD.bounds.tolist())


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_every_returned_path_is_collision_free_on_random_scenes(seed):
    scene = random_scene(seed)
    planner = HybridPlanner()
    rng = np.random.default_rng(seed)
    for start, target in zip(scene.starts, scene.targets, strict=True):
        vel = rng.uniform(-2, 2, 2)
        plan = planner.plan(FIELD, scene.obstacles, _robot(start, target, vel), LIMITS, DT)
        if plan.method == "none":
            continue
        assert _check(plan, scene.obstacles) == []
        assert np.allclose(plan.path[0], start) and np.allclose(plan.path[-1], target)
        steps = np.hypot(*np.diff(plan.path, axis=0).T)
        assert steps.max() <= 0.05 + 1e-12
        assert plan.length_m == pytest.approx(steps.sum())


def test_paths_are_at_least_as_long_as_the_visibility_graph_bound():
    scene = random_scene(7)
    planner = HybridPlanner()
    check = Scene.build(
        FIELD, scene.obstacles[:, :2], scene.obstacles[:, 2], FIELD.defense_areas(ROBOT_RADIUS_M)
    )
    graph = VisibilityGraph(check)
    for start, target in zip(scene.starts, scene.targets, strict=True):
        plan = planner.plan(FIELD, scene.obstacles, _robot(start, target), LIMITS, DT)
        assert plan.length_m >= graph.shortest_length(start, target) - 1e-9


def test_clear_line_is_planned_straight_with_the_bang_bang_eta():
    plan = HybridPlanner().plan(
        FIELD, np.array([[0.0, 3.0, 0.18]]), _robot([-4, 0], [4, 0]), LIMITS, DT
    )
    assert plan.method == "straight"
    assert plan.eta_s == pytest.approx(8 / 3 + 1)
    assert plan.cmd_vel == pytest.approx([3.0 * DT, 0.0])


def test_obstacle_on_the_line_gives_a_parabola():
    obstacles = np.array([[0.0, 0.0, 0.18]])
    plan = HybridPlanner().plan(FIELD, obstacles, _robot([-4, 0], [4, 0]), LIMITS, DT)
    assert plan.method == "parabola"
    assert _check(plan, obstacles) == []
    assert plan.eta_s > 8 / 3 + 1


def test_a_wall_with_a_gap_falls_back_to_errt():
    wall = np.array([[0.0, y, 0.18] for y in np.arange(-4.5, 4.6, 0.3) if abs(y - 3.0) > 0.5])
    plan = HybridPlanner().plan(FIELD, wall, _robot([-3, -3], [3, -3]), LIMITS, DT)
    assert plan.method == "errt"
    assert _check(plan, wall) == []
    assert plan.path[:, 1].max() > 2.5  # through the gap near y = 3


def test_robot_without_the_flag_keeps_out_of_the_defense_areas():
    plan = HybridPlanner().plan(
        FIELD, np.zeros((0, 3)), _robot([-3.5, -2.5], [-3.5, 2.5]), LIMITS, DT
    )
    assert plan.method == "straight"
    plan = HybridPlanner().plan(
        FIELD, np.zeros((0, 3)), _robot([-4.5, -2.5], [-4.5, 2.5]), LIMITS, DT
    )
    assert plan.method != "straight" and _check(plan, np.zeros((0, 3))) == []


def test_goalkeeper_may_cross_its_defense_area():
    plan = HybridPlanner().plan(
        FIELD, np.zeros((0, 3)), _robot([-5.5, -1.0], [-5.5, 1.0], allow=True), LIMITS, DT
    )
    assert plan.method == "straight" and not plan.target_blocked


def test_target_inside_the_defense_area_is_moved_to_its_edge():
    plan = HybridPlanner().plan(FIELD, np.zeros((0, 3)), _robot([0.0, 0.0], [5.0, 0.0]), LIMITS, DT)
    assert plan.target_blocked
    assert plan.path[-1] == pytest.approx([6.0 - 1.8 - ROBOT_RADIUS_M - 1e-3, 0.0])


def test_start_inside_an_obstacle_leaves_it_radially_and_is_flagged():
    obstacles = np.array([[0.0, 0.0, 0.18]])
    plan = HybridPlanner().plan(FIELD, obstacles, _robot([0.05, 0.0], [0.0, 3.0]), LIMITS, DT)
    assert plan.escaped and plan.method != "none"
    first_out = next(p for p in plan.path if np.hypot(*p) >= 0.18)
    assert first_out[1] == pytest.approx(0.0, abs=1e-9)  # straight out along +x, the nearest way
    assert _check(plan, obstacles) == []


def test_enclosed_target_gives_no_plan_and_a_braking_command():
    ring = np.array(
        [[3 + 0.5 * np.cos(a), 3 + 0.5 * np.sin(a), 0.18] for a in np.linspace(0, 2 * np.pi, 24)]
    )
    plan = HybridPlanner().plan(FIELD, ring, _robot([-3, -3], [3, 3], vel=(1.0, 0.0)), LIMITS, DT)
    assert plan.method == "none"
    assert plan.cmd_vel == pytest.approx([1.0 - 3.0 * DT, 0.0])


def test_waypoint_cache_keeps_nodes_of_the_last_errt_path():
    wall = np.array([[0.0, y, 0.18] for y in np.arange(-4.5, 4.6, 0.3) if abs(y - 3.0) > 0.5])
    planner = HybridPlanner()
    planner.plan(FIELD, wall, _robot([-3, -3], [3, -3], robot_id=5), LIMITS, DT)
    assert len(planner.cache.points(5)) > 0
    assert len(planner.cache.points(6)) == 0


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_a_batch_plans_like_one_robot_at_a_time(seed):
    scene = random_scene(seed)
    robots = [
        _robot(s, t, robot_id=k, allow=(k == 0))
        for k, (s, t) in enumerate(zip(scene.starts, scene.targets, strict=True))
    ]
    together = HybridPlanner().plan_batch(FIELD, scene.obstacles, robots, LIMITS, DT)
    alone = HybridPlanner()
    for robot, plan in zip(robots, together, strict=True):
        single = alone.plan(FIELD, scene.obstacles, robot, LIMITS, DT)
        assert plan.robot_id == robot.robot_id
        if "errt" not in (plan.method, single.method):  # ERRT draws differ with the order
            assert plan.method == single.method
            assert np.allclose(plan.path, single.path)
            assert np.allclose(plan.cmd_vel, single.cmd_vel)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_starts_inside_obstacles_escape_and_then_stay_clear(seed):
    scene = random_scene(seed)
    rng = np.random.default_rng(seed)
    planner = HybridPlanner()
    for k, target in enumerate(scene.targets[:4]):
        x, y, r = scene.obstacles[k]
        angle = rng.uniform(0, 2 * np.pi)
        start = np.clip(
            [x + 0.5 * r * np.cos(angle), y + 0.5 * r * np.sin(angle)], [-6, -4.5], [6, 4.5]
        )
        plan = planner.plan(FIELD, scene.obstacles, _robot(start, target), LIMITS, DT)
        assert plan.escaped
        if plan.method != "none":
            assert _check(plan, scene.obstacles) == []


def _team_as_obstacles(scene, body_m=0.18):
    """The scene's obstacles followed by one disc per robot at its start (the whole team)."""
    bodies = np.column_stack([scene.starts, np.full(len(scene.starts), body_m)])
    return np.vstack([scene.obstacles, bodies])


def test_a_robot_ignoring_its_own_body_gets_a_normal_plan():
    obstacles = np.array([[0.0, 3.0, 0.18], [-4.0, 0.0, 0.18]])  # the second is the robot itself
    robot = _robot([-4.0, 0.0], [4.0, 0.0])
    own = PlanRobot(1, robot.pos, robot.vel, robot.target, ignore=(1,))
    trapped = HybridPlanner().plan(FIELD, obstacles, robot, LIMITS, DT)
    plan = HybridPlanner().plan(FIELD, obstacles, own, LIMITS, DT)
    assert trapped.escaped
    assert plan.method == "straight" and not plan.escaped
    assert plan.eta_s == pytest.approx(8 / 3 + 1)


def test_an_ignored_obstacle_on_the_line_does_not_bend_the_path():
    obstacles = np.array([[0.0, 0.0, 0.18]])
    robot = PlanRobot(1, np.array([-4.0, 0.0]), np.zeros(2), np.array([4.0, 0.0]), ignore=(0,))
    assert HybridPlanner().plan(FIELD, obstacles, robot, LIMITS, DT).method == "straight"


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_team_batch_with_ignore_lists_stays_clear_of_every_obstacle_it_does_not_ignore(seed):
    scene = random_scene(seed)
    obstacles = _team_as_obstacles(scene)
    own = len(scene.obstacles)
    rng = np.random.default_rng(seed)
    robots = [
        PlanRobot(k, s, rng.uniform(-2, 2, 2), t, k == 0, (own + k,))
        for k, (s, t) in enumerate(zip(scene.starts, scene.targets, strict=True))
    ]
    plans = HybridPlanner().plan_batch(FIELD, obstacles, robots, LIMITS, DT)
    for k, (robot, plan) in enumerate(zip(robots, plans, strict=True)):
        applies = np.delete(obstacles, own + k, axis=0)
        inside = np.hypot(*(applies[:, :2] - robot.pos).T) < applies[:, 2]
        assert plan.escaped == bool(inside.any())
        if plan.method == "none":
            continue
        assert _check(plan, applies, allow=robot.allow_defense_area) == []
        assert np.hypot(*np.diff(plan.path, axis=0).T).max() <= 0.05 + 1e-12


@settings(max_examples=10, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_a_team_batch_with_ignore_lists_plans_like_one_robot_at_a_time(seed):
    scene = random_scene(seed)
    obstacles = _team_as_obstacles(scene)
    own = len(scene.obstacles)
    robots = [
        PlanRobot(k, s, np.zeros(2), t, False, (own + k,))
        for k, (s, t) in enumerate(zip(scene.starts, scene.targets, strict=True))
    ]
    together = HybridPlanner().plan_batch(FIELD, obstacles, robots, LIMITS, DT)
    alone = HybridPlanner()
    for robot, plan in zip(robots, together, strict=True):
        single = alone.plan(
            FIELD,
            np.delete(obstacles, own + robot.robot_id, axis=0),
            PlanRobot(robot.robot_id, robot.pos, robot.vel, robot.target),
            LIMITS,
            DT,
        )
        if "errt" not in (plan.method, single.method):
            assert plan.method == single.method
            assert np.allclose(plan.path, single.path)


ZONE = np.array([[-1.0, -1.0, 1.0, 1.0]])  # a forbidden square across the straight line


def test_a_batch_zone_is_kept_out_of_by_every_robot_that_does_not_ignore_it():
    planner = HybridPlanner()
    plans = planner.plan_batch(FIELD, np.zeros((0, 3)), [_robot([-3.0, 0.0], [3.0, 0.0])], LIMITS, DT, zones=ZONE)
    scene = Scene.build(FIELD, np.zeros((0, 2)), np.zeros(0), ZONE)
    assert plans[0].method != "straight"
    assert scene.segments_free(plans[0].path[:-1], plans[0].path[1:]).all()


def test_a_robot_listing_a_zone_in_ignore_zones_goes_straight_through_it():
    robot = PlanRobot(1, np.array([-3.0, 0.0]), np.zeros(2), np.array([3.0, 0.0]), ignore_zones=(0,))
    other = _robot([-3.0, 2.0], [3.0, -0.5], robot_id=2)
    plans = HybridPlanner().plan_batch(FIELD, np.zeros((0, 3)), [robot, other], LIMITS, DT, zones=ZONE)
    assert plans[0].method == "straight" and plans[1].method != "straight"


def test_a_start_inside_a_zone_and_a_disc_that_overlap_still_escapes():
    zone = np.array([[3.8, -2.2, 6.4, 2.2]])
    ball = np.array([[4.16, -0.68, 0.74]])  # a ball's circle across the zone's edge
    plan = HybridPlanner().plan_batch(FIELD, ball, [_robot([4.27, -1.15], [3.3, -0.5])], LIMITS, DT, zones=zone)[0]
    assert plan.escaped and plan.method != "none"
