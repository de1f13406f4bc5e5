import math

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from host_ai.field import Field
from host_ai.planning.geometry import Scene
from host_ai.planning.parabola import (
    Parabolas,
    ParabolaSettings,
    arc_bounding_boxes,
    arcs_clearance_ok,
    arcs_free,
    arcs_miss_rects,
    best_parabola,
    best_parabolas,
    candidate_points,
    through_four,
)

coordinate = st.floats(-6.0, 6.0, allow_nan=False)
point = st.tuples(coordinate, coordinate)


def _cross(o, a, b):
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _triangle_area(a, b, c):
    return abs(_cross(a, b, c)) / 2


def _in_convex_position(points, margin):
    """Every point is a hull vertex, clear of the triangle of the other three by `margin` area."""
    for k in range(4):
        others = [points[j] for j in range(4) if j != k]
        whole = _triangle_area(*others)
        parts = sum(_triangle_area(points[k], others[i], others[(i + 1) % 3]) for i in range(3))
        if parts - whole < margin:
            return False
    return True


def _residuals(arcs, index, points):
    one = arcs.take(np.array([index]))
    x, y = one.local(np.array(points, dtype=float))
    return np.abs(y - (one.k1[:, None] * x + one.k2[:, None] * x * x))[0]


def _well_conditioned(points):
    gaps = [math.dist(a, b) for i, a in enumerate(points) for b in points[i + 1 :]]
    areas = [_triangle_area(*(points[j] for j in range(4) if j != k)) for k in range(4)]
    return min(gaps) > 0.3 and min(areas) > 0.3


def _distinct_axis_orientations(points):
    """How many roots of A t^2 + B t + C = 0 put the four points at distinct x' (a graph)."""
    p1, p2, start, target = (np.array(p) for p in points)
    chord = target - start
    length = np.hypot(*chord)
    u = chord / length
    n = np.array([-u[1], u[0]])
    local = [((p - start) @ u / length, (p - start) @ n / length) for p in (p1, p2, start, target)]
    (x1, y1), (x2, y2) = local[0], local[1]
    coefficients = [
        y1 * y2 * (y2 - y1),
        2 * y1 * y2 * (x2 - x1),
        y1 * x2 * (x2 - 1) - y2 * x1 * (x1 - 1),
    ]
    count = 0
    for t in np.roots(coefficients):
        if abs(t.imag) > 1e-9:
            continue
        theta = math.atan(t.real)
        xs = sorted(x * math.cos(theta) + y * math.sin(theta) for x, y in local)
        count += min(b - a for a, b in zip(xs[:-1], xs[1:], strict=True)) > 0.05
    return count


@settings(max_examples=300, deadline=None)
@given(st.tuples(point, point, point, point))
def test_both_parabolas_pass_through_four_points_in_convex_position(points):
    assume(_well_conditioned(points) and _in_convex_position(points, 0.3))
    p1, p2, start, target = (np.array(p) for p in points)
    arcs, valid = through_four(p1[None], p2[None], start, target)
    # Two points at (nearly) the same x' or p1p2 parallel to start-target (A = 0) lose a root;
    # every other convex set has two. Whatever is returned passes through all four points.
    if _distinct_axis_orientations(points) == 2:
        assert valid.sum() == 2
    for index in np.flatnonzero(valid):
        assert _residuals(arcs, index, points).max() < 1e-9


def test_two_parabolas_for_a_generic_convex_set():
    points = ((0.3, 1.1), (2.2, 1.7), (0.0, 0.0), (3.0, 0.2))
    assert _in_convex_position(points, 0.1)
    arcs, valid = through_four(
        np.array([points[0]]), np.array([points[1]]), np.array(points[2]), np.array(points[3])
    )
    assert valid.sum() == 2


@settings(max_examples=200, deadline=None)
@given(st.tuples(point, point, point), st.floats(0.05, 0.9), st.floats(0.05, 0.9))
def test_no_parabola_when_a_point_is_inside_the_triangle_of_the_others(corners, wa, wb):
    assume(_triangle_area(*corners) > 0.5 and wa + wb < 0.95)
    a, b, c = (np.array(p) for p in corners)
    inner = a + wa * (b - a) + wb * (c - a)
    for order in ((inner, a, b, c), (a, inner, b, c), (a, b, inner, c), (a, b, c, inner)):
        _, valid = through_four(order[0][None], order[1][None], order[2], order[3])
        assert not valid.any()


