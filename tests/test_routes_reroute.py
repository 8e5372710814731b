"""``mavmission reroute``: every original item kept, in order; detours inserted where legs
cross; the output passes ``check`` and an independent reading of its legs."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mavmission.cli import commands as cli
from mavmission.errors import NoPathError
from mavmission.files.missionfile import read_mission_file, render_mission
from mavmission.files.qgcplan import from_plan
from mavmission.mission.items import Mission, MissionItem
from mavmission.mission.mavlink_enums import MavCmd, MavFrame
from mavmission.routes.check import check_mission
from mavmission.routes.obstacles import read_obstacles, world_of
from mavmission.routes.reroute import reroute_mission
from mavmission.world.mapfile import Obstacle, load_map, parse_map
from tests.routekit import (
    EXAMPLE_MISSIONS,
    EXAMPLES,
    NAV,
    do,
    independent_crossings,
    mission_of,
    nav,
)

ROOT_TESTS = Path(__file__).resolve().parent
GOLDEN = ROOT_TESTS / "golden" / "routes"
MAP = """
version: 1
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
start: [0, -50]
goal: [10, -50]
altitude: 30
safety_margin: 1.0
obstacles:
  - {center: [100, 0], radius: 10, name: tree}
"""
SPEC = parse_map(MAP, "t.yaml")
ORIGIN = SPEC.origin


def kept_in_order(before: Mission, after: Mission) -> list[int]:
    """The new index of every original item; asserts they are unchanged but for seq and
    DO_JUMP targets, which must point at the same original items."""
    new_index: list[int] = []
    j = 0
    for it in before.items:
        while not _same(it, after.items[j]):
            assert after.items[j].command == MavCmd.NAV_WAYPOINT, after.items[j]
            j += 1
        new_index.append(j)
        j += 1
    assert all(it.command == MavCmd.NAV_WAYPOINT for it in after.items[j:])
    for old, new in zip(before.items, new_index, strict=True):
        if old.command == MavCmd.DO_JUMP:
            target = int(after.items[new].param1)
            assert target == new_index[int(old.param1)]
    return new_index


def _same(a: MissionItem, b: MissionItem) -> bool:
    if a.command == MavCmd.DO_JUMP:
        b = MissionItem(**{**b.__dict__, "param1": a.param1})
    return a.same_as(b.with_seq(a.seq))


def _heightless(spec):  # type: ignore[no-untyped-def]
    """The map without the obstacles that have a height (flown over at some altitudes)."""
    from dataclasses import replace

    return replace(spec, obstacles=tuple(o for o in spec.obstacles if o.height is None))


@pytest.mark.parametrize(("name", "obstacles"), EXAMPLE_MISSIONS)
def test_every_example_mission_reroutes_and_keeps_every_item(
    name: str, obstacles: str, tmp_path: Path
) -> None:
    mission = read_mission_file(EXAMPLES / name)
    world = read_obstacles([EXAMPLES / obstacles], mission)
    result = reroute_mission(mission, world)
    assert result.changed and result.after.ok
    new_index = kept_in_order(mission, result.mission)
    added = sorted(set(range(len(result.mission.items))) - set(new_index))
    assert added == sorted(s for c in result.changed for s in c.added_seqs)
    assert [it.seq for it in result.mission.items] == list(range(len(result.mission.items)))
    # Written and read back, the file passes check, and an independent reading of its
    # legs (obstacles without a height: those block every leg) finds none crossing.
    out = tmp_path / f"out{Path(name).suffix}"
    out.write_text(render_mission(out, result.mission))
    back = read_mission_file(out, firmware=mission.firmware)
    assert check_mission(back, world).ok
    assert reroute_mission(back, world).changed == ()  # nothing left to reroute
    spec = load_map(EXAMPLES / obstacles)
    assert independent_crossings(back, _heightless(spec)) == []


def test_inserted_waypoints_take_the_legs_frame_altitudes_and_acceptance_radius() -> None:
    mission = read_mission_file(EXAMPLES / "cmac-survey.plan")
    world = read_obstacles([EXAMPLES / "cmac.yaml"], mission)
    result = reroute_mission(mission, world)
    items = result.mission.items
    by_leg = {(c.leg.a.seq, c.leg.to_seq): c for c in result.changed}
    # 5 (LOITER_TIME, 40 m relative) -> 7 (waypoint, 619 m AMSL = 35 m above home): the
    # detour is written in AMSL, between 624 and 619 m, with waypoint 7's acceptance radius.
    c = by_leg[(5, 7)]
    for s in c.added_seqs:
        it = items[s]
        assert it.frame == MavFrame.GLOBAL_INT
        assert 584 + 35 <= it.z <= 584 + 40
        assert it.param2 == mission.items[7].param2
    # 3 -> 4 at 30 m relative: relative frame, 30 m.
    for s in by_leg[(3, 4)].added_seqs:
        assert items[s].frame == MavFrame.GLOBAL_RELATIVE_ALT_INT and items[s].z == 30
    # RTL's way home: detour waypoints then one above home, at the last altitude, before RTL.
    rtl = by_leg[(7, 8)]
    last = items[rtl.added_seqs[-1]]
    assert (last.x, last.y) == (mission.items[0].x, mission.items[0].y)
    assert items[rtl.added_seqs[-1] + 1].command == MavCmd.NAV_RETURN_TO_LAUNCH
    # DO_JUMP still repeats the field pass from waypoint 3 (now further down the list).
    jump = next(it for it in items if it.command == MavCmd.DO_JUMP)
    target = items[int(jump.param1)]
    assert (target.x, target.y, target.command) == (
        mission.items[3].x,
        mission.items[3].y,
        mission.items[3].command,
    )


def test_golden_rerouted_plan(update_golden: bool) -> None:
    mission = read_mission_file(EXAMPLES / "cmac-survey.plan")
    world = read_obstacles([EXAMPLES / "cmac.yaml"], mission)
    text = render_mission("x.plan", reroute_mission(mission, world, fence=True).mission)
    golden = GOLDEN / "cmac-survey.rerouted.plan"
    if update_golden:
        golden.parent.mkdir(parents=True, exist_ok=True)
        golden.write_text(text, encoding="utf-8", newline="")
    assert golden.read_text(encoding="utf-8") == text, "run pytest --update-golden and review"
    back = from_plan(text, "golden")
    assert render_mission("x.plan", back) == text


def test_fence_adds_the_obstacles_the_mission_does_not_fly_over() -> None:
    mission = read_mission_file(EXAMPLES / "cmac-survey.plan")
    world = read_obstacles([EXAMPLES / "cmac.yaml"], mission)
    result = reroute_mission(mission, world, fence=True)
    circles = [it for it in result.mission.fence if it.command == 5004]
    assert result.fence_added == len(circles) == len(world.spec.obstacles) - 1
    assert any("shed" in w for w in result.warnings)
    assert reroute_mission(mission, world).mission.fence == mission.fence


@st.composite
def missions(draw: st.DrawFn) -> tuple[Mission, list[Obstacle]]:
    obstacles = [
        Obstacle(
            i,
            (draw(st.floats(20, 280)), draw(st.floats(20, 280))),
            draw(st.floats(4, 25)),
        )
        for i in range(draw(st.integers(1, 6)))
    ]

    def free(e: float, n: float) -> bool:
        return all(math.dist((e, n), o.center) > o.radius + 1.2 for o in obstacles)

    items: list[MissionItem] = []
    n_nav = draw(st.integers(2, 6))
    nav_seqs: list[int] = []
    firmware = draw(st.sampled_from(["px4", "ardupilot"]))
    first = 1 if firmware == "ardupilot" else 0
    for k in range(n_nav):
        e, n = draw(st.floats(0, 300)), draw(st.floats(0, 300))
        if not free(e, n):
            e, n = -30.0 - 10 * k, -30.0
        frame = draw(st.sampled_from([MavFrame.GLOBAL_RELATIVE_ALT_INT, MavFrame.GLOBAL_INT]))
        alt = draw(st.floats(10, 60))
        cmd = MavCmd.NAV_TAKEOFF if k == 0 else draw(st.sampled_from([16, 16, 19, 82]))
        z = alt + ORIGIN.alt if frame == MavFrame.GLOBAL_INT else alt
        nav_seqs.append(first + len(items))
        items.append(nav(ORIGIN, cmd, e, n, z, frame, p2=draw(st.sampled_from([0.0, 2.0, 5.0]))))
        for _ in range(draw(st.integers(0, 2))):
            kind = draw(st.sampled_from(["speed", "servo", "jump"]))
            if kind == "speed":
                items.append(do(MavCmd.DO_CHANGE_SPEED, 1, draw(st.floats(2, 15))))
            elif kind == "servo":
                items.append(do(MavCmd.DO_SET_SERVO, 9, 1500))
            else:
                items.append(do(MavCmd.DO_JUMP, draw(st.sampled_from(nav_seqs)), 2))
    return mission_of(ORIGIN, items, firmware), obstacles


@settings(
    max_examples=25,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
@given(missions())
def test_property_every_item_kept_in_order_and_every_leg_clears(
    case: tuple[Mission, list[Obstacle]],
) -> None:
    from dataclasses import replace

    mission, obstacles = case
    spec = replace(SPEC, obstacles=tuple(obstacles))
    world = world_of(spec)
    try:
        result = reroute_mission(mission, world, time_limit=5.0)
    except NoPathError as exc:
        assert "seq" in str(exc)
        return
    kept_in_order(mission, result.mission)
    text = render_mission("x.plan", result.mission)
    back = from_plan(text, "x.plan")
    assert independent_crossings(back, spec) == []


def test_a_waypoint_inside_an_obstacle_is_exit_3_with_its_seq_and_nothing_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    mission = mission_of(
        ORIGIN,
        [nav(ORIGIN, MavCmd.NAV_TAKEOFF, 0, 0, 30), nav(ORIGIN, MavCmd.NAV_WAYPOINT, 102, 3, 30)],
    )
    with pytest.raises(NoPathError, match=r"seq 1 \(NAV_WAYPOINT\) lies .* inside obstacles\[0\]"):
        reroute_mission(mission, world_of(SPEC))
    src, obstacles, out = tmp_path / "m.plan", tmp_path / "o.yaml", tmp_path / "out.plan"
    src.write_text(render_mission(src, mission))
    obstacles.write_text(MAP)
    assert cli.main(["reroute", str(src), "--obstacles", str(obstacles), "-o", str(out)]) == 3
    assert "seq 1 (NAV_WAYPOINT)" in capsys.readouterr().err
    assert not out.exists()


def test_a_leg_that_cannot_be_rerouted_is_exit_3_with_its_seqs(tmp_path: Path) -> None:
    ring = [
        Obstacle(i, (100 + 30 * math.cos(a), 100 + 30 * math.sin(a)), 6.0)
        for i, a in enumerate(k * 2 * math.pi / 24 for k in range(24))
    ]
    from dataclasses import replace

    spec = replace(SPEC, obstacles=tuple(ring))
    mission = mission_of(
        ORIGIN,
        [nav(ORIGIN, MavCmd.NAV_TAKEOFF, 0, 0, 30), nav(ORIGIN, MavCmd.NAV_WAYPOINT, 100, 100, 30)],
    )
    with pytest.raises(NoPathError, match=r"seq 0 -> seq 1 .* cannot be rerouted"):
        reroute_mission(mission, world_of(spec))


def test_cli_reroute_writes_reports_plots_and_the_output_passes_check(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out, plot = tmp_path / "rerouted.waypoints", tmp_path / "before-after.png"
    args = ["reroute", str(EXAMPLES / "cmac-mavproxy.waypoints")]
    args += ["--obstacles", str(EXAMPLES / "cmac.yaml"), "-o", str(out), "--plot", str(plot)]
    assert cli.main(args) == 0
    text = capsys.readouterr().out
    assert "3 of 5 legs crossed obstacles and were rerouted" in text
    assert "'windsock pole'" in text
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert cli.main(["check", str(out), "--obstacles", str(EXAMPLES / "cmac.yaml")]) == 0
    capsys.readouterr()
    assert cli.main([*args, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert [(c["from_seq"], c["to_seq"]) for c in doc["changed_legs"]] == [(1, 3), (3, 4), (4, 5)]
    for c in doc["changed_legs"]:
        assert c["added_waypoints"] >= 1 and c["extra_length"] > 0


def test_cli_reroute_bad_input_is_exit_2_and_nothing_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    base = ["reroute", str(EXAMPLES / "zurich-inspection.plan")]
    base += ["--obstacles", str(EXAMPLES / "zurich.yaml")]
    assert cli.main([*base, "-o", str(tmp_path / "x.kml")]) == 2
    assert "unknown mission file type" in capsys.readouterr().err
    assert cli.main([*base, "-o", str(tmp_path / "no" / "x.plan")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert cli.main([*base, "-o", str(tmp_path / "x.plan"), "--plot", "x.jpg"]) == 2
    assert list(tmp_path.iterdir()) == []


def test_a_complex_item_without_waypoints_is_refused_clearly_never_dropped(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A structure scan stores no waypoints (QGroundControl generates them): refused, with
    what to do, and nothing written."""
    src = ROOT_TESTS / "corpus" / "mavsdk" / "qgroundcontrol_sample_with_structured_scan.plan"
    out = tmp_path / "out.plan"
    args = ["reroute", str(src), "--obstacles", str(EXAMPLES / "zurich.yaml"), "-o", str(out)]
    assert cli.main(args) == 2
    err = capsys.readouterr().err
    assert "complex item 'StructureScan' stores no waypoints" in err and "Traceback" not in err
    assert not out.exists()


