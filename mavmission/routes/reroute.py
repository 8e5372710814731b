"""Reroute an existing mission around obstacles: keep every item, in order, and insert the
cheapest detour waypoints into each leg that crosses one.

Each crossing leg is planned as its own 2D problem (the leg's two stops, the obstacles that
block its altitude) with the selected algorithm, which minimises ``length + turn_cost x
turns`` and re-checks its path independently. The detour's waypoints go just before the
leg's destination item (after any DO_ items between the two stops, so they still apply),
at altitudes interpolated along the detour between the leg's end altitudes, written in the
destination's altitude frame, with its acceptance radius. DO_JUMP targets are renumbered
to the items they pointed at. RTL's straight line home is rerouted by waypoints that end
above home, before the RTL item. The rerouted mission is checked again, as written (degE7
positions, float altitudes), before it is handed back: it passes :func:`check_mission`.
A QGroundControl survey or corridor scan, which the reader expanded into its stored
waypoints, is rerouted through them like any other legs.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from mavmission.errors import MavmissionError, NoPathError
from mavmission.mission.build import FENCE_CAPACITY
from mavmission.mission.items import Mission, MissionItem, MissionType
from mavmission.mission.mavlink_enums import MavCmd, MavFrame, command_name
from mavmission.planning.dispatch import plan
from mavmission.planning.geometry import path_length
from mavmission.planning.problem import PlanResult, Problem
from mavmission.routes.check import LegReport, MissionCheck, Obstacles, check_mission
from mavmission.routes.legs import MissionLeg, MissionLegs, z_in_frame
from mavmission.routes.obstacles import World
from mavmission.world.geodesy import deg_to_e7, enu_to_geodetic

__all__ = ["QUANTISATION_ALLOWANCE_M", "ChangedLeg", "Reroute", "reroute_mission"]

#: Detours keep this much more than the clearance: positions are written as degE7 integers
#: (1.1 cm steps), so a detour planned to just touch the clearance could, once rounded,
#: come up to ~0.8 cm inside it.
QUANTISATION_ALLOWANCE_M = 0.05
_TERRAIN = frozenset({MavFrame.GLOBAL_TERRAIN_ALT, MavFrame.GLOBAL_TERRAIN_ALT_INT})


@dataclass(frozen=True)
class ChangedLeg:
    """A leg that crossed an obstacle and the detour now flown instead."""

    leg: MissionLeg
    obstacle: str
    #: The detour in local metres, from the leg's start to its end.
    path: tuple[tuple[float, ...], ...]
    #: Seqs of the inserted waypoints in the rerouted mission.
    added_seqs: tuple[int, ...]
    #: The leg's original straight length.
    straight: float
    turn_cost: float
    time_s: float

    @property
    def added(self) -> int:
        return len(self.added_seqs)

    @property
    def length(self) -> float:
        return path_length(self.path)

    @property
    def extra_length(self) -> float:
        return self.length - self.straight

    @property
    def extra_cost(self) -> float:
        """What the detour adds to ``length + turn_cost x turns`` (its inner vertices)."""
        return self.extra_length + self.turn_cost * max(0, len(self.path) - 2)

    def to_json(self) -> dict[str, Any]:
        return {
            "from_seq": self.leg.a.seq,
            "to_seq": self.leg.to_seq,
            "kind": self.leg.kind,
            "obstacle": self.obstacle,
            "added_waypoints": self.added,
            "added_seqs": list(self.added_seqs),
            "straight_length": round(self.straight, 3),
            "length": round(self.length, 3),
            "extra_length": round(self.extra_length, 3),
            "extra_cost": round(self.extra_cost, 3),
            "path": [[round(v, 3) for v in p] for p in self.path],
            "time_s": round(self.time_s, 4),
        }


@dataclass(frozen=True)
class Reroute:
    """The rerouted mission, what changed, and the checks before and after."""

    original: Mission
    mission: Mission
    changed: tuple[ChangedLeg, ...]
    before: MissionCheck
    after: MissionCheck
    time_s: float
    fence_added: int = 0
    warnings: tuple[str, ...] = ()

    @property
    def extra_length(self) -> float:
        return sum(c.extra_length for c in self.changed)

    @property
    def extra_cost(self) -> float:
        return sum(c.extra_cost for c in self.changed)

    def to_json(self) -> dict[str, Any]:
        return {
            "ok": self.after.ok,
            "items_before": len(self.original.items),
            "items_after": len(self.mission.items),
            "changed_legs": [c.to_json() for c in self.changed],
            "added_waypoints": sum(c.added for c in self.changed),
            "extra_length": round(self.extra_length, 3),
            "extra_cost": round(self.extra_cost, 3),
            "fence_added": self.fence_added,
            "time_s": round(self.time_s, 4),
            "warnings": list(self.warnings),
            "check_before": self.before.to_json(),
        }


def reroute_mission(
    mission: Mission,
    world: World,
    *,
    algorithm: str = "optimal",
    fence: bool = False,
    turn_cost: float | None = None,
    time_limit: float | None = None,
) -> Reroute:
    """Reroute every leg of ``mission`` that crosses an obstacle of ``world``.

    Raises :class:`NoPathError` (exit 3) naming the item's seq when a stop lies inside an
    obstacle, a loiter circle cuts one, or a leg has no detour. ``fence`` adds the
    obstacles the mission does not fly over to the geofence as exclusion circles.
    """
    t0 = time.perf_counter()
    before = check_mission(mission, world)
    if before.findings:
        raise NoPathError(f"{before.findings[0].message}; move the item (nothing was written)")
    legs = before.stops
    obstacles = Obstacles(world)
    inserts: dict[int, list[MissionItem]] = {}
    planned: list[tuple[LegReport, PlanResult, float]] = []
    for report in before.crossing:
        t_leg = time.perf_counter()
        result = _detour(world, obstacles, report, algorithm, turn_cost, time_limit)
        planned.append((report, result, time.perf_counter() - t_leg))
        inserts[report.leg.insert_at] = _waypoints(mission, legs, world, report.leg, result)
    items, new_seq = _merged(mission, inserts)
    by_old_seq = {mission.items[i].seq: s for i, s in new_seq.items()}
    # A survey's waypoints stay its waypoints: detours inside it become part of it, the
    # detour into its first waypoint belongs to the leg before it.
    complexes = tuple(
        replace(c, first_seq=by_old_seq[c.first_seq], last_seq=by_old_seq[c.last_seq])
        for c in mission.complex_items
    )
    rerouted = replace(mission, items=tuple(items), complex_items=complexes)
    changed = []
    for report, result, seconds in planned:
        first = new_seq[report.leg.insert_at] - len(inserts[report.leg.insert_at])
        added = tuple(range(first, new_seq[report.leg.insert_at]))
        changed.append(
            ChangedLeg(
                report.leg,
                report.obstacle or "",
                tuple(result.waypoints),
                added,
                report.length,
                result.turn_cost,
                seconds,
            )
        )
    warnings: list[str] = []
    fence_added = 0
    if fence:
        rerouted, fence_added = _with_fence(rerouted, world, obstacles, warnings)
    after = check_mission(rerouted, world)
    if not after.ok:
        bad = after.crossing[0] if after.crossing else None
        what = bad.leg.name if bad is not None else after.findings[0].message
        raise MavmissionError(
            f"internal error: the rerouted mission fails its own check ({what}); nothing "
            "was written"
        )
    return Reroute(
        mission,
        rerouted,
        tuple(changed),
        before,
        after,
        time.perf_counter() - t0,
        fence_added,
        tuple(warnings),
    )


def _detour(
    world: World,
    obstacles: Obstacles,
    report: LegReport,
    algorithm: str,
    turn_cost: float | None,
    time_limit: float | None,
) -> PlanResult:
    """Plan the leg around the obstacles that block its altitude, with the allowance for
    degE7 rounding unless an end of the leg is closer than that to an obstacle."""
    leg = report.leg
    h = leg.lowest
    spec = world.spec
    a, b = leg.a.xy, leg.b.xy
    allowance = QUANTISATION_ALLOWANCE_M
    if any(obstacles.segment(p, p, h)[1] <= allowance for p in (a, b)):
        allowance = 0.0
    box = spec.bounds
    bounds = None
    if box is not None and box.polygon is None and box.contains(a) and box.contains(b):
        bounds = (box.min, box.max)
    circles = obstacles.blocking(h, "circle")
    polygons = obstacles.blocking(h, "polygon").tolist()
    corridors = obstacles.blocking(h, "corridor").tolist()
    opts = spec.planner
    problem = Problem(
        start=a,
        goal=b,
        centers=obstacles.centers[circles],
        radii=obstacles.radii[circles] + allowance,
        bounds=bounds,
        turn_cost=opts.turn_cost if turn_cost is None else turn_cost,
        max_turn_deg=opts.max_turn_deg,
        time_limit=opts.time_limit if time_limit is None else time_limit,
        ray_step_deg=opts.ray_step_deg,
        max_depth=opts.max_depth,
        labels=tuple(obstacles.labels[int(i)] for i in circles),
        polygons=tuple(obstacles.polygons[k] for k in polygons),
        corridors=tuple(obstacles.corridors[k] for k in corridors),
        corridor_widths=np.array([obstacles.corridor_widths[k] for k in corridors]) + allowance,
        inflation=world.clearance + allowance,
        polygon_labels=tuple(obstacles.polygon_labels[k] for k in polygons),
        corridor_labels=tuple(obstacles.corridor_labels[k] for k in corridors),
    )
    result = plan(problem, algorithm)
    if not result.found:
        raise NoPathError(
            f"{leg.name} ({command_name(leg.a.command)} -> "
            f"{'home' if leg.kind == 'rtl' else command_name(leg.b.command)}) crosses "
            f"{report.obstacle} and cannot be rerouted: {result.reason or result.status.value}"
            "; nothing was written",
            result.to_json(),
        )
    return result


def _waypoints(
    mission: Mission, legs: MissionLegs, world: World, leg: MissionLeg, result: PlanResult
) -> list[MissionItem]:
    """The detour's inner vertices (and home, for RTL) as NAV_WAYPOINT items."""
    path = result.waypoints
    vertices = path[1:] if leg.kind == "rtl" else path[1:-1]
    total = path_length(path)
    along = [0.0, *itertools.accumulate(math.dist(p, q) for p, q in itertools.pairwise(path))]
    a_item = mission.items[leg.a.index]
    b_item = mission.items[leg.b.index] if leg.kind == "leg" else a_item
    frame = b_item.frame
    acceptance = b_item.param2 if b_item.command == MavCmd.NAV_WAYPOINT else 0.0
    if math.isnan(acceptance):
        acceptance = 0.0
    origin = world.origin
    out = []
    for k, p in enumerate(vertices, start=1):
        t = along[k] / total if total > 0 else 0.0
        if frame in _TERRAIN or leg.height_a is None or leg.height_b is None:
            if a_item.frame != frame or frame not in _TERRAIN:
                raise NoPathError(
                    f"{leg.name}: the leg changes altitude frame between terrain-relative and "
                    f"another frame ({a_item.frame} -> {frame}); cannot place its detour "
                    "altitudes; nothing was written"
                )
            z_b = a_item.z if leg.kind == "rtl" else b_item.z
            z = a_item.z + t * (z_b - a_item.z)
            up = 0.0
        else:
            up = leg.height_a + t * (leg.height_b - leg.height_a)
            z = z_in_frame(up, frame, legs.home_amsl, origin)
        lat, lon, _ = enu_to_geodetic(p[0], p[1], up, origin)
        out.append(
            MissionItem(
                seq=0,
                frame=frame,
                command=MavCmd.NAV_WAYPOINT,
                param2=acceptance,
                param4=math.nan,
                x=deg_to_e7(lat, limit=90.0),
                y=deg_to_e7(lon),
                z=round(z, 6),
            )
        )
    return out


