"""Check an existing mission against obstacles: every leg, every stop, every loiter circle.

A leg is checked in 2D against the footprints of the obstacles that reach its altitude: an
obstacle with a ``height`` blocks a leg when ``height + clearance`` is at or above the
leg's lowest altitude (the rule the planner uses for a 2D map's flight altitude); one
without a height blocks every leg. The verdict on each leg comes from the planner's
independent checker (:func:`~mavmission.planning.geometry.check_path`), exact, no sampling.
Stops inside an obstacle (takeoffs and landings down to the ground) and loiter circles (the
ring of the item's radius param) that come closer than the clearance are findings of their
own. See ``docs/routes.md``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mavmission.mission.items import Mission
from mavmission.mission.mavlink_enums import command_name
from mavmission.planning.geometry import CHECK_SLACK_M, check_path, segments_min_clearance
from mavmission.routes.legs import LOITER_RADIUS_PARAM, MissionLeg, MissionLegs, Stop, mission_legs
from mavmission.routes.obstacles import World
from mavmission.world.obstacles import Vertex, point_polygon_distance, point_segment_distance

__all__ = ["Finding", "LegReport", "MissionCheck", "Obstacles", "check_mission"]


class Obstacles:
    """The world's obstacles (circles, polygons, corridors) and which block an altitude.

    Every verdict goes through the planner's independent checker
    (:func:`~mavmission.planning.geometry.check_path`), one obstacle kind at a time so that
    the nearest obstacle can be named.
    """

    def __init__(self, world: World) -> None:
        spec = world.spec
        self.world = world
        self.clearance = world.clearance
        self.centers = spec.centers()[:, :2] if spec.obstacles else np.zeros((0, 2))
        self.radii = spec.inflated_radii() if spec.obstacles else np.zeros(0)
        self.labels = tuple(o.label for o in spec.obstacles)
        self.polygons = [np.array(p.vertices, dtype=float) for p in spec.polygons]
        self.polygon_vertices = [p.vertices for p in spec.polygons]
        self.polygon_labels = tuple(p.label for p in spec.polygons)
        self.corridors = [np.array(c.points, dtype=float) for c in spec.corridors]
        self.corridor_widths = np.array([c.radius for c in spec.corridors]) + self.clearance
        self.corridor_labels = tuple(c.label for c in spec.corridors)
        self.corridor_points = [c.points for c in spec.corridors]
        self._boxes = {"polygon": _boxes(self.polygons), "corridor": _boxes(self.corridors)}
        self._tops = {
            "circle": _tops(spec.obstacles),
            "polygon": _tops(spec.polygons),
            "corridor": _tops(spec.corridors),
        }

    def _nearest_first(
        self, kind: str, height: float | None, a: Sequence[float], b: Sequence[float]
    ) -> list[tuple[int, float]]:
        """The blocking polygons or corridors with a lower bound on their gap to a-b (the
        distance between bounding boxes, less the clearance), smallest bound first: a city's
        footprints are not each checked against every leg."""
        idx = self.blocking(height, kind)
        if len(idx) == 0:
            return []
        boxes = self._boxes[kind][idx]
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        dx = np.maximum(0.0, np.maximum(boxes[:, 0] - hi[0], lo[0] - boxes[:, 2]))
        dy = np.maximum(0.0, np.maximum(boxes[:, 1] - hi[1], lo[1] - boxes[:, 3]))
        pad = self.clearance if kind == "polygon" else self.corridor_widths[idx]
        # Also: the box's centre's distance to the segment, less its half diagonal (tighter
        # for the long diagonal legs whose own box holds half a city).
        centre = 0.5 * (boxes[:, :2] + boxes[:, 2:])
        half = 0.5 * np.hypot(boxes[:, 2] - boxes[:, 0], boxes[:, 3] - boxes[:, 1])
        av, d = np.asarray(a, float), np.asarray(b, float) - np.asarray(a, float)
        dd = float(d @ d)
        t = np.zeros(len(idx)) if dd == 0.0 else np.clip((centre - av) @ d / dd, 0.0, 1.0)
        to_centre = np.hypot(*(centre - (av + t[:, None] * d)).T)
        bounds = np.maximum(np.hypot(dx, dy), to_centre - half) - pad
        order = np.argsort(bounds, kind="stable")
        return [(int(idx[i]), float(bounds[i])) for i in order]

    @property
    def count(self) -> int:
        return len(self.radii) + len(self.polygons) + len(self.corridors)

    def blocking(self, height: float | None, kind: str = "circle") -> np.ndarray:
        """Indices of the obstacles of ``kind`` that block a vehicle at ``height`` above the
        origin (all of them when the height is unknown)."""
        tops = self._tops[kind]
        if height is None:
            return np.arange(len(tops))
        return np.nonzero(tops + self.clearance >= height)[0]

    def segment(
        self, a: Sequence[float], b: Sequence[float], height: float | None
    ) -> tuple[bool, float, str | None]:
        """Whether a-b keeps the clearance from every obstacle blocking ``height``, its
        smallest gap, and the obstacle with that gap (None when nothing blocks)."""
        path = [tuple(a), tuple(b)]
        ok, best, nearest = True, math.inf, None
        idx = self.blocking(height, "circle")
        if len(idx):
            centers, radii = self.centers[idx], self.radii[idx]
            verdict = check_path(path, centers, radii)
            gap, j = segments_min_clearance(path[0], path[1], centers, radii)
            ok = verdict.ok
            best, nearest = gap, self.labels[int(idx[j])]
        none = np.zeros((0, 2)), np.zeros(0)
        for k, bound in self._nearest_first("polygon", height, a, b):
            if bound >= best:
                break  # its gap is at least the bound: neither nearer nor crossing
            verdict = check_path(path, *none, polygons=[self.polygons[k]], inflation=self.clearance)
            gap = verdict.clearance if verdict.ok else min(verdict.clearance, -CHECK_SLACK_M * 2)
            ok = ok and verdict.ok
            if gap < best:
                best, nearest = gap, self.polygon_labels[k]
        for k, bound in self._nearest_first("corridor", height, a, b):
            if bound >= best:
                break
            verdict = check_path(
                path,
                *none,
                corridors=[self.corridors[k]],
                corridor_widths=self.corridor_widths[k : k + 1],
            )
            gap = verdict.clearance if verdict.ok else min(verdict.clearance, -CHECK_SLACK_M * 2)
            ok = ok and verdict.ok
            if gap < best:
                best, nearest = gap, self.corridor_labels[k]
        return ok, best, nearest

    def ring(
        self, center: Sequence[float], radius: float, height: float | None
    ) -> tuple[float, str | None]:
        """The smallest gap between the circle of ``radius`` around ``center`` and a
        blocking obstacle. A connected region at distances [lo, hi] from the centre (after
        inflation) meets the ring exactly when lo <= radius <= hi."""
        c = np.asarray(center, float)
        best, nearest = math.inf, None
        idx = self.blocking(height, "circle")
        if len(idx):
            d = np.hypot(*(self.centers[idx] - c).T)
            gaps = np.abs(d - radius) - self.radii[idx]
            j = int(np.argmin(gaps))
            best, nearest = float(gaps[j]), self.labels[int(idx[j])]
        for k in self.blocking(height, "polygon").tolist():
            ring = self.polygons[k]
            lo = point_polygon_distance(center, self.polygon_vertices[k]) - self.clearance
            hi = float(np.hypot(*(ring - c).T).max()) + self.clearance
            gap = max(lo - radius, radius - hi)
            if gap < best:
                best, nearest = gap, self.polygon_labels[k]
        for k in self.blocking(height, "corridor").tolist():
            line, width = self.corridors[k], float(self.corridor_widths[k])
            points = self.corridor_points[k]
            near = min(point_segment_distance(center, p, q) for p, q in _pieces(points))
            lo = near - width
            hi = float(np.hypot(*(line - c).T).max()) + width
            gap = max(lo - radius, radius - hi)
            if gap < best:
                best, nearest = gap, self.corridor_labels[k]
        return best, nearest


def _pieces(points: Sequence[tuple[float, float]]) -> list[tuple[Vertex, Vertex]]:
    """A polyline's segments (a single point is a segment of length 0)."""
    if len(points) == 1:
        return [(points[0], points[0])]
    return list(itertools.pairwise(points))


