"""Obstacle maps (YAML, version 1): load, validate strictly, and hold as typed data.

A map is untrusted input. It is read with a safe loader that builds only plain scalars, lists
and mappings, refuses duplicate keys, and is checked field by field so that every error names
the file, the field path and the offending value. See ``docs/map-format.md``.
"""

from __future__ import annotations

import difflib
import itertools
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import yaml

from mavmission.errors import MapError
from mavmission.world.obstacles import (
    Corridor,
    Polygon,
    point_in_polygon,
    point_polygon_distance,
    point_segment_distance,
    self_intersection,
    signed_area,
)

__all__ = [
    "ALGORITHMS",
    "END_ACTIONS",
    "FIRMWARES",
    "MAX_FILE_BYTES",
    "MAX_OBSTACLES",
    "MAX_VIA",
    "AltitudeLimits",
    "Bounds",
    "MapSpec",
    "MissionOptions",
    "Obstacle",
    "Origin",
    "PlannerOptions",
    "Vehicle",
    "load_map",
    "parse_map",
]

#: Refuse files larger than this before reading them (the largest benchmark map is 0.4 MB).
MAX_FILE_BYTES = 50 * 1024 * 1024
#: Refuse maps with more obstacles than this (benchmarks go to 5000).
MAX_OBSTACLES = 200_000
#: Refuse maps with more via points than this: each one is a leg planned on its own.
MAX_VIA = 1000

FIRMWARES = ("px4", "ardupilot")
ALGORITHMS = ("optimal", "seed")
END_ACTIONS = ("rtl", "land", "return", "none")
ALTITUDE_FRAMES = ("relative", "amsl")


@dataclass(frozen=True)
class Origin:
    """Geodetic origin of the local east/north/up frame (WGS84 degrees, metres AMSL)."""

    lat: float
    lon: float
    alt: float


@dataclass(frozen=True)
class Obstacle:
    """A circle (2D) or sphere (3D) as written in the map, before inflation."""

    index: int
    center: tuple[float, ...]
    radius: float
    name: str | None = None
    #: Metres above the origin; None = infinitely tall.
    height: float | None = None
    #: The file it was imported from; None when written in the map itself.
    source: str | None = None

    @property
    def label(self) -> str:
        """How errors and reports refer to it: ``obstacles[3] 'water tower'``, or
        ``zones.geojson: feature 2 'mast'`` for an imported one."""
        where = (
            f"{self.source}: feature {self.index}" if self.source else f"obstacles[{self.index}]"
        )
        return where + (f" {self.name!r}" if self.name else "")


@dataclass(frozen=True)
class Bounds:
    """The workspace: an axis-aligned box, or (2D) a polygon that may be concave.

    For a polygon, ``min`` and ``max`` are its bounding box and ``polygon`` its vertices
    (counter-clockwise, no closing vertex).
    """

    min: tuple[float, ...]
    max: tuple[float, ...]
    polygon: tuple[tuple[float, float], ...] | None = None

    def contains(self, point: Sequence[float], tol: float = 0.0) -> bool:
        in_box = all(
            lo - tol <= p <= hi + tol for p, lo, hi in zip(point, self.min, self.max, strict=True)
        )
        if not in_box or self.polygon is None:
            return in_box
        return point_in_polygon(point, self.polygon) or (
            tol > 0 and point_polygon_distance(point, self.polygon) <= tol
        )


@dataclass(frozen=True)
class AltitudeLimits:
    """Limits on z for 3D maps, metres above the origin."""

    min: float
    max: float


@dataclass(frozen=True)
class Vehicle:
    radius: float = 0.0
    firmware: str = "px4"
    #: Fixed-wing: corners are flown as arcs of this radius (metres); None = turns on the spot.
    turn_radius: float | None = None


@dataclass(frozen=True)
class PlannerOptions:
    algorithm: str = "optimal"
    turn_cost: float = 10.0
    #: Maximum heading change at a waypoint, degrees (fixed-wing); None = unlimited.
    max_turn_deg: float | None = None
    #: Wall-clock budget for the search, seconds.
    time_limit: float = 30.0
    #: Thesis method: angular step of the ray fan, degrees.
    ray_step_deg: float = 10.0
    #: Thesis method: depth limit of the depth-first search (turning points).
    max_depth: int = 3


