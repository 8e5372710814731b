"""GeoJSON (RFC 7946) export of a planned mission, for any map viewer.

Features: the planned path (LineString), the home point, every positional mission item
(Point), every obstacle as a polygon approximating its circle (or a sphere's horizontal
section through its centre) with the exact centre and radii as properties, and the bounds.
Coordinates are ``[lon, lat]`` (GeoJSON order, unlike .plan's ``[lat, lon]``); path and
waypoint points add a third value, the altitude in metres AMSL.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import Any

from mavmission.mission.items import Mission
from mavmission.mission.mavlink_enums import GLOBAL_FRAMES, MavFrame, command_name, frame_name
from mavmission.world.geodesy import e7_to_deg, enu_to_geodetic
from mavmission.world.mapfile import MapSpec

__all__ = ["CIRCLE_VERTICES", "to_geojson"]

#: Vertices of the polygon that approximates each obstacle circle.
CIRCLE_VERTICES = 36


def _r(value: float) -> float:
    return round(value, 9)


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
    if spec.bounds is not None:
        (x0, y0), (x1, y1) = spec.bounds.min[:2], spec.bounds.max[:2]
        ring = []
        for e, n in ((x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)):
            lat, lon, _ = enu_to_geodetic(e, n, 0.0, origin)
            ring.append([_r(lon), _r(lat)])
        features.append(
            _feature(
                {"type": "Polygon", "coordinates": [ring]},
                {
                    "kind": "bounds",
                    "min_enu_m": list(spec.bounds.min),
                    "max_enu_m": list(spec.bounds.max),
                },
            )
        )
    doc = {"type": "FeatureCollection", "features": features}
    return json.dumps(doc, indent=1, allow_nan=False) + "\n"