def _boxes(shapes: Sequence[np.ndarray]) -> np.ndarray:
    """(n, 4) bounding boxes (min x, min y, max x, max y)."""
    if not shapes:
        return np.zeros((0, 4))
    return np.array([[*s.min(axis=0), *s.max(axis=0)] for s in shapes], dtype=float)


def _tops(obstacles: Sequence[Any]) -> np.ndarray:
    return np.array(
        [math.inf if o.height is None else o.height for o in obstacles], dtype=float
    ).reshape(-1)


@dataclass(frozen=True)
class LegReport:
    """One leg's verdict: its smallest clearance to a blocking obstacle and which one."""

    leg: MissionLeg
    length: float
    clearance: float
    obstacle: str | None
    ok: bool

    def to_json(self, mission: Mission) -> dict[str, Any]:
        a, b = self.leg.a, self.leg.b
        return {
            "from_seq": a.seq,
            "to_seq": self.leg.to_seq,
            "kind": self.leg.kind,
            "from": command_name(a.command),
            "to": "home" if self.leg.kind == "rtl" else command_name(b.command),
            "length": round(self.length, 3),
            "clearance": _finite(self.clearance),
            "obstacle": self.obstacle,
            "ok": self.ok,
        }


@dataclass(frozen=True)
class Finding:
    """A stop inside an obstacle ("inside") or a loiter circle that cuts one ("loiter")."""

    kind: str
    seq: int
    obstacle: str
    clearance: float
    message: str

    def to_json(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "seq": self.seq,
            "obstacle": self.obstacle,
            "clearance": round(self.clearance, 3),
            "message": self.message,
        }


