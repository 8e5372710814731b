"""``mavmission check``: every leg between position items against the obstacles at its
altitude, stops inside obstacles, loiter circles; DO_ items and DO_JUMP's legs skipped."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from mavmission.cli import commands as cli
from mavmission.errors import InputError
from mavmission.files.missionfile import read_mission_file
from mavmission.mission.mavlink_enums import MavCmd, MavFrame
from mavmission.routes.check import check_mission
from mavmission.routes.obstacles import read_obstacles, world_of
from mavmission.world.mapfile import load_map, parse_map
from tests.routekit import EXAMPLE_MISSIONS, EXAMPLES, do, independent_crossings, mission_of, nav

EXPECTED_CROSSINGS = {
    "cmac-survey.plan": [(3, 4, "tower"), (5, 7, "silo"), (7, 8, "mast")],
    "cmac-mavproxy.waypoints": [(1, 3, "pond trees"), (3, 4, "hangar"), (4, 5, "windsock pole")],
    "zurich-inspection.plan": [(0, 2, "oak"), (3, 5, "crane"), (5, 6, "antenna")],
}

MAP = """
version: 1
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
start: [0, -50]
goal: [10, -50]
altitude: 30
safety_margin: 1.0
obstacles:
  - {center: [100, 0], radius: 10, name: tree}
  - {center: [200, 100], radius: 10, height: 20, name: shed}
