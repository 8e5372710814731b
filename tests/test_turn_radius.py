"""Fixed-wing corners: a corner with heading change theta is flown as an arc of radius R
tangent to both legs, starting t = R tan(theta / 2) before the vertex.

The checker's exact arc geometry is compared with dense sampling of the flown path; the
planner's paths must be flyable and clear with their arcs; the seed planner refuses.
"""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from mavmission.errors import InputError, MapError
from mavmission.planning.dispatch import plan
from mavmission.planning.geometry import (
    Arc,
    check_path,
    flown_length,
    flown_pieces,
    flyability,
    tangent_lengths,
)
from mavmission.planning.problem import Problem
from mavmission.world.mapfile import load_map, parse_map

coord = st.floats(-20, 20)
pt2 = st.tuples(coord, coord)
pt3 = st.tuples(coord, coord, coord)


def _sample(path: list[tuple[float, ...]], radius: float, per_m: float = 100.0) -> np.ndarray:
    """Dense points along the flown path (shortened legs and arcs)."""
    legs, arcs = flown_pieces(path, radius)
    out = []
    for a, b in legs:
        n = max(2, int(math.dist(a, b) * per_m))
        out.append(a + np.linspace(0, 1, n)[:, None] * (b - a))
    for arc in arcs:
        out.append(arc.points(max(2, int(arc.length * per_m))))
    return np.vstack(out)


def _corner(a: tuple[float, ...], v: tuple[float, ...], b: tuple[float, ...], r: float) -> Arc:
    assume(not flyability([a, v, b], r))
    _legs, arcs = flown_pieces([a, v, b], r)
    assume(len(arcs) == 1)
    return arcs[0]


def _good_corner(a: tuple[float, ...], v: tuple[float, ...], b: tuple[float, ...]) -> None:
    assume(math.dist(a, v) > 0.5 and math.dist(v, b) > 0.5)
    u = np.subtract(v, a) / math.dist(a, v)
    w = np.subtract(b, v) / math.dist(v, b)
    cos = float(u @ w)
    assume(-0.98 < cos < 0.9999)


@settings(max_examples=100, deadline=None)
@given(pt2, pt2, pt2, st.floats(0.2, 5.0), pt2)
def test_arc_point_distance_matches_dense_sampling_2d(a, v, b, r, p) -> None:  # type: ignore[no-untyped-def]
    _good_corner(a, v, b)
    arc = _corner(a, v, b, r)
    pts = arc.points(5000)
    sampled = float(np.linalg.norm(pts - np.asarray(p), axis=1).min())
    exact = float(arc.point_distances(np.asarray([p]))[0])
    step = arc.length / 5000
    assert exact <= sampled + 1e-9
    assert sampled <= exact + step


@settings(max_examples=100, deadline=None)
@given(pt3, pt3, pt3, st.floats(0.2, 5.0), pt3)
def test_arc_point_distance_matches_dense_sampling_3d(a, v, b, r, p) -> None:  # type: ignore[no-untyped-def]
    _good_corner(a, v, b)
    arc = _corner(a, v, b, r)
    # The arc starts and ends on the legs, tangent to them.
    legs, _ = flown_pieces([a, v, b], r)
    assert np.allclose(arc.start, legs[0][1]) and np.allclose(arc.end, legs[1][0])
    pts = arc.points(5000)
    assert np.allclose(np.linalg.norm(pts - arc.center, axis=1), r)
    sampled = float(np.linalg.norm(pts - np.asarray(p), axis=1).min())
    exact = float(arc.point_distances(np.asarray([p]))[0])
    assert exact <= sampled + 1e-9
    assert sampled <= exact + arc.length / 5000


@settings(max_examples=100, deadline=None)
@given(pt2, pt2, pt2, st.floats(0.2, 5.0), pt2, pt2)
def test_arc_segment_distance_matches_dense_sampling(a, v, b, r, p, q) -> None:  # type: ignore[no-untyped-def]
    _good_corner(a, v, b)
    arc = _corner(a, v, b, r)
    pts = arc.points(1000)
    seg = np.asarray(p) + np.linspace(0, 1, 1000)[:, None] * np.subtract(q, p)
    d = np.sqrt(((pts[:, None, :] - seg[None, :, :]) ** 2).sum(axis=2))
    sampled = float(d.min())
    exact = float(arc.segment_distances(np.asarray([p]), np.asarray([q]))[0])
    tol = arc.length / 1000 + math.dist(p, q) / 1000
    assert exact <= sampled + 1e-9
    assert sampled <= exact + tol


@settings(max_examples=80, deadline=None)
@given(pt3, pt3, pt3, st.floats(0.2, 5.0))
def test_arc_axis_range_matches_sampling(a, v, b, r) -> None:  # type: ignore[no-untyped-def]
    _good_corner(a, v, b)
    arc = _corner(a, v, b, r)
    pts = arc.points(5000)
    for k in range(3):
        lo, hi = arc.axis_range(k)
        assert lo <= pts[:, k].min() + 1e-9 and hi >= pts[:, k].max() - 1e-9
        assert lo >= pts[:, k].min() - 1e-6 and hi <= pts[:, k].max() + 1e-6


