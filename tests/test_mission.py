"""The mission builder: item order, flavours (home at seq 0 only for ArduPilot), frames, fence."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mavmission.mission.build import FENCE_CAPACITY, build_mission, retarget
from mavmission.mission.items import MissionType
from mavmission.mission.mavlink_enums import MavCmd, MavFrame
from mavmission.world.geodesy import e7_to_deg, geodetic_to_enu
from mavmission.world.mapfile import MissionOptions, parse_map
from tests.missionkit import PATHS, mission_for, spec_for

MAP = """
version: 1
origin: {lat: -33.9, lon: 18.4, alt: 12.0}
start: [0, 0]
goal: [100, 50]
altitude: 30
bounds: {min: [-20, -20], max: [150, 100]}
vehicle: {radius: 0.5, firmware: FW}
safety_margin: 1.0
obstacles:
  - {center: [50, 25], radius: 10}
  - {center: [80, 80], radius: 4}
mission: {takeoff_altitude: 12, speed: 7, acceptance_radius: 3, end: END}
"""
PATH = [(0.0, 0.0), (40.0, 45.0), (100.0, 50.0)]


def spec(firmware: str = "px4", end: str = "rtl"):  # type: ignore[no-untyped-def]
    return parse_map(MAP.replace("FW", firmware).replace("END", end), "test.yaml")


def commands(items) -> list[int]:  # type: ignore[no-untyped-def]
    return [it.command for it in items]


def test_px4_has_no_home_item() -> None:
    m = build_mission(spec("px4"), PATH)
    assert commands(m.items) == [22, 178, 16, 16, 20]
    assert [it.seq for it in m.items] == list(range(5))
    assert m.home == pytest.approx((-33.9, 18.4, 12.0))


def test_ardupilot_home_at_seq_0_and_takeoff_is_not_swallowed() -> None:
    m = build_mission(spec("ardupilot"), PATH)
    assert commands(m.items) == [16, 22, 178, 16, 16, 20]
    home, takeoff = m.items[0], m.items[1]
    assert (home.seq, home.frame, home.z) == (0, MavFrame.GLOBAL_INT, 12.0)
    assert (takeoff.seq, takeoff.command) == (1, MavCmd.NAV_TAKEOFF)
    px4 = build_mission(spec("px4"), PATH)
    for a, b in zip(px4.items, m.items[1:], strict=True):
        assert a.with_seq(b.seq).same_as(b)


def test_item_fields() -> None:
    m = build_mission(spec("px4"), PATH)
    takeoff, speed, wp1, wp2, rtl = m.items
    assert (takeoff.frame, takeoff.z, takeoff.param1) == (
        MavFrame.GLOBAL_RELATIVE_ALT_INT,
        12.0,
        0.0,
    )
    assert math.isnan(takeoff.param4)
    assert (speed.frame, speed.param1, speed.param2, speed.param3) == (
        MavFrame.MISSION,
        1.0,
        7.0,
        -1.0,
    )
    for wp in (wp1, wp2):
        assert (wp.frame, wp.param1, wp.param2, wp.param3, wp.z) == (6, 0.0, 3.0, 0.0, 30.0)
        assert math.isnan(wp.param4)
    assert (rtl.frame, rtl.x, rtl.y, rtl.z, rtl.params) == (
        MavFrame.MISSION,
        0,
        0,
        0.0,
        (0, 0, 0, 0),
    )
    assert (takeoff.x, takeoff.y) == (-339000000, 184000000)


def test_amsl_frame_adds_origin_altitude() -> None:
    m = build_mission(spec("px4"), PATH, altitude_frame="amsl")
    assert m.altitude_frame == "amsl"
    positional = [it for it in m.items if it.frame != MavFrame.MISSION]
    assert {it.frame for it in positional} == {MavFrame.GLOBAL_INT}
    assert [it.z for it in positional] == [24.0, 42.0, 42.0]


def test_map_altitude_frame_is_the_default() -> None:
    s = spec("px4")
    s = replace(s, mission=replace(s.mission, altitude_frame="amsl"))
    assert build_mission(s, PATH).altitude_frame == "amsl"
    assert build_mission(s, PATH, altitude_frame="relative").altitude_frame == "relative"


def test_end_actions() -> None:
    *_, last_wp, land = build_mission(spec("px4", "land"), PATH).items
    assert (land.command, land.frame, land.z) == (MavCmd.NAV_LAND, 6, 0.0)
    assert (land.x, land.y) == (last_wp.x, last_wp.y)  # lands at the goal
    assert commands(build_mission(spec("px4", "none"), PATH).items)[-1] == MavCmd.NAV_WAYPOINT


def test_defaults_takeoff_to_flight_altitude_and_no_speed_item() -> None:
    s = replace(spec("px4"), mission=MissionOptions())
    m = build_mission(s, PATH)
    assert commands(m.items) == [22, 16, 16, 20]
    assert m.items[0].z == 30.0
    assert m.items[1].param2 == 2.0


def test_fence_circles_and_bounds_polygon() -> None:
    s = spec("px4")
    m = build_mission(s, PATH)
    poly, circles = m.fence[:4], m.fence[4:]
    assert [it.seq for it in m.fence] == list(range(6))
    assert {it.mission_type for it in m.fence} == {MissionType.FENCE}
    assert {(it.command, it.param1) for it in poly} == {
        (MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION, 4.0)
    }
    assert [(it.command, it.param1) for it in circles] == [(5004, 11.5), (5004, 5.5)]
    corners = [geodetic_to_enu(e7_to_deg(it.x), e7_to_deg(it.y), 12.0, s.origin)[:2] for it in poly]
    assert corners == [
        pytest.approx(c, abs=0.02) for c in [(-20, -20), (150, -20), (150, 100), (-20, 100)]
    ]
    centre = geodetic_to_enu(e7_to_deg(circles[0].x), e7_to_deg(circles[0].y), 12.0, s.origin)
    assert centre[:2] == pytest.approx((50, 25), abs=0.02)
    assert build_mission(s, PATH, fence=False).fence == ()


def test_fence_over_capacity_warns_instead_of_truncating() -> None:
    m = mission_for("dense-forest", "px4", fence=True)
    assert len(m.fence) == 4 + 1200
    assert any(f"at most {FENCE_CAPACITY['px4']}" in w for w in m.warnings)
    small = build_mission(spec("px4"), PATH)
    assert not any("at most" in w for w in small.warnings)


def test_3d_spheres_under_the_route_stay_out_of_the_fence() -> None:
    m = mission_for("sphere-field", "px4", fence=True)
    s = spec_for("sphere-field")
    skipped = len(s.obstacles) - (len(m.fence) - 4)
    assert skipped > 0
    assert any(f"{skipped} sphere(s) left out" in w for w in m.warnings)


def test_3d_uses_vertex_altitudes() -> None:
    m = mission_for("sphere-field", "px4", fence=False)
    wps = [it for it in m.items if it.command == MavCmd.NAV_WAYPOINT]
    zs = [p[2] for p in PATHS["sphere-field"][1:]]
    assert [it.z for it in wps] == [pytest.approx(z, abs=0.01) for z in zs]


def test_rtl_warning_when_the_return_line_crosses_obstacles() -> None:
    assert any("RTL" in w for w in build_mission(spec("px4"), PATH).warnings)
    assert not any("RTL" in w for w in build_mission(spec("px4", "land"), PATH).warnings)


@pytest.mark.parametrize(
    ("path", "message"),
    [
        ([(0.0, 0.0)], "at least start and goal"),
        ([(0.0, 0.0, 1.0), (100.0, 50.0, 1.0)], "coordinates"),
        ([(1.0, 0.0), (100.0, 50.0)], "start"),
        ([(0.0, 0.0), (100.0, 51.0)], "goal"),
        ([(0.0, 0.0), (math.nan, 1.0), (100.0, 50.0)], "not finite"),
    ],
)
def test_bad_paths(path: list[tuple[float, ...]], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        build_mission(spec("px4"), path)


def test_retarget_round_trip() -> None:
    px4 = build_mission(spec("px4"), PATH)
    ap = build_mission(spec("ardupilot"), PATH)
    converted = retarget(px4, "ardupilot")
    assert len(converted.items) == len(ap.items)
    for a, b in zip(converted.items, ap.items, strict=True):
        assert a.same_as(b), a.differences(b)
    back = retarget(converted, "px4")
    for a, b in zip(back.items, px4.items, strict=True):
        assert a.same_as(b)


square = st.tuples(st.floats(-15, 145), st.floats(-15, 95))


@settings(max_examples=60, deadline=None)
@given(st.lists(square, min_size=0, max_size=6), st.sampled_from(["px4", "ardupilot"]))
def test_waypoints_land_on_the_path_vertices(
    middle: list[tuple[float, float]], firmware: str
) -> None:
    s = spec(firmware)
    path = [(0.0, 0.0), *middle, (100.0, 50.0)]
    m = build_mission(s, path)
    wps = [it for it in m.items if it.command == MavCmd.NAV_WAYPOINT][
        1 if firmware == "ardupilot" else 0 :
    ]
    assert len(wps) == len(path) - 1
    assert [it.seq for it in m.items] == list(range(len(m.items)))
    for it, p in zip(wps, path[1:], strict=True):
        e, n, _ = geodetic_to_enu(e7_to_deg(it.x), e7_to_deg(it.y), s.origin.alt + 30.0, s.origin)
        # degE7 is 1.1 cm of latitude at most; less in longitude away from the equator.
        assert math.hypot(e - p[0], n - p[1]) < 0.012


def test_mission_across_the_antimeridian_round_trips() -> None:
    from mavmission.files.qgcplan import from_plan, to_plan
    from mavmission.files.wpl import from_wpl, to_wpl

    text = (
        MAP.replace("FW", "ardupilot").replace("END", "land").replace("lon: 18.4", "lon: 179.9995")
    )
    s = parse_map(text, "dateline.yaml")
    m = build_mission(s, PATH)
    lons = [e7_to_deg(it.y) for it in m.items if it.frame != MavFrame.MISSION]
    assert lons[0] > 179.999 and lons[-1] < -179.999  # start east of the line, goal west of it
    assert all(-180 <= lon < 180 for lon in lons)
    for back in (from_plan(to_plan(m), "d.plan"), from_wpl(to_wpl(m), "d.wpl")):
        assert all(a.same_as(b) for a, b in zip(m.items, back.items, strict=True))
