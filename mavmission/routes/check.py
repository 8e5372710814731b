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

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from mavmission.mission.items import Mission
from mavmission.mission.mavlink_enums import command_name
from mavmission.planning.geometry import CHECK_SLACK_M, check_path, segments_min_clearance
from mavmission.routes.legs import LOITER_RADIUS_PARAM, MissionLeg, MissionLegs, Stop, mission_legs
from mavmission.routes.obstacles import World

__all__ = ["Finding", "LegReport", "MissionCheck", "Obstacles", "check_mission"]


class Obstacles:
    """The world's obstacles as arrays, and which of them block a given altitude."""

    def __init__(self, world: World) -> None:
        spec = world.spec
        self.world = world
        self.centers = spec.centers()[:, :2] if spec.obstacles else np.zeros((0, 2))
        self.radii = spec.inflated_radii() if spec.obstacles else np.zeros(0)
        self.tops = np.array(
            [math.inf if o.height is None else o.height for o in spec.obstacles], dtype=float
        )
        self.labels = tuple(o.label for o in spec.obstacles)

    def blocking(self, height: float | None) -> np.ndarray:
        """Indices of the obstacles that block a vehicle at ``height`` above the origin
        (all of them when the height is unknown)."""
        if height is None:
            return np.arange(len(self.radii))
        return np.nonzero(self.tops + self.world.clearance >= height)[0]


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
            "obstacle_count": len(self.world.spec.obstacles),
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
    idx = obstacles.blocking(leg.lowest)
    path = [leg.a.xy, leg.b.xy]
    length = math.dist(*path)
    if len(idx) == 0:
        return LegReport(leg, length, math.inf, None, True)
    centers, radii = obstacles.centers[idx], obstacles.radii[idx]
    verdict = check_path(path, centers, radii)
    gap, j = segments_min_clearance(path[0], path[1], centers, radii)
    k = verdict.obstacle if not verdict.ok and verdict.obstacle >= 0 else j
    return LegReport(leg, length, gap, obstacles.labels[int(idx[k])], verdict.ok)


def _check_stop(obstacles: Obstacles, stop: Stop) -> list[Finding]:
    if stop.implied:
        return []  # the same place as the stop before, already checked there
    idx = obstacles.blocking(stop.ground_height)
    if len(idx) == 0:
        return []
    gap, j = segments_min_clearance(stop.xy, stop.xy, obstacles.centers[idx], obstacles.radii[idx])
    if gap >= -CHECK_SLACK_M:
        return []
    label = obstacles.labels[int(idx[j])]
    column = " (its column down to the ground)" if stop.ground_height == 0.0 else ""
    return [
        Finding(
            "inside",
            stop.seq,
            label,
            gap,
            f"seq {stop.seq} ({command_name(stop.command)}){column} lies {-gap:.2f} m inside "
            f"{label} (clearance {obstacles.world.clearance:g} m included)",
        )
    ]


def _check_loiter(obstacles: Obstacles, stop: Stop, radius: float) -> list[Finding]:
    """The ring of ``radius`` around the stop against each blocking disc: the ring's gap to a
    disc of inflated radius R at distance d is ``|d - radius| - R``."""
    idx = obstacles.blocking(stop.height)
    if len(idx) == 0:
        return []
    d = np.hypot(*(obstacles.centers[idx] - np.asarray(stop.xy)).T)
    gaps = np.abs(d - radius) - obstacles.radii[idx]
    j = int(np.argmin(gaps))
    if gaps[j] >= -CHECK_SLACK_M:
        return []
    label = obstacles.labels[int(idx[j])]
    return [
        Finding(
            "loiter",
            stop.seq,
            label,
            float(gaps[j]),
            f"seq {stop.seq} ({command_name(stop.command)}): the loiter circle of radius "
            f"{radius:g} m cuts {label} by {-float(gaps[j]):.2f} m",
        )
    ]


def _finite(x: float) -> float | None:
    return round(x, 3) if math.isfinite(x) else None
