"""Mission files written by other tools (tests/corpus, provenance in its README).

Every file is either read and kept whole through .plan and WPL round trips, or refused with a
message that says why and what to do. Then one group of tests per class of issue 13: what
QGroundControl, pymavlink and Mission Planner do with the file is what mavmission does.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from mavmission.cli import main
from mavmission.errors import MissionFileError
from mavmission.files.missionfile import (
    check_flyable,
    lost_in,
    read_mission_file,
    render_mission,
)
from mavmission.files.qgcplan import from_plan, to_plan
from mavmission.files.wpl import from_wpl, to_wpl, wpl_list
from mavmission.mission.items import Mission, MissionItem, MissionType

CORPUS = Path(__file__).resolve().parent / "corpus"
FILES = sorted(
    str(p.relative_to(CORPUS)) for p in CORPUS.rglob("*") if p.is_file() and p.suffix != ".md"
)

#: Files that cannot be flown (or read) as written, and the reason the message must give.
REFUSED = {
    "handwritten/plan-crlf-generic-firmware.plan": r"neither PX4 \(12\) nor ArduPilot .*--firmware",
    "handwritten/plan-int-autocontinue.plan": r"autoContinue: expected true or false",
    "handwritten/plan-missing-rallypoints.plan": r"rallyPoints: required key is missing",
    "handwritten/python-nan-literal.plan": r"NaN is not valid JSON .* write null",
    "handwritten/survey-without-items.plan": (
        r"Items: complex item 'survey' stores no waypoints .* open the plan in QGroundControl"
    ),
    "mavsdk/qgroundcontrol_sample_with_structured_scan.plan": (
        r"'StructureScan' stores no waypoints: QGroundControl generates them .*mavmission download"
    ),
    "mavsdk/qgroundcontrol_sample_without_mission.plan": r"mission: required key is missing",
}
#: Files that are read but cannot be written in one of the formats, and why.
UNWRITABLE = {
    (
        "ardupilot-shape/fence-5005.txt",
        ".plan",
    ): r"command 5005 .*a WPL file.* keeps the fence list",
    ("qgroundcontrol/ArduPilotSITL-ArduPlane.plan", ".waypoints"): r"calculated above terrain",
    ("qgroundcontrol/PX4SITL-PX4-MultiRotor.plan", ".waypoints"): r"calculated above terrain",
    ("qgroundcontrol/TerrainTest-ArduCopter.plan", ".waypoints"): r"calculated above terrain",
}


def _read(name: str, firmware: str | None = None) -> Mission:
    return read_mission_file(CORPUS / name, firmware=firmware)


def _close(a: float, b: float, tol: float) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return abs(a - b) <= tol * max(1.0, abs(a))


def _same(a: MissionItem, b: MissionItem, *, wpl: bool, in_plan_list: bool = False) -> bool:
    """Equal as far as the file format can hold them (WPL: 8 decimals, altitude 6)."""
    keys = (a.seq, a.frame, a.command, a.x, a.y, a.mission_type)
    if keys != (b.seq, b.frame, b.command, b.x, b.y, b.mission_type):
        return False
    if not in_plan_list and a.autocontinue != b.autocontinue:
        return False  # .plan fence and rally entries have no autoContinue
    tol = 1e-8 if wpl else 0.0
    params = zip(a.params, b.params, strict=True)
    if not all(_close(p, q, tol) for p, q in params):
        return False
    if not wpl and a.above_terrain != b.above_terrain:
        return False  # WPL flies the computed AMSL altitude and has no such mode
    if (a.file_xy is None) != (b.file_xy is None):
        return False
    if (
        a.file_xy
        and b.file_xy
        and not all(_close(p, q, tol) for p, q in zip(a.file_xy, b.file_xy, strict=True))
    ):
        return False
    return _close(a.z, b.z, 5e-7 if wpl else 0.0)


def _home_fixup(a: MissionItem, b: MissionItem) -> MissionItem:
    """ArduPilot's item 0 is written as the planned home: current 1, and a home of unknown
    altitude becomes "0 m above home" (the vehicle replaces item 0 anyway)."""
    if a.seq == 0 and b.seq == 0 and a.command == b.command == 16:
        return b
    return a


@pytest.mark.parametrize("name", FILES)
def test_every_file_is_read_and_kept_whole_or_refused_with_a_reason(
    name: str, tmp_path: Path
) -> None:
    if name in REFUSED:
        with pytest.raises(MissionFileError, match=REFUSED[name]) as info:
            _read(name)
        assert str(info.value).startswith(str(CORPUS / name))
        return
    mission = _read(name)
    for suffix in (".plan", ".waypoints"):
        out = tmp_path / f"out{suffix}"
        if (name, suffix) in UNWRITABLE:
            with pytest.raises(MissionFileError, match=UNWRITABLE[(name, suffix)]):
                render_mission(out, mission)
            continue
        out.write_text(render_mission(out, mission), encoding="utf-8")
        back = read_mission_file(out, firmware=mission.firmware)
        wpl = suffix == ".waypoints"
        if wpl:
            lists = [(wpl_list(mission), wpl_list(back), False)]
        else:
            lists = [
                (mission.items, back.items, False),
                (mission.fence, back.fence, True),
                (mission.rally, back.rally, True),
            ]
        for before, after, plan_list in lists:
            assert len(before) == len(after), (suffix, before, after)
            if plan_list:  # a .plan keeps polygons, then circles, then the return point
                before = tuple(sorted(before, key=lambda it: (it.command == 5000, it.seq)))
                before = tuple(it.with_seq(k) for k, it in enumerate(before))
            for a, b in zip(before, after, strict=True):
                a = _home_fixup(a, b) if not plan_list else a
                assert _same(a, b, wpl=wpl, in_plan_list=plan_list), (
                    suffix,
                    a.differences(b),
                )
        # Written by mavmission, the file comes back byte for byte.
        assert render_mission(out, back) == out.read_text(encoding="utf-8")


# --------------------------------------------------------------------------- A: AltitudeMode 3


@pytest.mark.parametrize(
    ("name", "pending"),
    [
        ("qgroundcontrol/PX4SITL-PX4-MultiRotor.plan", [5, 7]),
        ("qgroundcontrol/TerrainTest-ArduCopter.plan", [6]),
    ],
)
def test_calculated_above_terrain_items_are_read_and_kept(name: str, pending: list[int]) -> None:
    m = _read(name)
    assert m.terrain_pending()[: len(pending)] == pending
    item = m.items[pending[0]]
    assert item.frame == 5 and math.isnan(item.z) and item.above_terrain is not None
    doc = json.loads(to_plan(m))
    index = pending[0] - (1 if m.firmware == "ardupilot" else 0)
    written = doc["mission"]["items"][index]
    assert (written["AltitudeMode"], written["params"][6], written["AMSLAltAboveTerrain"]) == (
        3,
        None,
        None,
    )
    assert written["Altitude"] == item.above_terrain


def test_calculated_above_terrain_needs_terrain_data_to_fly_or_go_to_wpl(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    src = CORPUS / "qgroundcontrol/PX4SITL-PX4-MultiRotor.plan"
    m = read_mission_file(src)
    with pytest.raises(MissionFileError, match=r"items \[5, 7\] .*calculated above terrain"):
        check_flyable(src, m)
    out = tmp_path / "x.waypoints"
    assert main(["convert", str(src), str(out)]) == 2
    err = capsys.readouterr().err
    assert "calculated above terrain" in err and "QGroundControl with terrain data" in err
    assert not out.exists()
    # The refusal comes before any socket: the port below is never opened.
    assert main(["upload", str(src), "udpout:127.0.0.1:9"]) == 2
    assert "have not been computed" in capsys.readouterr().err


def test_show_names_the_altitude_mode(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["show", str(CORPUS / "qgroundcontrol/PX4SITL-PX4-MultiRotor.plan")]) == 0
    out = capsys.readouterr().out
    assert "terrain+80 (not computed)" in out and "terrain+40 (not computed)" in out


def test_computed_terrain_altitude_flies_as_amsl_and_keeps_its_mode() -> None:
    m = _read("handwritten/plan-terrain-modes-computed.plan")
    computed = [it for it in m.items if it.above_terrain is not None]
    assert len(computed) == 1 and computed[0].z == 548.5 and computed[0].frame == 5
    check_flyable("x.plan", m)
    wpl = from_wpl(to_wpl(m), "x.waypoints", firmware=m.firmware)
    assert [it.z for it in wpl.items if it.seq == computed[0].seq] == [548.5]
    back = from_plan(to_plan(m), "x.plan")
    assert [it.above_terrain for it in back.items] == [it.above_terrain for it in m.items]


# ------------------------------------------------------------------ B: Altitude vs params[6]


def test_altitude_mode_0_and_contradictions_fly_what_qgc_uploads() -> None:
    m = _read("teams/uci-uav-forge-mission.plan")
    assert [it.frame for it in m.items[:2]] == [6, 6]
    assert m.items[0].z == 5  # params[6]; the file's Altitude says 3
    notes = [w for w in m.warnings if "differs from params[6]" in w]
    assert len(notes) == 4  # items 0, 1, 2 and 4; item 3 agrees
    assert "QGroundControl shows 3 but uploads 5" in notes[0]
    m = _read("handwritten/plan-altitude-contradiction.plan")
    assert any("AltitudeMode 2 (AMSL) contradicts frame 3" in w for w in m.warnings)
    assert any("Altitude 50 differs from params[6] 30" in w for w in m.warnings)


# --------------------------------------------------------------------------- C, D: whitespace, seq


def test_space_separated_wpl_reads_like_the_tab_separated_one() -> None:
    spaced = _read("ardupilot-shape/space-separated-spline.txt")
    tabbed = from_wpl(
        (CORPUS / "ardupilot-shape/space-separated-spline.txt").read_text().replace(" ", "\t"),
        "t.txt",
    )
    assert spaced.items == tabbed.items and len(spaced.items) == 6
    mixed = _read("handwritten/mixed-whitespace.waypoints")
    assert len(mixed.items) == 3 and mixed.warnings == ()


def test_seq_gaps_are_renumbered_with_a_warning_and_jumps_follow() -> None:
    m = _read("ardupilot-shape/seq-gap.txt")
    assert [it.seq for it in m.items] == [0, 1, 2, 3, 4, 5]
    jump = m.items[4]
    assert jump.command == 177 and jump.param1 == 3  # the row numbered 4 in the file
    (note,) = m.warnings
    assert "lines 5, 6, 7" in note and "renumbered" in note
    px4 = _read("ardupilot-shape/seq-gap.txt", "px4")
    assert px4.items[3].param1 == 2


# --------------------------------------------------------------------------- E: home rows


def test_a_takeoff_at_seq_0_is_a_mission_item_not_home() -> None:
    m = _read("mavsdk/mission_planner_sample.txt")
    assert [it.command for it in m.items] == [16, 22, 16, 16, 20]
    assert m.items[1].z == 15 and m.items[0].frame == 6 and m.items[0].z == 0
    assert any("no home row (row 0 is NAV_TAKEOFF" in w for w in m.warnings)
    assert math.isnan(m.home[2]) if m.home else False
    px4 = _read("mavsdk/mission_planner_sample.txt", "px4")
    assert [it.command for it in px4.items] == [22, 16, 16, 20]
    doc = json.loads(to_plan(m))
    assert [it["command"] for it in doc["mission"]["items"]] == [22, 16, 16, 20]


def test_a_frame_3_home_row_has_no_amsl_altitude(capsys: pytest.CaptureFixture[str]) -> None:
    name = "ardupilot-shape/home-frame3-comments.txt"
    m = _read(name)
    assert m.home is not None and math.isnan(m.home[2])
    assert m.items[0].frame == 6 and m.items[0].z == 0
    assert json.loads(to_plan(m))["mission"]["plannedHomePosition"][2] is None
    assert main(["show", str(CORPUS / name)]) == 0
    captured = capsys.readouterr()
    assert "altitude unknown" in captured.out and "m AMSL" not in captured.out
    assert "not a height above sea level" in captured.err


@pytest.mark.parametrize(
    ("name", "commands", "why"),
    [
        ("handwritten/no-home-row.waypoints", [16, 16, 16], "the first row is seq 1"),
        ("handwritten/qgc-wpl-120.txt", [16, 22, 16, 16, 177, 21], "QGC WPL 120"),
    ],
)
def test_files_without_a_home_row_keep_every_row(name: str, commands: list[int], why: str) -> None:
    m = _read(name)
    assert [it.command for it in m.items] == commands
    assert any(why in w for w in m.warnings)
    if 177 in commands:  # QGC WPL 120 counts jump targets without home (QGC adds 1)
        assert m.items[commands.index(177)].param1 == 2


def test_header_only_files_are_empty_missions() -> None:
    m = _read("ardupilot-shape/empty.txt")
    assert (m.items, m.fence, m.rally) == ((), (), ())
    assert to_wpl(m) == "QGC WPL 110\n"
    assert from_plan(to_plan(m), "e.plan").items == ()


# --------------------------------------------------------------------------- F: complex items


@pytest.mark.parametrize(
    ("name", "kind", "count", "corners"),
    [
        ("mavsdk/qgroundcontrol_sample_with_survey.plan", "survey", 12, 4),
        ("handwritten/corridor-scan.plan", "CorridorScan", None, 2),
    ],
)
def test_surveys_with_stored_items_are_expanded(
    name: str, kind: str, count: int | None, corners: int, capsys: pytest.CaptureFixture[str]
) -> None:
    m = _read(name)
    (survey,) = m.complex_items
    assert survey.kind == kind and len(survey.boundary) == corners
    stored = json.loads((CORPUS / name).read_text())["mission"]["items"]
    inner = next(i for i in stored if i["type"] == "ComplexItem")["TransectStyleComplexItem"]
    assert survey.last_seq - survey.first_seq + 1 == len(inner["Items"])
    if count is not None:
        assert len(inner["Items"]) == count
    first = m.items[survey.first_seq]
    assert (first.command, first.frame) == (inner["Items"][0]["command"], 6)
    assert any(f"the {kind} (items" in note for note in lost_in("x.plan", m))
    assert main(["show", str(CORPUS / name)]) == 0
    out = capsys.readouterr().out
    assert "complex items" in out and f"{survey.boundary[0][0]:.7f}" in out


def test_a_survey_shifts_with_the_flavour() -> None:
    name = "mavsdk/qgroundcontrol_sample_with_survey.plan"
    px4, ap = _read(name), _read(name, "ardupilot")
    assert ap.complex_items[0].first_seq == px4.complex_items[0].first_seq + 1


# --------------------------------------------------------------------------- G, H: old .plan shapes


def test_version_1_fence_and_rally_are_read() -> None:
    m = _read("handwritten/plan-v1-geofence-rally.plan")
    assert [it.command for it in m.fence] == [5001] * 4 + [5000]
    assert m.fence[-1].z == 0  # a version-1 return point has no altitude
    assert [(it.command, it.z) for it in m.rally] == [(5100, 30)]
    assert sum("version 1" in w for w in m.warnings) == 2
    empty = _read("qgroundcontrol/SectionTest.plan")
    assert empty.fence == () and empty.rally == ()


@pytest.mark.parametrize(
    ("change", "where"),
    [
        (lambda g: g["circles"][0]["circle"].update(center=[47.0, 8.0, 0.0]), "circles[0]"),
        (lambda g: g["polygons"][0].update(inclusion="true"), "polygons[0].inclusion"),
        (lambda g: g.update(version=7), "geoFence.version"),
    ],
)
def test_an_unreadable_fence_is_left_out_with_a_warning(change: object, where: str) -> None:
    doc = json.loads((CORPUS / "px4/multicopter_mission_geofence_avoid.plan").read_text())
    change(doc["geoFence"])  # type: ignore[operator]
    m = from_plan(json.dumps(doc), "f.plan")
    assert m.fence == () and len(m.items) == 5
    (note,) = [w for w in m.warnings if "left out" in w]
    assert note.startswith("f.plan: geoFence") and where in note


def test_rally_points_version_3_keep_their_frame() -> None:
    doc = json.loads((CORPUS / "qgroundcontrol/simple_square.plan").read_text())
    doc["rallyPoints"] = {
        "version": 3,
        "points": [
            {"coordinate": [47.1, 8.1, 500], "frame": 0},
            {"coordinate": [47.2, 8.2, 30], "frame": 3},
        ],
    }
    m = from_plan(json.dumps(doc), "r.plan")
    assert [(it.frame, it.z) for it in m.rally] == [(5, 500), (6, 30)]


def test_an_old_standalone_fence_file_is_a_fence(tmp_path: Path) -> None:
    m = _read("handwritten/legacy-qgc.fence")
    assert m.items == () and [it.command for it in m.fence] == [5001] * 3 + [5000]
    assert any("FENCE_ACTION, FENCE_MAXALT) are vehicle parameters" in w for w in m.warnings)
    with pytest.raises(MissionFileError, match=r"name the output .plan"):
        render_mission(tmp_path / "x.fence", m)


def test_legacy_items_and_mission_files_are_read(tmp_path: Path) -> None:
    section = _read("qgroundcontrol/SectionTest.plan")
    assert section.items[0].command == 22 and section.items[0].z == 20
    old = _read("qgroundcontrol/OldFileFormat.mission")
    assert len(old.items) == 7 and old.firmware == "ardupilot"
    takeoff = old.items[1]  # frame 2, so its coordinate is params 5/6 as they are
    assert takeoff.frame == 2 and takeoff.file_xy is not None
    assert takeoff.file_xy[0] == pytest.approx(47.660137763851573)
    with pytest.raises(MissionFileError, match=r"writes .plan .*name the output .plan"):
        render_mission(tmp_path / "x.mission", old)


# ------------------------------------------------------------------ I, J: fence and rally files


@pytest.mark.parametrize(
    ("name", "commands"),
    [
        ("ardupilot-shape/fence-list.txt", [5001] * 5 + [5002] * 4 + [5004]),
        ("ardupilot-shape/fence-legacy-latlon.txt", [5000] + [5001] * 4),
        ("ardupilot-shape/fence-5005.txt", [5005]),
    ],
)
def test_fence_files_are_fences_not_missions(name: str, commands: list[int]) -> None:
    m = _read(name)
    assert m.items == () and m.home is None
    assert [it.command for it in m.fence] == commands
    assert all(it.mission_type == MissionType.FENCE for it in m.fence)
    assert [it.seq for it in m.fence] == list(range(len(commands)))
    assert from_wpl(to_wpl(m), "f.txt").fence == m.fence
    assert lost_in("f.waypoints", m) == []


@pytest.mark.parametrize(
    ("name", "z"),
    [
        ("ardupilot-shape/rally-list.txt", [60.0]),
        ("ardupilot-shape/rally-legacy.txt", [60.0, 55.5]),
    ],
)
def test_rally_files_are_rally_points(name: str, z: list[float]) -> None:
    m = _read(name)
    assert m.items == () and [it.z for it in m.rally] == z  # metres above home, not x1000
    assert all(it.frame == 6 and it.command == 5100 for it in m.rally)
    doc = json.loads(to_plan(m))
    assert [p[2] for p in doc["rallyPoints"]["points"]] == z
    assert doc["mission"]["items"] == []


def test_a_mission_with_fence_commands_warns() -> None:
    text = (
        "QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t47.0\t8.0\t400\t1\n"
        "1\t0\t0\t5001\t3\t0\t0\t0\t47.1\t8.1\t0\t1\n"
    )
    m = from_wpl(text, "m.waypoints")
    assert len(m.items) == 2 and any("line 3: fence or rally commands" in w for w in m.warnings)


# ------------------------------------------------------------------ item 9: lossless params


def test_mission_frame_params_5_and_6_survive_file_conversion() -> None:
    m = _read("ardupilot-shape/mission-frame-params.waypoints")
    mount = m.items[2]
    assert (mount.x, mount.y, mount.file_xy) == (12, -3, (12.5, -3.25))  # x/y: the wire form
    doc = json.loads(to_plan(m))
    assert doc["mission"]["items"][1]["params"][4:6] == [12.5, -3.25]
    assert doc["mission"]["items"][2]["params"][4:6] == [None, 0.75]
    back = from_wpl(to_wpl(from_plan(to_plan(m), "p.plan")), "w.waypoints")
    assert back.items[2].file_xy == (12.5, -3.25)
    assert back.items[2].same_as(mount)


def test_check_treats_pending_terrain_altitudes_and_unknown_homes_as_unknown(
    capsys: pytest.CaptureFixture[str],
) -> None:
    site = str(CORPUS.parent.parent / "missions" / "routes" / "zurich.yaml")
    plan = CORPUS / "qgroundcontrol/PX4SITL-PX4-MultiRotor.plan"
    assert main(["check", str(plan), "--obstacles", site]) == 0
    assert "items [5, 7] fly terrain-relative altitudes" in capsys.readouterr().err
    wpl = CORPUS / "ardupilot-shape/home-frame3-comments.txt"
    assert main(["check", str(wpl), "--obstacles", site]) == 0
    assert "the home altitude is unknown" in capsys.readouterr().err


def test_uploading_a_fence_file_sets_the_fence_and_leaves_the_mission_alone(
    capsys: pytest.CaptureFixture[str],
) -> None:
    from mavmission.mavlink.connection import connect
    from mavmission.mavlink.fake import spawn_fake_autopilot
    from mavmission.mavlink.transfers import download_mission

    mission_file = CORPUS / "ardupilot-shape/seq-gap.txt"
    fence_file = CORPUS / "ardupilot-shape/fence-list.txt"
    with spawn_fake_autopilot("udpin:127.0.0.1:0", "--flavour", "ardupilot", timeout_s=60) as fake:
        for path in (mission_file, fence_file):
            args = ["upload", str(path), fake.url_for_client, "--timeout", "5"]
            assert main(args) == 0, capsys.readouterr().err
        assert "uploaded 10 fence items" in capsys.readouterr().out
        with connect(fake.url_for_client) as conn:
            held = download_mission(conn)
    assert [it.command for it in held.items[1:]] == [22, 19, 16, 177, 21]
    assert [it.command for it in held.fence] == [5001] * 5 + [5002] * 4 + [5004]