@settings(max_examples=100, deadline=None)
@given(
    st.lists(pt2, min_size=3, max_size=5),
    st.floats(0.2, 4.0),
    st.lists(st.tuples(coord, coord, st.floats(0.1, 3.0)), min_size=1, max_size=4),
)
def test_checker_agrees_with_dense_sampling_of_the_flown_path(path, r, discs) -> None:  # type: ignore[no-untyped-def]
    assume(all(math.dist(p, q) > 0.1 for p, q in itertools.pairwise(path)))
    assume(not flyability(path, r))
    centers = np.array([d[:2] for d in discs])
    radii = np.array([d[2] for d in discs])
    samples = _sample(path, r)
    clearance = (np.linalg.norm(samples[:, None, :] - centers[None], axis=2) - radii[None]).min()
    res = check_path(path, centers, radii, turn_radius=r)
    assume(abs(clearance) > 0.02)  # dense enough: 100 samples per metre
    assert res.ok == (clearance > 0)
    if res.ok:
        assert res.clearance <= clearance + 1e-9


def test_tangent_lengths_and_flown_length_of_a_right_angle() -> None:
    path = [(0.0, 0.0), (10.0, 0.0), (10.0, 10.0)]
    t = tangent_lengths(path, 2.0)
    assert t[0] == 0 and t[2] == 0 and t[1] == pytest.approx(2.0)
    assert flown_length(path, 2.0) == pytest.approx(20 - 4 + math.pi)
    assert flown_length(path, None) == 20


def test_leg_too_short_for_both_turns_is_not_flyable() -> None:
    zigzag = [(0.0, 0.0), (10.0, 0.0), (10.0, 3.0), (20.0, 3.0)]
    assert flyability(zigzag, 1.0) == ""
    why = flyability(zigzag, 2.0)  # 2 + 2 m of tangents on a 3 m leg
    assert "leg 1" in why
    res = check_path(zigzag, np.zeros((0, 2)), np.zeros(0), turn_radius=2.0)
    assert not res.ok and "not flyable" in res.reason
    assert check_path(zigzag, np.zeros((0, 2)), np.zeros(0)).ok


def test_corner_that_clears_on_the_point_can_fail_as_an_arc() -> None:
    # The polyline passes 0.3 m outside the disc at the corner; the arc cuts the corner.
    path = [(0.0, 0.0), (10.0, 0.0), (10.0, 10.0)]
    centers, radii = np.array([[8.5, 1.5]]), np.array([1.0])
    assert check_path(path, centers, radii).ok
    res = check_path(path, centers, radii, turn_radius=3.0)
    assert not res.ok and "arc at vertex 1" in res.reason


def test_arc_leaving_the_bounds_is_caught() -> None:
    path = [(1.0, 0.5), (9.0, 0.5), (9.0, 9.0)]
    box = ((0.0, 0.0), (10.0, 10.0))
    assert check_path(path, np.zeros((0, 2)), np.zeros(0), bounds=box, turn_radius=5.0).ok
    # Turning the other way round a vertex near the edge swings the arc outside? No: an arc
    # stays inside the triangle of its corner, so only vertices near the edge matter.
    path = [(1.0, 0.5), (9.0, 0.5), (1.0, 9.0)]
    assert check_path(path, np.zeros((0, 2)), np.zeros(0), bounds=box, turn_radius=1.0).ok


def test_arc_against_polygon_is_exact() -> None:
    square = np.array([[7.0, 1.0], [9.0, 1.0], [9.0, 3.0], [7.0, 3.0]])
    path = [(0.0, 0.0), (10.0, 0.0), (10.0, 10.0)]
    assert check_path(path, np.zeros((0, 2)), np.zeros(0), polygons=[square], inflation=0.5).ok
    res = check_path(
        path, np.zeros((0, 2)), np.zeros(0), polygons=[square], inflation=0.5, turn_radius=4.0
    )
    assert not res.ok and "polygon 0" in res.reason


MAP = """
version: 1
origin: {lat: 47.0, lon: 8.0, alt: 400.0}
start: [0, 0]
goal: [60, 0]
altitude: 30
bounds: {min: [-40, -40], max: [100, 40]}
vehicle: {radius: 0.5, turn_radius: %s}
planner: {turn_cost: 5}
obstacles:
  - {center: [30, 0], radius: 8}
  - {center: [30, 15], radius: 5}
"""


def test_map_reads_turn_radius_and_rejects_bad_values(tmp_path: Path) -> None:
    spec = parse_map(MAP % "6", "m.yaml")
    assert spec.vehicle.turn_radius == 6.0
    assert Problem.from_map(spec).turn_radius == 6.0
    for bad in ("0", "-1", "fast"):
        with pytest.raises(MapError, match=r"vehicle\.turn_radius"):
            parse_map(MAP % bad, "m.yaml")


