"""The planner's world: field, defense areas and circular obstacles, with exact collision checks.

A `Scene` holds what a robot's centre must avoid: discs (an obstacle's centre and the clearance
the robot's centre keeps from it), axis-aligned rectangles (the defense areas, grown by a margin)
and the outside of the field. Every check here is exact and vectorised over many segments and
obstacles at once: closest point of a segment to a disc centre, Liang-Barsky clipping against a
rectangle, and the convexity of the field. Nothing samples points along a path.

It deliberately knows nothing about robots, parabolas or trees; the planners build on it.
"""

import bisect
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from host_ai.field import Field

# Touching a clearance circle exactly is allowed; the planner keeps this much more.
PLANNER_SLACK_M = 1e-6


@dataclass(frozen=True)
class Scene:
    """Everything one robot's centre must avoid in one frame."""

    bounds: np.ndarray  # [xmin, ymin, xmax, ymax] of the field
    centres: np.ndarray  # (K, 2) obstacle centres
    radii: np.ndarray  # (K,) clearance from each centre
    rects: np.ndarray  # (M, 4) forbidden rectangles [xmin, ymin, xmax, ymax]

    @classmethod
    def build(
        cls,
        field: Field,
        centres: np.ndarray,
        radii: np.ndarray,
        forbidden_rects: np.ndarray | None = None,
        slack_m: float = 0.0,
    ) -> "Scene":
        centres = np.asarray(centres, dtype=float).reshape(-1, 2)
        radii = np.asarray(radii, dtype=float).reshape(-1) + slack_m
        rects = np.zeros((0, 4)) if forbidden_rects is None else np.asarray(forbidden_rects, float)
        return cls(field.bounds, centres, radii, rects.reshape(-1, 4))

    def without_discs(self, indices: tuple[int, ...]) -> "Scene":
        """The same scene without the discs at `indices` (a robot's own body, say)."""
        keep = np.ones(len(self.radii), dtype=bool)
        keep[list(indices)] = False
        return Scene(self.bounds, self.centres[keep], self.radii[keep], self.rects)

    def points_free(self, points: np.ndarray, ignored: np.ndarray | None = None) -> np.ndarray:
        """True where a point (N, 2) is on the field, outside every disc and every rectangle.

        `ignored` (N, K), optional: True where disc k does not apply to point i.
        """
        p = np.asarray(points, dtype=float).reshape(-1, 2)
        b = self.bounds
        ok = (p[:, 0] >= b[0]) & (p[:, 0] <= b[2]) & (p[:, 1] >= b[1]) & (p[:, 1] <= b[3])
        if len(self.radii):
            d2 = ((p[:, None, :] - self.centres[None, :, :]) ** 2).sum(-1)
            inside = d2 < self.radii**2
            if ignored is not None:
                inside &= ~ignored
            ok &= ~inside.any(axis=1)
        if len(self.rects):
            r = self.rects
            inside = (
                (p[:, None, 0] > r[:, 0])
                & (p[:, None, 0] < r[:, 2])
                & (p[:, None, 1] > r[:, 1])
                & (p[:, None, 1] < r[:, 3])
            )
            ok &= ~inside.any(axis=1)
        return ok

    def segments_free(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """True where the segment a[i] -> b[i] keeps out of every forbidden region (exact)."""
        a = np.asarray(a, dtype=float).reshape(-1, 2)
        b = np.asarray(b, dtype=float).reshape(-1, 2)
        bb = self.bounds
        ok = (
            (np.minimum(a[:, 0], b[:, 0]) >= bb[0])
            & (np.maximum(a[:, 0], b[:, 0]) <= bb[2])
            & (np.minimum(a[:, 1], b[:, 1]) >= bb[1])
            & (np.maximum(a[:, 1], b[:, 1]) <= bb[3])
        )
        lo = np.minimum(a.min(axis=0), b.min(axis=0))
        hi = np.maximum(a.max(axis=0), b.max(axis=0))
        if len(self.radii):
            # Only discs that reach the box around all segments can be hit.
            c, r = self.centres, self.radii
            near = (
                (c[:, 0] + r > lo[0])
                & (c[:, 0] - r < hi[0])
                & (c[:, 1] + r > lo[1])
                & (c[:, 1] - r < hi[1])
            )
            if near.any():
                ok &= ~segments_hit_circles(a, b, c[near], r[near]).any(axis=1)
        if len(self.rects):
            r = self.rects
            near = (r[:, 2] > lo[0]) & (r[:, 0] < hi[0]) & (r[:, 3] > lo[1]) & (r[:, 1] < hi[1])
            if near.any():
                ok &= ~segments_hit_rects(a, b, r[near]).any(axis=1)
        return ok

    @cached_property
    def _plain(self) -> tuple[tuple, tuple, list, float, tuple]:
        """Obstacles as Python tuples, for checking one segment at a time without numpy overhead:
        bounds, discs (cx, cy, r^2) sorted by cx, their cx, the largest r, rectangles."""
        order = np.argsort(self.centres[:, 0], kind="stable")
        centres, radii = self.centres[order], self.radii[order]
        discs = tuple(zip(*centres.T.tolist(), (radii**2).tolist(), strict=True))
        widest = float(radii.max(initial=0.0))
        rects = tuple(map(tuple, self.rects.tolist()))
        return tuple(self.bounds.tolist()), discs, centres[:, 0].tolist(), widest, rects

    def _discs_near(self, x_lo: float, x_hi: float) -> tuple:
        """The discs whose centre is within the largest radius of [x_lo, x_hi] in x: the only
        ones that can reach a point or segment spanning that range."""
        _, discs, xs, widest, _ = self._plain
        return discs[bisect.bisect_left(xs, x_lo - widest) : bisect.bisect_right(xs, x_hi + widest)]

    def point_free(self, x: float, y: float) -> bool:
        """`points_free` for one point in plain Python."""
        (xmin, ymin, xmax, ymax), _, _, _, rects = self._plain
        if not (xmin <= x <= xmax and ymin <= y <= ymax):
            return False
        for cx, cy, r2 in self._discs_near(x, x):
            if (x - cx) ** 2 + (y - cy) ** 2 < r2:
                return False
        return not any(x0 < x < x1 and y0 < y < y1 for x0, y0, x1, y1 in rects)

    def segment_free(self, ax: float, ay: float, bx: float, by: float) -> bool:
        """`segments_free` for one segment in plain Python (the tree's inner loop)."""
        (xmin, ymin, xmax, ymax), _, _, _, rects = self._plain
        if min(ax, bx) < xmin or max(ax, bx) > xmax or min(ay, by) < ymin or max(ay, by) > ymax:
            return False
        discs = self._discs_near(min(ax, bx), max(ax, bx))
        dx, dy = bx - ax, by - ay
        dd = dx * dx + dy * dy
        for cx, cy, r2 in discs:
            rx, ry = cx - ax, cy - ay
            t = (rx * dx + ry * dy) / dd if dd > 0 else 0.0
            t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
            gx, gy = rx - t * dx, ry - t * dy
            if gx * gx + gy * gy < r2:
                return False
        for x0, y0, x1, y1 in rects:
            enter, leave = 0.0, 1.0
            for d, a, lo, hi in ((dx, ax, x0, x1), (dy, ay, y0, y1)):
                if d == 0.0:
                    if not lo < a < hi:
                        enter, leave = 1.0, 0.0
                    continue
                t1, t2 = (lo - a) / d, (hi - a) / d
                enter = max(enter, min(t1, t2))
                leave = min(leave, max(t1, t2))
            if enter < leave:
                return False
        return True

    def polyline_free(self, path: np.ndarray) -> bool:
        path = np.asarray(path, dtype=float).reshape(-1, 2)
        if len(path) == 1:
            return bool(self.points_free(path)[0])
        return bool(self.segments_free(path[:-1], path[1:]).all())


def segments_hit_circles(
    a: np.ndarray, b: np.ndarray, centres: np.ndarray, radii: np.ndarray
) -> np.ndarray:
    """(N, K) True where segment i comes closer than radii[k] to centres[k]."""
    dx, dy = b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]
    dd = dx * dx + dy * dy
    rx = centres[None, :, 0] - a[:, 0, None]
    ry = centres[None, :, 1] - a[:, 1, None]
    with np.errstate(invalid="ignore", divide="ignore"):
        t = (rx * dx[:, None] + ry * dy[:, None]) / dd[:, None]
    t = np.clip(np.where(dd[:, None] > 0, t, 0.0), 0.0, 1.0)
    gx = rx - t * dx[:, None]
    gy = ry - t * dy[:, None]
    return gx * gx + gy * gy < radii[None, :] ** 2


