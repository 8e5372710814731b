"""The CLI with obstacle files: ``validate FILE``, ``plan MAP --obstacles FILE`` and
``plan --start --goal --altitude`` without any map file."""

from __future__ import annotations

import json
from pathlib import Path

import pymap3d
import pytest

from mavmission.cli import main
from mavmission.files.qgcplan import from_plan
from mavmission.mission.mavlink_enums import MavCmd

START = (47.397742, 8.545594)
GOAL = (47.3995, 8.5475)


def _geo(x: float, y: float) -> list[float]:
    """GeoJSON [lon, lat] of local (x, y) around START."""
    lat, lon, _ = pymap3d.enu2geodetic(x, y, 0.0, START[0], START[1], 0.0)
    return [float(lon), float(lat)]


def _write(path: Path, features: list[dict]) -> Path:
    path.write_text(json.dumps({"type": "FeatureCollection", "features": features}))
    return path


def mast(x: float, y: float, r: float, name: str = "mast") -> dict:
    return {
        "type": "Feature",
        "properties": {"name": name, "radius": r},
        "geometry": {"type": "Point", "coordinates": _geo(x, y)},
    }


def block(x: float, y: float, w: float, name: str = "block") -> dict:
    ring = [_geo(x, y), _geo(x + w, y), _geo(x + w, y + w), _geo(x, y + w), _geo(x, y)]
    return {
        "type": "Feature",
        "properties": {"name": name},
        "geometry": {"type": "Polygon", "coordinates": [ring]},
    }


def test_validate_an_obstacle_file_prints_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _write(tmp_path / "z.geojson", [mast(50, 50, 5), block(100, 0, 20)])
    assert main(["validate", str(path)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out == [f"{path}: ok: 2 obstacles (1 polygon, 1 circle)"]


def test_validate_a_bad_obstacle_file_exits_2_naming_the_feature(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = mast(50, 50, 5)
    del bad["properties"]["radius"]
    path = _write(tmp_path / "z.geojson", [block(100, 0, 20), bad])
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{path}: features[1] 'mast'" in err and "radius" in err and "Traceback" not in err


def test_plan_without_a_map_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    obstacles = _write(tmp_path / "masts.geojson", [mast(72, 98, 15)])  # mid-way
    out = tmp_path / "mission.plan"
    args = ["plan", "--start", f"{START[0]},{START[1]},488", "--goal", f"{GOAL[0]},{GOAL[1]}"]
    args += ["--altitude", "30", "--obstacles", str(obstacles), "-o", str(out)]
    assert main(args) == 0
    assert "command line: planned with optimal" in capsys.readouterr().out
    mission = from_plan(out.read_text(), str(out))
    assert mission.home == pytest.approx((START[0], START[1], 488.0), abs=1e-7)
    waypoints = [it for it in mission.items if it.command == MavCmd.NAV_WAYPOINT]
    goal = waypoints[-1]
    assert (goal.x / 1e7, goal.y / 1e7) == pytest.approx(GOAL, abs=2e-7)
    assert len(waypoints) >= 2  # the mast on the straight line forces a turn
    assert [it.command for it in mission.fence] == [MavCmd.NAV_FENCE_CIRCLE_EXCLUSION]


def test_plan_adds_obstacle_files_to_the_map(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    the_map = tmp_path / "m.yaml"
    the_map.write_text(
        f"version: 1\norigin: {{lat: {START[0]}, lon: {START[1]}, alt: 488}}\nstart: [0, 0]\n"
        "goal: [240, 0]\naltitude: 30\nobstacles:\n  - {center: [60, 0], radius: 10}\n"
    )
    extra = _write(tmp_path / "more.geojson", [mast(150, 0, 10, "pylon")])
    assert main(["plan", str(the_map), "--obstacles", str(extra), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["mission"]["fence_items"] == 2
    xs = [p[0] for p in result["path"]]
    ys = [p[1] for p in result["path"]]
    assert len(xs) >= 3 and any(abs(y) > 10 for y in ys)


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (["plan"], "needs a map file, or --start, --goal and --altitude"),
        (["plan", "--start", "47.39,8.54", "--altitude", "30"], "missing --goal"),
        (["plan", "m.yaml", "--start", "47.39,8.54"], "--start: only without a map file"),
        (["plan", "--start", "47.39,8.54", "--goal", "47.39,8.54", "--altitude", "30"], "--goal"),
        (
            ["plan", "--start", "47.39,8.54", "--goal", "48.39,8.54", "--altitude", "9"],
            "111.",
        ),
        (
            [
                *("plan", "--start", "47.39,8.54", "--goal", "47.391,8.54", "--altitude", "9"),
                *("--obstacles", "nowhere.kml"),
            ],
            "nowhere.kml: file not found",
        ),
    ],
)
def test_plan_without_a_map_bad_input_exits_2(
    args: list[str], says: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(args) == 2
    err = capsys.readouterr().err
    assert says in err and "Traceback" not in err


def test_a_bad_start_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["plan", "--start", "47.39", "--goal", "47.3,8.5", "--altitude", "9"])
    assert exc.value.code == 2 and "expected LAT,LON" in capsys.readouterr().err


def test_plan_around_buildings_from_a_geojson_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    the_map = tmp_path / "m.yaml"
    the_map.write_text(
        f"version: 1\norigin: {{lat: {START[0]}, lon: {START[1]}, alt: 488}}\nstart: [0, 0]\n"
        "goal: [143.88, 195.45]\naltitude: 30\nsafety_margin: 1\nobstacles: []\n"
    )
    buildings = _write(tmp_path / "city.geojson", [block(50, 80, 40, "hall"), mast(200, 200, 8)])
    out = tmp_path / "mission.plan"
    args = ["plan", str(the_map), "--obstacles", str(buildings), "-o", str(out), "--json"]
    assert main(args) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["mission"]["fence_items"] == 4 + 1 and len(result["path"]) >= 3
    mission = from_plan(out.read_text(), str(out))
    commands = sorted({it.command for it in mission.fence})
    assert commands == [
        MavCmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
        MavCmd.NAV_FENCE_CIRCLE_EXCLUSION,
    ]


def test_plan_without_a_map_around_a_building(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    buildings = _write(tmp_path / "city.geojson", [block(50, 80, 40, "hall")])
    args = ["plan", "--start", f"{START[0]},{START[1]}", "--goal", f"{GOAL[0]},{GOAL[1]}"]
    args += ["--altitude", "30", "--obstacles", str(buildings), "--json"]
    assert main(args) == 0


def test_plan_the_city_block_with_a_simplified_fence(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    root = Path(__file__).resolve().parent.parent
    out = tmp_path / "city.plan"
    args = ["plan", str(root / "missions" / "city-block.yaml"), "--fence-simplify", "-o", str(out)]
    assert main([*args, "--json"]) == 0
    captured = capsys.readouterr()
    result = json.loads(captured.out)
    assert result["mission"]["fence_items"] <= 64  # PX4's default fence storage
    assert "usually stores at most" not in captured.err
    mission = from_plan(out.read_text(), str(out))
    assert mission.fence[0].command == MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION
