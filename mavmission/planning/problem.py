"""What a planner is given and what it returns; no MAVLink, no geodesy.

A :class:`Problem` holds *inflated* obstacles (radius + vehicle radius + safety margin) as
numpy arrays so that planners can index thousands of them without Python loops. A
:class:`PlanResult` is returned for every outcome, "no path" included: expected failures are
values, not exceptions (as in OMPL's ``PlannerStatus``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import numpy as np

from mavmission.errors import InputError
from mavmission.planning.geometry import path_cost, path_length
from mavmission.world.mapfile import MapSpec

__all__ = ["PLANNING_MARGIN_M", "PlanResult", "PlanStatus", "Point", "Problem"]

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
    """A planning problem in local metres (2D circles or 3D spheres)."""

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

    @property
    def dim(self) -> int:
        return len(self.start)

    def label(self, i: int) -> str:
        return self.labels[i] if i < len(self.labels) else f"obstacles[{i}]"

    @classmethod
    def from_map(cls, spec: MapSpec, **overrides: Any) -> Problem:
        """Build the problem a map describes; ``overrides`` replace planner options."""
        if spec.polygons or spec.corridors or (spec.bounds and spec.bounds.polygon):
            kind = "a polygon workspace" if not (spec.polygons or spec.corridors) else "polygon"
            raise InputError(
                f"{spec.source}: {kind} obstacles are read and validated, but the planners "
                "do not plan around them yet; use circles for now"
                if kind == "polygon"
                else f"{spec.source}: bounds.polygon ({kind}) is read and validated, but the "
                "planners do not plan inside it yet; use bounds {min, max} for now"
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
        return cls(
            start=spec.start,
            goal=spec.goal,
            centers=spec.centers(),
            radii=spec.inflated_radii(),
            bounds=bounds,
            z_limits=z_limits,
            labels=tuple(o.label for o in spec.obstacles),
            **values,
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

    @property
    def found(self) -> bool:
        return len(self.waypoints) >= 2

    @property
    def length(self) -> float:
        return path_length(self.waypoints) if self.found else math.inf

    @property
    def turns(self) -> int:
        return max(0, len(self.waypoints) - 2)

    @property
    def cost(self) -> float:
        return path_cost(self.waypoints, self.turn_cost) if self.found else math.inf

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
        }


def _finite(x: float) -> float | None:
    return x if math.isfinite(x) else None


def as_points(points: Sequence[Sequence[float]]) -> tuple[Point, ...]:
    return tuple(tuple(float(v) for v in p) for p in points)
