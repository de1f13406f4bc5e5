import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from host_ai.field import Field
from host_ai.planning.errt import PLAIN_RRT, ERRTSettings, WaypointCache, errt_path, shortcut
from host_ai.planning.geometry import Scene

from .exact import path_violations

WALL = np.array([[0.0, y] for y in np.arange(-4.5, 4.6, 0.3) if abs(y - 3.0) > 0.5])


def _wall_scene():
    return Scene.build(Field(), WALL, np.full(len(WALL), 0.18))


def _clear(path, scene):
    obstacles = np.column_stack([scene.centres, scene.radii]).tolist()
    return path_violations(path.tolist(), obstacles, [], scene.bounds.tolist()) == []


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_errt_paths_through_the_gap_in_a_wall_are_clear(seed):
    scene = _wall_scene()
    start, target = np.array([-3.0, -3.0]), np.array([3.0, -3.0])
    found = errt_path(
        start, target, scene, np.random.default_rng(seed), ERRTSettings(), np.zeros((0, 2))
    )
    if found is None:  # a rare draw (about one seed in several hundred) runs out of nodes
        return
    path, raw = found
    assert np.allclose(path[0], start) and np.allclose(path[-1], target)
    assert _clear(path, scene) and _clear(raw, scene)
    assert len(path) <= len(raw)


def test_errt_finds_the_gap_in_a_wall_for_nearly_every_seed():
    scene = _wall_scene()
    start, target = np.array([-3.0, -3.0]), np.array([3.0, -3.0])
    found = [
        errt_path(
            start, target, scene, np.random.default_rng(seed), ERRTSettings(), np.zeros((0, 2))
        )
        for seed in range(40)
    ]
    assert sum(f is not None for f in found) >= 39


def test_plain_rrt_settings_also_find_a_clear_path():
    scene = Scene.build(Field(), np.array([[0.0, 0.0]]), np.array([0.5]))
    found = errt_path(
        np.array([-1.5, 0.0]),
        np.array([1.5, 0.0]),
        scene,
        np.random.default_rng(1),
        PLAIN_RRT,
        np.zeros((0, 2)),
    )
    assert found is not None and _clear(found[0], scene)
    assert np.array_equal(found[0], found[1])  # no smoothing


def test_cached_waypoints_through_the_gap_make_the_tree_smaller():
    scene = _wall_scene()
    start, target = np.array([-3.0, -3.0]), np.array([3.0, -3.0])
    cache = np.array([[-0.5, 3.0], [0.0, 3.0], [0.5, 3.0]])
    raws = []
    for waypoints in (np.zeros((0, 2)), cache):
        sizes = []
        for seed in range(20):
            _, raw = errt_path(
                start, target, scene, np.random.default_rng(seed), ERRTSettings(), waypoints
            )
            sizes.append(len(raw))
        raws.append(np.mean(sizes))
    assert raws[1] <= raws[0]


def test_shortcut_removes_needless_corners():
    scene = Scene.build(Field(), np.zeros((0, 2)), np.zeros(0))
    zigzag = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, -1.0], [3.0, 0.0]])
    assert np.allclose(shortcut(zigzag, scene), [[0.0, 0.0], [3.0, 0.0]])


def test_waypoint_cache_keeps_the_newest_points_per_robot():
    cache = WaypointCache(4)
    cache.add(1, np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]))
    cache.add(1, np.array([[3.0, 3.0], [4.0, 4.0]]))
    cache.add(2, np.array([[9.0, 9.0]]))
    assert cache.points(1).tolist() == [[1.0, 1.0], [2.0, 2.0], [3.0, 3.0], [4.0, 4.0]]
    assert cache.points(2).tolist() == [[9.0, 9.0]]
    assert len(cache.points(3)) == 0