"""
SPEC = parse_map(MAP, "t.yaml")
ORIGIN = SPEC.origin
REL, AMSL, TERRAIN = MavFrame.GLOBAL_RELATIVE_ALT_INT, MavFrame.GLOBAL_INT, 11


def crossing(mission, spec=SPEC) -> list[tuple[int, int]]:  # type: ignore[no-untyped-def]
    return [(r.leg.a.seq, r.leg.to_seq) for r in check_mission(mission, world_of(spec)).crossing]


@pytest.mark.parametrize(("name", "obstacles"), EXAMPLE_MISSIONS)
def test_the_example_missions_cross_where_they_were_drawn_to(name: str, obstacles: str) -> None:
    mission = read_mission_file(EXAMPLES / name)
    world = read_obstacles([EXAMPLES / obstacles], mission)
    check = check_mission(mission, world)
    got = [(r.leg.a.seq, r.leg.to_seq, r.obstacle) for r in check.crossing]
    assert got == [
        (a, b, f"obstacles[{_index(world, o)}] '{o}'") for a, b, o in EXPECTED_CROSSINGS[name]
    ]
    assert not check.ok and not check.findings
    for r in check.crossing:
        assert r.clearance < 0


def _index(world, name: str) -> int:  # type: ignore[no-untyped-def]
    return next(o.index for o in world.spec.obstacles if o.name == name)


@pytest.mark.parametrize(
    ("name", "obstacles"), [m for m in EXAMPLE_MISSIONS if m[0] != "cmac-survey.plan"]
)
def test_the_verdicts_agree_with_an_independent_reading(name: str, obstacles: str) -> None:
    """pymap3d and check_path straight on the items, nothing of routes/ (these missions
    have no obstacle low enough to be flown over, and no RTL)."""
    mission = read_mission_file(EXAMPLES / name)
    spec = load_map(EXAMPLES / obstacles)
    assert crossing(mission, spec) == independent_crossings(mission, spec)


def test_a_low_obstacle_blocks_only_legs_below_its_top() -> None:
    items = [
        nav(ORIGIN, MavCmd.NAV_TAKEOFF, 150, 100, 30),
        nav(ORIGIN, MavCmd.NAV_WAYPOINT, 250, 100, 30),
    ]
    assert crossing(mission_of(ORIGIN, items)) == []  # 30 m over a 20 m shed (+1 m margin)
    low = [
        nav(ORIGIN, MavCmd.NAV_TAKEOFF, 150, 100, 21),
        nav(ORIGIN, MavCmd.NAV_WAYPOINT, 250, 100, 30),
    ]
    assert crossing(mission_of(ORIGIN, low)) == [(0, 1)]  # 21 m is within the shed's 20 + 1
    tall = replace(SPEC, obstacles=(SPEC.obstacles[0], replace(SPEC.obstacles[1], height=None)))
    assert crossing(mission_of(ORIGIN, items), tall) == [(0, 1)]


def test_relative_and_amsl_altitudes_mean_the_same_leg() -> None:
    def leg(frame: int, alt: float) -> list:  # type: ignore[type-arg]
        z = alt + ORIGIN.alt if frame == AMSL else alt
        return [
            nav(ORIGIN, MavCmd.NAV_TAKEOFF, 150, 100, z, frame),
            nav(ORIGIN, 16, 250, 100, z, frame),
        ]

    for alt in (15.0, 30.0):
        rel = check_mission(mission_of(ORIGIN, leg(REL, alt)), world_of(SPEC))
        amsl = check_mission(mission_of(ORIGIN, leg(AMSL, alt)), world_of(SPEC))
        assert [r.ok for r in rel.legs] == [r.ok for r in amsl.legs]
        assert rel.legs[0].clearance == pytest.approx(amsl.legs[0].clearance, abs=0.02)


def test_relative_altitudes_are_above_home_not_above_the_origin() -> None:
    """Home 15 m above the origin: 10 m relative is 25 m above the origin, over the shed."""
    items = [
        nav(ORIGIN, MavCmd.NAV_TAKEOFF, 150, 100, 10),
        nav(ORIGIN, MavCmd.NAV_WAYPOINT, 250, 100, 10),
    ]
    low_home = mission_of(ORIGIN, items)
    high_home = replace(low_home, home=(ORIGIN.lat, ORIGIN.lon, ORIGIN.alt + 15.0))
    assert crossing(low_home) == [(0, 1)]
    assert crossing(high_home) == []


def test_terrain_frames_are_blocked_by_every_obstacle_and_say_so() -> None:
    items = [
        nav(ORIGIN, MavCmd.NAV_TAKEOFF, 150, 100, 30, TERRAIN),
        nav(ORIGIN, MavCmd.NAV_WAYPOINT, 250, 100, 30, TERRAIN),
    ]
    check = check_mission(mission_of(ORIGIN, items), world_of(SPEC))
    assert [(r.leg.a.seq, r.leg.b.seq) for r in check.crossing] == [(0, 1)]
    assert any("terrain" in n for n in check.notes)


def test_items_without_a_position_and_do_jump_legs_are_skipped() -> None:
    # seq: 0 takeoff, 1 speed, 2 wp, 3 wp, 4 jump -> 0, 5 servo, 6 wp. The jump's leg
    # 3 -> 0 would cross the tree; it is not a leg. 2 -> 3 -> 6 are.
    items = [
        nav(ORIGIN, MavCmd.NAV_TAKEOFF, 0, 0, 30),
        do(MavCmd.DO_CHANGE_SPEED, 1, 5),
        nav(ORIGIN, MavCmd.NAV_WAYPOINT, 0, 60, 30),
        nav(ORIGIN, MavCmd.NAV_WAYPOINT, 200, 0, 30),
        do(MavCmd.DO_JUMP, 0, 2),
        do(MavCmd.DO_SET_SERVO, 9, 1500),
        nav(ORIGIN, MavCmd.NAV_WAYPOINT, 220, -40, 30),
    ]
    check = check_mission(mission_of(ORIGIN, items), world_of(SPEC))
    assert [(r.leg.a.seq, r.leg.b.seq) for r in check.legs] == [(0, 2), (2, 3), (3, 6)]
    assert check.ok


def test_rtl_flies_straight_home_and_that_line_is_a_leg() -> None:
    items = [
        nav(ORIGIN, MavCmd.NAV_TAKEOFF, 0, 0, 30),
        nav(ORIGIN, MavCmd.NAV_WAYPOINT, 0, 60, 30),
        nav(ORIGIN, MavCmd.NAV_WAYPOINT, 200, 0, 30),
        do(MavCmd.NAV_RETURN_TO_LAUNCH),
    ]
    for firmware in ("px4", "ardupilot"):
        check = check_mission(mission_of(ORIGIN, items, firmware), world_of(SPEC))
        (bad,) = check.crossing
        assert bad.leg.kind == "rtl" and bad.leg.b.name == "home"
        assert "home (RTL" in bad.leg.name and "tree" in (bad.obstacle or "")


def test_a_takeoff_at_0_0_is_where_the_vehicle_is() -> None:
    """MAVProxy and Mission Planner write the takeoff at latitude/longitude 0/0."""
    items = [
        replace(nav(ORIGIN, MavCmd.NAV_TAKEOFF, 0, 0, 20), x=0, y=0),
        nav(ORIGIN, MavCmd.NAV_WAYPOINT, 200, 0, 30),
    ]
    check = check_mission(mission_of(ORIGIN, items, "ardupilot"), world_of(SPEC))
    (leg,) = check.legs
    assert leg.leg.a.xy == pytest.approx((0.0, 0.0), abs=0.01)
    assert not leg.ok and any("0/0" in n for n in check.notes)


def test_a_waypoint_inside_an_obstacle_and_a_takeoff_under_one_are_findings() -> None:
    items = [
        nav(ORIGIN, MavCmd.NAV_TAKEOFF, 200, 100, 30),  # under the 20 m shed: its climb column
        nav(ORIGIN, MavCmd.NAV_WAYPOINT, 103, 2, 30),  # inside the tree
        nav(ORIGIN, MavCmd.NAV_WAYPOINT, 0, 100, 30),
    ]
    check = check_mission(mission_of(ORIGIN, items), world_of(SPEC))
    assert [(f.kind, f.seq) for f in check.findings] == [("inside", 0), ("inside", 1)]
    assert "column down to the ground" in check.findings[0].message
    assert not check.ok


def test_a_loiter_circle_that_cuts_an_obstacle_is_a_finding() -> None:
    def loiter(radius: float) -> list:  # type: ignore[type-arg]
        return [
            nav(ORIGIN, MavCmd.NAV_TAKEOFF, 70, 60, 30),
            nav(ORIGIN, MavCmd.NAV_LOITER_TURNS, 70, 0, 30, p1=2, p3=radius),
        ]

    # The tree (radius 10 + 1 margin) is 30 m from the loiter centre.
    assert check_mission(mission_of(ORIGIN, loiter(15)), world_of(SPEC)).ok
    assert check_mission(mission_of(ORIGIN, loiter(45)), world_of(SPEC)).ok  # rings it
    check = check_mission(mission_of(ORIGIN, loiter(-25)), world_of(SPEC))  # counter-clockwise
    (finding,) = check.findings
    assert finding.kind == "loiter" and finding.seq == 1
    assert finding.clearance == pytest.approx(abs(30 - 25) - 11, abs=0.01)


def test_cli_check_exit_codes_table_and_json(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    mission, obstacles = EXAMPLES / "zurich-inspection.plan", EXAMPLES / "zurich.yaml"
    assert cli.main(["check", str(mission), "--obstacles", str(obstacles)]) == 3
    out = capsys.readouterr().out
    assert "3 leg(s) cross" in out and "CROSSES" in out and "'crane'" in out
    assert cli.main(["check", str(mission), "--obstacles", str(obstacles), "--json"]) == 3
    doc = json.loads(capsys.readouterr().out)
    assert doc["ok"] is False and doc["crossing"] == 3 and len(doc["legs"]) == 4
    assert {"from_seq", "to_seq", "length", "clearance", "obstacle", "ok"} <= set(doc["legs"][0])
    clear = tmp_path / "clear.yaml"
    clear.write_text(
        (EXAMPLES / "zurich.yaml").read_text().split("obstacles:")[0] + "obstacles: []\n"
    )
    assert cli.main(["check", str(mission), "--obstacles", str(clear)]) == 0
    assert "all clear" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("obstacles", "message"),
    [
        ("missing.yaml", "missing.yaml: file not found"),
        ("zones.kmz", "cannot import obstacles from a '.kmz' file"),
        ("../sphere-field.yaml", "a 3D map (spheres)"),
    ],
)
def test_cli_check_bad_obstacles_are_exit_2(
    obstacles: str, message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    mission = EXAMPLES / "zurich-inspection.plan"
    assert cli.main(["check", str(mission), "--obstacles", str(EXAMPLES / obstacles)]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_margin_overrides_the_maps_clearance() -> None:
    mission = read_mission_file(EXAMPLES / "zurich-inspection.plan")
    loose = read_obstacles([EXAMPLES / "zurich.yaml"], mission, margin=0.0)
    strict = read_obstacles([EXAMPLES / "zurich.yaml"], mission, margin=40.0)
    assert loose.clearance == 0.0 and strict.clearance == 40.0
    for a, b in zip(
        check_mission(mission, loose).legs, check_mission(mission, strict).legs, strict=True
    ):
        assert b.clearance == pytest.approx(a.clearance - 40.0)
    with pytest.raises(InputError, match="--margin"):
        read_obstacles([EXAMPLES / "zurich.yaml"], mission, margin=-1.0)


def _geojson(path: Path, features: list[dict]) -> Path:  # type: ignore[type-arg]
    """GeoJSON polygons given in local metres around the mission's home (ORIGIN)."""
    import pymap3d

    def geo(x: float, y: float) -> list[float]:
        lat, lon, _ = pymap3d.enu2geodetic(x, y, 0.0, ORIGIN.lat, ORIGIN.lon, ORIGIN.alt)
        return [float(lon), float(lat)]

    out = []
    for f in features:
        ring = [geo(x, y) for x, y in f["ring"]]
        props = {"name": f["name"], **({"height": f["height"]} if "height" in f else {})}
        out.append(
            {
                "type": "Feature",
                "properties": props,
                "geometry": {"type": "Polygon", "coordinates": [[*ring, ring[0]]]},
            }
        )
    path.write_text(json.dumps({"type": "FeatureCollection", "features": out}))
    return path


