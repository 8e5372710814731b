"""What a mission is checked against: the obstacles of a map file (and, with issue 17's
importers, of GeoJSON, KML and ``.plan`` geofence files), in local metres around one origin.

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
) -> World:
    """Read the obstacle sources given to ``check`` / ``reroute --obstacles``.

    At most one map file (``.yaml``): it gives the origin. Raises :class:`InputError`
    (exit 2) naming the file for anything it cannot use.
    """
    if not paths:
        raise InputError("--obstacles: give a map file (.yaml) with the obstacles")
    sources = [os.fspath(p) for p in paths]
    maps = [s for s in sources if Path(s).suffix.lower() in MAP_SUFFIXES]
    others = [s for s in sources if s not in maps]
    if len(maps) > 1:
        raise InputError(
            f"--obstacles: {maps[1]}: only one map file (its origin is the local frame); "
            f"already have {maps[0]}"
        )
    for other in others:
        raise InputError(
            f"--obstacles: {other}: importing obstacles from GeoJSON, KML or .plan geofence "
            "files comes with the obstacle importers (issue 17), not in this build yet; "
            "give a map file (.yaml)"
        )
    spec = load_map(maps[0])
    world = world_of(spec, margin=margin)
    del mission  # the origin comes from the map; importer files will use the mission's home
    return world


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
    if spec.polygons or spec.corridors:
        raise InputError(
            f"{spec.source}: polygon and corridor obstacles are read and validated, but "
            "check and reroute need the polygon checker (issue 17), not in this build yet; "
            "use circles for now"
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
