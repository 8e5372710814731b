"""What a planner is given and what it returns; no MAVLink, no geodesy.

A :class:`Problem` holds *inflated* obstacles (radius + vehicle radius + safety margin) as
numpy arrays so that planners can index thousands of them without Python loops. A
:class:`PlanResult` is returned for every outcome, "no path" included: expected failures are
values, not exceptions (as in OMPL's ``PlannerStatus``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import numpy as np

from mavmission.errors import InputError
from mavmission.planning.geometry import (
    PathCheck,
    check_path,
    flown_length,
    flown_pieces,
    path_cost,
    path_length,
)
from mavmission.world.mapfile import MapSpec

__all__ = [
    "PLANNING_MARGIN_M",
    "PlanResult",
    "PlanStatus",
    "Point",
    "Problem",
    "dropped_note",
    "flown_polyline",
]

Point = tuple[float, ...]

#: Planners keep this much extra clearance beyond the inflated radius, so that the
#: independent checker (1e-9 m slack) never sees a path that merely touches an obstacle.
PLANNING_MARGIN_M = 1e-6


class PlanStatus(StrEnum):
    """Why the planner stopped."""

    #: A path was found and the search proved nothing cheaper exists within the reported gap.
    SOLVED = "solved"
    #: The planner proved that no collision-free path exists.
    NO_PATH = "no_path"
    #: The budget ran out; a path may or may not have been found (``waypoints`` says).
    TIMEOUT = "timeout"
    #: The search finished without a path but could not prove none exists (e.g. depth limit).
    EXHAUSTED = "exhausted"


@dataclass(frozen=True)
class Problem:
    """A planning problem in local metres: 2D circles, polygons, corridors, a workspace
    ring; or 3D spheres."""

    start: Point
    goal: Point
    #: (N, dim) obstacle centres.
    centers: np.ndarray
    #: (N,) inflated radii.
    radii: np.ndarray
    #: Optional workspace box (min corner, max corner).
    bounds: tuple[Point, Point] | None = None
    #: Optional (min z, max z) for 3D problems.
    z_limits: tuple[float, float] | None = None
    turn_cost: float = 10.0
    max_turn_deg: float | None = None
    time_limit: float = 30.0
    ray_step_deg: float = 10.0
    max_depth: int = 3
    #: How to name obstacle i in messages (``obstacles[12] 'water tower'``).
    labels: tuple[str, ...] = ()
    #: 2D polygon obstacles: (k, 2) vertex arrays, counter-clockwise, no closing vertex,
    #: *not* inflated: a path must keep ``inflation`` from each closed polygon region.
    polygons: tuple[np.ndarray, ...] = ()
    #: 2D polyline obstacles (power lines, fences): (k, 2) point arrays, not inflated.
    corridors: tuple[np.ndarray, ...] = ()
    #: (len(corridors),) half-widths *with* the inflation: the clearance each polyline needs.
    corridor_widths: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: 2D inclusion ring (counter-clockwise, not inflated): the path stays inside it, at least
    #: ``inflation`` from its edges. ``bounds`` is then its bounding box.
    workspace: np.ndarray | None = None
    #: Vehicle radius + safety margin: the clearance from polygons and the workspace ring.
    inflation: float = 0.0
    polygon_labels: tuple[str, ...] = ()
    corridor_labels: tuple[str, ...] = ()
    #: What ``from_map`` left out and why (obstacles lower than the flight altitude), or "".
    dropped: str = ""
    #: Fixed-wing: every corner is flown as an arc of this radius (metres); None = corners
    #: on the point. Cost and validity are then those of the flown path.
    turn_radius: float | None = None

    @property
    def dim(self) -> int:
        return len(self.start)

    def label(self, i: int) -> str:
        return self.labels[i] if i < len(self.labels) else f"obstacles[{i}]"

    def check(self, path: Sequence[Sequence[float]]) -> PathCheck:
        """The independent checker (:func:`~mavmission.planning.geometry.check_path`) applied
        to every obstacle kind of this problem."""
        return check_path(
            path,
            self.centers,
            self.radii,
            bounds=self.bounds,
            z_limits=self.z_limits,
            polygons=self.polygons,
            inflation=self.inflation,
            corridors=self.corridors,
            corridor_widths=self.corridor_widths,
            workspace=self.workspace,
            turn_radius=self.turn_radius,
        )

    @property
    def has_polygons(self) -> bool:
        """Whether the problem needs the polygon planner (polygons, corridors or a ring)."""
        return bool(self.polygons or self.corridors or self.workspace is not None)

    @classmethod
    def from_map(cls, spec: MapSpec, **overrides: Any) -> Problem:
        """Build the problem a map describes; ``overrides`` replace planner options.

        On a 2D map, obstacles whose height + inflation is below the flight altitude are left
        out (the vehicle flies over them); ``dropped`` says how many.
        """
        if spec.dim == 3 and (spec.polygons or spec.corridors):
            raise InputError(
                f"{spec.source}: polygon and corridor obstacles (vertical prisms) are not "
                "supported on 3D maps yet; use spheres"
            )
        bounds = None if spec.bounds is None else (spec.bounds.min, spec.bounds.max)
        limits = spec.altitude_limits
        z_limits = None if limits is None else (limits.min, limits.max)
        opts = spec.planner
        values: dict[str, Any] = {
            "turn_cost": opts.turn_cost,
            "max_turn_deg": opts.max_turn_deg,
            "time_limit": opts.time_limit,
            "ray_step_deg": opts.ray_step_deg,
            "max_depth": opts.max_depth,
        }
        values.update({k: v for k, v in overrides.items() if v is not None})
        keep = _blocks(spec)
        circles = [o for o in spec.obstacles if keep(o.height)]
        polygons = [p for p in spec.polygons if keep(p.height)]
        corridors = [c for c in spec.corridors if keep(c.height)]
        inflation = spec.inflation
        centers = (
            np.array([o.center for o in circles], dtype=float)
            if circles
            else np.zeros((0, spec.dim))
        )
        radii = np.array([o.radius for o in circles], dtype=float) + inflation
        ring = spec.bounds.polygon if spec.bounds is not None else None
        return cls(
            start=spec.start,
            goal=spec.goal,
            centers=centers,
            radii=radii.reshape(-1),
            bounds=bounds,
            z_limits=z_limits,
            labels=tuple(o.label for o in circles),
            polygons=tuple(np.array(p.vertices, dtype=float) for p in polygons),
            corridors=tuple(np.array(c.points, dtype=float) for c in corridors),
            corridor_widths=np.array([c.radius + inflation for c in corridors], dtype=float),
            workspace=None if ring is None else np.array(ring, dtype=float),
            inflation=inflation,
            polygon_labels=tuple(p.label for p in polygons),
            corridor_labels=tuple(c.label for c in corridors),
            dropped=dropped_note(spec),
            turn_radius=spec.vehicle.turn_radius,
            **values,
        )


def _blocks(spec: MapSpec) -> Callable[[float | None], bool]:
    """Whether an obstacle of a given height blocks a 2D map's flight altitude."""
    altitude = spec.altitude
    if spec.dim != 2 or altitude is None:
        return lambda height: True
    return lambda height: height is None or height + spec.inflation >= altitude