def test_reroute_uploads_to_the_vehicle_and_it_holds_the_rerouted_mission(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from mavmission.mavlink.connection import connect
    from mavmission.mavlink.fake import spawn_fake_autopilot
    from mavmission.mavlink.transfers import download_mission

    out = tmp_path / "rerouted.plan"
    with spawn_fake_autopilot("udpin:127.0.0.1:0", "--flavour", "ardupilot", timeout_s=60) as fake:
        args = ["reroute", str(EXAMPLES / "cmac-survey.plan")]
        args += ["--obstacles", str(EXAMPLES / "cmac.yaml"), "-o", str(out)]
        args += ["--upload", fake.url_for_client, "--timeout", "5"]
        assert cli.main(args) == 0, capsys.readouterr().err
        assert "uploaded" in capsys.readouterr().out
        with connect(fake.url_for_client) as conn:
            held = download_mission(conn)
    written = read_mission_file(out)
    assert [it.command for it in held.items[1:]] == [it.command for it in written.items[1:]]
    for a, b in zip(held.items[1:], written.items[1:], strict=True):
        assert (a.x, a.y) == (b.x, b.y)
    assert sum(1 for it in held.items if it.command in NAV) > 8


def test_reroute_around_polygons_and_corridors_from_a_map() -> None:
    from dataclasses import replace

    from mavmission.world.obstacles import Corridor

    text = MAP + "  - {polygon: [[180, -30], [230, -30], [230, 40], [180, 40]], name: hall}\n"
    line = Corridor(0, ((300.0, -60.0), (300.0, 60.0)), 3.0, "power line", source="lines.kml")
    spec = replace(parse_map(text, "poly.yaml"), corridors=(line,))
    items = [nav(ORIGIN, MavCmd.NAV_TAKEOFF, 0, 0, 30), nav(ORIGIN, 16, 400, 0, 30)]
    mission = mission_of(ORIGIN, items)
    world = world_of(spec)
    before = check_mission(mission, world)
    assert not before.ok
    result = reroute_mission(mission, world)
    (changed,) = result.changed
    # One turn clears the tree, the hall and the power line, by the planner's checker.
    import numpy as np

    from mavmission.planning.geometry import check_path

    assert check_path(
        changed.path,
        spec.centers(),
        spec.inflated_radii(),
        polygons=[np.array(p.vertices) for p in spec.polygons],
        inflation=spec.inflation,
        corridors=[np.array(line.points)],
        corridor_widths=[line.radius + spec.inflation],
    ).ok
    kept_in_order(mission, result.mission)
    back = from_plan(render_mission("x.plan", result.mission), "x.plan")
    assert check_mission(back, world).ok


def test_a_rerouted_plan_passes_check_against_its_own_geofence(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """--fence writes the obstacles as exclusion circles; read back through the .plan
    geofence importer (no map: around the mission's home), they are clear of every leg."""
    out = tmp_path / "fenced.plan"
    args = ["reroute", str(EXAMPLES / "zurich-inspection.plan")]
    args += ["--obstacles", str(EXAMPLES / "zurich.yaml"), "-o", str(out), "--fence"]
    assert cli.main(args) == 0
    capsys.readouterr()
    assert cli.main(["check", str(out), "--obstacles", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["obstacle_count"] == 5 and doc["origin"]["from"] == "the mission's home"
    assert (
        cli.main(["check", str(EXAMPLES / "zurich-inspection.plan"), "--obstacles", str(out)]) == 3
    )


def test_a_survey_is_rerouted_through_its_generated_waypoints(tmp_path: Path) -> None:
    """QGroundControl's sample survey (MAVSDK's test file), expanded by the reader into its
    stored waypoints; a mast on one survey line is passed around inside the survey."""
    import pymap3d

    source = ROOT_TESTS / "corpus" / "mavsdk" / "qgroundcontrol_sample_with_survey.plan"
    mission = read_mission_file(source)
    (survey,) = mission.complex_items
    assert mission.home is not None
    lat, lon, alt = mission.home
    # The survey line from seq 3 to seq 5 runs along latitude 47.3977060.
    e, n, _ = pymap3d.geodetic2enu(47.3977060, 8.5460, alt, lat, lon, alt)
    obstacles = tmp_path / "mast.yaml"
    obstacles.write_text(
        f"version: 1\norigin: {{lat: {lat}, lon: {lon}, alt: {alt}}}\nstart: [0, 0]\n"
        f"goal: [1, 1]\naltitude: 50\nobstacles:\n"
        f"  - {{center: [{e:.3f}, {n:.3f}], radius: 4, name: mast}}\n"
    )
    world = read_obstacles([obstacles], mission)
    result = reroute_mission(mission, world)
    (changed,) = result.changed
    assert (changed.leg.a.seq, changed.leg.b.seq) == (3, 5)
    kept_in_order(mission, result.mission)
    (moved,) = result.mission.complex_items
    assert moved.kind == survey.kind and moved.first_seq == survey.first_seq
    assert moved.last_seq == survey.last_seq + changed.added
    assert all(moved.first_seq < s <= moved.last_seq for s in changed.added_seqs)
    back = from_plan(render_mission("x.plan", result.mission), "x.plan")
    assert check_mission(back, world).ok


def test_fence_adds_polygons_and_corridors_the_mission_does_not_fly_over() -> None:
    """--fence writes each polygon the mission avoids as an exclusion polygon of its own
    vertices (inside its inflated outline, so the rerouted legs never breach it); a low one
    that the mission flies over is left out, since a fence zone is a full-height column."""
    from tests.routekit import mission_of, nav

    spec = parse_map(
        MAP.replace("  - {center: [100, 0], radius: 10, name: tree}\n", "")
        + "  - {polygon: [[40, -5], [60, -5], [60, 5], [40, 5]], name: barn, height: 5}\n"
        + "  - {polygon: [[70, -5], [80, -5], [80, 5], [70, 5]], name: mast base}\n"
        + "  - {polygon: [[0, 200], [20, 200], [20, 220]], name: far shed}\n",
        "t.yaml",
    )
    world = world_of(spec)
    mission = mission_of(
        ORIGIN,
        [nav(ORIGIN, MavCmd.NAV_TAKEOFF, 0, 0, 20), nav(ORIGIN, MavCmd.NAV_WAYPOINT, 100, 0, 20)],
    )
    result = reroute_mission(mission, world, fence=True)
    zone = [it for it in result.mission.fence if it.command == 5002]
    # The mast base (rerouted around) and the far shed are fenced; the low barn is flown over.
    assert [it.param1 for it in zone] == [4.0] * 4 + [3.0] * 3
    assert result.fence_added == 7 and any("barn" in w for w in result.warnings)
    assert check_mission(result.mission, world).ok
    again = reroute_mission(result.mission, world, fence=True)
    assert again.mission.fence == result.mission.fence  # a zone is never added twice