def segments_hit_rects(a: np.ndarray, b: np.ndarray, rects: np.ndarray) -> np.ndarray:
    """(N, M) True where segment i passes through the open interior of rectangle m (Liang-Barsky)."""
    d = (b - a)[:, None, :]
    lo = rects[None, :, 0:2] - a[:, None, :]
    hi = rects[None, :, 2:4] - a[:, None, :]
    with np.errstate(invalid="ignore", divide="ignore"):
        t1 = lo / d
        t2 = hi / d
    t_near = np.minimum(t1, t2)
    t_far = np.maximum(t1, t2)
    parallel = d == 0.0
    # A segment parallel to a slab is inside it for all t, or for none.
    inside_slab = (lo < 0.0) & (hi > 0.0)
    t_near = np.where(parallel, np.where(inside_slab, -np.inf, np.inf), t_near)
    t_far = np.where(parallel, np.where(inside_slab, np.inf, -np.inf), t_far)
    enter = np.maximum(t_near.max(axis=-1), 0.0)
    leave = np.minimum(t_far.min(axis=-1), 1.0)
    return enter < leave


def escape_point(scene: Scene, start: np.ndarray, step_out_m: float = 1e-3) -> np.ndarray | None:
    """The nearest point outside the disc or rectangle that contains `start`, or None if none does.

    Only the region(s) containing the start are left; leaving one disc into an overlapping one is
    repeated a few times. The result is clamped to the field. Where regions overlap so that this
    walk does not come out (a ball's circle across a defense area and a zone), the nearest free
    point of rings round the start is taken instead (`nearest_free_point`).
    """
    point = np.asarray(start, dtype=float).copy()
    moved = False
    for _ in range(4):
        if scene.points_free(point)[0]:
            return point if moved else None
        gap = point - scene.centres
        dist = np.hypot(gap[:, 0], gap[:, 1])
        inside = np.flatnonzero(dist < scene.radii)
        if len(inside):
            k = inside[np.argmin(scene.radii[inside] - dist[inside])]
            direction = gap[k] / dist[k] if dist[k] > 0 else np.array([1.0, 0.0])
            point = scene.centres[k] + direction * (scene.radii[k] + step_out_m)
        else:
            r = scene.rects
            px, py = point
            hit = np.flatnonzero((px > r[:, 0]) & (px < r[:, 2]) & (py > r[:, 1]) & (py < r[:, 3]))
            if not len(hit):
                point = np.clip(point, scene.bounds[:2], scene.bounds[2:])
            else:
                xmin, ymin, xmax, ymax = r[hit[0]]
                exits = np.array(
                    [
                        [xmin - step_out_m, py],
                        [xmax + step_out_m, py],
                        [px, ymin - step_out_m],
                        [px, ymax + step_out_m],
                    ]
                )
                on_field = (
                    (exits[:, 0] >= scene.bounds[0])
                    & (exits[:, 0] <= scene.bounds[2])
                    & (exits[:, 1] >= scene.bounds[1])
                    & (exits[:, 1] <= scene.bounds[3])
                )
                cost = np.hypot(*(exits - point).T) + np.where(on_field, 0.0, np.inf)
                point = exits[np.argmin(cost)]
        moved = True
    return point if scene.points_free(point)[0] else nearest_free_point(scene, start)


