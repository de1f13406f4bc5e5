"""An independent exact checker for returned paths (scalar, written apart from the planner's).

Segment against disc: distance from the centre to the closest point of the segment. Segment
against an open rectangle: an end strictly inside, or a proper crossing of one of its edges, or
the segment running through the interior along its length (checked at the midpoint of the part
clipped to the rectangle's x range).
"""

import math


def point_segment_distance(px, py, ax, ay, bx, by):
    dx, dy = bx - ax, by - ay
    length2 = dx * dx + dy * dy
    if length2 == 0.0:
        return math.hypot(px - ax, py - ay)
    t = max(0.0, min(1.0, ((px - ax) * dx + (py - ay) * dy) / length2))
    return math.hypot(px - (ax + t * dx), py - (ay + t * dy))


def _inside(x, y, rect):
    x0, y0, x1, y1 = rect
    return x0 < x < x1 and y0 < y < y1


def segment_enters_rect(ax, ay, bx, by, rect):
    """True when some point of the segment is strictly inside the rectangle.

    The segment meets a convex set in one sub-interval; its ends are where the segment crosses
    the rectangle's edge lines, so testing the midpoints between all such crossings is exact.
    """
    x0, y0, x1, y1 = rect
    ts = {0.0, 1.0}
    for a, d, lo, hi in ((ax, bx - ax, x0, x1), (ay, by - ay, y0, y1)):
        if d != 0.0:
            for edge in (lo, hi):
                t = (edge - a) / d
                if 0.0 < t < 1.0:
                    ts.add(t)
    ts = sorted(ts)
    return (
        any(
            _inside(ax + (bx - ax) * (t0 + t1) / 2, ay + (by - ay) * (t0 + t1) / 2, rect)
            for t0, t1 in zip(ts[:-1], ts[1:], strict=True)
        )
        or _inside(ax, ay, rect)
        or _inside(bx, by, rect)
    )


def path_violations(path, obstacles, rects, bounds):
    """List of human-readable reasons the polyline is not clear (empty when it is)."""
    problems = []
    xmin, ymin, xmax, ymax = bounds
    for (ax, ay), (bx, by) in zip(path[:-1], path[1:], strict=True):
        for x, y in ((ax, ay), (bx, by)):
            if not (xmin <= x <= xmax and ymin <= y <= ymax):
                problems.append(f"point ({x:.3f}, {y:.3f}) off the field")
        for ox, oy, r in obstacles:
            gap = point_segment_distance(ox, oy, ax, ay, bx, by)
            if gap < r:
                problems.append(f"segment within {gap:.4f} < {r} of obstacle ({ox:.2f}, {oy:.2f})")
        for rect in rects:
            if segment_enters_rect(ax, ay, bx, by, rect):
                problems.append(f"segment enters rectangle {rect}")
    return problems