@settings(max_examples=200, deadline=None)
@given(
    st.floats(-3.0, 3.0),
    st.floats(-2.0, 2.0).filter(lambda k: abs(k) > 1e-6 or k == 0.0),
    st.floats(0.01, 10.0),
    st.floats(0.0, 1.0),
)
def test_arc_length_matches_numerical_integration(k1, k2, x_end, fraction):
    arcs = Parabolas(
        np.zeros((1, 2)),
        np.array([[1.0, 0.0]]),
        np.array([[0.0, 1.0]]),
        np.array([k1]),
        np.array([k2]),
        np.array([x_end]),
    )
    x0 = fraction * x_end
    closed = arcs.arc_length(np.array([x0]), np.array([x_end]))[0]
    numeric, _ = quad(
        lambda x: math.sqrt(1 + (k1 + 2 * k2 * x) ** 2),
        x0,
        x_end,
        epsabs=1e-13,
        epsrel=1e-13,
        limit=200,
    )
    assert abs(closed - numeric) < 1e-9


def _random_arcs(rng, count):
    start = rng.uniform(-3, 3, (count, 2))
    heading = rng.uniform(-np.pi, np.pi, count)
    axis_x = np.stack([np.cos(heading), np.sin(heading)], axis=1)
    axis_y = np.stack([-axis_x[:, 1], axis_x[:, 0]], axis=1)
    return Parabolas(
        start,
        axis_x,
        axis_y,
        rng.uniform(-1.5, 1.5, count),
        rng.uniform(-0.8, 0.8, count),
        rng.uniform(0.5, 6.0, count),
    )


def _dense_points(arcs, samples=20_001):
    x = np.linspace(0.0, 1.0, samples)[None, :] * arcs.x_end[:, None]
    return arcs.points(x)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_arc_clearance_agrees_with_dense_distance(seed):
    rng = np.random.default_rng(seed)
    arcs = _random_arcs(rng, 8)
    centres = rng.uniform(-6, 6, (12, 2))
    radii = rng.uniform(0.1, 1.5, 12)
    ok = arcs_clearance_ok(arcs, centres, radii)
    dense = _dense_points(arcs)
    gaps = np.hypot(*(dense[:, :, None, :] - centres[None, None]).transpose(3, 0, 1, 2)).min(axis=1)
    margin = gaps - radii[None, :]
    # Dense sampling overestimates the distance by at most ~1e-6 here; skip grazing cases.
    decided = np.abs(margin).min(axis=1) > 1e-4
    assert np.array_equal(ok[decided], (margin > 0).all(axis=1)[decided])


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_arc_bounding_box_and_rectangle_checks_agree_with_dense_points(seed):
    rng = np.random.default_rng(seed)
    arcs = _random_arcs(rng, 16)
    corner = rng.uniform(-5, 3, 2)
    rect = np.concatenate([corner, corner + rng.uniform(0.5, 3.0, 2)])[None, :]
    dense = _dense_points(arcs)
    box = arc_bounding_boxes(arcs)
    assert np.allclose(box[:, :2], dense.min(axis=1), atol=1e-6)
    assert np.allclose(box[:, 2:], dense.max(axis=1), atol=1e-6)
    inside = (
        (dense[..., 0] > rect[0, 0])
        & (dense[..., 0] < rect[0, 2])
        & (dense[..., 1] > rect[0, 1])
        & (dense[..., 1] < rect[0, 3])
    ).any(axis=1)
    assert not (arcs_miss_rects(arcs, rect) & inside).any()


def test_candidate_points_are_the_centres_of_large_grid_cells():
    start, target = np.array([0.0, 0.0]), np.array([4.0, 0.0])
    # One obstacle at x = 2, y = 1 in the start->target frame; one behind the start is ignored.
    centres = np.array([[2.0, 1.0], [-1.0, 0.5]])
    points = candidate_points(start, target, centres, np.array([0.25, 0.25]), 0.5, 3.0)
    # x lines 0, 2, 4; y lines -1, 0, 1, 2 (outer lines 2 r + C = 1 beyond): two columns of three.
    expected = {(x, y) for x in (1.0, 3.0) for y in (-0.5, 0.5, 1.5)}
    assert {tuple(np.round(p, 9)) for p in points} == expected


