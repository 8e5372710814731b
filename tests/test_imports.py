"""Obstacles from GeoJSON, KML and QGroundControl .plan fences: what is read, what is refused.

Every shape lands in local metres around the map origin (checked against pymap3d directly),
is validated like a polygon written in the map, and a bad file is refused whole with one
MapError naming the file, the feature and the value. Fuzzed inputs never crash.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pymap3d
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mavmission.errors import MapError
from mavmission.world.imports import (
    CIRCLE_ZONE_VERTICES,
    load_obstacles,
    parse_obstacles,
)
from mavmission.world.mapfile import Origin, load_map, parse_map

ORIGIN = Origin(47.397742, 8.545594, 488.0)


def enu(lat: float, lon: float) -> tuple[float, float]:
    e, n, _ = pymap3d.geodetic2enu(lat, lon, ORIGIN.alt, ORIGIN.lat, ORIGIN.lon, ORIGIN.alt)
    return float(e), float(n)


def square(lon: float, lat: float, d: float = 0.0002) -> list[list[float]]:
    """A closed GeoJSON ring (lon, lat), counter-clockwise."""
    return [[lon, lat], [lon + d, lat], [lon + d, lat + d], [lon, lat + d], [lon, lat]]


def feature(geometry: dict, **props: object) -> dict:
    return {"type": "Feature", "properties": props, "geometry": geometry}


def collection(*features: dict) -> str:
    return json.dumps({"type": "FeatureCollection", "features": list(features)})


def geojson(text: str, origin: Origin | None = ORIGIN, **kw: float):
    return parse_obstacles(text, "zones.geojson", "geojson", origin, **kw)


def refused(text: str, kind: str = "geojson", source: str = "zones.geojson") -> str:
    with pytest.raises(MapError) as info:
        parse_obstacles(text, source, kind, ORIGIN)
    message = str(info.value)
    assert message.startswith(source), message
    return message


# --------------------------------------------------------------------------- GeoJSON


def test_geojson_polygons_circles_corridors_and_a_workspace() -> None:
    text = collection(
        feature(
            {"type": "Polygon", "coordinates": [square(8.5460, 47.3980)]},
            name="hangar",
            height=14,
        ),
        feature({"type": "Point", "coordinates": [8.5470, 47.3985]}, name="mast", radius=5),
        feature(
            {"type": "LineString", "coordinates": [[8.5450, 47.3990], [8.5480, 47.3992]]},
            name="power line",
            radius=3,
        ),
        feature({"type": "Polygon", "coordinates": [square(8.544, 47.397, 0.006)]}, inclusion=True),
    )
    layer = geojson(text)
    (hangar,) = layer.polygons
    assert hangar.name == "hangar" and hangar.height == 14 and hangar.index == 0
    assert hangar.source == "zones.geojson" and hangar.label == "zones.geojson: feature 0 'hangar'"
    assert hangar.area > 0 and len(hangar.vertices) == 4  # closing vertex dropped, CCW
    assert hangar.vertices[0] == pytest.approx(enu(47.3980, 8.5460), abs=1e-9)
    (mast,) = layer.circles
    assert mast.radius == 5 and mast.center == pytest.approx(enu(47.3985, 8.5470), abs=1e-9)
    (line,) = layer.corridors
    assert line.radius == 3 and line.points[1] == pytest.approx(enu(47.3992, 8.5480), abs=1e-9)
    assert layer.workspace is not None and len(layer.workspace) == 4
    assert layer.summary() == (
        "3 obstacles (1 polygon, 1 circle, 1 corridor), workspace polygon of 4 vertices"
    )


def test_multipolygon_parts_and_filled_holes_with_a_note() -> None:
    hole = [[8.54605, 47.39805], [8.54606, 47.39805], [8.54606, 47.39806], [8.54605, 47.39805]]
    text = collection(
        feature(
            {
                "type": "MultiPolygon",
                "coordinates": [[square(8.5460, 47.3980), hole], [square(8.5470, 47.3980)]],
            },
            name="twin",
        )
    )
    layer = geojson(text)
    assert [p.name for p in layer.polygons] == ["twin", "twin"]
    assert layer.notes == (
        "features[0] 'twin' part 0: 1 hole filled (treated as part of the obstacle)",
    )


def test_bare_geometry_and_single_feature_and_geometry_collection() -> None:
    bare = json.dumps({"type": "Polygon", "coordinates": [square(8.546, 47.398)]})
    assert len(geojson(bare).polygons) == 1
    single = json.dumps(feature({"type": "Point", "coordinates": [8.546, 47.398]}, radius=2))
    assert len(geojson(single).circles) == 1
    both = json.dumps(
        {
            "type": "GeometryCollection",
            "geometries": [
                {"type": "Polygon", "coordinates": [square(8.546, 47.398)]},
                {"type": "Polygon", "coordinates": [square(8.547, 47.398)]},
            ],
        }
    )
    assert len(geojson(both).polygons) == 2


def test_lines_without_radius_take_the_corridor_default() -> None:
    text = collection(
        feature({"type": "LineString", "coordinates": [[8.545, 47.399], [8.548, 47.399]]})
    )
    assert geojson(text, corridor_radius=4.0).corridors[0].radius == 4.0
    message = refused(text)
    assert "features[0]" in message and "needs a radius" in message


def test_no_origin_means_the_first_vertex() -> None:
    layer = geojson(
        collection(feature({"type": "Polygon", "coordinates": [square(8.5, 47.4)]})), None
    )
    assert layer.origin == Origin(47.4, 8.5, 0.0)
    assert layer.polygons[0].vertices[0] == pytest.approx((0.0, 0.0), abs=1e-9)


def test_several_inclusion_zones_mean_their_overlap() -> None:
    text = collection(
        feature({"type": "Polygon", "coordinates": [square(8.544, 47.397, 0.004)]}, inclusion=True),
        feature({"type": "Polygon", "coordinates": [square(8.546, 47.397, 0.004)]}, inclusion=True),
    )
    layer = geojson(text)
    assert layer.workspace is not None
    area = shapely.Polygon(layer.workspace)
    x0, _ = enu(47.397, 8.546)
    x1, _ = enu(47.397, 8.548)
    assert area.bounds[0] == pytest.approx(x0, abs=0.01)  # the overlap starts at the second
    assert area.bounds[2] == pytest.approx(x1, abs=0.01)  # and ends where the first ends
    assert any("where they all overlap" in n for n in layer.notes)


def test_inclusion_zones_that_do_not_overlap_are_refused() -> None:
    text = collection(
        feature({"type": "Polygon", "coordinates": [square(8.544, 47.397)]}, inclusion=True),
        feature({"type": "Polygon", "coordinates": [square(8.548, 47.397)]}, inclusion=True),
    )
    assert "do not overlap" in refused(text)


def test_an_inclusion_circle_becomes_its_inscribed_polygon() -> None:
    text = collection(
        feature({"type": "Point", "coordinates": [8.546, 47.398]}, radius=100, inclusion=True)
    )
    ring = geojson(text).workspace
    assert ring is not None and len(ring) == CIRCLE_ZONE_VERTICES
    cx, cy = enu(47.398, 8.546)
    assert all(math.hypot(x - cx, y - cy) == pytest.approx(100) for x, y in ring)


@pytest.mark.parametrize(
    ("text", "says"),
    [
        ("", "file is empty"),
        ("{", "not valid JSON"),
        ('{"type": "Feature", "type": "Feature"}', "appears twice"),
        ('{"type": "Polygon", "coordinates": [[[NaN, 1], [2, 2], [3, 1]]]}', "NaN"),
        ("[1, 2]", "expected a GeoJSON object"),
        ('{"type": "Banana"}', "expected FeatureCollection"),
        ('{"type": "FeatureCollection", "features": 3}', "features"),
        (
            collection(feature({"type": "Polygon", "coordinates": [[[8.5, 47.4], [8.6, 47.4]]]})),
            "at least 3",
        ),
        (
            collection(
                feature(
                    {
                        "type": "Polygon",
                        "coordinates": [
                            [[8.5, 47.4], [8.501, 47.401], [8.501, 47.4], [8.5, 47.401]]
                        ],
                    },
                    name="bow tie",
                )
            ),
            "features[0] 'bow tie': the polygon intersects itself",
        ),
        (
            collection(feature({"type": "Point", "coordinates": [8.546, 47.398]})),
            "needs a 'radius'",
        ),
        (
            collection(feature({"type": "Point", "coordinates": [8.546, 47.398]}, radius=-1)),
            "features[0].properties.radius: expected a radius > 0 metres (got -1)",
        ),
        (
            collection(feature({"type": "Point", "coordinates": [8.546, 97.0]}, radius=1)),
            "latitude in [-90, 90]",
        ),
        (
            collection(feature({"type": "Point", "coordinates": [47.398, 8.546]}, radius=1)),
            "latitude and longitude swapped",
        ),
        (
            collection(
                feature({"type": "Polygon", "coordinates": [square(8.546, 47.398)]}, height="tall")
            ),
            "features[0].properties.height",
        ),
        (
            collection(
                feature(
                    {"type": "Polygon", "coordinates": [square(8.546, 47.398)]}, inclusion="yes"
                )
            ),
            "expected true or false",
        ),
        (
            '{"type": "Polygon", "crs": {"properties": {"name": "EPSG:2056"}}, "coordinates": []}',
            "reproject",
        ),
    ],
)
def test_bad_geojson_is_refused_naming_file_feature_and_value(text: str, says: str) -> None:
    assert says in refused(text)


def test_a_bad_feature_refuses_the_whole_file(tmp_path: Path) -> None:
    good = feature({"type": "Polygon", "coordinates": [square(8.546, 47.398)]})
    bad = feature({"type": "Point", "coordinates": [8.546, 47.398]})
    path = tmp_path / "zones.geojson"
    path.write_text(collection(good, bad))
    with pytest.raises(MapError, match=r"features\[1\]"):
        load_obstacles(path, ORIGIN)


# --------------------------------------------------------------------------- KML

KML = """<?xml version="1.0" encoding="UTF-8"?>
<kml xmlns="http://www.opengis.net/kml/2.2">
<Document><name>zones</name>
 <Folder><name>no-fly</name>
  <Placemark><name>airfield</name>
   <Polygon><outerBoundaryIs><LinearRing><coordinates>
     8.5460,47.3980,0 8.5465,47.3980,0 8.5465,47.3982,0 8.5460,47.3982,0 8.5460,47.3980,0
   </coordinates></LinearRing></outerBoundaryIs>
   <innerBoundaryIs><LinearRing><coordinates>
     8.5461,47.3981 8.5462,47.3981 8.5462,47.39815 8.5461,47.3981
   </coordinates></LinearRing></innerBoundaryIs>
   </Polygon>
  </Placemark>
  <Placemark><name>tower block</name>
   <Polygon><extrude>1</extrude><altitudeMode>relativeToGround</altitudeMode>
    <outerBoundaryIs><LinearRing><coordinates>
     8.5470,47.3980,25 8.5472,47.3980,25 8.5472,47.3982,25 8.5470,47.3982,25 8.5470,47.3980,25
    </coordinates></LinearRing></outerBoundaryIs></Polygon>
  </Placemark>
 </Folder>
 <Placemark><name>power line</name>
  <ExtendedData>
   <Data name="radius"><value>4</value></Data><Data name="height"><value>20</value></Data>
  </ExtendedData>
  <MultiGeometry>
   <LineString><coordinates>8.5450,47.3990 8.5480,47.3992</coordinates></LineString>
   <Point><coordinates>8.5480,47.3992</coordinates></Point>
  </MultiGeometry>
 </Placemark>
