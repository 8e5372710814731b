"""Obstacles from geodetic files: GeoJSON, KML and QGroundControl ``.plan`` geofences.

Each reader (``geojson_import``, ``kml_import``, ``fence_import``) turns its file into
:class:`GeoShape` records in latitude/longitude; this module converts them to local
east/north metres around the map origin (pymap3d, in :mod:`mavmission.world.geodesy`),
validates every shape exactly as a polygon written in the map is validated, and combines the
inclusion zones into one workspace. A file is imported whole or not at all: the first bad
feature raises :class:`MapError` naming the file, the feature and the value.

Several inclusion zones mean their **intersection**, as both autopilots enforce them today:
ArduPilot keeps the vehicle "within the complete overlap area of all of the inclusion fences"
(its polygon-fence wiki; union only with Plane's FENCE_OPTIONS bit), and PX4's
``Geofence::isInsidePolygonOrCircle`` ANDs every zone (since the 1.14 dataman rewrite;
older releases ORed the inclusion zones). See docs/map-format.md.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from typing import Any

from mavmission.errors import MapError
from mavmission.world import IMPORT_SUFFIXES  # file suffix -> reader
from mavmission.world.mapfile import (
    MAX_FILE_BYTES,
    MAX_OBSTACLES,
    Bounds,
    MapSpec,
    Obstacle,
    Origin,
    _Validator,
)
from mavmission.world.obstacles import Corridor, Polygon, Vertex, signed_area

__all__ = [
    "CIRCLE_ZONE_VERTICES",
    "IMPORT_SUFFIXES",
    "MAX_DISTANCE_M",
    "GeoShape",
    "ObstacleLayer",
    "bare_map",
    "file_kind",
    "load_obstacles",
    "with_layers",
]

#: A shape further than this from the origin is refused: the file is for another place, or
#: its latitude and longitude are swapped (the common GeoJSON mistake).
MAX_DISTANCE_M = 100_000.0
#: An inclusion circle becomes the inscribed regular polygon with this many vertices: inside
#: the circle, so a path that keeps to it keeps to the circle (it gives up at most
#: 1 - cos(pi/64) = 0.12 % of the radius).
CIRCLE_ZONE_VERTICES = 64


@dataclass(frozen=True)
class GeoShape:
    """One obstacle or zone as a reader found it, in WGS84 degrees.

    ``points`` are ``(lat, lon)``: a polygon's ring (no closing vertex), a circle's centre,
    or a line's vertices. ``where`` is how errors point at it (``features[3]``,
    ``placemark 2 'airfield'``, ``geoFence.circles[0]``).
    """

    kind: str  # "polygon" | "circle" | "line"
    index: int
    where: str
    points: tuple[tuple[float, float], ...]
    name: str | None = None
    height: float | None = None
    radius: float | None = None
    inclusion: bool = False


@dataclass(frozen=True)
class ObstacleLayer:
    """What one file contributes to a map, in local metres around ``origin``."""

    source: str
    origin: Origin
    circles: tuple[Obstacle, ...] = ()
    polygons: tuple[Polygon, ...] = ()
    corridors: tuple[Corridor, ...] = ()
    #: The inclusion zones combined (their intersection), counter-clockwise; None = none.
    workspace: tuple[Vertex, ...] | None = None
    #: What was read but changed or left out (holes filled, empty geometries skipped).
    notes: tuple[str, ...] = ()

    @property
    def count(self) -> int:
        return len(self.circles) + len(self.polygons) + len(self.corridors)

    def summary(self) -> str:
        """``12 obstacles (10 polygons, 2 circles), workspace polygon of 5 vertices``."""
        parts = [
            (len(self.polygons), "polygon"),
            (len(self.circles), "circle"),
            (len(self.corridors), "corridor"),
        ]
        kinds = ", ".join(f"{n} {what}{'s' if n != 1 else ''}" for n, what in parts if n)
        text = f"{self.count} obstacle{'' if self.count == 1 else 's'}" + (
            f" ({kinds})" if kinds else ""
        )
        if self.workspace is not None:
            text += f", workspace polygon of {len(self.workspace)} vertices"
        return text


def file_kind(path: str | os.PathLike[str]) -> str:
    """``geojson``, ``kml`` or ``plan`` from the suffix; MapError for anything else."""
    source = os.fspath(path)
    suffix = os.path.splitext(source)[1].lower()
    kind = IMPORT_SUFFIXES.get(suffix)
    if kind is None:
        raise MapError(
            source,
            "",
            f"cannot import obstacles from a {suffix or 'suffix-less'!r} file; expected one of "
            f"{', '.join(IMPORT_SUFFIXES)} (GeoJSON, KML, QGroundControl .plan)",
        )
    return kind


def read_text(source: str) -> str:
    """The file as UTF-8 text, refused above :data:`MAX_FILE_BYTES` before it is read."""
    try:
        size = os.stat(source).st_size
    except FileNotFoundError:
        raise MapError(source, "", "file not found") from None
    except OSError as exc:
        raise MapError(source, "", f"cannot read file: {exc.strerror}") from None
    if size > MAX_FILE_BYTES:
        raise MapError(
            source, "", f"file is {size / 1e6:.1f} MB; the limit is {MAX_FILE_BYTES / 1e6:.0f} MB"
        )
    try:
        with open(source, "rb") as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise MapError(source, "", f"cannot read file: {exc.strerror}") from None
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise MapError(source, "", f"not UTF-8 text (bad byte at offset {exc.start})") from None


def load_obstacles(
    path: str | os.PathLike[str],
    origin: Origin | None = None,
    *,
    corridor_radius: float | None = None,
) -> ObstacleLayer:
    """Read a GeoJSON, KML or QGroundControl ``.plan`` file into local obstacles.

    ``origin`` is the map's; None uses the file's first vertex (at altitude 0), which is
    what ``mavmission validate`` does with a file on its own. ``corridor_radius`` (metres)
    is the half-width of lines that carry no radius of their own. Raises :class:`MapError`.
    """
    source = os.fspath(path)
    kind = file_kind(source)
    text = read_text(source)
    return parse_obstacles(text, source, kind, origin, corridor_radius=corridor_radius)


def parse_obstacles(
    text: str,
    source: str,
    kind: str,
    origin: Origin | None = None,
    *,
    corridor_radius: float | None = None,
) -> ObstacleLayer:
    """:func:`load_obstacles` on text already read (``kind`` as from :func:`file_kind`)."""
    notes: list[str] = []
    if kind == "geojson":
        from mavmission.world.geojson_import import read_geojson

        shapes = read_geojson(text, source, notes)
    elif kind == "kml":
        from mavmission.world.kml_import import read_kml

        shapes = read_kml(text, source, notes)
    elif kind == "plan":
        from mavmission.world.fence_import import read_plan_fence

        shapes = read_plan_fence(text, source, notes)
    else:
        raise ValueError(f"unknown obstacle file kind {kind!r}")
    return build_layer(source, shapes, origin, notes, corridor_radius=corridor_radius)


# --------------------------------------------------------------------------- conversion


def build_layer(
    source: str,
    shapes: Sequence[GeoShape],
    origin: Origin | None,
    notes: Sequence[str] = (),
    *,
    corridor_radius: float | None = None,
) -> ObstacleLayer:
    """Convert and validate ``shapes``; the first bad one raises :class:`MapError`."""
    if len(shapes) > MAX_OBSTACLES:
        raise MapError(
            source, "", f"{len(shapes)} obstacles; the limit is {MAX_OBSTACLES}", has_value=False
        )
    if origin is None:
        first = next((s.points[0] for s in shapes if s.points), (0.0, 0.0))
        origin = Origin(first[0], first[1], 0.0)
    lats = [p[0] for s in shapes for p in s.points]
    lons = [p[1] for s in shapes for p in s.points]
    from mavmission.world.geodesy import geodetic_to_enu_many  # pymap3d: only with files

    local = geodetic_to_enu_many(lats, lons, origin)
    check = _Validator(source)
    circles: list[Obstacle] = []
    polygons: list[Polygon] = []
    corridors: list[Corridor] = []
    zones: list[tuple[GeoShape, tuple[Vertex, ...]]] = []
    at = 0
    for shape in shapes:
        pts = local[at : at + len(shape.points)]
        at += len(shape.points)
        for (x, y), geo in zip(pts, shape.points, strict=True):
            distance = math.hypot(x, y)
            if not distance <= MAX_DISTANCE_M:
                raise MapError(
                    source,
                    shape.where,
                    f"lies {distance / 1000:.0f} km from the map origin ({origin.lat:g}, "
                    f"{origin.lon:g}); is the file for another place, or are latitude and "
                    "longitude swapped?",
                    value=[geo[0], geo[1]],
                    has_value=True,
                )
        if shape.kind == "polygon":
            ring = check.polygon([[x, y] for x, y in pts], shape.where)
            if shape.inclusion:
                zones.append((shape, ring))
            else:
                polygons.append(Polygon(shape.index, ring, shape.name, shape.height, source))
        elif shape.kind == "circle":
            radius = _radius(check, shape, None)
            if shape.inclusion:
                zones.append((shape, _inscribed(pts[0], radius)))
            else:
                circles.append(
                    Obstacle(shape.index, pts[0], radius, shape.name, shape.height, source)
                )
        elif shape.kind == "line":
            if shape.inclusion:
                raise check.fail(
                    shape.where, "a line cannot be an inclusion zone (use a polygon)", None, False
                )
            radius = _radius(check, shape, corridor_radius)
            points = _dedupe(pts)
            if len(points) < 2:
                raise check.fail(
                    shape.where,
                    f"a line needs at least 2 distinct vertices, got {len(points)}",
                    [list(p) for p in shape.points],
                )
            corridors.append(
                Corridor(shape.index, tuple(points), radius, shape.name, shape.height, source)
            )
        else:  # pragma: no cover - readers make only the three kinds
            raise ValueError(f"unknown shape kind {shape.kind!r}")
    workspace = None
    if zones:
        rings = [ring for _, ring in zones]
        labels = [f"{source}: {s.where}" for s, _ in zones]
        workspace = intersect_zones(rings, labels, source, check)
        if len(zones) > 1:
            notes = [
                *notes,
                f"{len(zones)} inclusion zones: the workspace is where they all overlap (as "
                "PX4 and ArduPilot enforce several inclusion fences)",
            ]
    return ObstacleLayer(
        source,
        origin,
        tuple(circles),
        tuple(polygons),
        tuple(corridors),
        workspace,
        tuple(notes),
    )


def _radius(check: _Validator, shape: GeoShape, default: float | None) -> float:
    value = shape.radius if shape.radius is not None else default
    if value is None:
        what = "circle" if shape.kind == "circle" else "line"
        raise check.fail(
            shape.where,
            f"a {what} needs a radius in metres (a 'radius' property; for lines without one "
            "give --corridor-radius or include: {file: ..., radius: ...})",
            None,
            False,
        )
    return check.number(
        value, f"{shape.where}.radius", check=lambda r: r > 0, expected="a radius > 0 metres"
    )


def _dedupe(points: Iterable[tuple[float, float]]) -> list[tuple[float, float]]:
    out: list[tuple[float, float]] = []
    for p in points:
        if not out or out[-1] != p:
            out.append(p)
    return out


def _inscribed(center: tuple[float, float], radius: float) -> tuple[Vertex, ...]:
    n = CIRCLE_ZONE_VERTICES
    return tuple(
        (
            center[0] + radius * math.cos(2 * math.pi * k / n),
            center[1] + radius * math.sin(2 * math.pi * k / n),
        )
        for k in range(n)
    )


def intersect_zones(
    rings: Sequence[Sequence[Vertex]], labels: Sequence[str], source: str, check: _Validator
) -> tuple[Vertex, ...]:
    """The one polygon where all inclusion ``rings`` overlap; MapError if there is none or it
    falls apart into pieces (the planner takes one workspace ring)."""
    if len(rings) == 1:
        return tuple(rings[0])
    import shapely

    area: shapely.geometry.base.BaseGeometry = shapely.Polygon(rings[0])
    for ring in rings[1:]:
        area = area.intersection(shapely.Polygon(ring))
    area = shapely.make_valid(area)
    pieces = [g for g in getattr(area, "geoms", [area]) if g.geom_type == "Polygon" and g.area > 0]
    if not pieces:
        raise check.fail(
            "inclusion zones",
            f"{', '.join(labels)} do not overlap: PX4 and ArduPilot let the vehicle fly only "
            "where all inclusion zones overlap, so nothing is left to fly in",
            None,
            False,
        )
    if len(pieces) > 1:
        sizes = ", ".join(f"{p.area:.0f} m²" for p in pieces[:5])
        raise check.fail(
            "inclusion zones",
            f"{', '.join(labels)} overlap in {len(pieces)} separate pieces ({sizes}); the "
            "workspace must be one polygon: keep the zones that overlap in one place",
            None,
            False,
        )
    coords = [(float(x), float(y)) for x, y in pieces[0].exterior.coords[:-1]]
    return check.polygon([list(c) for c in coords], "inclusion zones")


# --------------------------------------------------------------------------- merging


def _box_ring(bounds: Bounds) -> tuple[Vertex, ...]:
    (x0, y0), (x1, y1) = bounds.min[:2], bounds.max[:2]
    return ((x0, y0), (x1, y0), (x1, y1), (x0, y1))


def with_layers(spec: MapSpec, layers: Sequence[ObstacleLayer]) -> MapSpec:
    """``spec`` with the layers' obstacles added and its workspace cut to their inclusion
    zones. The start and goal are checked again against everything. Raises MapError.
    """
    if not layers:
        return spec
    check = _Validator(spec.source)
    if spec.dim != 2:
        raise check.fail(
            "include",
            f"obstacles from {layers[0].source} are 2D (polygons, circles, corridors); "
            "a 3D map takes spheres",
            None,
            False,
        )
    for layer in layers:
        if layer.origin != spec.origin:
            raise ValueError(f"{layer.source} was imported around another origin than the map's")
    total = len(spec.obstacles) + len(spec.polygons) + len(spec.corridors)
    total += sum(layer.count for layer in layers)
    if total > MAX_OBSTACLES:
        raise check.fail(
            "include", f"{total} obstacles in all; the limit is {MAX_OBSTACLES}", None, False
        )
    bounds = spec.bounds
    zoned = [layer for layer in layers if layer.workspace is not None]
    if zoned:
        rings: list[Sequence[Vertex]] = []
        labels: list[str] = []
        if bounds is not None:
            rings.append(bounds.polygon if bounds.polygon is not None else _box_ring(bounds))
            labels.append(f"{spec.source}: bounds")
        for layer in zoned:
            assert layer.workspace is not None
            rings.append(layer.workspace)
            labels.append(f"{layer.source}: inclusion zones")
        ring = intersect_zones(rings, labels, spec.source, check)
        if signed_area(ring) < 0:  # pragma: no cover - check.polygon orients it
            ring = tuple(reversed(ring))
        xs, ys = [v[0] for v in ring], [v[1] for v in ring]
        bounds = Bounds((min(xs), min(ys)), (max(xs), max(ys)), ring)
    merged = replace(
        spec,
        obstacles=spec.obstacles + tuple(c for layer in layers for c in layer.circles),
        polygons=spec.polygons + tuple(p for layer in layers for p in layer.polygons),
        corridors=spec.corridors + tuple(c for layer in layers for c in layer.corridors),
        bounds=bounds,
        notes=spec.notes + tuple(f"{layer.source}: {n}" for layer in layers for n in layer.notes),
    )
    check.check_endpoints(merged)
    return merged


def bare_map(
    start: Sequence[float],
    goal: Sequence[float],
    altitude: float,
    source: str = "command line",
) -> MapSpec:
    """A map with no file: the origin is ``start`` (``(lat, lon)`` or ``(lat, lon, alt)``,
    degrees and metres AMSL), the goal ``(lat, lon)``; vehicle, planner and mission take
    their defaults and there are no obstacles until :func:`with_layers` adds some."""
    check = _Validator(source)
    lat, lon = lat_lon(check, start[0], start[1], "--start")
    alt = check.number(start[2] if len(start) > 2 else 0.0, "--start", expected="metres AMSL")
    origin = Origin(lat, lon, alt)
    glat, glon = lat_lon(check, goal[0], goal[1], "--goal")
    from mavmission.world.geodesy import geodetic_to_enu_many  # pymap3d: only with files

    ((gx, gy),) = geodetic_to_enu_many([glat], [glon], origin)
    distance = math.hypot(gx, gy)
    if not 0 < distance <= MAX_DISTANCE_M:
        raise check.fail(
            "--goal",
            f"lies {distance / 1000:.3f} km from the start; expected more than 0 and at most "
            f"{MAX_DISTANCE_M / 1000:.0f} km",
            [glat, glon],
        )
    height = check.number(
        altitude, "--altitude", check=lambda a: a > 0, expected="an altitude > 0 metres"
    )
    return MapSpec(
        source=source,
        dim=2,
        origin=origin,
        start=(0.0, 0.0),
        goal=(gx, gy),
        obstacles=(),
        altitude=height,
    )


# --------------------------------------------------------------------------- shared parsing


class _Duplicate(Exception):
    pass


def _pairs(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise _Duplicate(key)
        out[key] = value
    return out


def _no_constants(name: str) -> Any:
    raise ValueError(f"the literal {name} is not valid JSON")


def parse_json(text: str, source: str) -> Any:
    """Strict JSON: duplicate keys, NaN/Infinity literals and absurd nesting are refused."""
    if not text.strip():
        raise MapError(source, "", "file is empty")
    try:
        return json.loads(text, object_pairs_hook=_pairs, parse_constant=_no_constants)
    except _Duplicate as exc:
        raise MapError(source, "", f"key {exc.args[0]!r} appears twice in one object") from None
    except json.JSONDecodeError as exc:
        raise MapError(
            source, f"line {exc.lineno} column {exc.colno}", f"not valid JSON ({exc.msg})"
        ) from None
    except ValueError as exc:
        raise MapError(source, "", str(exc)) from None
    except RecursionError:
        raise MapError(source, "", "JSON nested too deeply") from None


def lat_lon(check: _Validator, lat: Any, lon: Any, where: str) -> tuple[float, float]:
    """A validated ``(lat, lon)`` in degrees."""
    la = check.number(
        lat, where, check=lambda v: -90 <= v <= 90, expected="a latitude in [-90, 90] degrees"
    )
    lo = check.number(
        lon, where, check=lambda v: -180 <= v <= 180, expected="a longitude in [-180, 180] degrees"
    )
    return la, lo


def ring_points(points: Sequence[tuple[float, float]]) -> tuple[tuple[float, float], ...]:
    """A ring without repeated consecutive vertices and without its closing vertex."""
    out = _dedupe(points)
    if len(out) > 1 and out[0] == out[-1]:
        out.pop()
    return tuple(out)
