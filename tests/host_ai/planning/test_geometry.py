import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from host_ai.field import Field
from host_ai.planning.geometry import (
    Scene,
    escape_point,
    polyline_length,
    resample_polyline,
    resample_polylines,
)

from .exact import point_segment_distance, segment_enters_rect


def _scene(centres=((0.0, 0.0),), radii=(0.5,), rects=None):
    return Scene.build(Field(), np.array(centres), np.array(radii), rects)


def test_defense_areas_are_at_the_goal_lines_and_grown_by_the_margin():
    areas = Field().defense_areas(0.1)
    assert np.allclose(areas[0], [-6.1, -1.9, -4.1, 1.9])
    assert np.allclose(areas[1], [4.1, -1.9, 6.1, 1.9])


def test_segment_passing_at_exactly_the_clearance_is_free_and_closer_is_not():
    scene = _scene()
    assert scene.segments_free([-1.0, 0.5], [1.0, 0.5])[0]
    assert not scene.segments_free([-1.0, 0.4999], [1.0, 0.4999])[0]
    assert scene.segment_free(-1.0, 0.5, 1.0, 0.5)
    assert not scene.segment_free(-1.0, 0.4999, 1.0, 0.4999)


def test_segment_ending_short_of_a_disc_is_free():
    scene = _scene()
    assert scene.segments_free([-2.0, 0.0], [-0.51, 0.0])[0]
    assert not scene.segments_free([-2.0, 0.0], [-0.49, 0.0])[0]


def test_segment_clipping_a_rectangle_corner_is_caught():
    scene = _scene((), (), np.array([[0.0, 0.0, 1.0, 1.0]]))
    assert not scene.segments_free([-0.1, 0.5], [0.5, 1.1])[0]
    assert scene.segments_free([-0.1, 1.0], [2.0, 1.0])[0]  # along an edge: not inside
    assert not scene.segments_free([0.5, -1.0], [0.5, 2.0])[0]  # vertical, through


def test_segments_leaving_the_field_are_not_free():
    scene = _scene((), ())
    assert not scene.segments_free([5.0, 0.0], [6.5, 0.0])[0]


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_vectorised_scalar_and_independent_checks_agree(seed):
    rng = np.random.default_rng(seed)
    centres = rng.uniform(-5, 5, (15, 2))
    radii = rng.uniform(0.05, 0.6, 15)
    rects = np.array([[-2.0, -1.0, -0.5, 1.5], [1.0, 2.0, 3.0, 2.5]])
    scene = Scene.build(Field(), centres, radii, rects)
    a = rng.uniform(-4.4, 4.4, (40, 2))
    b = a + rng.uniform(-3, 3, (40, 2))
    b = np.clip(b, -4.4, 4.4)
    fast = scene.segments_free(a, b)
    for i in range(40):
        slow = scene.segment_free(*a[i], *b[i])
        independent = all(
            point_segment_distance(*c, *a[i], *b[i]) >= r
            for c, r in zip(centres, radii, strict=True)
        ) and not any(segment_enters_rect(*a[i], *b[i], rect) for rect in rects)
        assert fast[i] == slow == independent


@settings(max_examples=100, deadline=None)
@given(
    st.lists(st.tuples(st.floats(-5, 5), st.floats(-4, 4)), min_size=2, max_size=8),
    st.floats(0.01, 0.5),
)
def test_resampled_polyline_keeps_the_shape_and_the_spacing(points, spacing):
    path = np.array(points)
    dense = resample_polyline(path, spacing)
    steps = np.hypot(*np.diff(dense, axis=0).T)
    assert steps.max() <= spacing + 1e-12
    assert polyline_length(dense) == pytest.approx(polyline_length(path), abs=1e-9)
    assert np.allclose(dense[0], path[0]) and np.allclose(dense[-1], path[-1])


def test_escape_from_a_disc_is_radial_and_just_outside():
    scene = _scene()
    exit_point = escape_point(scene, np.array([0.1, 0.0]))
    assert exit_point[1] == pytest.approx(0.0)
    assert exit_point[0] == pytest.approx(0.5 + 1e-3)


def test_escape_from_a_defense_area_takes_the_nearest_edge():
    rects = Field().defense_areas(0.0)
    scene = _scene((), (), rects)
    exit_point = escape_point(scene, np.array([4.5, 1.5]))
    assert exit_point == pytest.approx([4.5, 1.8 + 1e-3])


def test_no_escape_needed_for_a_free_point():
    assert escape_point(_scene(), np.array([2.0, 2.0])) is None


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_masked_point_checks_agree_with_the_scene_without_the_ignored_discs(seed):
    rng = np.random.default_rng(seed)
    scene = Scene.build(Field(), rng.uniform(-6, 6, (8, 2)), rng.uniform(0.1, 1.5, 8))
    points = rng.uniform(-6, 6, (20, 2))
    ignored = rng.random((20, 8)) < 0.4
    masked = scene.points_free(points, ignored)
    for i in range(20):
        alone = scene.without_discs(tuple(np.flatnonzero(ignored[i]).tolist()))
        assert masked[i] == alone.points_free(points[i])[0] == alone.point_free(*points[i])


@settings(max_examples=100, deadline=None)
@given(
    st.lists(
        st.lists(st.tuples(st.floats(-6, 6), st.floats(-4.5, 4.5)), min_size=1, max_size=6),
        min_size=1,
        max_size=5,
    ),
    st.floats(0.01, 1.0),
)
def test_many_paths_resample_as_each_one_alone(paths, spacing):
    arrays = [np.array(path) for path in paths]
    together = resample_polylines(arrays, spacing)
    assert len(together) == len(arrays)
    for path, dense in zip(arrays, together, strict=True):
        assert np.array_equal(dense, resample_polylines([path], spacing)[0])
        assert np.array_equal(dense[[0, -1]], path[[0, -1]])
        if len(path) > 1:
            assert np.hypot(*np.diff(dense, axis=0).T).max() <= spacing * (1 + 1e-9)
