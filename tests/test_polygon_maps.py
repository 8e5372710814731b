"""Polygon obstacles and polygon workspaces in map format v1: what is read, what is refused."""

from __future__ import annotations

import pytest

from mavmission.errors import InputError, MapError
from mavmission.planning.problem import Problem
from mavmission.world.mapfile import parse_map
from mavmission.world.obstacles import point_polygon_distance, self_intersection, signed_area

HEAD = """version: 1
origin: {lat: 47.4, lon: 8.5, alt: 400}
start: [0, 0]
goal: [100, 0]
altitude: 30
safety_margin: 0.5
"""


def parsed(obstacles: str, extra: str = ""):
    return parse_map(HEAD + extra + "obstacles:\n" + obstacles, "m.yaml")


def refused(obstacles: str, extra: str = "") -> str:
    with pytest.raises(MapError) as info:
        parsed(obstacles, extra)
    return str(info.value)


def test_a_polygon_is_read_counter_clockwise_without_its_closing_vertex() -> None:
    spec = parsed(
        "  - {center: [50, 30], radius: 2}\n"
        "  - {polygon: [[40, 10], [40, 20], [60, 20], [60, 10], [40, 10]], name: hangar, "
        "height: 14}\n"
    )
    (poly,) = spec.polygons
    assert poly.index == 1 and poly.name == "hangar" and poly.height == 14
    assert len(poly.vertices) == 4 and poly.area == pytest.approx(200.0)
    assert spec.obstacles[0].index == 0 and spec.obstacles[0].height is None
    assert poly.label == "obstacles[1] 'hangar'"


@pytest.mark.parametrize(
    ("ring", "says"),
    [
        ("[[40, 10], [60, 20], [60, 10], [40, 20]]", "intersects itself: edge 0"),
        ("[[40, 10], [50, 10], [60, 10]]", "zero area"),
        ("[[40, 10], [50, 10]]", "at least 3 vertices"),
        ("[[40, 10], [50, 10], [50, 10], [45, 20]]", "repeats vertex 1"),
        ("[[40, 10], [50, .nan], [45, 20]]", "NaN"),
        ("[[40, 10], [50, 10], [50, 20], [45, 5], [45, 15]]", "intersects itself"),
    ],
)
def test_bad_polygons_are_refused_naming_the_obstacle(ring: str, says: str) -> None:
    message = refused(f"  - {{polygon: {ring}}}\n")
    assert "obstacles[0].polygon" in message and says in message


def test_start_inside_an_inflated_polygon_is_refused() -> None:
    message = refused("  - {polygon: [[-0.2, 0.3], [5, 0.3], [5, 5], [-0.2, 5]], name: shed}\n")
    assert "start" in message and "'shed'" in message


def test_polygons_are_2d_only() -> None:
    text = HEAD.replace("start: [0, 0]", "start: [0, 0, 5]").replace(
        "goal: [100, 0]", "goal: [9, 9, 5]"
    )
    text = text.replace("altitude: 30\n", "")
    with pytest.raises(MapError, match="2D maps only"):
        parse_map(text + "obstacles:\n  - {polygon: [[1, 1], [2, 1], [2, 2]]}\n", "m.yaml")


def test_a_polygon_workspace_is_its_bounding_box_plus_the_ring() -> None:
    spec = parsed(
        "  []\n", "bounds: {polygon: [[-5, -5], [120, -5], [120, 5], [50, 2], [-5, 5]]}\n"
    )
    assert spec.bounds is not None and spec.bounds.polygon is not None
    assert spec.bounds.min == (-5, -5) and spec.bounds.max == (120, 5)
    assert spec.bounds.contains((0, 0)) and not spec.bounds.contains((50, 4))


def test_the_problem_carries_polygons_workspace_and_inflation() -> None:
    spec = parsed(
        "  - {polygon: [[40, -10], [60, -10], [60, 10], [40, 10]], name: hangar}\n"
        "  - {center: [20, 30], radius: 2}\n",
        "bounds: {polygon: [[-5, -20], [120, -20], [120, 40], [-5, 40]]}\n",
    )
    problem = Problem.from_map(spec)
    assert problem.has_polygons and len(problem.polygons) == 1
    assert problem.polygons[0].shape == (4, 2) and problem.inflation == 0.5
    assert problem.polygon_labels == ("obstacles[0] 'hangar'",)
    assert problem.workspace is not None and problem.workspace.shape == (4, 2)
    assert list(problem.radii) == [2.5] and problem.dropped == ""


def test_obstacles_lower_than_the_flight_altitude_are_dropped_and_counted() -> None:
    spec = parsed(
        "  - {polygon: [[40, -10], [60, -10], [60, 10], [40, 10]], name: shed, height: 29}\n"
        "  - {polygon: [[40, 20], [60, 20], [60, 30], [40, 30]], name: tower, height: 29.5}\n"
        "  - {center: [20, 30], radius: 2, height: 10}\n"
        "  - {center: [20, -30], radius: 2}\n"
    )
    problem = Problem.from_map(spec)
    # 29 + 0.5 < 30 is dropped; 29.5 + 0.5 reaches the altitude and blocks.
    assert problem.polygon_labels == ("obstacles[1] 'tower'",)
    assert problem.labels == ("obstacles[3]",)
    assert problem.dropped.startswith("2 obstacles lower than the flight altitude (30 m)")
    assert "'shed'" in problem.dropped and "obstacles[2]" in problem.dropped


def test_the_seed_planner_refuses_polygons_with_a_clear_message() -> None:
    from mavmission.planning.dispatch import plan

    spec = parsed("  - {polygon: [[40, -10], [60, -10], [60, 10], [40, 10]]}\n")
    with pytest.raises(InputError, match=r"seed planner .* circles only .* 1 polygon"):
        plan(Problem.from_map(spec), "seed")


def test_polygon_predicates() -> None:
    square = ((0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0))
    assert signed_area(square) == 1.0 and signed_area(square[::-1]) == -1.0
    assert self_intersection(square) is None
    assert self_intersection(((0.0, 0.0), (1.0, 1.0), (1.0, 0.0), (0.0, 1.0))) == (0, 2)
    assert point_polygon_distance((0.5, 0.5), square) == 0.0
    assert point_polygon_distance((3.0, 0.5), square) == 2.0
    assert point_polygon_distance((2.0, 2.0), square) == pytest.approx(2**0.5)
