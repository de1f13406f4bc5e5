"""Yardsticks for the planner: seeded SSL scenes and the shortest collision-free path.

`random_scene(seed)` draws the benchmark's scenes: 21 obstacles of clearance 0.18 m anywhere on
the 12 x 9 m field and 11 robots whose starts and targets are free (outside every clearance and
both defense areas). `shortest_path_length` is the visibility-graph length around the same
obstacles: each disc is replaced by the regular polygon inscribed in it (vertices on the circle,
edges checked against the polygon's inner circle), so the result is at most the true shortest
length and within 1 - cos(pi / sides) of it; rectangles add their corners. Dijkstra from scipy.

For tests, the benchmark and figures; nothing here runs on the real-time path.
"""

from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from host_ai.field import ROBOT_RADIUS_M, Field
from host_ai.planning.geometry import Scene, segments_hit_rects

OBSTACLE_COUNT = 21
OBSTACLE_CLEARANCE_M = 0.18
ROBOT_COUNT = 11


@dataclass(frozen=True)
class ScenePlan:
    obstacles: np.ndarray  # (21, 3) rows x, y, r
    starts: np.ndarray  # (11, 2)
    targets: np.ndarray  # (11, 2)


def random_scene(seed: int, field: Field | None = None) -> ScenePlan:
    field = field or Field()
    rng = np.random.default_rng(seed)
    half = field.bounds[2:]
    obstacles = np.column_stack(
        [
            rng.uniform(-half[0], half[0], OBSTACLE_COUNT),
            rng.uniform(-half[1], half[1], OBSTACLE_COUNT),
            np.full(OBSTACLE_COUNT, OBSTACLE_CLEARANCE_M),
        ]
    )
    check = Scene.build(
        field, obstacles[:, :2], obstacles[:, 2], field.defense_areas(ROBOT_RADIUS_M)
    )
    points = []
    while len(points) < 2 * ROBOT_COUNT:
        draw = rng.uniform(-half, half, (4 * ROBOT_COUNT, 2))
        points.extend(draw[check.points_free(draw)])
    points = np.array(points[: 2 * ROBOT_COUNT])
    return ScenePlan(obstacles, points[:ROBOT_COUNT], points[ROBOT_COUNT:])


class VisibilityGraph:
    """Shortest paths among one scene's obstacles, reusable for many start/target pairs."""

    def __init__(self, scene: Scene, sides: int = 16) -> None:
        self.scene = scene
        angle = 2 * np.pi * np.arange(sides) / sides
        ring = np.stack([np.cos(angle), np.sin(angle)], axis=1)
        discs = (scene.centres[:, None, :] + scene.radii[:, None, None] * ring[None]).reshape(-1, 2)
        r = scene.rects
        corners = np.concatenate(
            [r[:, [0, 1]], r[:, [2, 1]], r[:, [2, 3]], r[:, [0, 3]]], axis=0
        ).reshape(-1, 2)
        vertices = np.vstack([discs, corners])
        # The polygon's own edges touch its inner circle; shrink a hair so they count as clear.
        self.inner = scene.radii * np.cos(np.pi / sides) * (1 - 1e-9)
        self.vertices = vertices[self._points_ok(vertices)]
        i, j = np.triu_indices(len(self.vertices), k=1)
        free = self._segments_ok(self.vertices[i], self.vertices[j])
        self.edges = (i[free], j[free])

    def _points_ok(self, p: np.ndarray) -> np.ndarray:
        b = self.scene.bounds
        ok = (p[:, 0] >= b[0] - 1e-12) & (p[:, 0] <= b[2] + 1e-12)
        ok &= (p[:, 1] >= b[1] - 1e-12) & (p[:, 1] <= b[3] + 1e-12)
        gap = np.hypot(*(p[:, None, :] - self.scene.centres[None]).transpose(2, 0, 1))
        ok &= (gap >= self.inner[None, :]).all(axis=1)
        r = self.scene.rects
        inside = (
            (p[:, None, 0] > r[:, 0] + 1e-9)
            & (p[:, None, 0] < r[:, 2] - 1e-9)
            & (p[:, None, 1] > r[:, 1] + 1e-9)
            & (p[:, None, 1] < r[:, 3] - 1e-9)
        )
        return ok & ~inside.any(axis=1)

    def _segments_ok(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        ok = np.ones(len(a), dtype=bool)
        for first in range(0, len(a), 20_000):
            sa, sb = a[first : first + 20_000], b[first : first + 20_000]
            d = sb - sa
            dd = np.maximum((d * d).sum(1), 1e-300)
            rel = self.scene.centres[None] - sa[:, None]
            t = np.clip((rel * d[:, None]).sum(-1) / dd[:, None], 0, 1)
            gap = rel - t[..., None] * d[:, None]
            hit = ((gap * gap).sum(-1) < self.inner[None] ** 2).any(axis=1)
            if len(self.scene.rects):
                shrunk = self.scene.rects + np.array([1e-9, 1e-9, -1e-9, -1e-9])
                hit |= segments_hit_rects(sa, sb, shrunk).any(axis=1)
            ok[first : first + 20_000] = ~hit
        return ok

    def shortest_length(self, start: np.ndarray, target: np.ndarray) -> float:
        """Shortest length start -> target through the graph (inf if disconnected)."""
        if self._segments_ok(start[None], target[None])[0]:
            return float(np.hypot(*(target - start)))
        n = len(self.vertices)
        ends = np.stack([start, target])
        links_i, links_j, weights = [self.edges[0]], [self.edges[1]], []
        weights.append(np.hypot(*(self.vertices[self.edges[0]] - self.vertices[self.edges[1]]).T))
        for k, end in enumerate(ends):
            free = self._segments_ok(np.broadcast_to(end, (n, 2)), self.vertices)
            idx = np.flatnonzero(free)
            links_i.append(np.full(len(idx), n + k))
            links_j.append(idx)
            weights.append(np.hypot(*(self.vertices[idx] - end).T))
        graph = csr_matrix(
            (np.concatenate(weights), (np.concatenate(links_i), np.concatenate(links_j))),
            shape=(n + 2, n + 2),
        )
        return float(dijkstra(graph, directed=False, indices=n)[n + 1])
