"""Golden .plan / .waypoints files for every example map, both flavours, with and without fence.

``pytest --update-golden`` rewrites them; review the diff by eye against
docs/formats.md before committing.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import pytest
import shapely

from mavmission.files.geojson import to_geojson
from mavmission.files.qgcplan import from_plan, to_plan
from mavmission.files.wpl import from_wpl, to_wpl
from mavmission.planning.geometry import check_path
from mavmission.world.imports import load_obstacles
from tests.missionkit import FIRMWARES, GOLDEN, MAPS, PATHS, mission_for, spec_for

CASES = [(m, fw, fence) for m in MAPS for fw in FIRMWARES for fence in (True, False)]


def _check(path: Path, text: str, update: bool) -> None:
    if update:
        path.write_text(text, encoding="utf-8", newline="")
    assert path.exists(), f"{path} missing: run pytest --update-golden"
    assert path.read_text(encoding="utf-8") == text, f"{path.name} differs from the golden file"


def _name(m: str, fw: str, fence: bool) -> str:
    return f"{m}.{fw}{'' if fence else '.nofence'}"


@pytest.mark.parametrize(("name", "firmware", "fence"), CASES)
def test_plan_golden_and_round_trip(
    name: str, firmware: str, fence: bool, update_golden: bool
) -> None:
    mission = mission_for(name, firmware, fence)
    text = to_plan(mission)
    _check(GOLDEN / f"{_name(name, firmware, fence)}.plan", text, update_golden)
    back = from_plan(text, "golden")
    assert to_plan(back) == text  # byte-identical round trip
    assert len(back.items) == len(mission.items) and len(back.fence) == len(mission.fence)
    for a, b in zip(mission.items + mission.fence, back.items + back.fence, strict=True):
        assert a.same_as(b), a.differences(b)


@pytest.mark.parametrize(("name", "firmware"), [(m, fw) for m in MAPS for fw in FIRMWARES])
def test_wpl_golden_and_round_trip(name: str, firmware: str, update_golden: bool) -> None:
    mission = mission_for(name, firmware, fence=False)
    text = to_wpl(mission)
    _check(GOLDEN / f"{name}.{firmware}.waypoints", text, update_golden)
    back = from_wpl(text, "golden", firmware=firmware)
    assert to_wpl(back) == text
    assert len(back.items) == len(mission.items)
    for a, b in zip(mission.items, back.items, strict=True):
        # WPL keeps 6 decimals of altitude; positions and params are exact.
        assert a.same_as(b, z_tol=5e-7), a.differences(b)


@pytest.mark.parametrize("name", [m for m in MAPS if m != "enclosed-goal"])
def test_golden_paths_are_collision_free(name: str) -> None:
    spec = spec_for(name)
    result = check_path(PATHS[name], spec.centers(), spec.inflated_radii())
    assert result.ok, result.reason
    # Polygons, corridors and a polygon workspace, exactly (GEOS distances), every obstacle
    # counted even if it is lower than the flight altitude.
    track = shapely.LineString(PATHS[name])
    for poly in spec.polygons:
        assert track.distance(shapely.Polygon(poly.vertices)) >= spec.inflation, poly.label
    for cor in spec.corridors:
        gap = track.distance(shapely.LineString(cor.points)) - cor.radius
        assert gap >= spec.inflation, cor.label
    if spec.bounds is not None and spec.bounds.polygon is not None:
        ring = shapely.Polygon(spec.bounds.polygon)
        assert ring.contains(track) and track.distance(ring.exterior) >= spec.inflation


def test_every_example_map_has_a_golden_path() -> None:
    examples = sorted(p.stem for p in (GOLDEN.parent.parent / "missions").glob("*.yaml"))
    assert examples == MAPS


def test_geojson_golden_with_polygons_corridors_and_a_workspace(update_golden: bool) -> None:
    spec = spec_for("city-block")
    text = to_geojson(spec, PATHS["city-block"], mission_for("city-block", "px4", True))
    _check(GOLDEN / "city-block.px4.geojson", text, update_golden)
    kinds = [f["geometry"]["type"] for f in json.loads(text)["features"]]
    assert kinds.count("Polygon") == len(spec.polygons) + len(spec.obstacles) + 1


@pytest.mark.parametrize(
    "name", ["city-block-buildings.geojson", "city-block-fence.plan", "city-block-nofly.kml"]
)
def test_importer_golden(name: str, update_golden: bool) -> None:
    """What each example obstacle file becomes around the city block's origin."""
    layer = load_obstacles(GOLDEN.parent.parent / "missions" / name, spec_for("city-block").origin)

    def pts(points: Sequence[Sequence[float]]) -> list[list[float]]:
        return [[round(v, 6) for v in p] for p in points]

    doc = {
        "polygons": [
            {"index": p.index, "name": p.name, "height": p.height, "vertices": pts(p.vertices)}
            for p in layer.polygons
        ],
        "circles": [
            {"index": c.index, "name": c.name, "center": pts([c.center])[0], "radius": c.radius}
            for c in layer.circles
        ],
        "corridors": [
            {"index": c.index, "name": c.name, "points": pts(c.points), "radius": c.radius}
            for c in layer.corridors
        ],
        "workspace": None if layer.workspace is None else pts(layer.workspace),
        "notes": list(layer.notes),
    }
    _check(GOLDEN / f"{name}.imported.json", json.dumps(doc, indent=1) + "\n", update_golden)