@dataclass(frozen=True)
class MissionCheck:
    """Everything :func:`check_mission` found; ``ok`` when nothing crosses."""

    mission: Mission
    world: World
    legs: tuple[LegReport, ...]
    findings: tuple[Finding, ...]
    notes: tuple[str, ...]
    stops: MissionLegs

    @property
    def crossing(self) -> tuple[LegReport, ...]:
        return tuple(r for r in self.legs if not r.ok)

    @property
    def ok(self) -> bool:
        return not self.crossing and not self.findings

    def to_json(self) -> dict[str, Any]:
        return {
            "ok": self.ok,
            "obstacles": list(self.world.sources),
            "obstacle_count": Obstacles(self.world).count,
            "clearance": self.world.clearance,
            "origin": {
                "lat": self.world.origin.lat,
                "lon": self.world.origin.lon,
                "alt": self.world.origin.alt,
                "from": self.world.origin_from,
            },
            "items": len(self.mission.items),
            "legs": [r.to_json(self.mission) for r in self.legs],
            "crossing": len(self.crossing),
            "findings": [f.to_json() for f in self.findings],
            "notes": list(self.notes),
        }


def check_mission(mission: Mission, world: World) -> MissionCheck:
    """Check every leg, stop and loiter circle of ``mission`` against ``world``."""
    obstacles = Obstacles(world)
    legs = mission_legs(mission, world.origin)
    reports = tuple(_check_leg(obstacles, leg) for leg in legs.legs)
    findings: list[Finding] = []
    notes = list(legs.notes)
    for stop in legs.stops:
        findings.extend(_check_stop(obstacles, stop))
        item = mission.items[stop.index]
        param = LOITER_RADIUS_PARAM.get(item.command)  # type: ignore[call-overload]
        if param is None:
            continue
        radius = abs(item.params[param - 1])
        if not math.isfinite(radius) or radius == 0.0:
            notes.append(
                f"seq {stop.seq} ({command_name(item.command)}): loiter radius 0 (the "
                "autopilot's default, unknown here): checked as a point"
            )
            continue
        findings.extend(_check_loiter(obstacles, stop, radius))
    return MissionCheck(mission, world, reports, tuple(findings), tuple(notes), legs)


def _check_leg(obstacles: Obstacles, leg: MissionLeg) -> LegReport:
    length = math.dist(leg.a.xy, leg.b.xy)
    ok, gap, nearest = obstacles.segment(leg.a.xy, leg.b.xy, leg.lowest)
    return LegReport(leg, length, gap, nearest, ok)


def _check_stop(obstacles: Obstacles, stop: Stop) -> list[Finding]:
    if stop.implied:
        return []  # the same place as the stop before, already checked there
    ok, gap, label = obstacles.segment(stop.xy, stop.xy, stop.ground_height)
    if ok or label is None:
        return []
    column = " (its column down to the ground)" if stop.ground_height == 0.0 else ""
    return [
        Finding(
            "inside",
            stop.seq,
            label,
            gap,
            f"seq {stop.seq} ({command_name(stop.command)}){column} lies {-gap:.2f} m inside "
            f"{label} (clearance {obstacles.clearance:g} m included)",
        )
    ]


def _check_loiter(obstacles: Obstacles, stop: Stop, radius: float) -> list[Finding]:
    gap, label = obstacles.ring(stop.xy, radius, stop.height)
    if gap >= -CHECK_SLACK_M or label is None:
        return []
    return [
        Finding(
            "loiter",
            stop.seq,
            label,
            gap,
            f"seq {stop.seq} ({command_name(stop.command)}): the loiter circle of radius "
            f"{radius:g} m cuts {label} by {-gap:.2f} m",
        )
    ]


def _finite(x: float) -> float | None:
    return round(x, 3) if math.isfinite(x) else None
