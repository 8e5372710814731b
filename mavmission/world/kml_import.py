"""KML obstacles (Google Earth, QGroundControl and Mission Planner exports): every Placemark
with a Polygon, LineString or Point, also inside Folders, Documents and MultiGeometry.

Parsed with defusedxml, which refuses entity expansion ("billion laughs"), external entities
and DTDs: a KML file is untrusted input. Namespaces are ignored (KML 2.0 to 2.2 and the gx
extensions all load). Per placemark, ``<ExtendedData>`` may give ``height`` (metres above
the map origin), ``radius`` (metres: a Point's radius or a LineString's half-width; KML has
no radius of its own) and ``inclusion`` (``true``: the workspace). Without ExtendedData a
height comes from an extruded polygon (``<extrude>1</extrude>``, ``relativeToGround``): its
highest vertex, taken as metres above the origin (flat ground assumed). Only a polygon's
``outerBoundaryIs`` is used: holes are filled, with a note.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any
from xml.etree.ElementTree import Element, ParseError

from mavmission.world.imports import GeoShape, lat_lon, ring_points
from mavmission.world.mapfile import _Validator

__all__ = ["read_kml"]


def _local(tag: Any) -> str:
    """``{http://www.opengis.net/kml/2.2}Polygon`` -> ``Polygon``."""
    text = tag if isinstance(tag, str) else ""
    return text.rsplit("}", 1)[-1]


def _children(node: Element, name: str) -> Iterator[Element]:
    return (c for c in node if _local(c.tag) == name)


def _child(node: Element, name: str) -> Element | None:
    return next(_children(node, name), None)


def _text(node: Element | None) -> str | None:
    if node is None or node.text is None:
        return None
    return node.text.strip()


_GEOMETRIES = {"Polygon", "LineString", "LinearRing", "Point", "MultiGeometry"}


class _Reader:
    def __init__(self, source: str, notes: list[str]) -> None:
        self.source = source
        self.check = _Validator(source)
        self.notes = notes
        self.shapes: list[GeoShape] = []

    def placemark(self, mark: Element, index: int) -> None:
        name = _text(_child(mark, "name")) or None
        label = f"placemark {index}" + (f" {name!r}" if name else "")
        data = self.extended(mark, label)
        geometries = [c for c in mark if _local(c.tag) in _GEOMETRIES]
        if not geometries:
            self.notes.append(f"{label}: no Polygon, LineString or Point; skipped")
            return
        for geometry in geometries:
            self.geometry(geometry, index, label, name, data, 0)

    def extended(self, mark: Element, label: str) -> dict[str, Any]:
        values: dict[str, str] = {}
        ext = _child(mark, "ExtendedData")
        if ext is not None:
            for node in ext.iter():
                kind = _local(node.tag)
                key = node.get("name")
                if kind == "Data" and key is not None:
                    values[key] = _text(_child(node, "value")) or ""
                elif kind == "SimpleData" and key is not None:
                    values[key] = _text(node) or ""
        out: dict[str, Any] = {"height": None, "radius": None, "inclusion": False}
        for key in ("height", "radius"):
            if key in values:
                out[key] = self.check.number(
                    _float(values[key]),
                    f"{label}.ExtendedData.{key}",
                    check=lambda v: v > 0,
                    expected=f"a {key} > 0 metres",
                )
        if "inclusion" in values:
            flag = values["inclusion"].lower()
            if flag not in ("true", "false", "1", "0"):
                raise self.check.fail(
                    f"{label}.ExtendedData.inclusion", "expected true or false", values["inclusion"]
                )
            out["inclusion"] = flag in ("true", "1")
        return out

    def geometry(
        self,
        node: Element,
        index: int,
        label: str,
        name: str | None,
        data: dict[str, Any],
        depth: int,
    ) -> None:
        kind = _local(node.tag)
        if kind == "MultiGeometry":
            if depth > 8:
                raise self.check.fail(label, "MultiGeometry nested too deeply", None, False)
            parts = [c for c in node if _local(c.tag) in _GEOMETRIES]
            for k, part in enumerate(parts):
                self.geometry(part, index, f"{label} part {k}", name, data, depth + 1)
            return
        if kind == "Polygon":
            outer = _child(node, "outerBoundaryIs")
            ring = _child(outer, "LinearRing") if outer is not None else None
            if ring is None:
                raise self.check.fail(
                    label, "a Polygon needs <outerBoundaryIs><LinearRing>", None, False
                )
            holes = len(list(_children(node, "innerBoundaryIs")))
            if holes:
                self.notes.append(
                    f"{label}: {holes} hole{'s' if holes > 1 else ''} filled (treated as part "
                    "of the obstacle)"
                )
            coords = self.coordinates(ring, label)
            points = ring_points([(lat, lon) for lat, lon, _ in coords])
            if len(points) < 3:
                raise self.check.fail(
                    f"{label}.coordinates",
                    f"a polygon ring needs at least 3 distinct vertices, got {len(points)}",
                    _text(_child(ring, "coordinates")),
                )
            height = data["height"]
            if height is None:
                height = self.extruded_height(node, coords, label)
            self.shapes.append(
                GeoShape("polygon", index, label, points, name, height, None, data["inclusion"])
            )
        elif kind == "LinearRing":
            coords = self.coordinates(node, label)
            points = ring_points([(lat, lon) for lat, lon, _ in coords])
            self.shapes.append(
                GeoShape(
                    "polygon", index, label, points, name, data["height"], None, data["inclusion"]
                )
            )
        elif kind == "LineString":
            coords = self.coordinates(node, label)
            points = tuple((lat, lon) for lat, lon, _ in coords)
            if len(points) < 2:
                raise self.check.fail(
                    f"{label}.coordinates", "a LineString needs at least 2 positions", len(points)
                )
            self.shapes.append(
                GeoShape(
                    "line",
                    index,
                    label,
                    points,
                    name,
                    data["height"],
                    data["radius"],
                    data["inclusion"],
                )
            )
        else:  # Point
            coords = self.coordinates(node, label)
            if len(coords) != 1:
                raise self.check.fail(
                    f"{label}.coordinates", "a Point has exactly one position", len(coords)
                )
            if data["radius"] is None:
                raise self.check.fail(
                    label,
                    "a Point becomes a circle and needs a radius: add <ExtendedData><Data "
                    'name="radius"><value>METRES</value></Data></ExtendedData>',
                    None,
                    False,
                )
            lat, lon, _ = coords[0]
            self.shapes.append(
                GeoShape(
                    "circle",
                    index,
                    label,
                    ((lat, lon),),
                    name,
                    data["height"],
                    data["radius"],
                    data["inclusion"],
                )
            )

    def coordinates(self, node: Element, label: str) -> list[tuple[float, float, float | None]]:
        text = _text(_child(node, "coordinates"))
        if not text:
            raise self.check.fail(label, "missing <coordinates>", None, False)
        out: list[tuple[float, float, float | None]] = []
        for k, tuple_text in enumerate(text.split()):
            parts = tuple_text.split(",")
            where = f"{label}.coordinates[{k}]"
            if len(parts) not in (2, 3):
                raise self.check.fail(where, "expected longitude,latitude[,altitude]", tuple_text)
            lat, lon = lat_lon(self.check, _float(parts[1]), _float(parts[0]), where)
            alt = None
            if len(parts) == 3:
                alt = self.check.number(_float(parts[2]), where, expected="an altitude in metres")
            out.append((lat, lon, alt))
        return out

    def extruded_height(
        self, node: Element, coords: list[tuple[float, float, float | None]], label: str
    ) -> float | None:
        if _text(_child(node, "extrude")) not in ("1", "true"):
            return None
        mode = _text(_child(node, "altitudeMode")) or "clampToGround"
        alts = [a for _, _, a in coords if a is not None]
        if not alts or mode != "relativeToGround":
            self.notes.append(
                f"{label}: extruded with altitudeMode {mode}: height not read (give "
                "ExtendedData height); taken as infinitely tall"
            )
            return None
        top = max(alts)
        if top <= 0:
            raise self.check.fail(
                f"{label}.coordinates", "an extruded polygon needs a height > 0", top
            )
        return top


def _float(text: str) -> Any:
    """The number in ``text``, or the text itself (so that the validator names it)."""
    try:
        return float(text)
    except ValueError:
        return text


def read_kml(text: str, source: str, notes: list[str]) -> list[GeoShape]:
    """Every placemark's obstacles in a KML document, in document order."""
    import defusedxml.ElementTree as safe_xml
    from defusedxml import DefusedXmlException

    check = _Validator(source)
    if not text.strip():
        raise check.fail("", "file is empty", None, False)
    try:
        root = safe_xml.fromstring(text.encode("utf-8"))
    except DefusedXmlException as exc:
        raise check.fail(
            "", f"refused: {type(exc).__name__} (KML needs no DTD or entities)", None, False
        ) from None
    except ParseError as exc:
        line, column = exc.position
        raise check.fail(
            f"line {line} column {column + 1}", f"not well-formed XML ({exc.msg})", None, False
        ) from None
    if _local(root.tag) != "kml":
        raise check.fail("", f"expected a <kml> document, not <{_local(root.tag)}>", None, False)
    reader = _Reader(source, notes)
    marks = [node for node in root.iter() if _local(node.tag) == "Placemark"]
    for index, mark in enumerate(marks):
        reader.placemark(mark, index)
    return reader.shapes