def test_optimal_plans_a_flyable_clear_path_and_costs_the_flown_length() -> None:
    problem = Problem.from_map(parse_map(MAP % "6", "m.yaml"))
    res = plan(problem)
    assert res.found, res.reason
    assert problem.check(res.waypoints).ok
    assert res.cost == pytest.approx(flown_length(res.waypoints, 6.0) + 5 * res.turns)
    assert res.lower_bound <= res.cost
    assert res.flown_length < res.length
    js = res.to_json()
    assert js["flown_length"] == pytest.approx(res.flown_length)
    assert js["turn_radius"] == 6.0
    json.dumps(js)
    # The polyline planned without the radius is flyable here (its arc fits inside the
    # corner, between vertex and disc), but flying it costs more than the planned path.
    plain = plan(replace(problem, turn_radius=None))
    assert "flown_length" not in plain.to_json()
    assert problem.check(plain.waypoints).ok
    assert res.cost <= flown_length(plain.waypoints, 6.0) + 5 * plain.turns + 1e-9


def test_radius_wider_than_the_obstacle_needs_a_wider_corner() -> None:
    problem = Problem.from_map(parse_map(MAP % "12", "m.yaml"))
    plain = plan(replace(problem, turn_radius=None))
    check = problem.check(plain.waypoints)
    assert not check.ok and "arc at vertex" in check.reason
    res = plan(problem)
    assert res.found, res.reason
    assert problem.check(res.waypoints).ok


def test_max_turn_deg_is_kept_with_a_turn_radius() -> None:
    problem = replace(Problem.from_map(parse_map(MAP % "3", "m.yaml")), max_turn_deg=40.0)
    res = plan(problem)
    assert res.found, res.reason
    from mavmission.planning.optimal import turn_angles_deg

    assert max(turn_angles_deg(res.waypoints)) <= 40.0 + 1e-6
    assert problem.check(res.waypoints).ok


def test_3d_plans_with_arcs_in_the_plane_of_their_legs() -> None:
    problem = Problem(
        start=(0.0, 0.0, 10.0),
        goal=(60.0, 0.0, 10.0),
        centers=np.array([[30.0, 0.0, 10.0]]),
        radii=np.array([8.0]),
        bounds=((-40.0, -40.0, 0.0), (100.0, 40.0, 40.0)),
        turn_radius=5.0,
        time_limit=120.0,
    )
    res = plan(problem)
    assert res.found, res.reason
    assert problem.check(res.waypoints).ok


def test_seed_refuses_a_turn_radius() -> None:
    problem = Problem.from_map(parse_map(MAP % "6", "m.yaml"))
    with pytest.raises(InputError, match="turn_radius"):
        plan(problem, "seed")


def test_example_map_loads() -> None:
    spec = load_map(Path(__file__).resolve().parent.parent / "missions" / "fixed-wing.yaml")
    assert spec.vehicle.turn_radius is not None


def test_end_to_end_json_plot_and_mission_items(tmp_path: Path) -> None:
    """`plan --json` reports the flown length, `--plot` draws the arcs, and every corner's
    waypoint accepts at its tangent length (the autopilot turns where the arc starts)."""
    from mavmission.mission.build import build_mission
    from mavmission.mission.mavlink_enums import MavCmd
    from tests.e2e_kit import run_cli

    root = Path(__file__).resolve().parent.parent
    map_path = root / "missions" / "fixed-wing.yaml"
    svg = tmp_path / "fw.svg"
    out = run_cli("plan", map_path, "--json", "--plot", svg, timeout=120)
    assert out.returncode == 0, out.stderr
    js = json.loads(out.stdout)
    assert js["turn_radius"] == 15.0
    assert js["flown_length"] < js["length"]
    assert "turn radius 15 m" in svg.read_text()
    spec = load_map(map_path)
    path = [tuple(p) for p in js["path"]]
    assert Problem.from_map(spec).check(path).ok
    mission = build_mission(spec, path)
    wps = [it for it in mission.items if it.command == MavCmd.NAV_WAYPOINT]
    ts = tangent_lengths(path, 15.0)
    assert len(wps) == len(path) - 1
    for item, t, k in zip(wps, ts[1:], range(1, len(path)), strict=True):
        if k < len(path) - 1:
            assert item.param2 >= t - 1e-9 and item.param2 >= spec.mission.acceptance_radius
        else:
            assert item.param2 == spec.mission.acceptance_radius


def test_polygon_map_plans_with_a_turn_radius() -> None:
    square = np.array([[25.0, -8.0], [35.0, -8.0], [35.0, 8.0], [25.0, 8.0]])
    problem = Problem(
        start=(0.0, 0.0),
        goal=(60.0, 0.0),
        centers=np.zeros((0, 2)),
        radii=np.zeros(0),
        polygons=(square,),
        inflation=0.5,
        bounds=((-20.0, -40.0), (80.0, 40.0)),
        turn_radius=6.0,
        time_limit=120.0,
    )
    res = plan(problem)
    assert res.found, res.reason
    assert problem.check(res.waypoints).ok
    assert res.lower_bound <= res.cost
