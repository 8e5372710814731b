"""Obstacle kinds beyond circles and spheres: polygons (buildings, no-fly zones) and
corridors (a power line or a fence: a polyline with a half-width), plus the plain 2D
polygon predicates their validation needs.

Everything is in local east/north metres and *before* inflation: the planner grows every
obstacle by ``vehicle.radius + safety_margin`` as an exact Minkowski sum with a disc.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

__all__ = [
    "Corridor",
    "Polygon",
    "point_in_polygon",
    "point_polygon_distance",
    "point_segment_distance",
    "self_intersection",
    "signed_area",
]

Vertex = tuple[float, float]


@dataclass(frozen=True)
class Polygon:
    """A simple polygon, counter-clockwise, without a repeated closing vertex.

    ``index`` is its place in the map's ``obstacles`` list (or in the file it came from,
    with ``source`` naming that file), so that messages point at what the user wrote.
    """

    index: int
    vertices: tuple[Vertex, ...]
    name: str | None = None
    #: Metres above the origin; None = infinitely tall.
    height: float | None = None
    #: The file it was imported from; None when written in the map itself.
    source: str | None = None

    @property
    def label(self) -> str:
        where = (
            f"{self.source}: feature {self.index}" if self.source else f"obstacles[{self.index}]"
        )
        return where + (f" {self.name!r}" if self.name else "")

    @property
    def area(self) -> float:
        return signed_area(self.vertices)


@dataclass(frozen=True)
class Corridor:
    """A polyline obstacle with a half-width ``radius`` (before inflation)."""

    index: int
    points: tuple[Vertex, ...]
    radius: float
    name: str | None = None
    height: float | None = None
    source: str | None = None

    @property
    def label(self) -> str:
        where = (
            f"{self.source}: feature {self.index}" if self.source else f"obstacles[{self.index}]"
        )
        return where + (f" {self.name!r}" if self.name else "")


def signed_area(vertices: Sequence[Vertex]) -> float:
    """Shoelace area: positive for counter-clockwise vertices."""
    total = 0.0
    n = len(vertices)
    for i in range(n):
        x1, y1 = vertices[i]
        x2, y2 = vertices[(i + 1) % n]
        total += x1 * y2 - x2 * y1
    return total / 2.0


def _orient(a: Vertex, b: Vertex, c: Vertex) -> float:
    return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])


def _on_segment(a: Vertex, b: Vertex, p: Vertex) -> bool:
    return min(a[0], b[0]) <= p[0] <= max(a[0], b[0]) and min(a[1], b[1]) <= p[1] <= max(a[1], b[1])


def segments_intersect(a: Vertex, b: Vertex, c: Vertex, d: Vertex) -> bool:
    """Whether closed segments ab and cd share a point (touching counts)."""
    d1, d2 = _orient(c, d, a), _orient(c, d, b)
    d3, d4 = _orient(a, b, c), _orient(a, b, d)
    if ((d1 > 0 and d2 < 0) or (d1 < 0 and d2 > 0)) and (
        (d3 > 0 and d4 < 0) or (d3 < 0 and d4 > 0)
    ):
        return True
    return (
        (d1 == 0 and _on_segment(c, d, a))
        or (d2 == 0 and _on_segment(c, d, b))
        or (d3 == 0 and _on_segment(a, b, c))
        or (d4 == 0 and _on_segment(a, b, d))
    )


def self_intersection(vertices: Sequence[Vertex]) -> tuple[int, int] | None:
    """The first pair of edges (i, j) of the closed ring that meet where they should not;
    edge i runs from vertex i to vertex i + 1. None for a simple polygon.

    Adjacent edges may share only their common vertex: folding back onto each other counts.
    O(n^2), which is fine for the buildings and zones operators draw (hundreds of vertices);
    the edge bounding boxes are sorted so that large rings stay quick in practice.
    """
    n = len(vertices)
    edges = [(vertices[i], vertices[(i + 1) % n]) for i in range(n)]
    order = sorted(range(n), key=lambda i: min(edges[i][0][0], edges[i][1][0]))
    for pos, i in enumerate(order):
        a, b = edges[i]
        max_x = max(a[0], b[0])
        for j in order[pos + 1 :]:
            c, d = edges[j]
            if min(c[0], d[0]) > max_x:
                break
            lo, hi = min(i, j), max(i, j)
            adjacent = hi - lo == 1 or (lo == 0 and hi == n - 1)
            if adjacent:
                # Shared vertex s; the other two ends must not lie on the other edge.
                first, second = (lo, hi) if hi - lo == 1 else (hi, lo)
                p, s = edges[first]
                _, q = edges[second]
                if _orient(p, s, q) == 0 and (_on_segment(p, s, q) or _on_segment(s, q, p)):
                    return lo, hi
                continue
            if segments_intersect(a, b, c, d):
                return lo, hi
    return None


def point_in_polygon(point: Sequence[float], vertices: Sequence[Vertex]) -> bool:
    """Even-odd rule; a point on the boundary may go either way (callers use distances)."""
    x, y = point[0], point[1]
    inside = False
    n = len(vertices)
    for i in range(n):
        x1, y1 = vertices[i]
        x2, y2 = vertices[(i + 1) % n]
        if (y1 > y) != (y2 > y):
            t = (y - y1) / (y2 - y1)
            if x < x1 + t * (x2 - x1):
                inside = not inside
    return inside


def point_segment_distance(p: Sequence[float], a: Vertex, b: Vertex) -> float:
    ax, ay = a
    dx, dy = b[0] - ax, b[1] - ay
    length2 = dx * dx + dy * dy
    t = 0.0 if length2 == 0 else max(0.0, min(1.0, ((p[0] - ax) * dx + (p[1] - ay) * dy) / length2))
    return math.hypot(p[0] - (ax + t * dx), p[1] - (ay + t * dy))


def point_polygon_distance(point: Sequence[float], vertices: Sequence[Vertex]) -> float:
    """Distance from ``point`` to the closed polygon region: 0 inside."""
    if point_in_polygon(point, vertices):
        return 0.0
    n = len(vertices)
    return min(point_segment_distance(point, vertices[i], vertices[(i + 1) % n]) for i in range(n))
