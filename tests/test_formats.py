"""Readers accept what QGC / Mission Planner / MAVProxy write and reject everything else clearly."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from mavmission.cli import main
from mavmission.errors import MissionFileError
from mavmission.files.missionfile import export_files, read_mission_file, write_mission_file
from mavmission.files.qgcplan import from_plan, to_plan
from mavmission.files.wpl import from_wpl, to_wpl
from mavmission.mission.items import Mission, MissionItem
from tests.missionkit import PATHS, mission_for, spec_for

DEMO_AP = mission_for("ardupilot-orchard", "ardupilot", fence=True)
DEMO_PX4 = mission_for("demo", "px4", fence=True)


def _plan_doc() -> dict[str, Any]:
    return json.loads(to_plan(DEMO_PX4))  # type: ignore[no-any-return]


def _edit(change: Callable[[dict[str, Any]], None]) -> str:
    doc = _plan_doc()
    change(doc)
    return json.dumps(doc)


def _items(doc: dict[str, Any]) -> list[dict[str, Any]]:
    return doc["mission"]["items"]  # type: ignore[no-any-return]


GOOD_PLAN = to_plan(DEMO_PX4)

BAD_PLANS: dict[str, tuple[str, str]] = {
    "empty": ("", "empty"),
    "truncated": (GOOD_PLAN[: len(GOOD_PLAN) // 2], r"line \d+ column \d+: not valid JSON"),
    "not json": ("QGC WPL 110\n", "not valid JSON"),
    "top-level array": ("[]", "expected a JSON object"),
    "wrong fileType": (_edit(lambda d: d.update(fileType="Mission")), 'fileType: expected "Plan"'),
    "wrong version": (_edit(lambda d: d.update(version=2)), "version: expected 1"),
    "missing groundStation": (_edit(lambda d: d.pop("groundStation")), "groundStation: required"),
    "missing geoFence": (_edit(lambda d: d.pop("geoFence")), "geoFence: required"),
    "missing rallyPoints": (_edit(lambda d: d.pop("rallyPoints")), "rallyPoints: required"),
    "missing mission": (_edit(lambda d: d.pop("mission")), "mission: required"),
    "mission version 1": (
        _edit(lambda d: d["mission"].update(version=1)),
        "mission.version: expected 2",
    ),
    "params of 6": (
        _edit(lambda d: _items(d)[0]["params"].pop()),
        r"items\[0\].params: expected exactly 7",
    ),
    "params string": (
        _edit(lambda d: _items(d)[1]["params"].__setitem__(1, "8")),
        r"items\[1\].params\[1\]: expected a number or null",
    ),
    "NaN literal": (GOOD_PLAN.replace("null", "NaN", 1), "NaN is not valid JSON"),
    "Infinity literal": (GOOD_PLAN.replace("null", "-Infinity", 1), "-Infinity is not valid JSON"),
    "lat out of range": (
        _edit(lambda d: _items(d)[0]["params"].__setitem__(4, 95.0)),
        r"items\[0\].params\[4\]: latitude must be within \[-90, 90\]",
    ),
    "lon out of range": (
        _edit(lambda d: _items(d)[0]["params"].__setitem__(5, -190.0)),
        r"items\[0\].params\[5\]: longitude must be within \[-180, 180\]",
    ),
    "autoContinue as number": (
        _edit(lambda d: _items(d)[0].update(autoContinue=1)),
        r"autoContinue: expected true or false",
    ),
    "complex item": (
        _edit(lambda d: _items(d).append({"type": "ComplexItem", "complexItemType": "survey"})),
        r"TransectStyleComplexItem.Items: complex item 'survey' stores no waypoints",
    ),
    "partial altitude trio": (
        _edit(lambda d: _items(d)[0].pop("AMSLAltAboveTerrain")),
        r"items\[0\].AMSLAltAboveTerrain: required",
    ),
    "local frame": (
        _edit(lambda d: _items(d)[0].update(frame=1)),
        r"items\[0\].frame: unsupported frame",
    ),
    "generic firmware": (
        _edit(lambda d: d["mission"].update(firmwareType=0)),
        "firmwareType: neither PX4 .* --firmware",
    ),
    "duplicate key": (
        GOOD_PLAN.replace('"fileType": "Plan",', '"fileType": "Plan", "fileType": "Plan",'),
        "appears twice",
    ),
    "home of 2": (
        _edit(lambda d: d["mission"].update(plannedHomePosition=[47.0, 8.0])),
        "plannedHomePosition: expected exactly 3",
    ),
    "huge number": (GOOD_PLAN.replace('"hoverSpeed": 8', '"hoverSpeed": 1e999'), "out of range"),
}


@pytest.mark.parametrize("case", sorted(BAD_PLANS))
def test_bad_plan_files_are_rejected(case: str) -> None:
    text, message = BAD_PLANS[case]
    with pytest.raises(MissionFileError, match=message) as info:
        from_plan(text, "bad.plan")
    assert str(info.value).startswith("bad.plan")


GOOD_WPL = to_wpl(DEMO_AP)
_LINES = GOOD_WPL.split("\n")


def _wpl_line(n: int, column: int, value: str) -> str:
    lines = list(_LINES)
    cols = lines[n].split("\t")
    cols[column] = value
    lines[n] = "\t".join(cols)
    return "\n".join(lines)


BAD_WPLS: dict[str, tuple[str, str]] = {
    "empty": ("", "empty"),
    "json": (GOOD_PLAN, r"bad.waypoints:1: expected the header 'QGC WPL 110'"),
    "version 100": (GOOD_WPL.replace("QGC WPL 110", "QGC WPL 100"), "110 and 120 are known"),
    "11 columns": (
        _wpl_line(2, 11, "").replace("\t\n", "\n", 1),
        r":3: expected 12 columns separated by tabs or spaces, got 11",
    ),
    "13 columns": (_wpl_line(2, 11, "1\t1"), r":3: expected 12 columns .*, got 13"),
    "non-numeric param": (
        _wpl_line(3, 5, "fast"),
        r":4: column 6 \(param2\): expected a number, got 'fast'",
    ),
    "non-numeric lat": (
        _wpl_line(2, 8, "47,39"),
        r":3: column 9 \(latitude/x\): expected a number",
    ),
    "infinite alt": (_wpl_line(2, 10, "inf"), r":3: column 11 \(altitude/z\): expected a number"),
    "float seq": (_wpl_line(2, 0, "1.0"), r":3: column 1 \(seq\): expected a whole number"),
    "lat out of range": (_wpl_line(2, 8, "91.0"), r":3: column 9 .*within \[-90, 90\]"),
    "lon out of range": (_wpl_line(2, 9, "-180.5"), r":3: column 10 .*within \[-180, 180\]"),
    "local frame": (_wpl_line(2, 2, "1"), r":3: column 3 \(frame\): unsupported frame 1"),
    "current 2": (_wpl_line(2, 1, "2"), r":3: column 2 \(current\): expected 0 or 1"),
    "autocontinue 7": (_wpl_line(2, 11, "7"), r":3: column 12 \(autocontinue\): expected 0 or 1"),
    "underscore number": (_wpl_line(2, 10, "1_5"), r":3: column 11 .*expected a number"),
}


@pytest.mark.parametrize("case", sorted(BAD_WPLS))
def test_bad_wpl_files_are_rejected(case: str) -> None:
    text, message = BAD_WPLS[case]
    with pytest.raises(MissionFileError, match=message):
        from_wpl(text, "bad.waypoints")


def test_wpl_reader_accepts_mission_planner_and_mavproxy_variants() -> None:
    # Mission Planner: CRLF, BOM-free, 6-decimal home, fallback home with command 0, frame 3
    # DO_CHANGE_SPEED; MAVProxy: %f (6 decimals), nan; pymavlink/MAVSDK: # comments, blanks.
    text = (
        "QGC WPL 110\r\n"
        "0\t1\t0\t0\t0\t0\t0\t0\t-35.363261\t149.165230\t584.000000\t1\r\n"
        "# takeoff\r\n"
        "\r\n"
        "1\t0\t3\t22\t0.00000000\t0.00000000\t0.00000000\t0.00000000\t-35.36326100\t149.16523000\t15.000000\t1\r\n"
        "2\t0\t3\t178\t1.000000\t5.000000\t-1.000000\t0.000000\t0.000000\t0.000000\t0.000000\t1\r\n"
        "3\t0\t3\t16\t0.000000\t2.000000\t0.000000\tnan\t-35.362000\t149.166000\t25.000000\t1\r\n"
    )
    m = from_wpl("\ufeff" + text, "mp.waypoints")
    assert [it.command for it in m.items] == [16, 22, 178, 16]
    assert [it.frame for it in m.items] == [5, 6, 6, 6]
    assert m.home == (-35.363261, 149.16523, 584.0)
    assert math.isnan(m.items[3].param4)
    px4 = from_wpl(text, "mp.waypoints", firmware="px4")
    assert [it.command for it in px4.items] == [22, 178, 16]
    assert [it.seq for it in px4.items] == [0, 1, 2]


def _jump_mission() -> Mission:
    """PX4 mission whose DO_JUMP (wire seq 3) jumps back to the first waypoint (wire seq 1)."""
    base = mission_for("demo", "px4", fence=False)
    items = list(base.items[:3])
    items.append(MissionItem(seq=3, frame=2, command=177, param1=1.0, param2=2.0))
    return Mission(firmware="px4", items=tuple(items), home=base.home)


def test_do_jump_targets_are_file_ids_and_wire_seqs() -> None:
    m = _jump_mission()
    plan = json.loads(to_plan(m))
    jump = plan["mission"]["items"][3]
    assert jump["params"][0] == 2  # doJumpId of the target (home at 0)
    assert plan["mission"]["items"][1]["doJumpId"] == 2
    wpl_cols = to_wpl(m).split("\n")[5].split("\t")  # header, home, then seq 1..
    assert float(wpl_cols[4]) == 2.0
    for back in (from_plan(to_plan(m), "j.plan"), from_wpl(to_wpl(m), "j.wpl", firmware="px4")):
        assert back.items[3].param1 == 1.0
    ap = from_plan(to_plan(m), "j.plan", firmware="ardupilot")
    assert ap.items[4].command == 177 and ap.items[4].param1 == 2.0


def test_converting_to_ardupilot_needs_a_home() -> None:
    doc = json.loads(GOOD_PLAN)
    doc["mission"]["plannedHomePosition"] = [None, None, None]
    assert from_plan(json.dumps(doc), "h.plan").home is None
    with pytest.raises(MissionFileError, match="needs a planned home"):
        from_plan(json.dumps(doc), "h.plan", firmware="ardupilot")


def test_do_jump_to_a_missing_id_is_rejected() -> None:
    doc = json.loads(to_plan(_jump_mission()))
    doc["mission"]["items"][3]["params"][0] = 42
    with pytest.raises(MissionFileError, match="no item has this doJumpId"):
        from_plan(json.dumps(doc), "j.plan")


@pytest.mark.parametrize(
    ("name", "firmware"),
    [("demo", "px4"), ("ardupilot-orchard", "ardupilot"), ("sphere-field", "ardupilot")],
)
def test_plan_wpl_plan_keeps_every_item(name: str, firmware: str) -> None:
    m = mission_for(name, firmware, fence=False)
    via = from_wpl(to_wpl(m), "x.waypoints", firmware=firmware)
    back = from_plan(to_plan(via), "x.plan")
    assert to_plan(back) == to_plan(m)
    assert len(back.items) == len(m.items)
    for a, b in zip(m.items, back.items, strict=True):
        assert a.same_as(b), a.differences(b)


def test_export_files_and_read_back(tmp_path: Path) -> None:
    spec = spec_for("demo")
    m = mission_for("demo", "px4", fence=True)
    written = export_files(
        spec,
        PATHS["demo"],
        m,
        plan=tmp_path / "a.plan",
        wpl=tmp_path / "a.waypoints",
        geojson=tmp_path / "a.geojson",
    )
    assert written == [str(tmp_path / n) for n in ("a.plan", "a.waypoints", "a.geojson")]
    assert to_plan(read_mission_file(tmp_path / "a.plan")) == to_plan(m)
    assert to_wpl(read_mission_file(tmp_path / "a.waypoints", firmware="px4")) == to_wpl(m)
    geo = json.loads((tmp_path / "a.geojson").read_text())
    kinds = [f["properties"]["kind"] for f in geo["features"]]
    assert kinds.count("obstacle") == len(spec.obstacles) and kinds.count("path") == 1
    tower = next(f for f in geo["features"] if f["properties"].get("name") == "water tower")
    assert (
        tower["properties"]["radius_m"] == 25 and tower["properties"]["inflated_radius_m"] == 26.4
    )
    ring = tower["geometry"]["coordinates"][0]
    assert ring[0] == ring[-1] and len(ring) == 37
    path = next(f for f in geo["features"] if f["properties"]["kind"] == "path")
    assert len(path["geometry"]["coordinates"]) == len(PATHS["demo"])
    lon, lat, _ = path["geometry"]["coordinates"][0]
    assert (lat, lon) == pytest.approx((47.397742, 8.545594))  # GeoJSON order is lon, lat


def test_read_mission_file_errors(tmp_path: Path) -> None:
    with pytest.raises(MissionFileError, match="file not found"):
        read_mission_file(tmp_path / "none.plan")
    with pytest.raises(MissionFileError, match=r"unknown mission file type '\.json'"):
        read_mission_file(tmp_path / "x.json")
    (tmp_path / "bin.plan").write_bytes(b"\xff\xfe{")
    with pytest.raises(MissionFileError, match="not UTF-8"):
        read_mission_file(tmp_path / "bin.plan")
    with pytest.raises(MissionFileError, match="unknown mission file type"):
        write_mission_file(tmp_path / "out.kml", DEMO_PX4)
    assert not (tmp_path / "out.kml").exists()


# --------------------------------------------------------------------------- CLI


def test_convert_plan_to_wpl_and_back(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    src = tmp_path / "m.plan"
    write_mission_file(src, DEMO_AP)
    assert main(["convert", str(src), str(tmp_path / "m.waypoints")]) == 0
    out = capsys.readouterr()
    assert "fence" in out.err and "warning" in out.err  # WPL has no fence list
    assert main(["convert", str(tmp_path / "m.waypoints"), str(tmp_path / "back.plan")]) == 0
    no_fence = Mission(
        firmware=DEMO_AP.firmware,
        items=DEMO_AP.items,
        home=DEMO_AP.home,
        altitude_frame=DEMO_AP.altitude_frame,
    )
    assert (tmp_path / "back.plan").read_text() == to_plan(no_fence)


def test_convert_changes_flavour(tmp_path: Path) -> None:
    src = tmp_path / "m.plan"
    write_mission_file(src, DEMO_PX4)
    assert main(["convert", str(src), str(tmp_path / "ap.plan"), "--firmware", "ardupilot"]) == 0
    ap = read_mission_file(tmp_path / "ap.plan")
    assert ap.firmware == "ardupilot" and len(ap.items) == len(DEMO_PX4.items) + 1
    assert json.loads((tmp_path / "ap.plan").read_text())["mission"]["firmwareType"] == 3


@pytest.mark.parametrize("case", ["truncated", "NaN literal", "params of 6", "lat out of range"])
def test_convert_bad_input_exits_2_and_writes_nothing(tmp_path: Path, case: str) -> None:
    src = tmp_path / "bad.plan"
    src.write_text(BAD_PLANS[case][0])
    out = tmp_path / "out.waypoints"
    proc = subprocess.run(
        [sys.executable, "-m", "mavmission", "convert", str(src), str(out)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    assert proc.stderr.startswith("mavmission: error: ") and str(src) in proc.stderr
    assert "Traceback" not in proc.stderr
    assert list(tmp_path.iterdir()) == [src]


def test_convert_bad_wpl_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    src = tmp_path / "bad.waypoints"
    src.write_text(BAD_WPLS["non-numeric param"][0])
    assert main(["convert", str(src), str(tmp_path / "o.plan")]) == 2
    assert "bad.waypoints:4: column 6 (param2)" in capsys.readouterr().err
    assert not (tmp_path / "o.plan").exists()


def test_show_prints_names(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    src = tmp_path / "m.plan"
    write_mission_file(src, DEMO_AP)
    assert main(["show", str(src)]) == 0
    out = capsys.readouterr().out
    for word in (
        "NAV_TAKEOFF",
        "DO_CHANGE_SPEED",
        "NAV_LAND",
        "GLOBAL_RELATIVE_ALT_INT",
        "MISSION",
        "NAV_FENCE_CIRCLE_EXCLUSION",
        "-35.3633511",
        "ardupilot",
    ):
        assert word in out


def test_show_prints_long_lists_as_plain_columns_with_every_row(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Beyond RICH_ROWS items ``show`` does not build a rich table (minutes for 65,535
    items): the same columns, aligned, one line per item."""
    from mavmission.cli.tables import RICH_ROWS

    n = RICH_ROWS + 5
    items = tuple(
        MissionItem(seq=i, frame=6, command=16, x=473977420 + i, y=85455940, z=30.0)
        for i in range(n)
    )
    src = tmp_path / "long.plan"
    write_mission_file(src, Mission(firmware="px4", items=items))
    assert main(["show", str(src)]) == 0
    lines = capsys.readouterr().out.splitlines()
    header = next(i for i, line in enumerate(lines) if line.split()[:2] == ["seq", "command"])
    rows = lines[header + 1 : header + 1 + n]
    assert [r.split()[0] for r in rows] == [str(i) for i in range(n)]
    assert rows[-1].split()[1:5] == [
        "NAV_WAYPOINT",
        "GLOBAL_RELATIVE_ALT_INT",
        "47.3978424",
        "8.5455940",
    ]
    assert len({len(r) for r in rows}) == 1  # aligned