</Document></kml>
"""


def test_kml_placemarks_in_folders_and_multigeometry() -> None:
    layer = parse_obstacles(KML, "nofly.kml", "kml", ORIGIN)
    airfield, tower = layer.polygons
    assert airfield.name == "airfield" and airfield.height is None and airfield.index == 0
    assert airfield.vertices[0] == pytest.approx(enu(47.3980, 8.5460), abs=1e-9)
    assert tower.name == "tower block" and tower.height == 25
    (line,) = layer.corridors
    assert line.radius == 4 and line.height == 20 and line.name == "power line"
    (pylon,) = layer.circles
    assert pylon.radius == 4 and pylon.index == 2
    assert layer.notes == (
        "placemark 0 'airfield': 1 hole filled (treated as part of the obstacle)",
    )


@pytest.mark.parametrize(
    ("text", "says"),
    [
        ("", "file is empty"),
        ("<kml><Placemark>", "not well-formed XML"),
        ("<gpx/>", "expected a <kml> document"),
        (
            '<?xml version="1.0"?><!DOCTYPE kml [<!ENTITY a "aaaa"><!ENTITY b "&a;&a;&a;">]>'
            "<kml><Placemark><name>&b;</name></Placemark></kml>",
            "refused: EntitiesForbidden",
        ),
        (
            "<kml><Placemark><name>mast</name><Point><coordinates>8.546,47.398</coordinates></Point></Placemark></kml>",
            "placemark 0 'mast': a Point becomes a circle and needs a radius",
        ),
        (
            "<kml><Placemark><name>wall</name><LineString><coordinates>"
            "8.546,47.398 8.547,abc</coordinates></LineString></Placemark></kml>",
            "placemark 0 'wall'.coordinates[1]",
        ),
        (
            "<kml><Placemark><name>x</name><ExtendedData><Data name='height'><value>-3</value>"
            "</Data></ExtendedData><Polygon><outerBoundaryIs><LinearRing><coordinates>"
            "8.546,47.398 8.547,47.398 8.547,47.399</coordinates>"
            "</LinearRing></outerBoundaryIs></Polygon></Placemark></kml>",
            "placemark 0 'x'.ExtendedData.height: expected a height > 0 metres (got -3.0)",
        ),
    ],
)
def test_bad_kml_is_refused_naming_the_placemark(text: str, says: str) -> None:
    assert says in refused(text, "kml", "nofly.kml")


# --------------------------------------------------------------------------- QGC fence

PLAN = {
    "fileType": "Plan",
    "geoFence": {
        "circles": [
            {
                "circle": {"center": [47.3985, 8.5470], "radius": 12.5},
                "inclusion": False,
                "version": 1,
            }
        ],
        "polygons": [
            {
                "inclusion": True,
                "polygon": [[47.397, 8.544], [47.397, 8.550], [47.401, 8.550], [47.401, 8.544]],
                "version": 1,
            },
            {
                "inclusion": False,
                "polygon": [[47.3980, 8.5460], [47.3980, 8.5465], [47.3982, 8.5465]],
                "version": 1,
            },
        ],
        "version": 2,
    },
    "groundStation": "QGroundControl",
    "mission": {},
    "rallyPoints": {"points": [], "version": 2},
    "version": 1,
}


def test_qgc_fence_exclusions_are_obstacles_and_inclusions_the_workspace() -> None:
    layer = parse_obstacles(json.dumps(PLAN), "fence.plan", "plan", ORIGIN)
    (circle,) = layer.circles
    assert circle.radius == 12.5 and circle.center == pytest.approx(enu(47.3985, 8.5470), abs=1e-9)
    (poly,) = layer.polygons
    assert poly.label == "fence.plan: feature 1 'exclusion polygon 1'"
    assert layer.workspace is not None
    assert layer.workspace[0] == pytest.approx(enu(47.397, 8.544), abs=1e-9)


@pytest.mark.parametrize(
    ("patch", "says"),
    [
        ({"fileType": "Mission"}, 'expected "Plan"'),
        ({"geoFence": {"version": 1, "polygon": []}}, "geoFence.version: expected 2"),
        ({"geoFence": {"version": 2, "polygons": []}}, "geoFence.circles: required key"),
        (
            {
                "geoFence": {
                    "version": 2,
                    "circles": [],
                    "polygons": [{"version": 1, "inclusion": 0, "polygon": []}],
                }
            },
            "geoFence.polygons[0].inclusion: expected true or false",
        ),
        (
            {
                "geoFence": {
                    "version": 2,
                    "polygons": [],
                    "circles": [
                        {
                            "version": 1,
                            "inclusion": False,
                            "circle": {"center": [47.4, 8.5, 3], "radius": 2},
                        }
                    ],
                }
            },
            "geoFence.circles[0].circle.center: expected exactly [latitude, longitude]",
        ),
        (
            {
                "geoFence": {
                    "version": 2,
                    "polygons": [],
                    "circles": [
                        {
                            "version": 1,
                            "inclusion": False,
                            "circle": {"center": [47.4, 8.5], "radius": 0},
                        }
                    ],
                }
            },
            "geoFence.circles[0].circle.radius: expected a radius > 0 metres (got 0)",
        ),
    ],
)
def test_bad_plan_fences_are_refused_naming_the_entry(patch: dict, says: str) -> None:
    assert says in refused(json.dumps({**PLAN, **patch}), "plan", "fence.plan")


# --------------------------------------------------------------------------- maps

MAP = """version: 1
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
start: [0, 0]
goal: [200, 300]
altitude: 30
safety_margin: 1
obstacles:
  - {center: [100, 100], radius: 5}