def test_polygons_from_a_geojson_file_without_a_map(tmp_path: Path) -> None:
    """No map: the origin is the mission's home, the clearance --margin (default 0)."""
    hall = {"name": "hall", "ring": [(80, -20), (120, -20), (120, 20), (80, 20)]}
    kiosk = {"name": "kiosk", "ring": [(180, 80), (220, 80), (200, 120)], "height": 10}
    zones = _geojson(tmp_path / "zones.geojson", [hall, kiosk])
    items = [
        nav(ORIGIN, MavCmd.NAV_TAKEOFF, 0, 0, 30),
        nav(ORIGIN, MavCmd.NAV_WAYPOINT, 200, 0, 30),  # through the hall
        nav(ORIGIN, MavCmd.NAV_WAYPOINT, 200, 200, 30),  # over the 10 m kiosk
        nav(ORIGIN, MavCmd.NAV_LOITER_TURNS, 60, 200, 30, p1=1, p3=40),
    ]
    mission = mission_of(ORIGIN, items)
    world = read_obstacles([zones], mission)
    assert world.origin_from == "the mission's home" and world.clearance == 0.0
    check = check_mission(mission, world)
    assert [(r.leg.a.seq, r.leg.b.seq, r.ok) for r in check.legs] == [
        (0, 1, False),
        (1, 2, True),
        (2, 3, True),
    ]
    assert "hall" in (check.legs[0].obstacle or "")
    # 1 m short of the kiosk's top, the same leg crosses it.
    low = mission_of(ORIGIN, [*items[:2], nav(ORIGIN, 16, 200, 200, 9), items[3]])
    assert not check_mission(low, read_obstacles([zones], low)).legs[1].ok
    # The loiter ring (radius 40 around (60, 200)) is clear; a radius of 200 cuts the hall
    # (181 to 228 m from the loiter centre).
    assert not check.findings
    wide = mission_of(ORIGIN, [*items[:3], nav(ORIGIN, 18, 60, 200, 30, p1=1, p3=200)])
    (finding,) = check_mission(wide, read_obstacles([zones], wide)).findings
    assert finding.kind == "loiter" and "hall" in finding.obstacle
    assert finding.clearance == pytest.approx(-(200 - 181.1), abs=0.2)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(st.floats(-200, 200), st.floats(-200, 200), st.floats(2, 40), st.floats(2, 40)),
        min_size=1,
        max_size=12,
    ),
    st.lists(st.tuples(st.floats(-200, 200), st.floats(-200, 200)), min_size=2, max_size=2),
    st.floats(0, 5),
)
# Segments of subnormal length once overflowed in check_path (found by hypothesis).
@example([(0.0, 0.0, 2.0, 4.0)], [(0.0, 0.0), (0.0, 2.2250738585072014e-308)], 0.0)
@example([(0.0, 0.0, 2.0, 2.0)], [(0.0, 2.2250738585072014e-308), (4.0, 0.0)], 0.0)
def test_property_pruned_leg_checks_match_every_polygon_checked(
    boxes: list[tuple[float, float, float, float]],
    segment: list[tuple[float, float]],
    clearance: float,
) -> None:
    """Polygons and corridors are visited nearest bounding box first and skipped once
    they cannot be nearer: the verdict and the smallest gap are those of checking each
    one with check_path."""
    import numpy as np

    from mavmission.planning.geometry import check_path
    from mavmission.routes.check import Obstacles
    from mavmission.routes.obstacles import World
    from mavmission.world.obstacles import Corridor, Polygon

    polygons = tuple(
        Polygon(i, ((x, y), (x + w, y), (x + w, y + h), (x, y + h)))
        for i, (x, y, w, h) in enumerate(boxes[::2])
    )
    corridors = tuple(
        Corridor(i, ((x, y), (x + w, y + h)), 1.5) for i, (x, y, w, h) in enumerate(boxes[1::2])
    )
    spec = replace(
        SPEC, obstacles=(), polygons=polygons, corridors=corridors, safety_margin=clearance
    )
    obstacles = Obstacles(World(spec, ("t",)))
    ok, best, _ = obstacles.segment(segment[0], segment[1], None)
    none = np.zeros((0, 2)), np.zeros(0)
    brute_ok, brute = True, float("inf")
    for p in polygons:
        v = check_path(segment, *none, polygons=[np.array(p.vertices)], inflation=clearance)
        brute_ok &= v.ok
        brute = min(brute, v.clearance if v.ok else min(v.clearance, -2e-9))
    for c in corridors:
        v = check_path(
            segment, *none, corridors=[np.array(c.points)], corridor_widths=[1.5 + clearance]
        )
        brute_ok &= v.ok
        brute = min(brute, v.clearance if v.ok else min(v.clearance, -2e-9))
    assert ok == brute_ok
    assert best == pytest.approx(brute, abs=1e-9)
