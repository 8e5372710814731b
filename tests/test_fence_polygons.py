"""Geofences for polygons, corridors and polygon workspaces, and ``--fence-simplify``.

The rule every fence zone obeys, checked here by dense sampling with our own point and
segment predicates (not with shapely, which builds the zones): it covers its obstacle, and
it stays inside the obstacle's inflated outline, so the planned path never breaches it.
"""

from __future__ import annotations

import itertools
import math

import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from mavmission.mission.build import FENCE_CAPACITY, build_mission
from mavmission.mission.fence import corridor_ring, simplify_zones
from mavmission.mission.mavlink_enums import MavCmd
from mavmission.world.geodesy import enu_to_geodetic
from mavmission.world.mapfile import parse_map
from mavmission.world.obstacles import point_in_polygon, point_segment_distance
from tests.missionkit import PATHS, spec_for

HEAD = """version: 1
origin: {lat: 47.4, lon: 8.5, alt: 400}
start: [0, 0]
goal: [100, 0]
altitude: 30
safety_margin: 1
"""
PATH = [(0.0, 0.0), (50.0, -20.0), (100.0, 0.0)]


def polygon_map(obstacles: str, extra: str = ""):
    return parse_map(HEAD + extra + "obstacles:\n" + obstacles, "m.yaml")


def test_polygons_become_exclusion_polygons_after_the_inclusion_ring() -> None:
    spec = polygon_map(
        "  - {polygon: [[40, -5], [60, -5], [60, 10], [40, 10]], name: hall}\n"
        "  - {center: [80, 20], radius: 3}\n",
        "bounds: {polygon: [[-10, -40], [110, -40], [110, 40], [50, 25], [-10, 40]]}\n",
    )
    fence = build_mission(spec, PATH).fence
    commands = [it.command for it in fence]
    assert commands == [MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION] * 5 + [
        MavCmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION
    ] * 4 + [MavCmd.NAV_FENCE_CIRCLE_EXCLUSION]
    assert [it.param1 for it in fence[:9]] == [5.0] * 5 + [4.0] * 4
    assert [it.seq for it in fence] == list(range(10))
    for it, (x, y) in zip(fence[5:9], spec.polygons[0].vertices, strict=True):
        lat, lon, _ = enu_to_geodetic(x, y, 0.0, spec.origin)
        assert (it.x, it.y) == (round(lat * 1e7), round(lon * 1e7))
    assert fence[9].param1 == pytest.approx(3 + 1)


def test_obstacles_below_the_flight_altitude_stay_out_of_the_fence() -> None:
    spec = polygon_map(
        "  - {polygon: [[40, -5], [60, -5], [60, 10], [40, 10]], height: 28.9}\n"
        "  - {polygon: [[40, 20], [60, 20], [60, 30]], height: 29.1, name: shed}\n"
        "  - {center: [80, 20], radius: 3, height: 5}\n"
    )
    mission = build_mission(spec, PATH)
    assert [it.param1 for it in mission.fence] == [3.0] * 3  # 29.1 m + 1 m: only the shed
    assert any("2 obstacle(s) lower than the flight altitude" in w for w in mission.warnings)


def test_a_zone_the_planned_path_crosses_is_left_out_with_a_warning() -> None:
    spec = polygon_map("  - {polygon: [[40, -30], [60, -30], [60, -10], [40, -10]]}\n")
    mission = build_mission(spec, PATH)
    assert mission.fence == ()
    assert any("crosses the fence polygon of obstacles[0]" in w for w in mission.warnings)


def _polyline_distance(p: tuple[float, float], points: list[tuple[float, float]]) -> float:
    return min(point_segment_distance(p, a, b) for a, b in itertools.pairwise(points))


def _ring_samples(ring: tuple[tuple[float, float], ...], per_edge: int = 8):
    n = len(ring)
    for i in range(n):
        (ax, ay), (bx, by) = ring[i], ring[(i + 1) % n]
        for k in range(per_edge):
            t = k / per_edge
            yield (ax + t * (bx - ax), ay + t * (by - ay))


def _inside_or_on(p: tuple[float, float], ring: tuple[tuple[float, float], ...]) -> bool:
    if point_in_polygon(p, ring):
        return True
    n = len(ring)
    return min(point_segment_distance(p, ring[i], ring[(i + 1) % n]) for i in range(n)) < 1e-6


millimetres = st.floats(-50, 50).map(lambda v: round(v, 3))  # coordinates as maps hold them
points = st.tuples(millimetres, millimetres)