def dropped_note(spec: MapSpec) -> str:
    """'3 obstacles lower than the flight altitude (30 m) were dropped: ...' or ""."""
    keep = _blocks(spec)
    low = [o.label for o in spec.obstacles if not keep(o.height)]
    low += [p.label for p in spec.polygons if not keep(p.height)]
    low += [c.label for c in spec.corridors if not keep(c.height)]
    if not low:
        return ""
    named = ", ".join(low[:4]) + (", ..." if len(low) > 4 else "")
    what = "obstacle" if len(low) == 1 else "obstacles"
    verb = "was" if len(low) == 1 else "were"
    return (
        f"{len(low)} {what} lower than the flight altitude ({spec.altitude:g} m) {verb} "
        f"dropped (height + inflation {spec.inflation:g} m below it): {named}"
    )


@dataclass(frozen=True)
class PlanResult:
    """The outcome of one planner run. ``waypoints`` is empty when there is no path."""

    algorithm: str
    status: PlanStatus
    waypoints: tuple[Point, ...] = ()
    #: Certified lower bound on the cost of any valid path (0 when nothing is proven).
    lower_bound: float = 0.0
    time_s: float = 0.0
    #: Human-readable reason, e.g. why there is no path or why the search stopped.
    reason: str = ""
    #: Whether the search explored everything it set out to (thesis method: depth-limited).
    complete: bool = False
    turn_cost: float = 10.0
    stats: dict[str, Any] = field(default_factory=dict)
    #: The problem's turn radius (set by :func:`~mavmission.planning.dispatch.plan`): cost is
    #: then flown length + turn_cost x turns.
    turn_radius: float | None = None

    @property
    def found(self) -> bool:
        return len(self.waypoints) >= 2

    @property
    def flown_length(self) -> float:
        """Length of the path the vehicle flies (corners as arcs of ``turn_radius``)."""
        return flown_length(self.waypoints, self.turn_radius) if self.found else math.inf

    @property
    def length(self) -> float:
        return path_length(self.waypoints) if self.found else math.inf

    @property
    def turns(self) -> int:
        return max(0, len(self.waypoints) - 2)

    @property
    def cost(self) -> float:
        if not self.found:
            return math.inf
        if self.turn_radius:
            return self.flown_length + self.turn_cost * self.turns
        return path_cost(self.waypoints, self.turn_cost)

    @property
    def gap(self) -> float:
        """``cost / lower_bound`` (1.0 means proven optimal); inf when no bound is known."""
        if not self.found:
            return math.inf
        return self.cost / self.lower_bound if self.lower_bound > 0 else math.inf

    def to_json(self) -> dict[str, Any]:
        """The ``mavmission plan --json`` object."""
        if not self.found:
            return {
                "error": "no_path",
                "reason": self.reason,
                "status": self.status.value,
                "algorithm": self.algorithm,
                "lower_bound": _finite(self.lower_bound),
                "time_s": round(self.time_s, 4),
                "complete": self.complete,
            }
        return {
            "path": [list(p) for p in self.waypoints],
            "length": self.length,
            "turns": self.turns,
            "cost": self.cost,
            "lower_bound": _finite(self.lower_bound),
            "gap": _finite(self.gap),
            "algorithm": self.algorithm,
            "time_s": round(self.time_s, 4),
            "status": self.status.value,
            "complete": self.complete,
            "reason": self.reason,
        } | (
            {"turn_radius": self.turn_radius, "flown_length": self.flown_length}
            if self.turn_radius
            else {}
        )


def _finite(x: float) -> float | None:
    return x if math.isfinite(x) else None


def as_points(points: Sequence[Sequence[float]]) -> tuple[Point, ...]:
    return tuple(tuple(float(v) for v in p) for p in points)


def flown_polyline(
    waypoints: Sequence[Sequence[float]] | np.ndarray, radius: float, step_deg: float = 2.0
) -> np.ndarray:
    """The flown path of a fixed-wing polyline as dense points (for drawing): every shortened
    leg, then its corner's arc sampled every ``step_deg`` degrees."""
    legs, arcs = flown_pieces([tuple(float(v) for v in p) for p in waypoints], radius)
    by_vertex = {a.vertex: a for a in arcs}
    out: list[np.ndarray] = []
    for k, (a, b) in enumerate(legs):
        out.extend([a, b])
        arc = by_vertex.get(k + 1)
        if arc is not None:
            out.extend(arc.points(max(8, int(math.degrees(arc.angle) / step_deg))))
    return np.asarray(out, float)