def test_missions_without_home_still_get_a_planned_home() -> None:
    px4 = mission_for("demo", "px4", fence=False)
    bare = Mission(firmware="px4", items=px4.items)
    doc = json.loads(to_plan(bare))
    first = px4.items[0]
    assert doc["mission"]["plannedHomePosition"] == [first.x / 1e7, first.y / 1e7, 0]
    assert to_wpl(bare).split("\n")[1].split("\t")[8:11] == [
        f"{first.x / 1e7:.8f}",
        f"{first.y / 1e7:.8f}",
        "0.000000",
    ]
    ap = mission_for("ardupilot-orchard", "ardupilot", fence=False)
    bare_ap = Mission(firmware="ardupilot", items=ap.items)
    assert json.loads(to_plan(bare_ap))["mission"]["plannedHomePosition"] == list(ap.home or ())


def test_px4_refusals_in_imported_files_are_warned() -> None:
    text = (
        "QGC WPL 110\n"
        "0\t1\t0\t16\t0\t0\t0\t0\t-35.363261\t149.165230\t584.000000\t1\n"
        "1\t0\t3\t178\t1\t5\t-1\t0\t0\t0\t0\t1\n"
        "2\t0\t10\t16\t0\t2\t0\t0\t-35.362\t149.166\t25\t1\n"
    )
    px4 = from_wpl(text, "mp.waypoints", firmware="px4")
    assert any("MAV_MISSION_UNSUPPORTED to items [0]" in w for w in px4.warnings)
    assert any("terrain" in w and "[1]" in w for w in px4.warnings)
    assert from_wpl(text, "mp.waypoints").warnings == ()
    assert from_plan(to_plan(DEMO_PX4), "ok.plan").warnings == ()


def test_unwritable_output_is_an_input_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    src = tmp_path / "m.plan"
    write_mission_file(src, DEMO_PX4)
    assert main(["convert", str(src), str(tmp_path / "no" / "such" / "dir.waypoints")]) == 2
    assert "cannot write file" in capsys.readouterr().err
