"""Obstacles from a QGroundControl ``.plan`` file's ``geoFence`` (the fence an operator already
drew): exclusion polygons and circles become obstacles, inclusion ones the workspace.

Only the ``geoFence`` object is read (the mission in the same file is not ours to check
here). The rules are QGroundControl 4's own (``GeoFenceController::load``,
``QGCFencePolygon``/``QGCFenceCircle``): ``version`` 2, ``polygons`` and ``circles``
arrays, each entry with ``version: 1`` and a boolean ``inclusion``, vertices and centres as
exactly two numbers ``[lat, lon]`` (latitude first, unlike GeoJSON). QGroundControl
silently ignores a version-1 fence (the single polygon of QGC 3.x); we refuse it instead of
importing nothing. ``breachReturn`` is not an obstacle and is ignored.
"""

from __future__ import annotations

from typing import Any

from mavmission.world.imports import GeoShape, lat_lon, parse_json, ring_points
from mavmission.world.mapfile import _Validator, type_name

__all__ = ["read_plan_fence"]


def _obj(check: _Validator, value: Any, where: str, required: tuple[str, ...]) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise check.fail(where, f"expected a JSON object, not {type_name(value)}", value)
    for key in required:
        if key not in value:
            raise check.fail(f"{where}.{key}", "required key is missing", None, False)
    return value


def _list(check: _Validator, value: Any, where: str) -> list[Any]:
    if not isinstance(value, list):
        raise check.fail(where, f"expected a JSON array, not {type_name(value)}", value)
    return value


def _inclusion(check: _Validator, value: Any, where: str) -> bool:
    if not isinstance(value, bool):
        raise check.fail(where, "expected true or false (a JSON boolean)", value)
    return value


def _version(check: _Validator, value: Any, where: str) -> None:
    if isinstance(value, bool) or value != 1:
        raise check.fail(where, "expected 1", value)


def _coordinate(check: _Validator, value: Any, where: str) -> tuple[float, float]:
    if not isinstance(value, list) or len(value) != 2:
        raise check.fail(where, "expected exactly [latitude, longitude]", value)
    return lat_lon(check, value[0], value[1], where)


def read_plan_fence(text: str, source: str, notes: list[str]) -> list[GeoShape]:
    """The fence's polygons (in file order), then its circles, as :class:`GeoShape`."""
    check = _Validator(source)
    top = _obj(check, parse_json(text, source), "", ("fileType", "geoFence"))
    if top["fileType"] != "Plan":
        raise check.fail(
            "fileType", 'expected "Plan" (a QGroundControl plan file)', top["fileType"]
        )
    fence = _obj(check, top["geoFence"], "geoFence", ("version",))
    if isinstance(fence["version"], bool) or fence["version"] != 2:
        raise check.fail(
            "geoFence.version",
            "expected 2 (QGroundControl 4; it ignores older fences, so re-save the plan in it)",
            fence["version"],
        )
    _obj(check, fence, "geoFence", ("polygons", "circles"))
    shapes: list[GeoShape] = []
    for i, raw in enumerate(_list(check, fence["polygons"], "geoFence.polygons")):
        where = f"geoFence.polygons[{i}]"
        entry = _obj(check, raw, where, ("version", "inclusion", "polygon"))
        _version(check, entry["version"], f"{where}.version")
        inclusion = _inclusion(check, entry["inclusion"], f"{where}.inclusion")
        vertices = _list(check, entry["polygon"], f"{where}.polygon")
        points = ring_points(
            [_coordinate(check, v, f"{where}.polygon[{k}]") for k, v in enumerate(vertices)]
        )
        if len(points) < 3:
            raise check.fail(
                f"{where}.polygon",
                f"a fence polygon needs at least 3 distinct vertices, got {len(points)}",
                vertices,
            )
        kind = "inclusion" if inclusion else "exclusion"
        shapes.append(
            GeoShape("polygon", i, where, points, f"{kind} polygon {i}", inclusion=inclusion)
        )
    for i, raw in enumerate(_list(check, fence["circles"], "geoFence.circles")):
        where = f"geoFence.circles[{i}]"
        entry = _obj(check, raw, where, ("version", "inclusion", "circle"))
        _version(check, entry["version"], f"{where}.version")
        inclusion = _inclusion(check, entry["inclusion"], f"{where}.inclusion")
        circle = _obj(check, entry["circle"], f"{where}.circle", ("center", "radius"))
        center = _coordinate(check, circle["center"], f"{where}.circle.center")
        radius = check.number(
            circle["radius"],
            f"{where}.circle.radius",
            check=lambda r: r > 0,
            expected="a radius > 0 metres",
        )
        kind = "inclusion" if inclusion else "exclusion"
        shapes.append(
            GeoShape(
                "circle",
                i,
                where,
                (center,),
                f"{kind} circle {i}",
                radius=radius,
                inclusion=inclusion,
            )
        )
    if not shapes:
        notes.append("the plan's geoFence is empty")
    return shapes