@dataclass(frozen=True)
class MissionOptions:
    takeoff_altitude: float | None = None
    speed: float | None = None
    acceptance_radius: float = 2.0
    end: str = "rtl"
    altitude_frame: str = "relative"


@dataclass(frozen=True)
class MapSpec:
    """A validated obstacle map. Points are tuples of floats of length ``dim``."""

    source: str
    dim: int
    origin: Origin
    start: tuple[float, ...]
    goal: tuple[float, ...]
    #: Circles (2D) or spheres (3D).
    obstacles: tuple[Obstacle, ...]
    name: str | None = None
    #: 2D: flight altitude above the origin (metres). None for 3D maps.
    altitude: float | None = None
    #: 3D: limits on z. None for 2D maps.
    altitude_limits: AltitudeLimits | None = None
    bounds: Bounds | None = None
    vehicle: Vehicle = field(default_factory=Vehicle)
    safety_margin: float = 0.0
    planner: PlannerOptions = field(default_factory=PlannerOptions)
    mission: MissionOptions = field(default_factory=MissionOptions)
    #: 2D polygon obstacles (buildings, no-fly zones), before inflation.
    polygons: tuple[Polygon, ...] = ()
    #: 2D polyline obstacles with a half-width (power lines, fences), before inflation.
    corridors: tuple[Corridor, ...] = ()
    #: What importing changed or left out (holes filled, empty features), for ``validate``.
    notes: tuple[str, ...] = ()
    #: Points the route passes through, in order, between start and goal (``via``).
    via: tuple[tuple[float, ...], ...] = ()

    def stops(self) -> tuple[tuple[str, tuple[float, ...]], ...]:
        """The route's stops with their names: start, ``via[i]``, goal, and start again
        when ``mission.end`` is ``return`` (the planned way home)."""
        out = [("start", self.start)]
        out += [(f"via[{i}]", p) for i, p in enumerate(self.via)]
        out.append(("goal", self.goal))
        if self.mission.end == "return":
            out.append(("start", self.start))
        return tuple(out)

    @property
    def inflation(self) -> float:
        """What is added to every obstacle radius: vehicle radius plus safety margin."""
        return self.vehicle.radius + self.safety_margin

    def flies_over(self, height: float | None) -> bool:
        """Whether a 2D path at ``altitude`` clears an obstacle of ``height`` (metres above
        the origin) from above: its height plus the inflation is below the altitude."""
        return (
            self.dim == 2
            and height is not None
            and self.altitude is not None
            and height + self.inflation < self.altitude
        )

    def centers(self) -> np.ndarray:
        """Obstacle centres as an (N, dim) float array."""
        if not self.obstacles:
            return np.zeros((0, self.dim))
        return np.array([o.center for o in self.obstacles], dtype=float)

    def radii(self) -> np.ndarray:
        """Obstacle radii as written in the map, as an (N,) float array."""
        return np.array([o.radius for o in self.obstacles], dtype=float)

    def inflated_radii(self) -> np.ndarray:
        """Obstacle radii plus inflation, as an (N,) float array."""
        return self.radii() + self.inflation

    def start_goal_distance(self) -> float:
        return math.dist(self.start, self.goal)


# --------------------------------------------------------------------------- YAML loading


class _StrictLoader(yaml.CSafeLoader if hasattr(yaml, "CSafeLoader") else yaml.SafeLoader):  # type: ignore[misc]
    """Safe loader that refuses duplicate keys (plain safe_load keeps the last one silently)."""


class _DuplicateKey(Exception):
    def __init__(self, key: Any, line: int) -> None:
        self.key = key
        self.line = line