def _merged(
    mission: Mission, inserts: dict[int, list[MissionItem]]
) -> tuple[list[MissionItem], dict[int, int]]:
    """Items with the detours inserted, renumbered; ``new_seq`` maps old index -> new seq."""
    out: list[MissionItem] = []
    new_seq: dict[int, int] = {}
    for index, item in enumerate(mission.items):
        out.extend(inserts.get(index, ()))
        new_seq[index] = len(out)
        out.append(item)
    by_old_seq = {mission.items[i].seq: s for i, s in new_seq.items()}
    renumbered = []
    for seq, item in enumerate(out):
        p1 = item.param1
        if item.command == MavCmd.DO_JUMP and math.isfinite(p1) and p1 == int(p1):
            target = by_old_seq.get(int(item.param1))
            if target is not None:
                item = replace(item, param1=float(target))
        renumbered.append(item.with_seq(seq))
    return renumbered, new_seq


def _with_fence(
    mission: Mission, world: World, obstacles: Obstacles, warnings: list[str]
) -> tuple[Mission, int]:
    """Add an exclusion zone for every obstacle the mission does not fly over: a circle per
    circle, an exclusion polygon per polygon (its own vertices: it covers the obstacle and
    lies inside the inflated outline) and per corridor (the tightest outer polygon inside
    its inflation, :func:`~mavmission.mission.fence.corridor_ring`).

    A fence zone is a column from the ground up: an obstacle lower than a leg that passes
    over it would be a fence breach on the planned route, so it is left out (and said).
    """
    legs = check_mission(mission, world).stops
    flown_over: set[int] = set()
    for leg in legs.legs:
        for i in _footprints(obstacles, [leg.a.xy, leg.b.xy]):
            flown_over.add(i)
    for stop in legs.stops:
        flown_over.update(_footprints(obstacles, [stop.xy, stop.xy]))
    spec = world.spec
    added = []
    skipped = []
    present = {(it.command, it.x, it.y, it.param1) for it in mission.fence}
    for i, ob in enumerate(spec.obstacles):
        if i in flown_over:
            skipped.append(ob.label)
            continue
        lat, lon, _ = enu_to_geodetic(ob.center[0], ob.center[1], 0.0, world.origin)
        circle = MissionItem(
            seq=0,
            frame=MavFrame.GLOBAL_INT,
            command=MavCmd.NAV_FENCE_CIRCLE_EXCLUSION,
            param1=round(float(obstacles.radii[i]), 6),
            x=deg_to_e7(lat, limit=90.0),
            y=deg_to_e7(lon),
            mission_type=MissionType.FENCE,
        )
        if (circle.command, circle.x, circle.y, circle.param1) not in present:
            added.append(circle)  # a circle the fence already has is not added twice
    added.extend(_zone_items(mission, world, legs, skipped))
    if skipped:
        warnings.append(
            f"{len(skipped)} obstacle(s) left out of the geofence because the mission flies "
            f"over them (a fence zone is a full-height column); first: {skipped[0]}"
        )
    fence = [*mission.fence, *added]
    capacity = FENCE_CAPACITY.get(mission.firmware)
    if capacity is not None and len(fence) > capacity:
        warnings.append(
            f"the geofence has {len(fence)} items but {mission.firmware} usually stores at "
            f"most {capacity}; the vehicle may reject it"
        )
    numbered = tuple(dataclasses.replace(it, seq=i) for i, it in enumerate(fence))
    return replace(mission, fence=numbered), len(added)


