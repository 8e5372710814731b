"""Geofence zones for polygon and corridor obstacles, and their simplification.

A fence zone Z for an obstacle O is a second line of defence, so it must hold two things:
it covers the obstacle (O ⊆ Z), and the planned path never breaches it, which holds when Z
stays inside the inflated obstacle (Z ⊆ O ⊕ disc(inflation)): the path keeps the
inflation distance from O. Polygons are fenced as drawn (Z = O). A corridor (a polyline
with a half-width) has no polygon that equals it, so its zone is the polygon
circumscribing its rounded ends and joins, which needs some inflation to fit.

``simplify_zones`` (``--fence-simplify``) gives obstacles whose inflated outlines overlap
one zone where one fits, and replaces each zone by the polygon with the fewest vertices
among: itself, its convex hull, and ``Z ⊕ disc(a)`` simplified by Douglas-Peucker with
tolerance ``a`` (for a few ``a`` up to half the inflation). Every candidate is *verified*
before it is used: it covers each member exactly (a polygon: GEOS ``covers``; a corridor:
its centre line lies inside and at least the half-width from the zone's boundary), and it
lies inside the inscribed polygon of the inflated outline (vertices on its arcs), hence
inside the exact rounded region. A zone no candidate fits stays as it was. shapely
(GEOS) does the polygon operations.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import shapely
from shapely.geometry.base import BaseGeometry

from mavmission.world.obstacles import signed_area

__all__ = ["FenceZone", "Shape", "corridor_ring", "exact_zone", "simplify_zones"]

Vertex = tuple[float, float]
#: Arc segments per quarter circle for the inscribed approximation of inflated regions.
_ARC = 32
#: GEOS splits a round join into n = round(angle / quantum) equal segments, so one segment
#: spans up to 1.5 quanta (quantum = 90° / quad_segs). A buffer of distance
#: d = r / cos(0.75 * quantum) therefore keeps every chord at least r from the line.
_HALF_SPAN = 0.75 * math.pi / 2
#: Slack (metres) allowed in the containment checks, for floating-point noise in GEOS.
_EPS = 1e-7


@dataclass(frozen=True)
class FenceZone:
    """One exclusion polygon for the fence: counter-clockwise ``ring`` in local metres, and
    the ``labels`` of the obstacles it covers (several after merging)."""

    ring: tuple[Vertex, ...]
    labels: tuple[str, ...]


def _ring(geom: shapely.Polygon) -> tuple[Vertex, ...]:
    geom = shapely.geometry.polygon.orient(geom, 1.0)
    return tuple((float(x), float(y)) for x, y in geom.exterior.coords[:-1])


#: An obstacle to fence: (vertices, half-width, label): a polygon's ring with half-width 0,
#: or a corridor's centre line with its half-width.
Shape = tuple[Sequence[Vertex], float, str]


def _geometry(shape: Shape) -> BaseGeometry:
    points, radius, _ = shape
    return shapely.Polygon(points) if radius <= 0 else shapely.LineString(points)


def _circumscribed(raw: BaseGeometry, radius: float, quads: int) -> BaseGeometry:
    """A buffer whose chords all keep at least ``radius`` from ``raw``."""
    return raw.buffer(radius / math.cos(_HALF_SPAN / quads), quad_segs=quads)


def _covers(zone: shapely.Polygon, raw: BaseGeometry, radius: float) -> bool:
    """``raw`` ⊕ disc(``radius``) ⊆ ``zone``, exactly up to :data:`_EPS`."""
    if radius <= 0:
        return bool(zone.buffer(_EPS).covers(raw))
    return bool(zone.covers(raw)) and float(zone.exterior.distance(raw)) >= radius - _EPS


def _valid(zone: BaseGeometry) -> bool:
    return (
        isinstance(zone, shapely.Polygon)
        and zone.is_valid
        and not zone.interiors
        and len(zone.exterior.coords) >= 4
    )


def corridor_ring(
    points: Sequence[Vertex], radius: float, inflation: float
) -> tuple[Vertex, ...] | None:
    """A polygon around the corridor ``points`` ⊕ disc(``radius``) that stays inside
    ``points`` ⊕ disc(``radius + inflation``); None when the inflation is too small for any
    buffer of at most 16 segments per quarter circle, or when the corridor encloses a hole
    (a polygon fence has none)."""
    line = shapely.LineString(points)
    limit = line.buffer(radius + inflation, quad_segs=_ARC).buffer(_EPS)
    for quads in (2, 4, 8, 16):
        zone = _circumscribed(line, radius, quads)
        if not isinstance(zone, shapely.Polygon) or not _valid(zone):
            continue
        if limit.covers(zone) and _covers(zone, line, radius):
            return _ring(zone)
    return None


def simplify_zones(shapes: Sequence[Shape], inflation: float) -> list[FenceZone]:
    """Fewer fence vertices for ``shapes`` (see :data:`Shape`).

    Obstacles whose inflated outlines overlap may share one zone (it must bridge the gap
    between them inside their inflated outlines); otherwise each gets its own, the smallest
    verified candidate, or its unsimplified zone when none verifies.
    """
    raws = [_geometry(shape) for shape in shapes]
    cores = [
        raw if shape[1] <= 0 else _circumscribed(raw, shape[1], 16)
        for raw, shape in zip(raws, shapes, strict=True)
    ]
    limits = [
        raw.buffer(shape[1] + inflation, quad_segs=_ARC)
        for raw, shape in zip(raws, shapes, strict=True)
    ]
    zones: list[FenceZone] = []
    for group in _overlapping(limits):
        members = [(raws[i], shapes[i][1]) for i in group]
        if len(group) > 1:
            core = shapely.union_all([cores[i] for i in group])
            limit = shapely.union_all([limits[i] for i in group])
            best = _best(core, limit, inflation, members)
            if best is not None:
                zones.append(FenceZone(_ring(best), tuple(shapes[i][2] for i in group)))
                continue
        for i in group:
            if shapes[i][1] <= 0 and len(shapes[i][0]) <= 4 and _convex(shapes[i][0]):
                # Nothing beats a convex quadrilateral or triangle: its hull is itself, and
                # growing then simplifying gives a quadrilateral again.
                zones.extend(exact_zone(shapes[i], inflation))
                continue
            own = _best(cores[i], limits[i], inflation, [(raws[i], shapes[i][1])])
            if own is None:
                zones.extend(exact_zone(shapes[i], inflation))
            else:
                zones.append(FenceZone(_ring(own), (shapes[i][2],)))
    return zones


def exact_zone(shape: Shape, inflation: float) -> list[FenceZone]:
    """The unsimplified zone: the polygon as drawn, or a corridor's tight circumscribing
    polygon; empty when a corridor has too little inflation for any."""
    points, radius, label = shape
    if radius <= 0:  # map polygons are validated counter-clockwise already
        ring = tuple((float(x), float(y)) for x, y in points)
        if signed_area(ring) < 0:
            ring = ring[::-1]
        return [FenceZone(ring, (label,))]
    body = corridor_ring(points, radius, inflation)
    return [] if body is None else [FenceZone(body, (label,))]


def _overlapping(shapes: Sequence[BaseGeometry]) -> list[list[int]]:
    """Groups of shapes that touch or overlap (connected components)."""
    tree = shapely.STRtree(list(shapes))
    parent = list(range(len(shapes)))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    left, right = tree.query(list(shapes), predicate="intersects")
    for a, b in zip(left.tolist(), right.tolist(), strict=True):
        ra, rb = find(a), find(b)
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)
    groups: dict[int, list[int]] = {}
    for i in range(len(shapes)):
        groups.setdefault(find(i), []).append(i)
    return list(groups.values())


def _convex(ring: Sequence[Vertex]) -> bool:
    """Whether every turn of the ring goes the same way (collinear turns allowed)."""
    n = len(ring)
    turns = [
        (ring[(k + 1) % n][0] - ring[k][0]) * (ring[(k + 2) % n][1] - ring[(k + 1) % n][1])
        - (ring[(k + 1) % n][1] - ring[k][1]) * (ring[(k + 2) % n][0] - ring[(k + 1) % n][0])
        for k in range(n)
    ]
    return all(t >= 0 for t in turns) or all(t <= 0 for t in turns)


def _vertices(geom: shapely.Polygon) -> int:
    return len(geom.exterior.coords) - 1


def _best(
    core: BaseGeometry,
    limit: BaseGeometry,
    inflation: float,
    members: Sequence[tuple[BaseGeometry, float]],
) -> shapely.Polygon | None:
    """The verified candidate with the fewest vertices, or None."""
    candidates: list[BaseGeometry] = [core, core.convex_hull]
    for fraction in (0.5, 0.25, 0.1):
        grow = inflation * fraction
        if grow > 0:
            candidates.append(core.buffer(grow, quad_segs=2, join_style="mitre").simplify(grow))
            candidates.append(core.buffer(grow, quad_segs=1).simplify(grow))
    bound = limit.buffer(_EPS)
    fitting = [
        c
        for c in candidates
        if isinstance(c, shapely.Polygon)
        and _valid(c)
        and bound.covers(c)
        and all(_covers(c, raw, radius) for raw, radius in members)
    ]
    if not fitting:
        return None
    return min(fitting, key=_vertices)