def _construct_mapping(loader: yaml.SafeLoader, node: yaml.MappingNode, deep: bool = False) -> Any:
    seen: set[Any] = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=True)
        try:
            duplicate = key in seen
        except TypeError:
            continue  # unhashable keys are rejected later as "not a string"
        if duplicate:
            raise _DuplicateKey(key, key_node.start_mark.line + 1)
        seen.add(key)
    return loader.construct_mapping(node, deep=deep)


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def load_map(path: str | os.PathLike[str]) -> MapSpec:
    """Read and validate a map file. Raises :class:`MapError` on any problem."""
    source = os.fspath(path)
    try:
        size = os.stat(source).st_size
    except FileNotFoundError:
        raise MapError(source, "", "file not found") from None
    except OSError as exc:
        raise MapError(source, "", f"cannot read file: {exc.strerror}") from None
    if size > MAX_FILE_BYTES:
        raise MapError(
            source,
            "",
            f"file is {size / 1e6:.1f} MB; maps are limited to {MAX_FILE_BYTES / 1e6:.0f} MB",
        )
    try:
        with open(source, "rb") as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise MapError(source, "", f"cannot read file: {exc.strerror}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise MapError(source, "", f"not UTF-8 text (bad byte at offset {exc.start})") from None
    return parse_map(text, source)


def parse_map(text: str, source: str = "<map>") -> MapSpec:
    """Validate map text; ``source`` is used in error messages."""
    if len(text.encode("utf-8")) > MAX_FILE_BYTES:
        raise MapError(source, "", f"map text exceeds {MAX_FILE_BYTES / 1e6:.0f} MB")
    # Cheap pre-scan so that a hostile map with millions of obstacles is refused before the
    # YAML parser builds them all. "center" appears once per obstacle; this over-counts only
    # if names contain the word, which is harmless far below the limit.
    if text.count("center") + text.count("polygon") > MAX_OBSTACLES + 16:
        raise MapError(
            source,
            "obstacles",
            f"more than {MAX_OBSTACLES} obstacles; the limit is {MAX_OBSTACLES}",
        )
    if not text.strip():
        raise MapError(source, "", "file is empty; expected a YAML mapping with 'version: 1'")
    try:
        data = yaml.load(text, Loader=_StrictLoader)
    except _DuplicateKey as exc:
        raise MapError(
            source, str(exc.key), "key appears twice in the same mapping", line=exc.line
        ) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = mark.line + 1 if mark is not None else None
        problem = getattr(exc, "problem", None) or str(exc)
        raise MapError(source, "", f"not valid YAML: {problem}", line=line) from None
    if data is None:
        raise MapError(source, "", "file is empty; expected a YAML mapping with 'version: 1'")
    return _Validator(source).map(data)


# --------------------------------------------------------------------------- validation

_TOP_KEYS = {
    "version",
    "name",
    "origin",
    "start",
    "goal",
    "altitude",
    "bounds",
    "vehicle",
    "safety_margin",
    "obstacles",
    "planner",
    "mission",
    "include",
    "via",
}
_REQUIRED_TOP = ("version", "origin", "start", "goal", "obstacles")


class _Validator:
    def __init__(self, source: str) -> None:
        self.source = source

    # -- primitives

    def fail(self, field: str, problem: str, value: Any = None, has_value: bool = True) -> MapError:
        return MapError(self.source, field, problem, value=value, has_value=has_value)

    def mapping(
        self,
        value: Any,
        field: str,
        allowed: set[str],
        required: Sequence[str] = (),
    ) -> Mapping[str, Any]:
        if not isinstance(value, dict):
            what = field if field else "the file"
            raise self.fail(field, f"expected a mapping for {what}, not {type_name(value)}", value)
        for key in value:
            if not isinstance(key, str):
                raise self.fail(join(field, str(key)), "keys must be strings", key)
            if key not in allowed:
                close = difflib.get_close_matches(key, sorted(allowed), n=1, cutoff=0.5)
                hint = f"; did you mean '{close[0]}'?" if close else ""
                raise self.fail(
                    join(field, key),
                    f"unknown key '{key}'{hint} (valid keys: {', '.join(sorted(allowed))})",
                    has_value=False,
                )
        for key in required:
            if key not in value:
                raise self.fail(join(field, key), "required field is missing", has_value=False)
        return value

    def number(
        self,
        value: Any,
        field: str,
        *,
        check: Callable[[float], bool] | None = None,
        expected: str = "a number",
    ) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(field, f"expected {expected}, not {type_name(value)}", value)
        number = float(value)
        if not math.isfinite(number):
            raise self.fail(field, f"expected {expected}; NaN and infinity are not allowed", value)
        if check is not None and not check(number):
            raise self.fail(field, f"expected {expected}", value)
        return number

    def string(self, value: Any, field: str) -> str:
        if not isinstance(value, str):
            raise self.fail(field, f"expected a string, not {type_name(value)}", value)
        return value

    def choice(self, value: Any, field: str, options: Sequence[str]) -> str:
        text = self.string(value, field)
        if text not in options:
            close = difflib.get_close_matches(text, options, n=1, cutoff=0.5)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            raise self.fail(field, f"expected one of {', '.join(options)}{hint}", value)
        return text

    def point(self, value: Any, field: str, dim: int | None) -> tuple[float, ...]:
        if not isinstance(value, list):
            raise self.fail(
                field, f"expected a point [x, y] or [x, y, z], not {type_name(value)}", value
            )
        if dim is None:
            if len(value) not in (2, 3):
                raise self.fail(
                    field, f"expected 2 (2D) or 3 (3D) coordinates, got {len(value)}", value
                )
        elif len(value) != dim:
            raise self.fail(
                field,
                f"expected {dim} coordinates like start (this is a {dim}D map: the dimension "
                f"follows from start), got {len(value)}",
                value,
            )
        return tuple(self.number(v, f"{field}[{i}]") for i, v in enumerate(value))

    # -- sections

    def map(self, data: Any) -> MapSpec:
        top = self.mapping(data, "", _TOP_KEYS, _REQUIRED_TOP)
        version = top["version"]
        if isinstance(version, bool) or version != 1:
            raise self.fail("version", "expected 1 (the only map format version)", version)
        name = None if top.get("name") is None else self.string(top["name"], "name")
        origin = self.origin(top["origin"])
        start = self.point(top["start"], "start", None)
        dim = len(start)
        goal = self.point(top["goal"], "goal", dim)
        via = self.via(top.get("via"), dim)

        altitude: float | None = None
        limits: AltitudeLimits | None = None
        if dim == 2:
            if "altitude" not in top:
                raise self.fail(
                    "altitude",
                    "required for a 2D map (flight altitude above origin, metres)",
                    has_value=False,
                )
            if isinstance(top["altitude"], dict):
                raise self.fail(
                    "altitude",
                    "a 2D map flies at one altitude: expected a number, not {min, max} "
                    "(that form is for 3D maps)",
                    top["altitude"],
                )
            altitude = self.number(
                top["altitude"],
                "altitude",
                check=lambda a: a > 0,
                expected="a positive altitude in metres above the origin",
            )
        else:
            limits = self.altitude_limits(top.get("altitude"))

        bounds = self.bounds(top["bounds"], dim) if top.get("bounds") is not None else None
        vehicle = self.vehicle(top.get("vehicle", {}))
        margin = self.number(
            top.get("safety_margin", 0.0),
            "safety_margin",
            check=lambda m: m >= 0,
            expected="a safety margin >= 0 metres",
        )
        obstacles, polygons = self.obstacles(top["obstacles"], dim)
        planner = self.planner(top.get("planner", {}))
        mission = self.mission(top.get("mission", {}), altitude)

        spec = MapSpec(
            source=self.source,
            dim=dim,
            origin=origin,
            start=start,
            goal=goal,
            obstacles=obstacles,
            name=name,
            altitude=altitude,
            altitude_limits=limits,
            bounds=bounds,
            vehicle=vehicle,
            safety_margin=margin,
            planner=planner,
            mission=mission,
            polygons=polygons,
            via=via,
        )
        includes = self.includes(top.get("include"), dim)
        if not includes:
            self.check_endpoints(spec)
            return spec
        from mavmission.world.imports import load_obstacles, with_layers

        layers = [load_obstacles(path, origin, corridor_radius=r) for path, r in includes]
        return with_layers(spec, layers)

    def includes(self, value: Any, dim: int) -> list[tuple[str, float | None]]:
        """``include:`` entries as (path, corridor radius), paths relative to the map file."""
        if value is None:
            return []
        if not isinstance(value, list):
            raise self.fail(
                "include",
                f"expected a list of obstacle files (GeoJSON, KML, .plan), not {type_name(value)}",
                value,
            )
        if value and dim != 2:
            raise self.fail(
                "include",
                "obstacle files hold 2D obstacles (polygons, circles, corridors); a 3D map "
                "takes spheres",
                has_value=False,
            )
        base = os.path.dirname(self.source) if not self.source.startswith("<") else ""
        out: list[tuple[str, float | None]] = []
        for i, item in enumerate(value):
            where = f"include[{i}]"
            radius: float | None = None
            if isinstance(item, dict):
                m = self.mapping(item, where, {"file", "radius"}, ("file",))
                name = self.string(m["file"], f"{where}.file")
                if m.get("radius") is not None:
                    radius = self.number(
                        m["radius"],
                        f"{where}.radius",
                        check=lambda r: r > 0,
                        expected="a half-width > 0 metres for lines without a radius",
                    )
            else:
                name = self.string(item, where)
            if not name:
                raise self.fail(where, "expected a file name", item)
            out.append((os.path.join(base, name), radius))
        return out

    def via(self, value: Any, dim: int) -> tuple[tuple[float, ...], ...]:
        if value is None:
            return ()
        if not isinstance(value, list):
            raise self.fail(
                "via", f"expected a list of points [[x, y], ...], not {type_name(value)}", value
            )
        if len(value) > MAX_VIA:
            raise self.fail(
                "via", f"{len(value)} via points; the limit is {MAX_VIA}", has_value=False
            )
        return tuple(self.point(p, f"via[{i}]", dim) for i, p in enumerate(value))

    def origin(self, value: Any) -> Origin:
        m = self.mapping(value, "origin", {"lat", "lon", "alt"}, ("lat", "lon"))
        lat = self.number(
            m["lat"],
            "origin.lat",
            check=lambda v: -90 <= v <= 90,
            expected="a latitude in [-90, 90] degrees",
        )
        lon = self.number(
            m["lon"],
            "origin.lon",
            check=lambda v: -180 <= v <= 180,
            expected="a longitude in [-180, 180] degrees",
        )
        alt = self.number(m.get("alt", 0.0), "origin.alt", expected="an altitude in metres AMSL")
        return Origin(lat, lon, alt)

    def altitude_limits(self, value: Any) -> AltitudeLimits | None:
        if value is None:
            return None
        if not isinstance(value, dict):
            raise self.fail(
                "altitude", "a 3D map takes altitude limits {min: ..., max: ...}", value
            )
        m = self.mapping(value, "altitude", {"min", "max"}, ("min", "max"))
        lo = self.number(m["min"], "altitude.min", expected="a minimum z in metres")
        hi = self.number(m["max"], "altitude.max", expected="a maximum z in metres")
        if lo > hi:
            raise self.fail(
                "altitude", f"min ({lo:g}) is above max ({hi:g})", {"min": lo, "max": hi}
            )
        return AltitudeLimits(lo, hi)

    def bounds(self, value: Any, dim: int) -> Bounds:
        if isinstance(value, dict) and "polygon" in value:
            m = self.mapping(value, "bounds", {"polygon"})
            if dim != 2:
                raise self.fail(
                    "bounds.polygon",
                    "a polygon workspace is for 2D maps; 3D maps take bounds {min, max}",
                    has_value=False,
                )
            ring = self.polygon(m["polygon"], "bounds.polygon")
            xs, ys = [v[0] for v in ring], [v[1] for v in ring]
            return Bounds((min(xs), min(ys)), (max(xs), max(ys)), ring)
        m = self.mapping(value, "bounds", {"min", "max"}, ("min", "max"))
        lo = self.point(m["min"], "bounds.min", dim)
        hi = self.point(m["max"], "bounds.max", dim)
        for axis, (a, b) in enumerate(zip(lo, hi, strict=True)):
            if a >= b:
                raise self.fail(
                    f"bounds.min[{axis}]",
                    f"must be below bounds.max[{axis}] ({b:g})",
                    a,
                )
        return Bounds(lo, hi)

    def vehicle(self, value: Any) -> Vehicle:
        m = self.mapping(value, "vehicle", {"radius", "firmware", "turn_radius"})
        radius = self.number(
            m.get("radius", 0.0),
            "vehicle.radius",
            check=lambda r: r >= 0,
            expected="a vehicle radius >= 0 metres (0 is a point vehicle)",
        )
        firmware = self.choice(m.get("firmware", "px4"), "vehicle.firmware", FIRMWARES)
        turn_radius = None
        if m.get("turn_radius") is not None:
            turn_radius = self.number(
                m["turn_radius"],
                "vehicle.turn_radius",
                check=lambda r: r > 0,
                expected="a turn radius > 0 metres (fixed-wing corners are flown as arcs)",
            )
        return Vehicle(radius, firmware, turn_radius)

    def obstacles(self, value: Any, dim: int) -> tuple[tuple[Obstacle, ...], tuple[Polygon, ...]]:
        if value is None:
            return (), ()
        if not isinstance(value, list):
            raise self.fail(
                "obstacles", f"expected a list of obstacles, not {type_name(value)}", value
            )
        if len(value) > MAX_OBSTACLES:
            raise self.fail(
                "obstacles",
                f"{len(value)} obstacles; the limit is {MAX_OBSTACLES}",
                has_value=False,
            )
        circles: list[Obstacle] = []
        polygons: list[Polygon] = []
        for i, item in enumerate(value):
            where = f"obstacles[{i}]"
            if isinstance(item, dict) and "polygon" in item:
                polygons.append(self.polygon_obstacle(item, where, i, dim))
                continue
            m = self.mapping(
                item, where, {"center", "radius", "name", "height"}, ("center", "radius")
            )
            center = self.point(m["center"], f"{where}.center", dim)
            radius = self.number(
                m["radius"],
                f"{where}.radius",
                check=lambda r: r > 0,
                expected="a radius > 0 metres",
            )
            name = None if m.get("name") is None else str(self.scalar_name(m["name"], where))
            circles.append(Obstacle(i, center, radius, name, self.height(m, where)))
        return tuple(circles), tuple(polygons)

    def height(self, m: Mapping[str, Any], where: str) -> float | None:
        if m.get("height") is None:
            return None
        return self.number(
            m["height"],
            f"{where}.height",
            check=lambda h: h > 0,
            expected="a height > 0 metres above the origin",
        )

    def polygon_obstacle(self, item: Any, where: str, index: int, dim: int) -> Polygon:
        m = self.mapping(item, where, {"polygon", "name", "height"}, ("polygon",))
        if dim != 2:
            raise self.fail(
                f"{where}.polygon",
                "polygon obstacles are supported on 2D maps only (a 3D map takes spheres)",
                has_value=False,
            )
        ring = self.polygon(m["polygon"], f"{where}.polygon")
        name = None if m.get("name") is None else str(self.scalar_name(m["name"], where))
        return Polygon(index, ring, name, self.height(m, where))

    def polygon(self, value: Any, field: str) -> tuple[tuple[float, float], ...]:
        """A simple polygon's vertices, counter-clockwise, closing vertex dropped."""
        if not isinstance(value, list):
            raise self.fail(
                field, f"expected a list of [x, y] vertices, not {type_name(value)}", value
            )
        ring = [self.point(v, f"{field}[{k}]", 2) for k, v in enumerate(value)]
        if len(ring) > 3 and ring[0] == ring[-1]:
            ring.pop()  # a repeated closing vertex, as GeoJSON writes it
        if len(ring) < 3:
            raise self.fail(field, f"a polygon needs at least 3 vertices, got {len(ring)}", value)
        for k in range(len(ring)):
            if ring[k] == ring[k - 1]:
                raise self.fail(
                    f"{field}[{k}]",
                    f"repeats vertex {(k - 1) % len(ring)}; remove the duplicate",
                    list(ring[k]),
                )
        vertices: list[tuple[float, float]] = [(v[0], v[1]) for v in ring]
        area = signed_area(vertices)
        xs, ys = [v[0] for v in vertices], [v[1] for v in vertices]
        span = max(max(xs) - min(xs), max(ys) - min(ys))
        (ax, ay), (bx, by) = vertices[0], vertices[1]
        if all(
            abs((bx - ax) * (y - ay) - (by - ay) * (x - ax)) <= 1e-12 * span * span
            for x, y in vertices
        ):
            raise self.fail(field, "the polygon has zero area (its vertices are collinear)", value)
        crossing = self_intersection(vertices)
        if crossing is not None:
            i, j = crossing
            n = len(vertices)
            raise self.fail(
                field,
                f"the polygon intersects itself: edge {i} ({fmt(vertices[i])} -> "
                f"{fmt(vertices[(i + 1) % n])}) meets edge {j} ({fmt(vertices[j])} -> "
                f"{fmt(vertices[(j + 1) % n])}); draw it as a simple polygon",
                has_value=False,
            )
        if abs(area) <= 1e-12 * span * span:
            raise self.fail(field, "the polygon has zero area", value)
        if area < 0:
            vertices.reverse()
        return tuple(vertices)

    def scalar_name(self, value: Any, where: str) -> str:
        if isinstance(value, str | int) and not isinstance(value, bool):
            return str(value)
        raise self.fail(f"{where}.name", f"expected a string, not {type_name(value)}", value)

    def planner(self, value: Any) -> PlannerOptions:
        keys = {"algorithm", "turn_cost", "max_turn_deg", "time_limit", "ray_step_deg", "max_depth"}
        m = self.mapping(value, "planner", keys)
        d = PlannerOptions()
        algorithm = self.choice(m.get("algorithm", d.algorithm), "planner.algorithm", ALGORITHMS)
        turn_cost = self.number(
            m.get("turn_cost", d.turn_cost),
            "planner.turn_cost",
            check=lambda c: c >= 0,
            expected="a turn cost >= 0 (metres per turn)",
        )
        max_turn = m.get("max_turn_deg")
        max_turn_deg = (
            None
            if max_turn is None
            else self.number(
                max_turn,
                "planner.max_turn_deg",
                check=lambda a: 0 < a <= 180,
                expected="a maximum turn angle in (0, 180] degrees",
            )
        )
        time_limit = self.number(
            m.get("time_limit", d.time_limit),
            "planner.time_limit",
            check=lambda t: t > 0,
            expected="a time limit > 0 seconds",
        )
        ray_step = self.number(
            m.get("ray_step_deg", d.ray_step_deg),
            "planner.ray_step_deg",
            check=lambda s: 0 < s <= 90,
            expected="a ray step in (0, 90] degrees",
        )
        depth_raw = m.get("max_depth", d.max_depth)
        if (
            isinstance(depth_raw, bool)
            or not isinstance(depth_raw, int)
            or not 1 <= depth_raw <= 20
        ):
            raise self.fail("planner.max_depth", "expected an integer from 1 to 20", depth_raw)
        return PlannerOptions(algorithm, turn_cost, max_turn_deg, time_limit, ray_step, depth_raw)

    def mission(self, value: Any, altitude: float | None) -> MissionOptions:
        keys = {"takeoff_altitude", "speed", "acceptance_radius", "end", "altitude_frame"}
        m = self.mapping(value, "mission", keys)
        d = MissionOptions()
        takeoff_raw = m.get("takeoff_altitude")
        takeoff = (
            None
            if takeoff_raw is None
            else self.number(
                takeoff_raw,
                "mission.takeoff_altitude",
                check=lambda a: a > 0,
                expected="a takeoff altitude > 0 metres",
            )
        )
        speed_raw = m.get("speed")
        speed = (
            None
            if speed_raw is None
            else self.number(
                speed_raw, "mission.speed", check=lambda s: s > 0, expected="a speed > 0 m/s"
            )
        )
        acceptance = self.number(
            m.get("acceptance_radius", d.acceptance_radius),
            "mission.acceptance_radius",
            check=lambda r: r >= 0,
            expected="an acceptance radius >= 0 metres",
        )
        end = self.choice(m.get("end", d.end), "mission.end", END_ACTIONS)
        frame = self.choice(
            m.get("altitude_frame", d.altitude_frame), "mission.altitude_frame", ALTITUDE_FRAMES
        )
        return MissionOptions(takeoff, speed, acceptance, end, frame)

    def check_endpoints(self, spec: MapSpec) -> None:
        named = [("start", spec.start), *((f"via[{i}]", p) for i, p in enumerate(spec.via))]
        if spec.via:
            for (before, p), (label, q) in itertools.pairwise([*named, ("goal", spec.goal)]):
                if p == q:
                    raise self.fail(
                        label,
                        f"is the same point as {before}: a route leg needs two different "
                        "stops; remove the repeated point",
                        list(q),
                    )
        for label, point in (*named, ("goal", spec.goal)):
            if spec.bounds is not None and not spec.bounds.contains(point):
                shape = (
                    f"the workspace polygon ({len(spec.bounds.polygon)} vertices, "
                    if spec.bounds.polygon is not None
                    else "bounds ("
                )
                raise self.fail(
                    label,
                    f"lies outside {shape}min {fmt(spec.bounds.min)}, max {fmt(spec.bounds.max)})",
                    list(point),
                )
            limits = spec.altitude_limits
            if limits is not None and not limits.min <= point[2] <= limits.max:
                raise self.fail(
                    label,
                    f"z lies outside the altitude limits [{limits.min:g}, {limits.max:g}]",
                    list(point),
                )
            for cor in spec.corridors:
                gap = min(
                    point_segment_distance(point, a, b) for a, b in itertools.pairwise(cor.points)
                )
                if gap - cor.radius <= spec.inflation:
                    raise self.fail(
                        label,
                        f"lies {max(gap - cor.radius, 0.0):g} m from {cor.label} (half-width "
                        f"{cor.radius:g} m, inflated by {spec.inflation:g} m = vehicle "
                        f"{spec.vehicle.radius:g} + margin {spec.safety_margin:g}); move it",
                        list(point),
                    )
            for poly in spec.polygons:
                distance = point_polygon_distance(point, poly.vertices)
                if distance <= spec.inflation:
                    where = "inside" if distance == 0 else f"{distance:g} m from"
                    raise self.fail(
                        label,
                        f"lies {where} {poly.label} (inflated by {spec.inflation:g} m = "
                        f"vehicle {spec.vehicle.radius:g} + margin {spec.safety_margin:g}); "
                        "move it or reshape the polygon",
                        list(point),
                    )
            if not spec.obstacles:
                continue
            centers = spec.centers()
            radii = spec.inflated_radii()
            dist = np.sqrt(((centers - np.asarray(point)) ** 2).sum(axis=1))
            inside = np.nonzero(dist <= radii)[0]
            if inside.size:
                ob = spec.obstacles[int(inside[0])]
                inflated = float(radii[inside[0]])
                raise self.fail(
                    label,
                    f"lies inside {ob.label} (centre {fmt(ob.center)}, inflated radius "
                    f"{inflated:g} m = radius {ob.radius:g} + vehicle {spec.vehicle.radius:g} "
                    f"+ margin {spec.safety_margin:g}); move it or shrink the obstacle",
                    list(point),
                )


def join(parent: str, key: str) -> str:
    return f"{parent}.{key}" if parent else key


def fmt(point: Sequence[float]) -> str:
    return "(" + ", ".join(f"{v:g}" for v in point) + ")"


def type_name(value: Any) -> str:
    if value is None:
        return "nothing (null)"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, int | float):
        return "a number"
    return type(value).__name__
