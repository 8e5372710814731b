"""Routes through via points and a planned way home: legs planned one by one and joined."""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

import pytest

from mavmission.cli import commands as cli
from mavmission.errors import MapError, NoPathError
from mavmission.mission.build import build_mission
from mavmission.mission.mavlink_enums import MavCmd
from mavmission.pipeline import JobOptions, run_job
from mavmission.planning.geometry import check_path, path_cost
from mavmission.planning.problem import Problem
from mavmission.planning.route import plan_route
from mavmission.world.geodesy import e7_to_deg, geodetic_to_enu
from mavmission.world.mapfile import parse_map

ROOT = Path(__file__).resolve().parent.parent
MAP = """
version: 1
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
start: [0, 0]
goal: [420, 260]
VIA
altitude: 30
bounds: {min: [-50, -50], max: [500, 320]}
vehicle: {radius: 0.4, firmware: px4}
safety_margin: 1.0
obstacles:
  - {center: [120, 80], radius: 25, name: water tower}
  - {center: [200, 110], radius: 18, name: oak group north}
  - {center: [300, 180], radius: 30, name: chapel spire}
  - {center: [260, 90], radius: 15, name: crane}
planner: {algorithm: optimal, turn_cost: 10}
mission: {takeoff_altitude: 20, acceptance_radius: 2, end: END}
"""


def spec(via: str = "", end: str = "land", dim3: bool = False):  # type: ignore[no-untyped-def]
    text = MAP.replace("VIA", f"via: {via}" if via else "").replace("END", end)
    return parse_map(text, "route.yaml")


def test_a_route_passes_every_via_point_in_order_and_costs_the_sum_of_its_legs() -> None:
    s = spec("[[200, 250], [300, 0], [100, 200]]")
    problem = Problem.from_map(s)
    route = plan_route(problem, s.stops())
    r = route.result
    assert [(leg.source, leg.target) for leg in route.legs] == [
        ("start", "via[0]"),
        ("via[0]", "via[1]"),
        ("via[1]", "via[2]"),
        ("via[2]", "goal"),
    ]
    for leg, (a, b) in zip(route.legs, itertools.pairwise(s.stops()), strict=True):
        assert leg.result.waypoints[0] == a[1] and leg.result.waypoints[-1] == b[1]
    # Every stop is a vertex of the joined path, in order.
    stops = [p for _, p in s.stops()]
    positions = [r.waypoints.index(p) for p in stops]
    assert positions == sorted(positions)
    inner_stops = len(s.via)
    assert r.cost == pytest.approx(
        sum(leg.result.cost for leg in route.legs) + problem.turn_cost * inner_stops
    )
    assert r.cost == pytest.approx(path_cost(r.waypoints, problem.turn_cost))
    assert r.turns == sum(leg.result.turns for leg in route.legs) + inner_stops
    assert r.lower_bound == pytest.approx(
        sum(leg.result.lower_bound for leg in route.legs) + problem.turn_cost * inner_stops
    )
    assert 0 < r.lower_bound <= r.cost + 1e-6
    assert check_path(r.waypoints, problem.centers, problem.radii, bounds=problem.bounds).ok


def test_a_map_without_via_points_plans_exactly_as_before() -> None:
    s = spec()
    problem = Problem.from_map(s)
    from mavmission.planning.dispatch import plan

    direct = plan(problem)
    route = plan_route(problem, s.stops())
    assert route.result.waypoints == direct.waypoints
    assert len(route.legs) == 1 and route.legs[0].result.waypoints == direct.waypoints


