"""The paper's parabola path (MRL ETDP 2020, section 2.1): four-point parabolas, candidate middle
points from the obstacle grid, exact arc checks and the penalty that picks one.

A parabola here is stored in world metres as p(X) = origin + X*axis_x + (k1*X + k2*X^2)*axis_y
for X in [0, x_end], with origin = the start, axis_x a unit vector normal to the symmetry axis and
axis_y = axis_x turned by +90 degrees (the symmetry axis direction). Everything is vectorised over
many parabolas at once. Arc length is closed form; an arc is checked against discs by the roots of
the cubic d|p(X) - c|^2/dX = 0, against rectangles by the quadratic crossings of their edges, and
against the field by the extremes of each coordinate (a quadratic in X). Nothing samples points.

It does not time a motion along the arc (see `trajectory`) or fall back to ERRT (see `planner`).
"""

import functools
from dataclasses import dataclass

import numpy as np

from host_ai.planning.geometry import Scene

_NEWTON_STEPS = 6  # inverting the arc length: plenty from the even-in-X first guess


@dataclass(frozen=True)
class Parabolas:
    """N parabolic arcs, each from its own origin, as arrays (see the module docstring)."""

    origin: np.ndarray  # (N, 2)
    axis_x: np.ndarray  # (N, 2) unit
    axis_y: np.ndarray  # (N, 2) unit, axis_x turned by +90 degrees
    k1: np.ndarray  # (N,)
    k2: np.ndarray  # (N,) 1/m
    x_end: np.ndarray  # (N,) m, > 0

    def __len__(self) -> int:
        return len(self.k1)

    def take(self, index: np.ndarray) -> "Parabolas":
        return Parabolas(*(getattr(self, name)[index] for name in self.__dataclass_fields__))

    def points(self, x: np.ndarray) -> np.ndarray:
        """World points (N, S, 2) at parameters x (N, S)."""
        y = self.k1[:, None] * x + self.k2[:, None] * x * x
        return (
            self.origin[:, None, :]
            + x[..., None] * self.axis_x[:, None, :]
            + y[..., None] * self.axis_y[:, None, :]
        )

    def local(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(X, Y) of world points (K, 2) in each parabola's frame, each (N, K)."""
        rel = points[None, :, :] - self.origin[:, None, :]
        return (rel * self.axis_x[:, None, :]).sum(-1), (rel * self.axis_y[:, None, :]).sum(-1)

    def arc_length(self, x0: np.ndarray | None = None, x1: np.ndarray | None = None) -> np.ndarray:
        """Closed-form length (m) from X = x0 to X = x1 (default: the whole arc)."""
        x0 = np.zeros_like(self.k1) if x0 is None else x0
        x1 = self.x_end if x1 is None else x1
        return _antiderivative(self.k1, self.k2, x1) - _antiderivative(self.k1, self.k2, x0)

    def tangent_start(self) -> np.ndarray:
        """(N, 2) unit tangent at the start, pointing along the arc."""
        t = self.axis_x + self.k1[:, None] * self.axis_y
        return t / np.hypot(t[:, 0], t[:, 1])[:, None]

    def max_curvature(self) -> np.ndarray:
        """Largest curvature (1/m) on the arc: at the vertex if it is on the arc, else at an end."""
        x_vertex = np.where(self.k2 != 0, -self.k1 / np.where(self.k2 != 0, 2 * self.k2, 1), 0.0)
        x_near = np.clip(x_vertex, 0.0, self.x_end)
        slope = self.k1 + 2 * self.k2 * x_near
        return 2 * np.abs(self.k2) / (1 + slope * slope) ** 1.5

    def polylines(self, spacing_m: float) -> list[np.ndarray]:
        """Points along each arc, consecutive ones at most `spacing_m` apart, all arcs in one pass.

        The points are spaced evenly in arc length (as few as the spacing allows: a chord is
        never longer than its arc), by inverting the closed-form length (`_x_at_arc_length`).
        """
        length = self.arc_length()
        # The margin covers the inversion error (~1e-9 m on extreme arcs).
        pieces = np.maximum(np.ceil(length / spacing_m * (1 + 1e-7)), 1).astype(int)
        owner = np.repeat(np.arange(len(self)), pieces + 1)
        first = np.cumsum(pieces + 1) - (pieces + 1)
        fraction = (np.arange(len(owner)) - first[owner]) / pieces[owner]
        k1, k2, end = self.k1[owner], self.k2[owner], self.x_end[owner]
        wanted = fraction * length[owner]
        x = _x_at_arc_length(k1, k2, _antiderivative(k1, k2, np.zeros_like(end)) + wanted)
        x = np.clip(x, 0.0, end)
        x[first] = 0.0
        x[first + pieces] = self.x_end  # each arc ends exactly at its end
        y = k1 * x + k2 * x * x
        points = (
            self.origin[owner] + x[:, None] * self.axis_x[owner] + y[:, None] * self.axis_y[owner]
        )
        return np.split(points, np.cumsum(pieces + 1)[:-1])

    @classmethod
    def concatenate(cls, parts: list["Parabolas"]) -> "Parabolas":
        names = cls.__dataclass_fields__
        return cls(*(np.concatenate([getattr(p, name) for p in parts]) for name in names))


def _antiderivative(k1: np.ndarray, k2: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Arc length from the vertex: s(Z) = Z/2 sqrt(1 + (cZ)^2) + asinh(cZ) / (2c), c = 2|k2|.

    Z is X measured from the vertex; for k2 == 0 the arc is a line of slope k1.
    """
    flat = k2 == 0
    c = 2 * np.abs(np.where(flat, 1.0, k2))
    z = np.where(flat, x, x + k1 / np.where(flat, 1.0, 2 * k2))
    curved = 0.5 * z * np.sqrt(1 + (c * z) ** 2) + np.arcsinh(c * z) / (2 * c)
    return np.where(flat, x * np.sqrt(1 + k1 * k1), curved)


def _x_at_arc_length(k1: np.ndarray, k2: np.ndarray, from_vertex_m: np.ndarray) -> np.ndarray:
    """X where the signed arc length from the vertex (`_antiderivative`) is `from_vertex_m`.

    S(Z) = Z/2 sqrt(1 + (cZ)^2) + asinh(cZ) / (2c) is odd and, for Z > 0, increasing and convex,
    with S(Z) >= Z and S(Z) >= c Z^2 / 2. So min(|s|, sqrt(2 |s| / c)) is at or above the root,
    and Newton steps from there descend monotonically onto it (quadratically near it).
    """
    flat = k2 == 0
    c = 2 * np.abs(np.where(flat, 1.0, k2))
    target = np.abs(from_vertex_m)
    z = np.minimum(target, np.sqrt(2 * target / c))
    for _ in range(_NEWTON_STEPS):
        cz = c * z
        root = np.sqrt(1 + cz * cz)
        z = z - (0.5 * z * root + np.arcsinh(cz) / (2 * c) - target) / root
    curved = np.sign(from_vertex_m) * z - k1 / np.where(flat, 1.0, 2 * k2)
    return np.where(flat, from_vertex_m / np.sqrt(1 + k1 * k1), curved)


def through_four(
    p1: np.ndarray, p2: np.ndarray, start: np.ndarray, target: np.ndarray
) -> tuple[Parabolas, np.ndarray]:
    """Both parabolas through start, target and each pair of middle points (mathpages kmath037).

    p1, p2 are (N, 2); start and target (2,) or (N, 2), one per pair. Returns 2N parabolas (root
    0 of every pair, then root 1) and a (2N,) mask of the real, non-degenerate ones. Only masked
    entries are meaningful. x_end is made positive by flipping axis_x where needed; it does not
    check the visiting order. Degenerate roots (two points at the same x', |c2| >= 1e3 in chord
    units) are left out.
    """
    p1 = np.asarray(p1, dtype=float).reshape(-1, 2)
    p2 = np.asarray(p2, dtype=float).reshape(-1, 2)
    start = np.broadcast_to(np.asarray(start, dtype=float), p1.shape)
    chord = np.asarray(target, dtype=float) - start
    length = np.hypot(chord[:, 0], chord[:, 1])
    u = chord / length[:, None]
    n = np.stack([-u[:, 1], u[:, 0]], axis=1)
    r1, r2 = (p1 - start) / length[:, None], (p2 - start) / length[:, None]
    x1, y1 = (r1 * u).sum(1), (r1 * n).sum(1)
    x2, y2 = (r2 * u).sum(1), (r2 * n).sum(1)
    a = y1 * y2 * (y2 - y1)
    b = 2 * y1 * y2 * (x2 - x1)
    c = y1 * x2 * (x2 - 1) - y2 * x1 * (x1 - 1)
    disc = b * b - 4 * a * c
    scale = np.abs(a) + np.abs(b) + np.abs(c)
    real = (disc >= 0) & (scale > 0) & (np.abs(y1) > 1e-12) & (np.abs(y2) > 1e-12)
    root_disc = np.sqrt(np.where(real, disc, 0.0))
    # Stable roots: q / a and c / q; when a == 0 only c / q is finite.
    q = -0.5 * (b + np.where(b >= 0, root_disc, -root_disc))
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.concatenate([q / a, c / q])
    valid = np.concatenate([real & (np.abs(a) > 1e-12 * scale), real & (np.abs(q) > 0)])
    valid &= np.isfinite(t)
    t = np.where(valid, t, 0.0)
    theta = np.arctan(t)
    cos, sin = np.cos(theta), np.sin(theta)
    x4p, y4p = cos, -sin
    # Fit c2 through start, target and whichever middle point is better conditioned (the other
    # may sit on the axis through the start, x' = 0, or below the target, x' = x4').
    fits = []
    for xm, ym in ((np.tile(x1, 2), np.tile(y1, 2)), (np.tile(x2, 2), np.tile(y2, 2))):
        xp = xm * cos + ym * sin
        yp = -xm * sin + ym * cos
        fits.append((xp * x4p * (xp - x4p), x4p * yp - xp * y4p))
    use_second = np.abs(fits[1][0]) > np.abs(fits[0][0])
    denom = np.where(use_second, fits[1][0], fits[0][0])
    numer = np.where(use_second, fits[1][1], fits[0][1])
    valid &= np.abs(denom) > 1e-9
    safe = np.where(valid, denom, 1.0)
    c2 = numer / safe
    c1 = (y4p - c2 * x4p * x4p) / x4p
    # A root this sharp (vertex radius < chord / 2000) is a numerical ghost of a degenerate set.
    valid &= np.abs(c2) < 1e3
    # World form: X = length * x', axis_x = (cos u + sin n), axis_y = (-sin u + cos n).
    u, n, length = np.tile(u, (2, 1)), np.tile(n, (2, 1)), np.tile(length, 2)
    axis_x = cos[:, None] * u + sin[:, None] * n
    axis_y = -sin[:, None] * u + cos[:, None] * n
    k1 = c1
    k2 = c2 / length
    x_end = length * x4p
    flip = x_end < 0
    axis_x = np.where(flip[:, None], -axis_x, axis_x)
    k1 = np.where(flip, -k1, k1)
    x_end = np.abs(x_end)
    # Keep the frame right-handed so axis_y = axis_x turned by +90 degrees.
    axis_y_rh = np.stack([-axis_x[:, 1], axis_x[:, 0]], axis=1)
    same = (axis_y_rh * axis_y).sum(1) > 0
    k1 = np.where(same, k1, -k1)
    k2 = np.where(same, k2, -k2)
    origin = np.tile(start, (2, 1))
    return Parabolas(origin, axis_x, axis_y_rh, k1, k2, x_end), valid


def _cubic_real_roots(a3: np.ndarray, a2: np.ndarray, a1: np.ndarray, a0: np.ndarray) -> np.ndarray:
    """Real roots (..., 4) of a3 x^3 + a2 x^2 + a1 x + a0 (NaN where a root is not real).

    Cardano/trigonometric roots of the monic cubic, plus the root of the linear part (what is
    left when a3, a2 vanish), each polished by Newton steps on the original polynomial. Extra
    candidates are harmless: callers evaluate the distance at every one and take the minimum.
    """
    with np.errstate(all="ignore"):
        big = np.abs(a3) > 1e-14
        inv = 1.0 / np.where(big, a3, 1.0)
        b, c, d = a2 * inv, a1 * inv, a0 * inv
        p = c - b * b / 3
        q = 2 * b**3 / 27 - b * c / 3 + d
        delta = (q / 2) ** 2 + (p / 3) ** 3
        sq = np.sqrt(np.maximum(delta, 0.0))
        one = np.cbrt(-q / 2 + sq) + np.cbrt(-q / 2 - sq)
        m = 2 * np.sqrt(np.maximum(-p / 3, 0.0))
        arg = np.clip(3 * q / np.where(p != 0, p * m, 1.0), -1.0, 1.0)
        phi = np.arccos(arg) / 3
        three = [m * np.cos(phi - 2 * np.pi * k / 3) for k in range(3)]
        shift = b / 3
        r0 = np.where(delta > 0, one, three[0]) - shift
        r1 = np.where(delta > 0, np.nan, three[1] - shift)
        r2 = np.where(delta > 0, np.nan, three[2] - shift)
        r0, r1, r2 = (np.where(big, r, np.nan) for r in (r0, r1, r2))
        linear = -a0 / np.where(a1 != 0, a1, np.nan)
        roots = np.stack([r0, r1, r2, linear], axis=-1)
        A3, A2, A1, A0 = (x[..., None] for x in (a3, a2, a1, a0))
        for _ in range(2):
            f = ((A3 * roots + A2) * roots + A1) * roots + A0
            df = (3 * A3 * roots + 2 * A2) * roots + A1
            step = np.where(df != 0, f / np.where(df != 0, df, 1.0), 0.0)
            roots = roots - step
    return roots


def arcs_clearance_ok(
    arcs: Parabolas,
    centres: np.ndarray,
    radii: np.ndarray,
    box: np.ndarray | None = None,
    margin_m: np.ndarray | float = 0.0,
    ignored: np.ndarray | None = None,
) -> np.ndarray:
    """(N,) True where arc i keeps at least radii[k] + margin_m[i] from every centres[k] (exact).

    Only (arc, obstacle) pairs whose disc overlaps the arc's bounding box `box`, and that are not
    `ignored` (N, K), are solved.
    """
    radii = (
        radii[None, :] + np.broadcast_to(np.asarray(margin_m, dtype=float), (len(arcs),))[:, None]
    )
    ok = np.ones(len(arcs), dtype=bool)
    if not radii.size or not len(arcs):
        return ok
    box = arc_bounding_boxes(arcs) if box is None else box
    near = (
        (centres[None, :, 0] + radii > box[:, None, 0])
        & (centres[None, :, 0] - radii < box[:, None, 2])
        & (centres[None, :, 1] + radii > box[:, None, 1])
        & (centres[None, :, 1] - radii < box[:, None, 3])
    )
    if ignored is not None:
        near &= ~ignored
    arc_i, obstacle_k = np.nonzero(near)
    if not len(arc_i):
        return ok
    rel = centres[obstacle_k] - arcs.origin[arc_i]
    alpha = (rel * arcs.axis_x[arc_i]).sum(1)
    beta = (rel * arcs.axis_y[arc_i]).sum(1)
    k1, k2, end = arcs.k1[arc_i], arcs.k2[arc_i], arcs.x_end[arc_i]
    roots = _cubic_real_roots(
        2 * k2 * k2, 3 * k1 * k2, 1 + k1 * k1 - 2 * beta * k2, -(alpha + beta * k1)
    )
    x = np.concatenate([np.zeros((len(arc_i), 1)), end[:, None], roots], axis=1)
    x = np.clip(np.nan_to_num(x, nan=0.0), 0.0, end[:, None])
    gap_x = x - alpha[:, None]
    gap_y = k1[:, None] * x + k2[:, None] * x * x - beta[:, None]
    hit = (gap_x * gap_x + gap_y * gap_y).min(axis=1) < radii[arc_i, obstacle_k] ** 2
    ok[arc_i[hit]] = False
    return ok


def _coordinate_quadratic(arcs: Parabolas, axis: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World coordinate `axis` along each arc as A X^2 + B X + C."""
    a = arcs.k2 * arcs.axis_y[:, axis]
    b = arcs.axis_x[:, axis] + arcs.k1 * arcs.axis_y[:, axis]
    return a, b, arcs.origin[:, axis]


def arc_bounding_boxes(arcs: Parabolas) -> np.ndarray:
    """(N, 4) exact [xmin, ymin, xmax, ymax] of each arc (each coordinate is a quadratic in X)."""
    box = np.empty((len(arcs), 4))
    for axis in (0, 1):
        a, b, c = _coordinate_quadratic(arcs, axis)
        with np.errstate(divide="ignore", invalid="ignore"):
            turn = np.where(a != 0, -b / (2 * a), 0.0)
        x = np.stack([np.zeros_like(a), arcs.x_end, np.clip(turn, 0.0, arcs.x_end)], axis=1)
        values = a[:, None] * x * x + b[:, None] * x + c[:, None]
        box[:, axis] = values.min(axis=1)
        box[:, axis + 2] = values.max(axis=1)
    return box


def arcs_miss_rects(arcs: Parabolas, rects: np.ndarray) -> np.ndarray:
    """(N,) True where no arc point enters the open interior of any rectangle (exact).

    `rects` is (M, 4), shared by all arcs, or (N, M, 4), each arc's own (grown by its margin).
    An arc whose ends are outside a rectangle enters it only by crossing an edge: each edge line
    meets the arc where a quadratic in X vanishes.
    """
    ok = np.ones(len(arcs), dtype=bool)
    rects = rects if rects.ndim == 3 else rects[None]
    if not rects.shape[1]:
        return ok
    ends = arcs.points(np.stack([np.zeros_like(arcs.x_end), arcs.x_end], axis=1))  # (N, 2, 2)
    r = rects[:, None, :, :]
    inside = (
        (ends[..., 0, None] > r[..., 0])
        & (ends[..., 0, None] < r[..., 2])
        & (ends[..., 1, None] > r[..., 1])
        & (ends[..., 1, None] < r[..., 3])
    )
    ok &= ~inside.any(axis=(1, 2))
    # The four edge lines at once: x = xmin, x = xmax (crossed where the x quadratic meets them,
    # inside the y span), y = ymin, y = ymax (the same with the axes swapped).
    (ax, bx, cx), (ay, by, cy) = (_coordinate_quadratic(arcs, axis) for axis in (0, 1))
    a, b, c = (
        np.stack([u, u, v, v], axis=1)[:, None, :] for u, v in ((ax, ay), (bx, by), (cx, cy))
    )
    oa, ob, oc = (
        np.stack([v, v, u, u], axis=1)[:, None, :, None] for u, v in ((ax, ay), (bx, by), (cx, cy))
    )
    edge = rects[:, :, [0, 2, 1, 3]]
    lo = rects[:, :, [1, 1, 0, 0], None]
    hi = rects[:, :, [3, 3, 2, 2], None]
    cc = c - edge
    disc = b * b - 4 * a * cc
    root_disc = np.sqrt(np.maximum(disc, 0.0))
    qq = -0.5 * (b + np.where(b >= 0, root_disc, -root_disc))
    with np.errstate(divide="ignore", invalid="ignore"):
        roots = np.stack([qq / a, cc / qq], axis=-1)
    roots = np.where((disc >= 0)[..., None] & np.isfinite(roots), roots, np.nan)
    on_arc = (roots >= 0) & (roots <= arcs.x_end[:, None, None, None])
    other = oa * roots**2 + ob * roots + oc
    crossing = on_arc & (other > lo) & (other < hi)
    ok &= ~crossing.any(axis=(1, 2, 3))
    return ok


def arcs_free(
    arcs: Parabolas, scene: Scene, chord_m: float = 0.0, ignored: np.ndarray | None = None
) -> np.ndarray:
    """(N,) True where the arc stays on the field, clear of every disc and every rectangle.

    `ignored` (N, K), optional: True where disc k does not apply to arc i. With chord_m > 0 the discs and rectangles are grown by the largest sagitta of a chord that
    long (kappa_max * chord^2 / 8), so the polyline sampled at that spacing is clear as well: each
    chord stays within its sagitta of the arc, and on the field since the field is convex.
    """
    margin = arcs.max_curvature() * chord_m * chord_m / 8 * 1.001 + (1e-12 if chord_m else 0.0)
    box = arc_bounding_boxes(arcs)
    bounds = scene.bounds
    ok = (box[:, 0] >= bounds[0]) & (box[:, 1] >= bounds[1])
    ok &= (box[:, 2] <= bounds[2]) & (box[:, 3] <= bounds[3])
    if len(scene.rects):
        # Each arc's own margin, so an arc's verdict does not depend on the others checked with it.
        r = scene.rects[None] + np.array([-1.0, -1.0, 1.0, 1.0]) * margin[:, None, None]
        overlap = (
            (box[:, None, 0] < r[:, :, 2])
            & (box[:, None, 2] > r[:, :, 0])
            & (box[:, None, 1] < r[:, :, 3])
            & (box[:, None, 3] > r[:, :, 1])
        ).any(axis=1)
        idx = np.flatnonzero(ok & overlap)
        if len(idx):
            ok[idx] = arcs_miss_rects(arcs.take(idx), r[idx])
    idx = np.flatnonzero(ok)
    if len(idx):
        ok[idx] = arcs_clearance_ok(
            arcs.take(idx),
            scene.centres,
            scene.radii,
            box[idx],
            margin[idx],
            None if ignored is None else ignored[idx],
        )
    return ok


def candidate_points(
    start: np.ndarray,
    target: np.ndarray,
    centres: np.ndarray,
    radii: np.ndarray,
    cell_min_m: float,
    band_m: float,
) -> np.ndarray:
    """Middle-point candidates (M, 2) for one robot: `candidate_grids` for a batch of one."""
    points, valid = candidate_grids(
        start[None],
        target[None],
        centres,
        radii,
        np.ones((1, len(radii)), bool),
        cell_min_m,
        band_m,
    )
    return points[0][valid[0]]


def candidate_grids(
    starts: np.ndarray,
    targets: np.ndarray,
    centres: np.ndarray,
    radii: np.ndarray,
    applies: np.ndarray,
    cell_min_m: float,
    band_m: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Middle-point candidates of R robots at once: cell centres (R, G, 2) and which are
    candidates (R, G); obstacle k counts for robot r where applies[r, k].

    Paper eqs. 2-5: obstacles go to the start->target frame (start at the origin, target on +x);
    those with 0 <= x <= x_t (and |y| <= band_m) give the vertical grid lines x = 0, their xs,
    x_t and the horizontal lines y = 0, their ys and one line beyond the outermost on each side.
    A cell is a candidate when both its sides are at least C = cell_min_m long. The paper leaves
    the outer lines' offset free; here it is 2 r + C, so the outer cells' centres clear the
    outermost obstacles by C / 2 beyond their clearance r. Robots have different numbers of
    lines: unused ones are NaN, sort last and make no cell. A robot's valid cells come in the
    order of its grid (x lines, then y lines).
    """
    chord = targets - starts
    length = np.hypot(chord[:, 0], chord[:, 1])
    u = chord / length[:, None]
    n = np.stack([-u[:, 1], u[:, 0]], axis=1)
    rel = centres[None, :, :] - starts[:, None, :]
    xs = (rel * u[:, None, :]).sum(-1)
    ys = (rel * n[:, None, :]).sum(-1)
    chosen = applies & (xs >= 0) & (xs <= length[:, None]) & (np.abs(ys) <= band_m)
    outer = 2 * np.where(chosen, radii[None, :], 0.0).max(axis=1, initial=0.0) + cell_min_m
    ys_chosen = np.where(chosen, ys, np.nan)
    with np.errstate(invalid="ignore"):
        low = np.minimum(np.fmin.reduce(ys_chosen, axis=1, initial=0.0), 0.0) - outer
        high = np.maximum(np.fmax.reduce(ys_chosen, axis=1, initial=0.0), 0.0) + outer
    zeros = np.zeros((len(starts), 1))
    # Repeated lines make empty cells, which the size test drops: no need to deduplicate.
    rx = np.sort(np.concatenate([zeros, length[:, None], np.where(chosen, xs, np.nan)], 1), 1)
    ry = np.sort(np.concatenate([low[:, None], zeros, high[:, None], ys_chosen], 1), 1)
    with np.errstate(invalid="ignore"):
        wide = np.diff(rx, axis=1) >= cell_min_m
        tall = np.diff(ry, axis=1) >= cell_min_m
    cx = (rx[:, :-1] + rx[:, 1:]) / 2
    cy = (ry[:, :-1] + ry[:, 1:]) / 2
    valid = (wide[:, :, None] & tall[:, None, :]).reshape(len(starts), -1)
    gx = np.repeat(cx, cy.shape[1], axis=1)
    gy = np.tile(cy, (1, cx.shape[1]))
    points = starts[:, None, :] + gx[..., None] * u[:, None, :] + gy[..., None] * n[:, None, :]
    return np.where(valid[..., None], points, 0.0), valid


@dataclass(frozen=True)
class ParabolaSettings:
    cell_min_m: float = 0.3  # the paper's C
    band_m: float = 3.0  # obstacles farther than this from the start->target line are ignored
    max_candidates: int = 16  # middle points kept (nearest the start->target line first)
    weight_length: float = 1.0  # penalty per metre of arc
    weight_curvature_m: float = 0.05  # penalty per 1/m of the largest curvature
    weight_angle_m: float = 0.5  # penalty per radian between velocity and start tangent, at v_max
    check_chunk: int = 16  # arcs per robot checked in the first batch, cheapest penalty first
    max_checked: int = 80  # arcs per robot checked at most (the rest in a second batch)


@functools.cache
def _pairs(count: int) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i < j) of `count` candidates (cached: the counts repeat)."""
    i, j = np.triu_indices(count, k=1)
    i.flags.writeable = j.flags.writeable = False
    return i, j


def best_parabolas(
    starts: np.ndarray,
    targets: np.ndarray,
    velocities_m_s: np.ndarray,
    v_max_m_s: float,
    scene: Scene,
    settings: ParabolaSettings,
    chord_m: float = 0.0,
    ignored: np.ndarray | None = None,
) -> list[Parabolas | None]:
    """For each robot (rows of starts, targets, velocities), the clear candidate parabola with
    the smallest penalty, or None (then ERRT runs). All robots share `scene`; every stage after
    the candidate grid runs once for all of them (numpy call overhead, not arithmetic, is what a
    single robot's search costs). `ignored` (R, K), optional, is True where disc k does not
    apply to robot r: it is left out of that robot's grid and masked out of its checks, so
    robots with different obstacle sets still share one vectorised pass.

    Penalty = w_len * arc length + w_curv * max curvature + w_angle * (|v| / v_max) * angle
    between the current velocity and the arc's start tangent; +inf for arcs that leave the
    field, enter a rectangle or come within an obstacle's clearance (grown by the sagitta of a
    `chord_m` chord, see `arcs_free`). Arcs are checked cheapest first, `check_chunk` per robot,
    then the rest up to `max_checked`; the first clear one is the minimum.
    """
    starts = np.asarray(starts, dtype=float).reshape(-1, 2)
    targets = np.asarray(targets, dtype=float).reshape(-1, 2)
    velocities = np.asarray(velocities_m_s, dtype=float).reshape(-1, 2)
    result: list[Parabolas | None] = [None] * len(starts)
    applies = np.ones((len(starts), len(scene.radii)), dtype=bool)
    if ignored is not None:
        applies &= ~ignored
    cells, valid_cell = candidate_grids(
        starts, targets, scene.centres, scene.radii, applies, settings.cell_min_m, settings.band_m
    )
    robot_of_cell, cell = np.nonzero(valid_cell)
    free = np.zeros(valid_cell.shape, dtype=bool)
    free[robot_of_cell, cell] = scene.points_free(
        cells[robot_of_cell, cell], None if ignored is None else ignored[robot_of_cell]
    )
    # Keep the max_candidates free cells nearest the start->target line (grid order if fewer).
    chord, rel = targets - starts, cells - starts[:, None, :]
    offset = np.abs(chord[:, None, 0] * rel[..., 1] - chord[:, None, 1] * rel[..., 0])
    crowded = free.sum(axis=1) > settings.max_candidates
    key = np.where(crowded[:, None], offset, np.arange(free.shape[1])[None, :])
    order = np.argsort(np.where(free, key, np.inf), axis=1, kind="stable")
    kept = order[:, : settings.max_candidates]
    kept_free = np.take_along_axis(free, kept, axis=1)
    kept_points = np.take_along_axis(cells, kept[..., None], axis=1)
    i, j = _pairs(kept.shape[1])
    robot_of_pair, pair = np.nonzero(kept_free[:, i] & kept_free[:, j])
    owner = robot_of_pair
    if not len(owner):
        return result
    p1, p2 = kept_points[owner, i[pair]], kept_points[owner, j[pair]]
    arcs, valid = through_four(p1, p2, starts[owner], targets[owner])
    owner = np.tile(owner, 2)
    middle_x = np.stack(
        [
            ((np.tile(p1, (2, 1)) - arcs.origin) * arcs.axis_x).sum(1),
            ((np.tile(p2, (2, 1)) - arcs.origin) * arcs.axis_x).sum(1),
        ],
        axis=1,
    )
    valid &= (middle_x > 0).all(axis=1) & (middle_x < arcs.x_end[:, None]).all(axis=1)
    idx = np.flatnonzero(valid)
    if not len(idx):
        return result
    arcs, owner = arcs.take(idx), owner[idx]
    penalty = settings.weight_length * arcs.arc_length()
    penalty += settings.weight_curvature_m * arcs.max_curvature()
    speed = np.hypot(velocities[:, 0], velocities[:, 1])
    moving = speed[owner] > 0
    if moving.any():
        heading = velocities[owner] / np.where(moving, speed[owner], 1.0)[:, None]
        cos_angle = (arcs.tangent_start() * heading).sum(1)
        angle = np.arccos(np.clip(cos_angle, -1.0, 1.0))
        weight = settings.weight_angle_m * np.minimum(speed[owner] / v_max_m_s, 1.0)
        penalty += np.where(moving, weight * angle, 0.0)
    order = np.lexsort((penalty, owner))  # by robot, cheapest first within each robot
    sorted_owner = owner[order]
    first_of = np.searchsorted(sorted_owner, sorted_owner)
    rank = np.arange(len(order)) - first_of
    solved = np.zeros(len(starts), dtype=bool)
    for lo, hi in ((0, settings.check_chunk), (settings.check_chunk, settings.max_checked)):
        pick = (rank >= lo) & (rank < hi) & ~solved[sorted_owner]
        if not pick.any():
            break
        chosen = order[pick]
        free = arcs_free(
            arcs.take(chosen), scene, chord_m, None if ignored is None else ignored[owner[chosen]]
        )
        winners = chosen[free]
        robots, first = np.unique(owner[winners], return_index=True)
        for robot, k in zip(robots.tolist(), winners[first].tolist(), strict=True):
            result[robot] = arcs.take(np.array([k]))
            solved[robot] = True
    return result


def best_parabola(
    start: np.ndarray,
    target: np.ndarray,
    velocity_m_s: np.ndarray,
    v_max_m_s: float,
    scene: Scene,
    settings: ParabolaSettings,
    chord_m: float = 0.0,
) -> Parabolas | None:
    """`best_parabolas` for one robot."""
    return best_parabolas(
        start[None],
        target[None],
        np.asarray(velocity_m_s)[None],
        v_max_m_s,
        scene,
        settings,
        chord_m,
    )[0]
