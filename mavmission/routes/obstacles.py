"""What a mission is checked against: the obstacles of a map file and of GeoJSON, KML and
``.plan`` geofence files (issue 17's importers), in local metres around one origin.

The origin is the map's when a map is given (its obstacles are written around it), else the
mission's home. The clearance every leg must keep is the map's inflation (vehicle radius +
safety margin) unless ``margin`` overrides it.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from mavmission.errors import InputError
from mavmission.mission.build import planned_home
from mavmission.mission.items import Mission
from mavmission.world.mapfile import MapSpec, Origin, Vehicle, load_map

__all__ = ["MAP_SUFFIXES", "World", "read_obstacles", "world_of"]

MAP_SUFFIXES = (".yaml", ".yml")


@dataclass(frozen=True)
class World:
    """Obstacles around ``spec.origin``, and the clearance legs keep from them.

    ``spec`` is a 2D map (its start and goal are not used); ``spec.inflation`` is the
    clearance (``vehicle.radius`` 0 and ``safety_margin`` = clearance).
    """

    spec: MapSpec
    sources: tuple[str, ...]
    #: Where the origin came from ("the map" or "the mission's home").
    origin_from: str = "the map"

    @property
    def clearance(self) -> float:
        return self.spec.inflation

    @property
    def origin(self) -> Origin:
        return self.spec.origin

    def label(self, i: int) -> str:
        return self.spec.obstacles[i].label


def world_of(spec: MapSpec, *, margin: float | None = None) -> World:
    """The world of a map already loaded (the Python API's entry point)."""
    _supported(spec)
    clearance = spec.inflation if margin is None else _margin(margin)
    return World(_with_clearance(spec, clearance), (spec.source,))


def read_obstacles(
    paths: Sequence[str | os.PathLike[str]],
    mission: Mission | None = None,
    *,
    margin: float | None = None,
    corridor_radius: float | None = None,
) -> World:
    """Read the obstacle sources given to ``check`` / ``reroute --obstacles``.

    At most one map file (``.yaml``): it gives the origin and the clearance. GeoJSON, KML
    and ``.plan`` geofence files (:func:`mavmission.world.imports.load_obstacles`) add
    their obstacles around that origin, or around the mission's home when there is no map
    (clearance ``margin``, default 0). Raises :class:`InputError` (exit 2) naming the file.
    """
    from mavmission.world.imports import load_obstacles

    if not paths:
        raise InputError("--obstacles: give a map file (.yaml) or an obstacle file")
    sources = [os.fspath(p) for p in paths]
    maps = [s for s in sources if Path(s).suffix.lower() in MAP_SUFFIXES]
    others = [s for s in sources if s not in maps]
    if len(maps) > 1:
        raise InputError(
            f"--obstacles: {maps[1]}: only one map file (its origin is the local frame); "
            f"already have {maps[0]}"
        )
    if maps:
        spec = load_map(maps[0])
        origin_from = "the map"
    else:
        if mission is None:
            raise InputError(
                f"--obstacles: {others[0]}: without a map file the origin is the mission's "
                "home, and there is no mission"
            )
        spec = _bare(origin_of_mission(mission), ", ".join(others))
        origin_from = "the mission's home"
    _supported(spec)
    layers = [load_obstacles(p, spec.origin, corridor_radius=corridor_radius) for p in others]
    notes = list(spec.notes)
    for layer in layers:
        notes += [f"{layer.source}: {n}" for n in layer.notes]
        if layer.workspace is not None:
            notes.append(
                f"{layer.source}: its inclusion zones are not checked (only obstacles are)"
            )
    merged = replace(
        spec,
        obstacles=spec.obstacles + tuple(c for layer in layers for c in layer.circles),
        polygons=spec.polygons + tuple(p for layer in layers for p in layer.polygons),
        corridors=spec.corridors + tuple(c for layer in layers for c in layer.corridors),
        notes=tuple(notes),
    )
    clearance = (merged.inflation if maps else 0.0) if margin is None else _margin(margin)
    return World(_with_clearance(merged, clearance), tuple(sources), origin_from)


def _bare(origin: Origin, source: str) -> MapSpec:
    """An empty 2D world around ``origin`` for obstacle files without a map."""
    return MapSpec(
        source=source,
        dim=2,
        origin=origin,
        start=(0.0, 0.0),
        goal=(0.0, 0.0),
        obstacles=(),
        altitude=1.0,
    )


def origin_of_mission(mission: Mission) -> Origin:
    """The mission's home as an origin (for obstacle files that carry no origin)."""
    lat, lon, alt = planned_home(mission)
    return Origin(lat, lon, alt)


def _supported(spec: MapSpec) -> None:
    if spec.dim != 2:
        raise InputError(
            f"{spec.source}: a 3D map (spheres): check and reroute work on 2D maps (obstacle "
            "footprints with heights) for now"
        )


def _margin(margin: float) -> float:
    if not (math.isfinite(margin) and margin >= 0):
        raise InputError(f"--margin: expected a finite number >= 0 metres, got {margin!r}")
    return float(margin)


def _with_clearance(spec: MapSpec, clearance: float) -> MapSpec:
    return replace(
        spec,
        vehicle=Vehicle(radius=0.0, firmware=spec.vehicle.firmware),
        safety_margin=clearance,
    )
