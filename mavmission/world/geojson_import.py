"""GeoJSON (RFC 7946) obstacles: polygons, circles (a Point with a ``radius``) and corridors
(a LineString with a ``radius``).

Longitude comes first, as RFC 7946 says. A FeatureCollection, a single Feature or a bare
geometry is accepted; GeometryCollections and the Multi* types are read part by part.
Properties read (everything else is ignored, so files from any GIS tool load):
``name``, ``height`` (metres above the map origin; absent = infinitely tall),
``radius`` (metres: a Point's radius, a LineString's half-width) and ``inclusion: true``
(the feature is the workspace, not an obstacle). A polygon's holes are filled: a building
with a courtyard is one obstacle, and a note says so.
"""

from __future__ import annotations

from typing import Any

from mavmission.world.imports import GeoShape, lat_lon, parse_json, ring_points
from mavmission.world.mapfile import _Validator, type_name

__all__ = ["read_geojson"]

_GEOMETRIES = {
    "Point",
    "MultiPoint",
    "LineString",
    "MultiLineString",
    "Polygon",
    "MultiPolygon",
    "GeometryCollection",
}
#: GeometryCollections nested deeper than this are refused (RFC 7946 discourages nesting).
_MAX_NESTING = 8


class _Reader:
    def __init__(self, source: str, notes: list[str]) -> None:
        self.source = source
        self.check = _Validator(source)
        self.notes = notes
        self.shapes: list[GeoShape] = []

    def fail(self, where: str, problem: str, value: Any = None, has_value: bool = True) -> Any:
        return self.check.fail(where, problem, value, has_value)

    def document(self, data: Any) -> list[GeoShape]:
        if not isinstance(data, dict) or not isinstance(data.get("type"), str):
            raise self.fail(
                "",
                f"expected a GeoJSON object with a 'type' member, not {type_name(data)}",
                has_value=False,
            )
        crs = data.get("crs")
        if crs is not None and "CRS84" not in str(crs) and "4326" not in str(crs):
            raise self.fail(
                "crs",
                "only WGS84 longitude/latitude is supported (RFC 7946); reproject the file",
                crs,
            )
        kind = data["type"]
        if kind == "FeatureCollection":
            features = data.get("features")
            if not isinstance(features, list):
                raise self.fail(
                    "features", f"expected a list of features, not {type_name(features)}", features
                )
            for i, feature in enumerate(features):
                self.feature(feature, i, f"features[{i}]")
        elif kind == "Feature":
            self.feature(data, 0, "feature")
        elif kind in _GEOMETRIES:
            self.geometry(data, 0, "geometry", {}, "geometry", 0)
        else:
            raise self.fail(
                "type",
                "expected FeatureCollection, Feature or a geometry type "
                f"({', '.join(sorted(_GEOMETRIES))})",
                kind,
            )
        return self.shapes

    def feature(self, value: Any, index: int, where: str) -> None:
        if not isinstance(value, dict) or value.get("type") != "Feature":
            raise self.fail(where, "expected a Feature object", value)
        props = value.get("properties")
        if props is None:
            props = {}
        if not isinstance(props, dict):
            raise self.fail(
                f"{where}.properties", f"expected an object, not {type_name(props)}", props
            )
        name = props.get("name")
        if name is not None:
            name = self.check.scalar_name(name, where)
        label = where + (f" {name!r}" if name else "")
        geometry = value.get("geometry")
        if geometry is None:
            self.notes.append(f"{label}: no geometry; skipped")
            return
        self.geometry(geometry, index, label, props, f"{label}.geometry", 0)

    def geometry(
        self, value: Any, index: int, label: str, props: dict[str, Any], where: str, depth: int
    ) -> None:
        if not isinstance(value, dict) or not isinstance(value.get("type"), str):
            raise self.fail(f"{where}", "expected a geometry object with a 'type'", value)
        if value["type"] not in _GEOMETRIES:
            got = value.get("type") if isinstance(value, dict) else value
            raise self.fail(
                f"{where}.type",
                f"expected a geometry type ({', '.join(sorted(_GEOMETRIES))})",
                got,
            )
        kind = value["type"]
        if kind == "GeometryCollection":
            if depth >= _MAX_NESTING:
                raise self.fail(where, "GeometryCollections nested too deeply", has_value=False)
            parts = value.get("geometries")
            if not isinstance(parts, list):
                raise self.fail(
                    f"{where}.geometries", f"expected a list, not {type_name(parts)}", parts
                )
            for k, part in enumerate(parts):
                self.geometry(part, index, label, props, f"{where}.geometries[{k}]", depth + 1)
            return
        coords = value.get("coordinates")
        at = f"{where}.coordinates"
        if kind == "Point":
            self.circle(self.position(coords, at), index, label, props)
        elif kind == "MultiPoint":
            for k, c in enumerate(self.array(coords, at)):
                self.circle(self.position(c, f"{at}[{k}]"), index, f"{label} point {k}", props)
        elif kind == "LineString":
            self.line(coords, at, index, label, props)
        elif kind == "MultiLineString":
            for k, c in enumerate(self.array(coords, at)):
                self.line(c, f"{at}[{k}]", index, f"{label} line {k}", props)
        elif kind == "Polygon":
            self.polygon(coords, at, index, label, props)
        else:  # MultiPolygon
            parts = self.array(coords, at)
            for k, c in enumerate(parts):
                part = f"{label} part {k}" if len(parts) > 1 else label
                self.polygon(c, f"{at}[{k}]", index, part, props)

    def array(self, value: Any, where: str) -> list[Any]:
        if not isinstance(value, list):
            raise self.fail(where, f"expected a list, not {type_name(value)}", value)
        return value

    def position(self, value: Any, where: str) -> tuple[float, float]:
        if not isinstance(value, list) or len(value) < 2:
            raise self.fail(where, "expected a position [longitude, latitude]", value)
        lon, lat = value[0], value[1]
        return lat_lon(self.check, lat, lon, where)

    def common(self, props: dict[str, Any], label: str) -> dict[str, Any]:
        out: dict[str, Any] = {"name": props.get("name")}
        if out["name"] is not None:
            out["name"] = self.check.scalar_name(out["name"], label)
        height = props.get("height")
        out["height"] = (
            None
            if height is None
            else self.check.number(
                height,
                f"{label}.properties.height",
                check=lambda h: h > 0,
                expected="a height > 0 metres above the origin",
            )
        )
        radius = props.get("radius")
        out["radius"] = (
            None
            if radius is None
            else self.check.number(
                radius,
                f"{label}.properties.radius",
                check=lambda r: r > 0,
                expected="a radius > 0 metres",
            )
        )
        inclusion = props.get("inclusion", False)
        if not isinstance(inclusion, bool):
            raise self.fail(f"{label}.properties.inclusion", "expected true or false", inclusion)
        out["inclusion"] = inclusion
        return out

    def circle(
        self, center: tuple[float, float], index: int, label: str, props: dict[str, Any]
    ) -> None:
        c = self.common(props, label)
        if c["radius"] is None:
            raise self.fail(
                label,
                "a Point becomes a circle and needs a 'radius' property in metres",
                has_value=False,
            )
        self.shapes.append(GeoShape("circle", index, label, (center,), **c))

    def line(self, coords: Any, where: str, index: int, label: str, props: dict[str, Any]) -> None:
        c = self.common(props, label)
        points = tuple(
            self.position(p, f"{where}[{k}]") for k, p in enumerate(self.array(coords, where))
        )
        if len(points) < 2:
            raise self.fail(where, "a LineString needs at least 2 positions", coords)
        self.shapes.append(GeoShape("line", index, label, points, **c))

    def polygon(
        self, coords: Any, where: str, index: int, label: str, props: dict[str, Any]
    ) -> None:
        c = self.common(props, label)
        rings = self.array(coords, where)
        if not rings:
            raise self.fail(where, "a Polygon needs an exterior ring", coords)
        outer = self.array(rings[0], f"{where}[0]")
        points = ring_points([self.position(p, f"{where}[0][{k}]") for k, p in enumerate(outer)])
        if len(points) < 3:
            raise self.fail(
                f"{where}[0]",
                f"a polygon ring needs at least 3 distinct vertices, got {len(points)}",
                outer,
            )
        if len(rings) > 1:
            holes = len(rings) - 1
            self.notes.append(
                f"{label}: {holes} hole{'s' if holes > 1 else ''} filled (treated as part of "
                "the obstacle)"
            )
        self.shapes.append(GeoShape("polygon", index, label, points, **c))


def read_geojson(text: str, source: str, notes: list[str]) -> list[GeoShape]:
    """Every obstacle and zone in a GeoJSON document; notes go to ``notes``."""
    return _Reader(source, notes).document(parse_json(text, source))