def _zone_items(
    mission: Mission, world: World, legs: MissionLegs, skipped: list[str]
) -> list[MissionItem]:
    """Exclusion polygons (5002) for the polygons and corridors the mission does not fly
    over; those it flies over are named in ``skipped``."""
    spec = world.spec
    if not spec.polygons and not spec.corridors:
        return []
    import shapely

    from mavmission.mission.fence import corridor_ring
    from mavmission.world.geodesy import enu_to_geodetic_many

    tracks: list[shapely.Geometry] = [shapely.LineString([leg.a.xy, leg.b.xy]) for leg in legs.legs]
    tracks += [shapely.Point(stop.xy) for stop in legs.stops]
    ground = shapely.GeometryCollection(tracks)
    rings: list[tuple[tuple[float, float], ...]] = []
    present: set[tuple[tuple[int, int], ...]] = set()
    polygon_items = [
        it for it in mission.fence if it.command == MavCmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION
    ]
    at = 0
    while at < len(polygon_items):  # the fence's own polygons, vertex count in param1
        count = max(1, int(polygon_items[at].param1))
        present.add(tuple((it.x, it.y) for it in polygon_items[at : at + count]))
        at += count
    for poly in spec.polygons:
        if ground.distance(shapely.Polygon(poly.vertices)) <= world.clearance:
            skipped.append(poly.label)
        else:
            rings.append(tuple(poly.vertices))
    for corridor in spec.corridors:
        line = shapely.LineString(corridor.points)
        if ground.distance(line) <= corridor.radius + world.clearance:
            skipped.append(corridor.label)
            continue
        ring = corridor_ring(corridor.points, corridor.radius, world.clearance)
        if ring is None:
            skipped.append(f"{corridor.label} (no fence polygon fits inside its clearance)")
        else:
            rings.append(ring)
    out: list[MissionItem] = []
    for ring in rings:
        geo = enu_to_geodetic_many(
            [v[0] for v in ring], [v[1] for v in ring], np.zeros(len(ring)), world.origin
        )
        items = [
            MissionItem(
                seq=0,
                frame=MavFrame.GLOBAL_INT,
                command=MavCmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
                param1=float(len(ring)),
                x=deg_to_e7(lat, limit=90.0),
                y=deg_to_e7(lon),
                mission_type=MissionType.FENCE,
            )
            for lat, lon, _ in geo
        ]
        if tuple((it.x, it.y) for it in items) not in present:
            out.extend(items)  # a zone the fence already has is not added twice
    return out


def _footprints(obstacles: Obstacles, segment: list[tuple[float, float]]) -> list[int]:
    """Obstacles whose inflated footprint the segment's ground track enters."""
    if len(obstacles.radii) == 0:
        return []
    a, b = np.asarray(segment[0], float), np.asarray(segment[1], float)
    d = b - a
    dd = float(d @ d)
    rel = obstacles.centers - a
    t = np.zeros(len(rel)) if dd == 0.0 else np.clip(rel @ d / dd, 0.0, 1.0)
    gap = np.hypot(*(obstacles.centers - (a + t[:, None] * d)).T) - obstacles.radii
    return [int(i) for i in np.nonzero(gap < 0.0)[0]]
