"""Map validation: every bad input names the file, the field, the value and what is expected."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from mavmission.errors import MapError
from mavmission.world import mapfile
from mavmission.world.mapfile import load_map, parse_map

ROOT = Path(__file__).resolve().parent.parent
MISSIONS = sorted((ROOT / "missions").glob("*.yaml"))

GOOD = """\
version: 1
name: test
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
start: [0, 0]
goal: [100, 0]
altitude: 30
bounds: {min: [-10, -50], max: [110, 50]}
vehicle: {radius: 0.5, firmware: px4}
safety_margin: 1.0
obstacles:
  - {center: [50, 0], radius: 10, name: tower}
  - {center: [50, 30], radius: 5}
planner: {algorithm: optimal, turn_cost: 10}
mission: {takeoff_altitude: 20, speed: 8, acceptance_radius: 2, end: rtl}
"""

GOOD_3D = """\
version: 1
origin: {lat: 47.0, lon: 8.0}
start: [0, 0, 10]
goal: [100, 0, 20]
altitude: {min: 5, max: 50}
obstacles:
  - {center: [50, 0, 15], radius: 10}
"""


def bad(text: str) -> str:
    with pytest.raises(MapError) as info:
        parse_map(text, "bad.yaml")
    return str(info.value)


def test_good_map_loads_with_all_fields() -> None:
    spec = parse_map(GOOD, "good.yaml")
    assert spec.dim == 2
    assert spec.name == "test"
    assert spec.altitude == 30
    assert len(spec.obstacles) == 2
    assert spec.obstacles[0].name == "tower"
    assert spec.inflation == pytest.approx(1.5)
    assert list(spec.inflated_radii()) == pytest.approx([11.5, 6.5])
    assert spec.vehicle.firmware == "px4"
    assert spec.mission.end == "rtl"
    assert spec.start_goal_distance() == 100


def test_defaults_for_everything_optional() -> None:
    spec = parse_map(
        "version: 1\norigin: {lat: 1, lon: 2}\nstart: [0, 0]\ngoal: [1, 1]\n"
        "altitude: 10\nobstacles: []\n"
    )
    assert spec.origin.alt == 0.0
    assert spec.bounds is None
    assert spec.vehicle == mapfile.Vehicle(0.0, "px4")
    assert spec.safety_margin == 0.0
    assert spec.planner == mapfile.PlannerOptions()
    assert spec.planner.algorithm == "optimal" and spec.planner.turn_cost == 10
    assert spec.mission == mapfile.MissionOptions()


def test_3d_map() -> None:
    spec = parse_map(GOOD_3D)
    assert spec.dim == 3
    assert spec.altitude is None
    assert spec.altitude_limits == mapfile.AltitudeLimits(5, 50)


@pytest.mark.parametrize("path", MISSIONS, ids=lambda p: p.name)
def test_example_maps_validate(path: Path) -> None:
    spec = load_map(path)
    assert spec.obstacles


def test_examples_cover_the_required_kinds() -> None:
    specs = {p.stem: load_map(p) for p in MISSIONS}
    assert "demo" in specs
    assert any(len(s.obstacles) >= 1000 and s.dim == 2 for s in specs.values())
    assert any(s.dim == 3 for s in specs.values())
    assert any(s.vehicle.firmware == "ardupilot" for s in specs.values())
    assert len(specs) >= 6


# ----------------------------------------------------------------- structure


def test_empty_file() -> None:
    assert bad("") == "bad.yaml: file is empty; expected a YAML mapping with 'version: 1'"
    assert "file is empty" in bad("# only a comment\n")


def test_not_yaml() -> None:
    msg = bad("version: 1\nstart: [0, 0\n")
    assert msg.startswith("bad.yaml:")
    assert "not valid YAML" in msg


def test_not_a_mapping() -> None:
    msg = bad("- 1\n- 2\n")
    assert "expected a mapping for the file, not a list" in msg


def test_unknown_key_suggests_closest() -> None:
    msg = bad(GOOD.replace("radius: 10, name", "radious: 10, name"))
    assert "obstacles[0].radious: unknown key 'radious'; did you mean 'radius'?" in msg


def test_unknown_top_level_key() -> None:
    msg = bad(GOOD + "obstacle_list: []\n")
    assert "obstacle_list: unknown key" in msg


def test_duplicate_keys() -> None:
    msg = bad(GOOD + "altitude: 40\n")
    assert msg.startswith("bad.yaml:15: altitude: key appears twice")


def test_duplicate_keys_nested() -> None:
    msg = bad(GOOD.replace("{radius: 0.5, firmware: px4}", "{radius: 0.5, radius: 0.7}"))
    assert "radius: key appears twice" in msg


def test_wrong_type() -> None:
    msg = bad(GOOD.replace("radius: 10, name", "radius: ten, name"))
    assert msg == (
        "bad.yaml: obstacles[0].radius: expected a radius > 0 metres, not a string (got 'ten')"
    )


def test_boolean_is_not_a_number() -> None:
    assert "safety_margin: expected a safety margin >= 0 metres, not a boolean (got True)" in bad(
        GOOD.replace("safety_margin: 1.0", "safety_margin: true")
    )


@pytest.mark.parametrize("field", ["version", "origin", "start", "goal", "obstacles"])
def test_missing_required_field(field: str) -> None:
    lines = [ln for ln in GOOD.splitlines() if not ln.startswith(field + ":")]
    if field == "obstacles":
        lines = [ln for ln in lines if not ln.startswith("  - ")]
    msg = bad("\n".join(lines) + "\n")
    assert f"bad.yaml: {field}: required field is missing" == msg


def test_missing_obstacle_radius() -> None:
    assert "obstacles[1].radius: required field is missing" in bad(
        GOOD.replace("{center: [50, 30], radius: 5}", "{center: [50, 30]}")
    )


def test_missing_altitude_2d() -> None:
    assert "altitude: required for a 2D map" in bad(GOOD.replace("altitude: 30\n", ""))


@pytest.mark.parametrize("literal", [".nan", ".inf", "-.inf", ".NaN"])
def test_nan_and_inf_anywhere(literal: str) -> None:
    assert "obstacles[1].center[1]: expected a number; NaN and infinity are not allowed" in bad(
        GOOD.replace("[50, 30]", f"[50, {literal}]")
    )
    assert "origin.alt" in bad(GOOD.replace("alt: 488.0", f"alt: {literal}"))
    assert "planner.turn_cost" in bad(GOOD.replace("turn_cost: 10", f"turn_cost: {literal}"))


@pytest.mark.parametrize("radius", ["0", "-3"])
def test_zero_or_negative_obstacle_radius(radius: str) -> None:
    msg = bad(GOOD.replace("radius: 5}", f"radius: {radius}}}"))
    assert f"obstacles[1].radius: expected a radius > 0 metres (got {radius})" in msg


def test_negative_vehicle_radius_and_margin() -> None:
    assert "vehicle.radius: expected a vehicle radius >= 0 metres" in bad(
        GOOD.replace("radius: 0.5, firmware", "radius: -0.5, firmware")
    )
    assert "safety_margin: expected a safety margin >= 0 metres (got -1.0)" in bad(
        GOOD.replace("safety_margin: 1.0", "safety_margin: -1.0")
    )


def test_zero_vehicle_radius_and_margin_are_valid() -> None:
    text = GOOD.replace("radius: 0.5, firmware", "radius: 0, firmware").replace(
        "safety_margin: 1.0", "safety_margin: 0"
    )
    assert parse_map(text).inflation == 0


@pytest.mark.parametrize(
    ("old", "new", "expected"),
    [
        (
            "lat: 47.397742",
            "lat: 91",
            "origin.lat: expected a latitude in [-90, 90] degrees (got 91)",
        ),
        ("lat: 47.397742", "lat: -90.5", "origin.lat: expected a latitude in [-90, 90]"),
        ("lon: 8.545594", "lon: 180.1", "origin.lon: expected a longitude in [-180, 180] degrees"),
        ("lon: 8.545594", "lon: -181", "origin.lon: expected a longitude in [-180, 180]"),
    ],
)
def test_lat_lon_out_of_range(old: str, new: str, expected: str) -> None:
    assert expected in bad(GOOD.replace(old, new))


def test_lat_lon_limits_are_inclusive() -> None:
    parse_map(GOOD.replace("lat: 47.397742", "lat: -90").replace("lon: 8.545594", "lon: 180"))


def test_mixed_2d_3d_points() -> None:
    msg = bad(GOOD.replace("goal: [100, 0]", "goal: [100, 0, 5]"))
    assert "goal: expected 2 coordinates like start (this is a 2D map" in msg
    msg = bad(GOOD.replace("[50, 30]", "[50, 30, 1]"))
    assert "obstacles[1].center: expected 2 coordinates" in msg
    assert "(got [50, 30, 1])" in msg


def test_point_with_wrong_length() -> None:
    assert "start: expected 2 (2D) or 3 (3D) coordinates, got 4" in bad(
        GOOD.replace("start: [0, 0]", "start: [0, 0, 0, 0]")
    )


def test_start_inside_inflated_obstacle_names_it() -> None:
    msg = bad(GOOD.replace("start: [0, 0]", "start: [40, 0]"))
    assert (
        "start: lies inside obstacles[0] 'tower' (centre (50, 0), inflated radius 11.5 m = "
        "radius 10 + vehicle 0.5 + margin 1)"
    ) in msg


def test_goal_inside_inflation_only() -> None:
    # 10.8 m from the centre: outside the raw radius, inside the inflated one.
    msg = bad(GOOD.replace("goal: [100, 0]", "goal: [60.8, 0]"))
    assert "goal: lies inside obstacles[0] 'tower'" in msg


def test_start_or_goal_outside_bounds() -> None:
    assert "start: lies outside bounds (min (-10, -50), max (110, 50)) (got [-20.0, 0.0])" in bad(
        GOOD.replace("start: [0, 0]", "start: [-20, 0]")
    )
    assert "goal: lies outside bounds" in bad(GOOD.replace("goal: [100, 0]", "goal: [100, 60]"))


def test_bounds_min_not_below_max() -> None:
    assert "bounds.min[0]: must be below bounds.max[0] (0)" in bad(
        GOOD.replace("min: [-10, -50], max: [110, 50]", "min: [0, -50], max: [0, 50]")
    )


def test_min_altitude_above_max() -> None:
    assert "altitude: min (60) is above max (50)" in bad(GOOD_3D.replace("min: 5", "min: 60"))


def test_3d_start_outside_altitude_limits() -> None:
    assert "start: z lies outside the altitude limits [5, 50]" in bad(
        GOOD_3D.replace("start: [0, 0, 10]", "start: [0, 0, 2]")
    )


def test_unknown_firmware_and_algorithm() -> None:
    assert "vehicle.firmware: expected one of px4, ardupilot; did you mean 'ardupilot'?" in bad(
        GOOD.replace("firmware: px4", "firmware: arducopter")
    )
    assert "planner.algorithm: expected one of optimal, seed (got 'astar')" in bad(
        GOOD.replace("algorithm: optimal", "algorithm: astar")
    )
    assert "mission.end: expected one of rtl, land, return, none" in bad(
        GOOD.replace("end: rtl", "end: loiter")
    )


def test_wrong_version() -> None:
    assert "version: expected 1 (the only map format version) (got 2)" in bad(
        GOOD.replace("version: 1", "version: 2")
    )


def test_yaml_tags_never_construct_objects() -> None:
    msg = bad(GOOD.replace("name: test", "name: !!python/object/apply:os.system ['true']"))
    assert "not valid YAML" in msg


def test_file_too_large_refused_before_reading(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "huge.yaml"
    path.write_text(GOOD)
    monkeypatch.setattr(mapfile, "MAX_FILE_BYTES", 100)
    with pytest.raises(MapError, match=r"huge\.yaml: file is 0\.0 MB; maps are limited to"):
        load_map(path)


def test_limits_are_generous() -> None:
    assert mapfile.MAX_FILE_BYTES >= 50 * 1024 * 1024
    assert mapfile.MAX_OBSTACLES >= 20 * 5000


def test_too_many_obstacles_refused_before_parsing(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(mapfile, "MAX_OBSTACLES", 3)
    many = GOOD + "".join(f"  - {{center: [{i}, 40], radius: 1}}\n" for i in range(30))
    many = many.replace("planner:", "planner_:")  # would fail later if it were parsed
    assert "obstacles: more than 3 obstacles; the limit is 3" in bad(many)


def test_missing_file() -> None:
    with pytest.raises(MapError, match=r"nope\.yaml: file not found"):
        load_map("nope.yaml")


def test_not_utf8(tmp_path: Path) -> None:
    path = tmp_path / "bin.yaml"
    path.write_bytes(b"version: 1\n\xff\xfe")
    with pytest.raises(MapError, match="not UTF-8"):
        load_map(path)


# ----------------------------------------------------------------- CLI


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "mavmission", *args], capture_output=True, text=True, timeout=60
    )


def test_cli_validate_ok() -> None:
    out = run_cli("validate", str(ROOT / "missions" / "demo.yaml"))
    assert out.returncode == 0, out.stderr
    assert "ok: 2D, 6 obstacles, start-goal distance 494.0 m" in out.stdout


def test_cli_validate_bad_map_exit_2_no_traceback(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(GOOD.replace("radius: 5}", "radius: -5}"))
    out = run_cli("validate", str(path))
    assert out.returncode == 2
    assert "Traceback" not in out.stderr
    assert f"mavmission: error: {path}: obstacles[1].radius: expected a radius > 0 metres" in (
        out.stderr
    )


def test_cli_unknown_option_is_exit_2() -> None:
    out = run_cli("validate", "--frobnicate", "x.yaml")
    assert out.returncode == 2
    assert "Traceback" not in out.stderr
