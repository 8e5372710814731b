"""GeoJSON (RFC 7946) export of a planned mission, for any map viewer.

Features: the planned path (LineString), the home point, every positional mission item
(Point), every circle obstacle as a polygon approximating it (or a sphere's horizontal
section through its centre) with the exact centre and radii as properties, every polygon
obstacle as drawn, every corridor as its centre line with ``radius`` (the form
:mod:`mavmission.world.geojson_import` reads back), and the bounds (a polygon workspace with
``inclusion: true``).
Coordinates are ``[lon, lat]`` (GeoJSON order, unlike .plan's ``[lat, lon]``); path and
waypoint points add a third value, the altitude in metres AMSL.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from typing import Any

from mavmission.mission.items import Mission
from mavmission.mission.mavlink_enums import GLOBAL_FRAMES, MavFrame, command_name, frame_name
from mavmission.world.geodesy import e7_to_deg, enu_to_geodetic, enu_to_geodetic_many
from mavmission.world.mapfile import MapSpec

__all__ = ["CIRCLE_VERTICES", "to_geojson"]

#: Vertices of the polygon that approximates each obstacle circle.
CIRCLE_VERTICES = 36


def _r(value: float) -> float:
    return round(value, 9)


def _file_name(source: str | None) -> str | None:
    """The file an obstacle came from, without the directories of this machine."""
    return None if source is None else os.path.basename(source)


def _feature(geometry: dict[str, Any], properties: dict[str, Any]) -> dict[str, Any]:
    return {"type": "Feature", "geometry": geometry, "properties": properties}


def to_geojson(spec: MapSpec, path: Sequence[Sequence[float]], mission: Mission) -> str:
    """A FeatureCollection of path, home, waypoints, obstacles and bounds, as JSON text."""
    origin = spec.origin
    features: list[dict[str, Any]] = []

    line = []
    for p in path:
        up = spec.altitude if spec.dim == 2 and spec.altitude is not None else float(p[2])
        lat, lon, alt = enu_to_geodetic(float(p[0]), float(p[1]), up, origin)
        line.append([_r(lon), _r(lat), round(alt, 3)])
    features.append(
        _feature(
            {"type": "LineString", "coordinates": line},
            {
                "kind": "path",
                "vertices": len(line),
                "map": spec.name or spec.source,
                "firmware": mission.firmware,
                "altitude_frame": mission.altitude_frame,
            },
        )
    )
    if mission.home is not None:
        lat, lon, alt = mission.home
        features.append(
            _feature(
                {"type": "Point", "coordinates": [_r(lon), _r(lat), round(alt, 3)]},
                {"kind": "home", "altitude_amsl_m": alt},
            )
        )
    home_alt = mission.home[2] if mission.home is not None else origin.alt
    for it in mission.items:
        if it.frame not in GLOBAL_FRAMES:
            continue
        relative = it.frame in (MavFrame.GLOBAL_RELATIVE_ALT, MavFrame.GLOBAL_RELATIVE_ALT_INT)
        amsl = it.z + home_alt if relative else it.z
        features.append(
            _feature(
                {
                    "type": "Point",
                    "coordinates": [_r(e7_to_deg(it.y)), _r(e7_to_deg(it.x)), round(amsl, 3)],
                },
                {
                    "kind": "mission_item",
                    "seq": it.seq,
                    "command": command_name(it.command),
                    "frame": frame_name(it.frame),
                    "z_m": it.z,
                    "altitude_frame": "relative" if relative else "amsl",
                },
            )
        )
    for ob in spec.obstacles:
        inflated = ob.radius + spec.inflation
        ring = []
        for k in range(CIRCLE_VERTICES + 1):
            a = 2.0 * math.pi * (k % CIRCLE_VERTICES) / CIRCLE_VERTICES
            lat, lon, _ = enu_to_geodetic(
                ob.center[0] + ob.radius * math.cos(a),
                ob.center[1] + ob.radius * math.sin(a),
                0.0,
                origin,
            )
            ring.append([_r(lon), _r(lat)])
        clat, clon, _ = enu_to_geodetic(ob.center[0], ob.center[1], 0.0, origin)
        props: dict[str, Any] = {
            "kind": "obstacle",
            "index": ob.index,
            "name": ob.name,
            "shape": "sphere" if spec.dim == 3 else "circle",
            "center_lat": clat,
            "center_lon": clon,
            "center_enu_m": list(ob.center),
            "radius_m": ob.radius,
            "inflated_radius_m": inflated,
        }
        features.append(_feature({"type": "Polygon", "coordinates": [ring]}, props))

    def lon_lat(points: Sequence[Sequence[float]]) -> list[list[float]]:
        geo = enu_to_geodetic_many(
            [p[0] for p in points], [p[1] for p in points], [0.0] * len(points), origin
        )
        return [[_r(lon), _r(lat)] for lat, lon, _ in geo]

    for poly in spec.polygons:
        features.append(
            _feature(
                {"type": "Polygon", "coordinates": [lon_lat([*poly.vertices, poly.vertices[0]])]},
                {
                    "kind": "obstacle",
                    "index": poly.index,
                    "name": poly.name,
                    "shape": "polygon",
                    "source": _file_name(poly.source),
                    "height": poly.height,
                    "flown_over": spec.flies_over(poly.height),
                    "inflation_m": spec.inflation,
                },
            )
        )
    for cor in spec.corridors:
        features.append(
            _feature(
                {"type": "LineString", "coordinates": lon_lat(cor.points)},
                {
                    "kind": "obstacle",
                    "index": cor.index,
                    "name": cor.name,
                    "shape": "corridor",
                    "source": _file_name(cor.source),
                    "height": cor.height,
                    "flown_over": spec.flies_over(cor.height),
                    "radius": cor.radius,
                    "inflation_m": spec.inflation,
                },
            )
        )
    if spec.bounds is not None:
        (x0, y0), (x1, y1) = spec.bounds.min[:2], spec.bounds.max[:2]
        corners = spec.bounds.polygon or ((x0, y0), (x1, y0), (x1, y1), (x0, y1))
        box: dict[str, Any] = {
            "kind": "bounds",
            "min_enu_m": list(spec.bounds.min),
            "max_enu_m": list(spec.bounds.max),
        }
        if spec.bounds.polygon is not None:
            box["inclusion"] = True
        features.append(
            _feature({"type": "Polygon", "coordinates": [lon_lat([*corners, corners[0]])]}, box)
        )
    doc = {"type": "FeatureCollection", "features": features}
    return json.dumps(doc, indent=1, allow_nan=False) + "\n"