def test_candidate_points_follow_the_start_to_target_frame():
    start, target = np.array([1.0, 1.0]), np.array([1.0, 5.0])
    points = candidate_points(start, target, np.array([[0.0, 3.0]]), np.array([0.0]), 0.5, 3.0)
    # The frame's +y is world -x here: an obstacle at world x = 0 is at frame y = +1, so the
    # y lines are -0.5, 0, 1, 1.5 and the cells' centres at frame y -0.25, 0.5, 1.25.
    assert {tuple(np.round(p, 9)) for p in points} == {
        (x, y) for y in (2.0, 4.0) for x in (1.25, 0.5, -0.25)
    }


def test_best_parabola_goes_round_an_obstacle_on_the_line():
    field = Field()
    scene = Scene.build(field, np.array([[0.0, 0.0]]), np.array([0.5]))
    start, target = np.array([-3.0, 0.0]), np.array([3.0, 0.0])
    arc = best_parabola(start, target, np.zeros(2), 3.0, scene, ParabolaSettings())
    assert arc is not None
    points = arc.polylines(0.05)[0]
    assert np.allclose(points[0], start) and np.allclose(points[-1], target, atol=1e-9)
    assert np.hypot(*points.T).min() >= 0.5
    assert arcs_free(arc, scene)[0]


def test_best_parabola_prefers_the_side_the_robot_already_moves_to():
    scene = Scene.build(Field(), np.array([[0.0, 0.0]]), np.array([0.5]))
    start, target = np.array([-3.0, 0.0]), np.array([3.0, 0.0])
    for vy in (2.0, -2.0):
        arc = best_parabola(start, target, np.array([1.0, vy]), 3.0, scene, ParabolaSettings())
        assert np.sign(arc.tangent_start()[0, 1]) == np.sign(vy)


def test_no_parabola_when_every_arc_would_leave_the_field():
    field = Field(length_m=6.0, width_m=0.8, defense_depth_m=0.0, defense_width_m=0.0)
    scene = Scene.build(field, np.array([[0.0, 0.0]]), np.array([0.39]))
    arc = best_parabola(
        np.array([-2.5, 0.0]), np.array([2.5, 0.0]), np.zeros(2), 3.0, scene, ParabolaSettings()
    )
    assert arc is None


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_masked_arc_checks_agree_with_each_arc_checked_without_its_ignored_discs(seed):
    rng = np.random.default_rng(seed)
    arcs = _random_arcs(rng, 12)
    scene = Scene.build(
        Field(),
        rng.uniform(-6, 4.5, (10, 2)),
        rng.uniform(0.1, 1.0, 10),
        Field().defense_areas(0.09),
    )
    ignored = rng.random((12, 10)) < 0.3
    masked = arcs_free(arcs, scene, 0.05, ignored)
    for i in range(12):
        alone = arcs_free(
            arcs.take(np.array([i])), scene.without_discs(np.flatnonzero(ignored[i])), 0.05
        )
        assert masked[i] == alone[0]


def test_an_arc_verdict_does_not_depend_on_the_arcs_checked_with_it():
    rng = np.random.default_rng(5)
    arcs = _random_arcs(rng, 40)
    scene = Scene.build(Field(), np.zeros((0, 2)), np.zeros(0), Field().defense_areas(0.09))
    together = arcs_free(arcs, scene, 0.05)
    alone = [arcs_free(arcs.take(np.array([i])), scene, 0.05)[0] for i in range(40)]
    assert together.tolist() == alone


def test_ignored_obstacle_on_the_line_leaves_the_best_parabola_unchanged_by_it():
    centres = np.array([[0.0, 0.0], [0.0, 0.6]])
    scene = Scene.build(Field(), centres, np.array([0.18, 0.18]))
    start, target, still = np.array([-3.0, 0.0]), np.array([3.0, 0.0]), np.zeros(2)
    ignored = np.array([[False, True]])
    best = best_parabolas(
        start[None], target[None], still[None], 3.0, scene, ParabolaSettings(), 0.05, ignored
    )[0]
    reference = best_parabola(
        start, target, still, 3.0, scene.without_discs((1,)), ParabolaSettings(), 0.05
    )
    assert best is not None and reference is not None
    assert np.allclose(best.k2, reference.k2) and np.allclose(best.axis_x, reference.axis_x)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(0.01, 0.5))
def test_polylines_of_many_arcs_keep_the_spacing_and_end_at_the_arc_ends(seed, spacing):
    arcs = _random_arcs(np.random.default_rng(seed), 6)
    ends = arcs.points(np.stack([np.zeros(6), arcs.x_end], axis=1))
    for k, points in enumerate(arcs.polylines(spacing)):
        assert np.hypot(*np.diff(points, axis=0).T).max() <= spacing
        assert np.array_equal(points[[0, -1]], ends[k])