def test_plan_json_lists_the_legs_and_keeps_the_whole_route_on_top(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "via.yaml"
    path.write_text(MAP.replace("VIA", "via: [[200, 250]]").replace("END", "land"))
    assert cli.main(["plan", str(path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    legs = out["legs"]
    assert [(leg["from"], leg["to"]) for leg in legs] == [("start", "via[0]"), ("via[0]", "goal")]
    for leg in legs:
        assert {"path", "length", "turns", "cost", "lower_bound"} <= set(leg)
        assert leg["lower_bound"] <= leg["cost"] + 1e-6
    assert out["path"][0] == [0.0, 0.0] and out["path"][-1] == [420.0, 260.0]
    assert [200.0, 250.0] in out["path"]
    assert out["cost"] == pytest.approx(sum(leg["cost"] for leg in legs) + 10.0)
    assert out["length"] == pytest.approx(sum(leg["length"] for leg in legs))


def _ring(center: tuple[float, float], radius: float, n: int = 24) -> str:
    """A closed ring of touching discs around ``center``: nothing gets in or out."""
    discs = []
    for k in range(n):
        a = 2 * math.pi * k / n
        x, y = center[0] + radius * math.cos(a), center[1] + radius * math.sin(a)
        discs.append(f"  - {{center: [{x:.3f}, {y:.3f}], radius: {radius * 0.2:.3f}}}")
    return "\n".join(discs)


def test_a_leg_without_a_path_is_exit_3_naming_the_leg(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = MAP.replace("VIA", "via: [[200, 250], [350, 20], [450, 300]]").replace("END", "land")
    text = text.replace("bounds: {min: [-50, -50], max: [500, 320]}\n", "")
    text = text.replace("obstacles:\n", "obstacles:\n" + _ring((450.0, 300.0), 20.0) + "\n")
    path = tmp_path / "trap.yaml"
    path.write_text(text)
    out_plan = tmp_path / "never.plan"
    assert cli.main(["plan", str(path), "-o", str(out_plan)]) == 3
    err = capsys.readouterr().err
    assert "no path: leg 2 (via[1] -> via[2]): " in err
    assert not out_plan.exists()
    assert cli.main(["plan", str(path), "--json"]) == 3
    out = json.loads(capsys.readouterr().out)
    assert out["error"] == "no_path" and out["reason"].startswith("leg 2 (via[1] -> via[2]): ")
    assert [leg.get("error") for leg in out["legs"]] == [None, None, "no_path"]
    with pytest.raises(NoPathError, match=r"leg 2 \(via\[1\] -> via\[2\]\)"):
        run_job(parse_map(text, "trap.yaml"), JobOptions())


def test_end_return_plans_the_way_home_and_lands_at_the_start() -> None:
    s = spec("[[300, 0]]", end="return")
    report = run_job(s, JobOptions())
    legs = report.legs
    assert [(leg.source, leg.target) for leg in legs] == [
        ("start", "via[0]"),
        ("via[0]", "goal"),
        ("goal", "start"),
    ]
    way_home = legs[-1].result
    assert way_home.waypoints[0] == s.goal and way_home.waypoints[-1] == s.start
    problem = Problem.from_map(s)
    assert check_path(report.result.waypoints, problem.centers, problem.radii).ok
    items = report.mission.items
    assert items[-1].command == MavCmd.NAV_LAND
    assert MavCmd.NAV_RETURN_TO_LAUNCH not in [it.command for it in items]
    # It lands where it took off: the start.
    takeoff = next(it for it in items if it.command == MavCmd.NAV_TAKEOFF)
    assert (items[-1].x, items[-1].y) == (takeoff.x, takeoff.y)
    last_wp = items[-2]
    e, n, _ = geodetic_to_enu(
        e7_to_deg(last_wp.x), e7_to_deg(last_wp.y), s.origin.alt + 30.0, s.origin
    )
    assert math.hypot(e, n) < 0.02
    assert not any("RTL" in w for w in report.mission.warnings)


def test_the_rtl_warning_suggests_a_planned_way_home() -> None:
    s = spec(end="rtl")
    mission = build_mission(s, [s.start, (150.0, 140.0), s.goal])
    (warning,) = [w for w in mission.warnings if "RTL" in w]
    assert "end: return" in warning


def test_a_3d_route_takes_via_points_with_z() -> None:
    text = """
version: 1
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
start: [0, 0, 20]
goal: [200, 0, 20]
via: [[100, 60, 40]]
altitude: {min: 5, max: 80}
obstacles:
  - {center: [50, 30, 30], radius: 12}
  - {center: [150, 30, 30], radius: 12}
mission: {end: land}
"""
    s = parse_map(text, "3d.yaml")
    report = run_job(s, JobOptions())
    assert (100.0, 60.0, 40.0) in report.result.waypoints
    problem = Problem.from_map(s)
    assert check_path(report.result.waypoints, problem.centers, problem.radii).ok


@pytest.mark.parametrize(
    ("via", "message"),
    [
        ("[[120, 80]]", "via[0]: lies inside obstacles[0] 'water tower'"),
        ("[[10, 10], [10, 10]]", "via[1]: is the same point as via[0]"),
        ("[[0, 0]]", "via[0]: is the same point as start"),
        ("[[10, 10, 5]]", "via[0]: expected 2 coordinates like start"),
        ("[[600, 10]]", "via[0]: lies outside bounds"),
        ("{x: 1}", "via: expected a list of points"),
    ],
)
def test_bad_via_points_are_named(via: str, message: str) -> None:
    with pytest.raises(MapError, match=message.replace("[", r"\[").replace("]", r"\]")):
        spec(via)


def test_the_plot_marks_the_via_points(tmp_path: Path) -> None:
    s = spec("[[200, 250], [300, 0]]")
    svg = tmp_path / "route.svg"
    run_job(s, JobOptions(plot_file=str(svg)))
    text = svg.read_text()
    assert "via[0]" in text and "via[1]" in text