@settings(max_examples=60, deadline=None)
@given(st.lists(points, min_size=2, max_size=4), st.floats(0.5, 8), st.floats(0.05, 4))
def test_a_corridor_zone_covers_the_corridor_and_stays_inside_its_inflation(
    line: list[tuple[float, float]], radius: float, inflation: float
) -> None:
    if any(math.dist(a, b) < 1e-3 for a, b in itertools.pairwise(line)):
        return
    ring = corridor_ring(line, radius, inflation)
    if ring is None:  # only when even 16 segments per quarter circle stick out too far,
        # or the corridor loops around a hole, which a fence polygon cannot have
        looped = shapely.LineString(line).buffer(radius * 1.01).interiors
        assert radius * (1 / math.cos(0.75 * math.pi / 32) - 1) > inflation * 0.5 or looped
        return
    for p in _ring_samples(ring):
        assert _polyline_distance(p, line) <= radius + inflation + 1e-7
    for a, b in itertools.pairwise(line):  # the body's boundary, sampled
        for k in range(64):
            angle = 2 * math.pi * k / 64
            for c in (a, b):
                p = (c[0] + radius * math.cos(angle), c[1] + radius * math.sin(angle))
                assert _inside_or_on(p, ring)
        for t in (0.25, 0.5, 0.75):
            m = (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]))
            length = math.dist(a, b)
            nx, ny = -(b[1] - a[1]) / length, (b[0] - a[0]) / length
            for side in (1, -1):
                assert _inside_or_on((m[0] + side * radius * nx, m[1] + side * radius * ny), ring)


def _rectangle(x: float, y: float, w: float, h: float) -> tuple[tuple[float, float], ...]:
    return ((x, y), (x + w, y), (x + w, y + h), (x, y + h))


@settings(max_examples=40, deadline=None)
@given(
    st.lists(
        st.tuples(st.floats(0, 60), st.floats(0, 60), st.floats(1, 12), st.floats(1, 12)),
        min_size=1,
        max_size=6,
    ),
    st.floats(0.0, 3.0),
)
def test_simplified_zones_cover_every_obstacle_and_stay_inside_the_inflation(
    boxes: list[tuple[float, float, float, float]], inflation: float
) -> None:
    rings = [_rectangle(*b) for b in boxes]
    zones = simplify_zones([(r, 0.0, f"o{i}") for i, r in enumerate(rings)], inflation)
    assert sorted(label for z in zones for label in z.labels) == sorted(
        f"o{i}" for i in range(len(rings))
    )
    by_label = {label: z.ring for z in zones for label in z.labels}
    for i, ring in enumerate(rings):
        zone = by_label[f"o{i}"]
        for p in _ring_samples(ring):
            assert _inside_or_on(p, zone), (i, p)
    for zone in zones:
        members = [rings[int(label[1:])] for label in zone.labels]
        for p in _ring_samples(zone.ring):
            gap = min(
                0.0
                if point_in_polygon(p, r)
                else min(point_segment_distance(p, r[k], r[(k + 1) % 4]) for k in range(4))
                for r in members
            )
            assert gap <= inflation + 1e-6, (zone.labels, p, gap)


def test_simplify_merges_a_terrace_and_fits_the_city_block_into_px4() -> None:
    spec = spec_for("city-block", "px4")
    plain = build_mission(spec, PATHS["city-block"])
    simple = build_mission(spec, PATHS["city-block"], fence_simplify=True)
    assert len(plain.fence) > FENCE_CAPACITY["px4"] >= len(simple.fence)
    assert any("try --fence-simplify" in w for w in plain.warnings)
    assert not any("usually stores at most" in w for w in simple.warnings)


def test_a_corridor_next_to_a_building_is_simplified_and_still_covered() -> None:
    line = [(0.0, 0.0), (30.0, 0.0), (30.0, 20.0)]
    house = _rectangle(5.0, 3.0, 10.0, 6.0)
    zones = simplify_zones([(line, 1.0, "wire"), (house, 0.0, "house")], 2.0)
    zone = next(z for z in zones if "wire" in z.labels)
    for a, b in itertools.pairwise(line):
        for t in (0.0, 0.5, 1.0):
            c = (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]))
            for k in range(32):
                angle = 2 * math.pi * k / 32
                assert _inside_or_on((c[0] + math.cos(angle), c[1] + math.sin(angle)), zone.ring)
    for p in _ring_samples(zone.ring):
        gap = _polyline_distance(p, line)
        if "house" in zone.labels and point_in_polygon(p, house):
            gap = 0.0
        assert gap <= 1.0 + 2.0 + 1e-6 or (
            "house" in zone.labels
            and min(point_segment_distance(p, house[k], house[(k + 1) % 4]) for k in range(4))
            <= 2.0 + 1e-6
        )