def nearest_free_point(
    scene: Scene, start: np.ndarray, step_m: float = 0.05, reach_m: float = 4.0, directions: int = 36
) -> np.ndarray | None:
    """The nearest free point on rings step_m apart round `start` (out to reach_m), or None."""
    radii = np.arange(step_m, reach_m + 1e-9, step_m)
    angles = np.linspace(0.0, 2.0 * np.pi, directions, endpoint=False)
    ring = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    points = (np.asarray(start, dtype=float)[None, None, :] + radii[:, None, None] * ring[None, :, :]).reshape(-1, 2)
    free = np.flatnonzero(scene.points_free(points))
    return points[free[0]].copy() if len(free) else None


def resample_polyline(path: np.ndarray, spacing_m: float) -> np.ndarray:
    """The same polyline with extra points on its segments so no two neighbours are > spacing_m apart."""
    return resample_polylines([path], spacing_m)[0]


def resample_polylines(paths: list[np.ndarray], spacing_m: float) -> list[np.ndarray]:
    """`resample_polyline` for many paths in one vectorised pass.

    The paths are chained end to end; the step from one path's last point to the next path's
    first is one piece at fraction 0, which emits exactly that last point.
    """
    paths = [np.asarray(path, dtype=float).reshape(-1, 2) for path in paths]
    if not paths:
        return []
    chained = np.concatenate(paths)
    seg = chained[1:] - chained[:-1]
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    pieces = np.maximum(np.ceil(seg_len / spacing_m * (1 + 1e-12)), 1).astype(int)
    ends = np.cumsum([len(path) for path in paths])
    pieces[ends[:-1] - 1] = 1
    owner = np.repeat(np.arange(len(seg)), pieces)
    first = np.cumsum(pieces) - pieces
    frac = (np.arange(pieces.sum()) - first[owner]) / pieces[owner]
    points = np.vstack([chained[owner] + frac[:, None] * seg[owner], chained[-1:]])
    # Path k's points start where the pieces of its first segment do; its last point is emitted
    # by the step to the next path (or appended at the very end).
    emitted = np.concatenate([[0], np.cumsum(pieces)])  # points emitted before each point's step
    offsets = [0, *emitted[ends[:-1]].tolist(), len(points)]
    return [points[a:b] for a, b in zip(offsets[:-1], offsets[1:], strict=True)]


def polyline_length(path: np.ndarray) -> float:
    seg = np.diff(np.asarray(path, dtype=float).reshape(-1, 2), axis=0)
    return float(np.hypot(seg[:, 0], seg[:, 1]).sum())