"""


def test_a_map_includes_files_relative_to_itself(tmp_path: Path) -> None:
    (tmp_path / "zones").mkdir()
    (tmp_path / "zones" / "b.geojson").write_text(
        collection(feature({"type": "Polygon", "coordinates": [square(8.5460, 47.3980)]}))
    )
    (tmp_path / "nofly.kml").write_text(KML)
    (tmp_path / "fence.plan").write_text(json.dumps(PLAN))
    path = tmp_path / "m.yaml"
    path.write_text(MAP + "include: [zones/b.geojson, nofly.kml, {file: fence.plan, radius: 2}]\n")
    spec = load_map(path)
    assert len(spec.obstacles) == 1 + 1 + 1 and spec.obstacles[0].source is None
    assert len(spec.polygons) == 1 + 2 + 1 and len(spec.corridors) == 1
    assert spec.bounds is not None and spec.bounds.polygon is not None
    assert any("hole filled" in n for n in spec.notes)


def test_an_include_that_covers_the_start_is_refused(tmp_path: Path) -> None:
    lat, lon = ORIGIN.lat - 0.0001, ORIGIN.lon - 0.0001
    (tmp_path / "b.geojson").write_text(
        collection(feature({"type": "Polygon", "coordinates": [square(lon, lat)]}, name="shed"))
    )
    path = tmp_path / "m.yaml"
    path.write_text(MAP + "include: [b.geojson]\n")
    with pytest.raises(MapError, match=r"start: lies inside .*b.geojson: feature 0 'shed'"):
        load_map(path)


def test_an_inclusion_zone_that_leaves_out_the_goal_is_refused(tmp_path: Path) -> None:
    (tmp_path / "b.geojson").write_text(
        collection(
            feature(
                {"type": "Polygon", "coordinates": [square(8.5455, 47.3977, 0.001)]},
                inclusion=True,
            )
        )
    )
    path = tmp_path / "m.yaml"
    path.write_text(MAP + "include: [b.geojson]\n")
    with pytest.raises(MapError, match="goal: lies outside the workspace polygon"):
        load_map(path)


@pytest.mark.parametrize(
    ("include", "says"),
    [
        ("include: [missing.geojson]", "missing.geojson: file not found"),
        ("include: [notes.txt]", "cannot import obstacles from a '.txt' file"),
        ("include: 3", "include: expected a list"),
        ("include: [{file: a.kml, radius: -2}]", "include[0].radius"),
    ],
)
def test_bad_includes(include: str, says: str) -> None:
    with pytest.raises(MapError, match=None) as info:
        parse_map(MAP + include + "\n", "m.yaml")
    assert says in str(info.value)


# --------------------------------------------------------------------------- fuzzing

_json_values = st.recursive(
    st.none() | st.booleans() | st.floats(allow_nan=False) | st.integers() | st.text(max_size=5),
    lambda inner: (
        st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=8), inner, max_size=5)
    ),
    max_leaves=30,
)
_keys = st.sampled_from(
    ["type", "features", "geometry", "coordinates", "properties", "radius", "name", "geoFence"]
)


def _mutated_geojson() -> st.SearchStrategy[str]:
    base = json.loads(
        collection(
            feature({"type": "Polygon", "coordinates": [square(8.546, 47.398)]}, name="a"),
            feature({"type": "Point", "coordinates": [8.547, 47.398]}, radius=3),
        )
    )

    def mutate(value: object, key: str, where: int) -> str:
        doc = json.loads(json.dumps(base))
        targets = [doc, doc["features"][where % 2], doc["features"][where % 2]["geometry"]]
        targets[where % 3][key] = value
        return json.dumps(doc)

    return st.builds(mutate, _json_values, _keys, st.integers(0, 5))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.one_of(_mutated_geojson(), st.text(max_size=200)))
def test_fuzzed_geojson_is_read_or_refused_cleanly(text: str) -> None:
    try:
        geojson(text)
    except MapError as exc:
        assert str(exc).startswith("zones.geojson")


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_fuzzed_kml_is_read_or_refused_cleanly(data: st.DataObject) -> None:
    cut = data.draw(st.integers(0, len(KML)))
    junk = data.draw(st.text(max_size=20))
    text = KML[:cut] + junk + KML[cut + data.draw(st.integers(0, 30)) :]
    try:
        parse_obstacles(text, "nofly.kml", "kml", ORIGIN)
    except MapError as exc:
        assert str(exc).startswith("nofly.kml")


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_json_values, st.sampled_from(["geoFence", "polygons", "circles", "circle", "polygon"]))
def test_fuzzed_plan_fences_are_read_or_refused_cleanly(value: object, key: str) -> None:
    doc = json.loads(json.dumps(PLAN))
    fence = doc["geoFence"]
    target = {
        "geoFence": doc,
        "polygons": fence,
        "circles": fence,
        "circle": fence["circles"][0],
        "polygon": fence["polygons"][1],
    }[key]
    target[key] = value
    try:
        parse_obstacles(json.dumps(doc), "fence.plan", "plan", ORIGIN)
    except MapError as exc:
        assert str(exc).startswith("fence.plan")
