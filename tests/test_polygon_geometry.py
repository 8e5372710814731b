"""The independent checker on polygons, corridors and polygon workspaces, against shapely.

A segment is valid only if it keeps the inflation from the *closed* polygon region: one that
lies inside a polygon has distance 0. Corridors are polylines with a half-width; a polygon
workspace keeps the path inside its ring and the inflation away from its edges.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Point
from shapely.geometry import Polygon as ShapelyPolygon

from mavmission.planning.geometry import check_path

NONE = np.zeros((0, 2)), np.zeros(0)


@st.composite
def star_polygons(draw: st.DrawFn) -> np.ndarray:
    """Simple polygons (star-shaped around a centre, so possibly concave), CCW."""
    n = draw(st.integers(3, 9))
    cx = draw(st.floats(-5, 5))
    cy = draw(st.floats(-5, 5))
    angles = sorted(draw(st.lists(st.floats(0, 2 * math.pi), min_size=n, max_size=n, unique=True)))
    assume(
        all(
            b - a > 0.05
            for a, b in zip(angles, [*angles[1:], angles[0] + 2 * math.pi], strict=True)
        )
    )
    radii = draw(st.lists(st.floats(0.3, 4.0), min_size=n, max_size=n))
    pts = np.array(
        [[cx + r * math.cos(a), cy + r * math.sin(a)] for a, r in zip(angles, radii, strict=True)]
    )
    assume(ShapelyPolygon(pts).is_valid and ShapelyPolygon(pts).area > 0.05)
    return pts


points = st.tuples(st.floats(-10, 10), st.floats(-10, 10))


@settings(max_examples=400, deadline=None)
@given(star_polygons(), points, points, st.floats(0.01, 2.0))
def test_segment_polygon_clearance_matches_shapely(
    poly: np.ndarray, a: tuple[float, float], b: tuple[float, float], r: float
) -> None:
    dist = (
        LineString([a, b]).distance(ShapelyPolygon(poly))
        if a != b
        else Point(a).distance(ShapelyPolygon(poly))
    )
    assume(abs(dist - r) > 1e-7)
    ok = check_path([a, b], *NONE, polygons=[poly], inflation=r).ok
    assert ok == (dist >= r)


@settings(max_examples=200, deadline=None)
@given(star_polygons(), points, points, points, st.floats(0.01, 1.5))
def test_a_polyline_is_valid_iff_every_segment_clears(
    poly: np.ndarray,
    a: tuple[float, float],
    m: tuple[float, float],
    b: tuple[float, float],
    r: float,
) -> None:
    shp = ShapelyPolygon(poly)
    d1 = LineString([a, m]).distance(shp) if a != m else Point(a).distance(shp)
    d2 = LineString([m, b]).distance(shp) if m != b else Point(m).distance(shp)
    assume(abs(d1 - r) > 1e-7 and abs(d2 - r) > 1e-7)
    assert check_path([a, m, b], *NONE, polygons=[poly], inflation=r).ok == (min(d1, d2) >= r)


@settings(max_examples=300, deadline=None)
@given(
    st.lists(points, min_size=2, max_size=5, unique=True),
    points,
    points,
    st.floats(0.0, 1.0),
    st.floats(0.01, 1.0),
)
def test_segment_corridor_clearance_matches_shapely(
    line: list[tuple[float, float]],
    a: tuple[float, float],
    b: tuple[float, float],
    half: float,
    r: float,
) -> None:
    seg = LineString([a, b]) if a != b else Point(a)
    dist = seg.distance(LineString(line))
    # GEOS answers inf for a line whose vertices differ only by ~1e-271 (seen with
    # hypothesis): no reference there.
    assume(math.isfinite(dist))
    width = half + r
    assume(abs(dist - width) > 1e-7)
    ok = check_path([a, b], *NONE, corridors=[np.array(line)], corridor_widths=[width]).ok
    assert ok == (dist >= width)


@settings(max_examples=300, deadline=None)
@given(star_polygons(), points, points, st.floats(0.01, 1.0))
def test_workspace_ring_keeps_the_path_inside_and_away_from_its_edges(
    ring: np.ndarray, a: tuple[float, float], b: tuple[float, float], r: float
) -> None:
    shp = ShapelyPolygon(ring)
    seg = LineString([a, b]) if a != b else Point(a)
    dist = seg.distance(shp.exterior)
    assume(abs(dist - r) > 1e-7)
    valid = shp.contains(seg) and dist >= r
    assert check_path([a, b], *NONE, workspace=ring, inflation=r).ok == valid


SQUARE = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]])


def test_a_segment_inside_a_polygon_is_invalid_however_far_from_its_edges() -> None:
    check = check_path([(1.5, 2.0), (2.5, 2.0)], *NONE, polygons=[SQUARE], inflation=0.5)
    assert not check.ok and "polygon 0" in check.reason


def test_rounded_corners_not_mitred() -> None:
    # 0.45 m from the corner diagonally: inside a mitred (square) inflation of 0.5, outside
    # the exact rounded one only if the distance to the corner is >= 0.5.
    corner = 4.0 + 0.5 / math.sqrt(2) + 1e-6
    assert check_path(
        [(corner, corner), (corner + 5, corner)], *NONE, polygons=[SQUARE], inflation=0.5
    ).ok
    near = 4.0 + 0.5 / math.sqrt(2) - 1e-4
    assert not check_path(
        [(near, near), (near + 5, near)], *NONE, polygons=[SQUARE], inflation=0.5
    ).ok


def test_without_inflation_touching_is_allowed_but_entering_is_not() -> None:
    assert check_path([(0.0, 0.0), (0.0, 4.0)], *NONE, polygons=[SQUARE], inflation=0.0).ok
    assert not check_path([(0.0, 0.0), (4.0, 4.0)], *NONE, polygons=[SQUARE], inflation=0.0).ok
    assert not check_path([(-1.0, 2.0), (5.0, 2.0)], *NONE, polygons=[SQUARE], inflation=0.0).ok


def test_a_concave_workspace_is_not_left_between_two_inside_vertices() -> None:
    u_shape = np.array(
        [[0, 0], [10, 0], [10, 10], [7, 10], [7, 3], [3, 3], [3, 10], [0, 10]], float
    )
    assert check_path(
        [(1.5, 9.0), (1.5, 1.5), (8.5, 1.5), (8.5, 9.0)], *NONE, workspace=u_shape, inflation=0.5
    ).ok
    check = check_path([(1.5, 9.0), (8.5, 9.0)], *NONE, workspace=u_shape, inflation=0.0)
    assert not check.ok and "leaves the workspace" in check.reason


@pytest.mark.parametrize("width", [0.4, 0.6])
def test_a_corridor_blocks_within_its_half_width(width: float) -> None:
    line = np.array([[0.0, 0.0], [10.0, 0.0]])
    ok = check_path([(5.0, 0.5), (6.0, 0.5)], *NONE, corridors=[line], corridor_widths=[width]).ok
    assert ok == (width < 0.5)
