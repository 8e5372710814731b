"""Turn a planned local path into the MISSION_ITEM_INT lists PX4 or ArduPilot expects.

The mission is: takeoff (to ``mission.takeoff_altitude``; default the 2D flight
``altitude``, or the z of the path's first vertex in 3D), an optional DO_CHANGE_SPEED, one
NAV_WAYPOINT per path vertex after the start, then the end action (RTL, LAND at the goal,
LAND at the start after the planned way home for ``return``, or nothing). Flavours differ
only in the home item: ArduPilot's list starts with home at seq 0 (the vehicle overwrites
it with its real home), PX4's has no home item. Commands without a
position (DO_CHANGE_SPEED, RTL) use MAV_FRAME_MISSION on both, because PX4 refuses them in
a global frame. The geofence (exclusion circles for circles, exclusion polygons for polygons
and corridors, an inclusion polygon for the bounds) is a second line of defence the
autopilot enforces in flight; no fence zone reaches outside its inflated obstacle, so the
planned path never breaches one.

Altitudes: 2D maps fly at the map's ``altitude`` above home. 3D vertices are converted
exactly (pymap3d), so z is the WGS84 height of the planned point above the origin's
height; this includes the earth's curvature (d²/2R: 5 mm at 250 m, 20 cm at 1.6 km).
Home is the start position at the origin's altitude.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from mavmission.mission.items import Mission, MissionItem, MissionType
from mavmission.mission.mavlink_enums import GLOBAL_FRAMES, MavCmd, MavFrame
from mavmission.world.geodesy import deg_to_e7, e7_to_deg, enu_to_geodetic, enu_to_geodetic_many
from mavmission.world.mapfile import ALTITUDE_FRAMES, MapSpec

__all__ = [
    "FENCE_CAPACITY",
    "SPEED_TYPE_GROUND",
    "build_mission",
    "flavour_warnings",
    "home_item",
    "mission_frame",
    "planned_home",
    "retarget",
]

#: Fence items a flavour usually stores. PX4: 64 fence points in dataman by default (the
#: figure given in issue 4). ArduPilot: ``AC_PolyFence_loader::max_items()`` is the fence
#: storage size / 8 bytes, "84 items on PixHawk" (its own comment); circles use more bytes.
FENCE_CAPACITY = {"px4": 64, "ardupilot": 84}

#: DO_CHANGE_SPEED param1: 1 = ground speed (what QGC uses for multirotors).
SPEED_TYPE_GROUND = 1.0

_NAN = math.nan


def mission_frame(altitude_frame: str) -> int:
    """Wire frame for positional items: relative -> GLOBAL_RELATIVE_ALT_INT, amsl -> GLOBAL_INT."""
    if altitude_frame == "relative":
        return int(MavFrame.GLOBAL_RELATIVE_ALT_INT)
    if altitude_frame == "amsl":
        return int(MavFrame.GLOBAL_INT)
    raise ValueError(
        f"altitude frame must be one of {', '.join(ALTITUDE_FRAMES)}, got {altitude_frame!r}"
    )


def build_mission(
    spec: MapSpec,
    path: Sequence[Sequence[float]],
    *,
    fence: bool = True,
    altitude_frame: str | None = None,
    fence_simplify: bool = False,
) -> Mission:
    """Mission for ``spec.vehicle.firmware`` flying ``path`` (local ENU, start and goal included).

    ``altitude_frame`` overrides ``spec.mission.altitude_frame`` ("relative" or "amsl").
    ``fence=False`` leaves the fence list empty; ``fence_simplify`` merges and simplifies the
    polygon fences to fit a vehicle's storage (:mod:`mavmission.mission.fence`). Raises
    ``ValueError`` when the path does not fit the map (wrong dimension, fewer than 2
    vertices, not from start to goal).
    """
    points = _check_path(spec, path)
    frame_name = spec.mission.altitude_frame if altitude_frame is None else altitude_frame
    frame = mission_frame(frame_name)
    origin = spec.origin
    amsl = frame_name == "amsl"
    warnings: list[str] = []

    def altitude_of(p: tuple[float, ...]) -> float:
        """z above home for a path vertex (see the module docstring)."""
        if spec.dim == 2:
            assert spec.altitude is not None
            return spec.altitude
        # Rounded to 1 µm (float32 on the wire keeps ~4 µm at 60 m) so that .plan and WPL
        # (6 decimals) hold the same value.
        return round(enu_to_geodetic(p[0], p[1], p[2], origin)[2] - origin.alt, 6)

    def latlon(p: Sequence[float], up: float) -> tuple[int, int]:
        lat, lon, _ = enu_to_geodetic(p[0], p[1], up, origin)
        return deg_to_e7(lat, limit=90.0), deg_to_e7(lon)

    def z_of(rel: float) -> float:
        return origin.alt + rel if amsl else rel

    start, goal = points[0], points[-1]
    home_x, home_y = latlon(start, 0.0)
    home = (home_x / 1e7, home_y / 1e7, origin.alt)

    items: list[MissionItem] = []
    if spec.vehicle.firmware == "ardupilot":
        items.append(
            MissionItem(
                seq=0,
                frame=MavFrame.GLOBAL_INT,
                command=MavCmd.NAV_WAYPOINT,
                current=1,
                x=home_x,
                y=home_y,
                z=origin.alt,
            )
        )

    first_alt = altitude_of(start)
    takeoff_alt = (
        spec.mission.takeoff_altitude if spec.mission.takeoff_altitude is not None else first_alt
    )
    if spec.dim == 3 and abs(takeoff_alt - first_alt) > 0.01:
        warnings.append(
            f"takeoff altitude {takeoff_alt:g} m differs from the start's z ({first_alt:.2f} m): "
            "the climb or descent from the takeoff point to the first waypoint is not a "
            "planned segment"
        )
    # Take off straight up from home, land straight down from the last waypoint: the same
    # degE7 position, whatever the altitude.
    items.append(
        MissionItem(
            seq=0,
            frame=frame,
            command=MavCmd.NAV_TAKEOFF,
            param4=_NAN,
            x=home_x,
            y=home_y,
            z=z_of(takeoff_alt),
        )
    )
    if spec.mission.speed is not None:
        items.append(
            MissionItem(
                seq=0,
                frame=MavFrame.MISSION,
                command=MavCmd.DO_CHANGE_SPEED,
                param1=SPEED_TYPE_GROUND,
                param2=spec.mission.speed,
                param3=-1.0,
            )
        )
    accept = corner_acceptance(points, spec.mission.acceptance_radius, spec.vehicle.turn_radius)
    for p, radius in zip(points[1:], accept[1:], strict=True):
        rel = altitude_of(p)
        x, y = latlon(p, rel if spec.dim == 2 else p[2])
        items.append(
            MissionItem(
                seq=0,
                frame=frame,
                command=MavCmd.NAV_WAYPOINT,
                param2=radius,
                param4=_NAN,
                x=x,
                y=y,
                z=z_of(rel),
            )
        )
    if spec.mission.end == "rtl":
        items.append(
            MissionItem(seq=0, frame=MavFrame.MISSION, command=MavCmd.NAV_RETURN_TO_LAUNCH)
        )
        crossed = _crossed_footprints(spec, [start, goal])
        if crossed:
            warnings.append(
                f"end action RTL flies straight from the goal back to home; that line passes "
                f"over {len(crossed)} obstacle(s) (first: {spec.obstacles[crossed[0]].label}); "
                "use end: return (a planned way home around the obstacles, landing at the "
                "start), check the RTL altitude, or use end: land"
            )
    elif spec.mission.end in ("land", "return"):
        x, y = items[-1].x, items[-1].y
        items.append(
            MissionItem(
                seq=0,
                frame=frame,
                command=MavCmd.NAV_LAND,
                param4=_NAN,
                x=x,
                y=y,
                z=z_of(0.0),
            )
        )
    items = [it.with_seq(i) for i, it in enumerate(items)]

    fence_items: list[MissionItem] = []
    if fence:
        fence_items = _fence(spec, points, warnings, fence_simplify)
        capacity = FENCE_CAPACITY[spec.vehicle.firmware]
        if len(fence_items) > capacity:
            polygons = sum(
                1 for it in fence_items if it.command == MavCmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION
            )
            hint = "" if fence_simplify or not polygons else ", try --fence-simplify"
            warnings.append(
                f"the geofence has {len(fence_items)} items ({polygons} polygon vertices) but "
                f"{spec.vehicle.firmware} usually stores at most {capacity}; the vehicle may "
                f"reject it (fly with --no-fence{hint}, or merge obstacles)"
            )

    return Mission(
        firmware=spec.vehicle.firmware,
        items=tuple(items),
        fence=tuple(fence_items),
        home=home,
        altitude_frame=frame_name,
        warnings=tuple(warnings),
    )


def retarget(mission: Mission, firmware: str) -> Mission:
    """The same mission for another flavour: add or drop ArduPilot's seq-0 home item.

    DO_JUMP targets (param1, a wire seq) move with the items they point at.
    """
    if firmware not in ("px4", "ardupilot"):
        raise ValueError(f"firmware must be px4 or ardupilot, got {firmware!r}")
    if firmware == mission.firmware:
        return mission
    if firmware == "ardupilot" and not mission.items:
        items: tuple[MissionItem, ...] = ()
        delta = 0
    elif firmware == "ardupilot":
        if mission.home is None:
            raise ValueError("cannot make an ArduPilot mission without a home position")
        shifted = [_shift_jump(it, +1).with_seq(it.seq + 1) for it in mission.items]
        items = (home_item(mission.home), *shifted)
        delta = +1
    else:
        rest = mission.items[1:]
        items = tuple(_shift_jump(it, -1).with_seq(it.seq - 1) for it in rest)
        delta = -1
    return Mission(
        firmware=firmware,
        items=items,
        fence=mission.fence,
        rally=mission.rally,
        home=mission.home,
        altitude_frame=mission.altitude_frame,
        warnings=mission.warnings,
        complex_items=tuple(c.shifted(delta) for c in mission.complex_items),
    )


def home_item(home: tuple[float, float, float]) -> MissionItem:
    """ArduPilot's seq-0 item for a planned home.

    A home whose altitude is unknown (NaN) becomes "0 m above home" (frame 6), which is true
    by definition and is what Mission Planner and ArduPilot's own files write in that case.
    """
    lat, lon, alt = home
    unknown = math.isnan(alt)
    return MissionItem(
        seq=0,
        frame=MavFrame.GLOBAL_RELATIVE_ALT_INT if unknown else MavFrame.GLOBAL_INT,
        command=MavCmd.NAV_WAYPOINT,
        current=1,
        x=deg_to_e7(lat, limit=90.0),
        y=deg_to_e7(lon),
        z=0.0 if unknown else alt,
    )


#: Commands PX4 accepts in a global frame (``parse_mavlink_mission_item``); any other command
#: must use MAV_FRAME_MISSION or PX4 answers MAV_MISSION_UNSUPPORTED.
_PX4_GLOBAL_OK = frozenset(
    {
        16,
        17,
        18,
        19,
        21,
        22,
        31,
        80,
        84,
        85,
        195,
        201,
        211,
        400,
        4501,
        5000,
        5001,
        5002,
        5003,
        5004,
        5100,
    }
)
_TERRAIN = frozenset({MavFrame.GLOBAL_TERRAIN_ALT, MavFrame.GLOBAL_TERRAIN_ALT_INT})


def flavour_warnings(mission: Mission) -> tuple[str, ...]:
    """What the flavour's autopilot is known to refuse in this (typically imported) mission.

    PX4 rejects terrain frames (MAV_MISSION_UNSUPPORTED_FRAME) and commands without a
    position sent in a global frame (MAV_MISSION_UNSUPPORTED), as Mission Planner writes
    DO_CHANGE_SPEED. Items are reported, not changed.
    """
    if mission.firmware != "px4":
        return ()
    out = []
    terrain = [it.seq for it in mission.items if it.frame in _TERRAIN]
    if terrain:
        out.append(f"PX4 rejects terrain-following frames; items {terrain} use one")
    wrong = [
        it.seq
        for it in mission.items
        if it.frame in GLOBAL_FRAMES and it.command not in _PX4_GLOBAL_OK
    ]
    if wrong:
        out.append(
            f"PX4 answers MAV_MISSION_UNSUPPORTED to items {wrong}: their commands take no "
            "position and need frame 2 (MAV_FRAME_MISSION)"
        )
    return tuple(out)


def planned_home(mission: Mission) -> tuple[float, float, float]:
    """Home for files: ``mission.home``, else ArduPilot's seq-0 item, else the first position.

    A PX4 mission downloaded from a vehicle has no home; files still need one, so the first
    global item's latitude/longitude with altitude 0 stands in.
    """
    if mission.home is not None:
        return mission.home
    if mission.firmware == "ardupilot" and mission.items:
        home = mission.items[0]
        return (e7_to_deg(home.x), e7_to_deg(home.y), home.z)
    for it in mission.items:
        if it.frame in GLOBAL_FRAMES:
            return (e7_to_deg(it.x), e7_to_deg(it.y), 0.0)
    return (0.0, 0.0, 0.0)


def corner_acceptance(
    points: Sequence[Sequence[float]], acceptance: float, turn_radius: float | None
) -> list[float]:
    """Acceptance radius per path vertex: ``acceptance``, raised at each corner to its tangent
    length ``R tan(theta / 2)`` (fixed-wing), so that the autopilot switches to the next leg
    where the planned arc begins. Rounded up to the centimetre (the planned arc then starts
    inside the radius)."""
    if not turn_radius:
        return [acceptance] * len(points)
    from mavmission.planning.geometry import tangent_lengths

    out = [acceptance] * len(points)
    for k, t in enumerate(tangent_lengths(points, turn_radius)):
        if 0 < k < len(points) - 1 and math.isfinite(t):
            out[k] = max(acceptance, math.ceil(t * 100.0) / 100.0)
    return out


def _shift_jump(item: MissionItem, delta: int) -> MissionItem:
    if item.command != MavCmd.DO_JUMP:
        return item
    return replace(item, param1=item.param1 + delta)


def _check_path(spec: MapSpec, path: Sequence[Sequence[float]]) -> list[tuple[float, ...]]:
    points = [tuple(float(v) for v in p) for p in path]
    if len(points) < 2:
        raise ValueError(f"a path needs at least start and goal, got {len(points)} vertices")
    for i, p in enumerate(points):
        if len(p) != spec.dim:
            raise ValueError(f"path vertex {i} has {len(p)} coordinates; the map is {spec.dim}D")
        if not all(math.isfinite(v) for v in p):
            raise ValueError(f"path vertex {i} is not finite: {p}")
    home = spec.mission.end == "return"
    end = ("start (end: return)", spec.start) if home else ("goal", spec.goal)
    for label, want, got in (("start", spec.start, points[0]), (*end, points[-1])):
        if math.dist(want, got) > 1e-6:
            where = "the start" if home else "the goal"
            raise ValueError(
                f"path must begin at the start and end at {where}: {label} {want}, path has {got}"
            )
    return points


def _crossed_footprints(spec: MapSpec, points: Sequence[Sequence[float]]) -> list[int]:
    """Obstacles whose horizontal footprint (inflated) the polyline's ground track enters."""
    if not spec.obstacles:
        return []
    centers = spec.centers()[:, :2]
    radii = spec.inflated_radii()
    hit: set[int] = set()
    for a, b in itertools.pairwise(points):
        a2, b2 = np.asarray(a[:2], float), np.asarray(b[:2], float)
        d = b2 - a2
        dd = float(d @ d)
        rel = centers - a2
        t = np.zeros(len(radii)) if dd == 0.0 else np.clip(rel @ d / dd, 0.0, 1.0)
        gap = np.sqrt(((centers - (a2 + t[:, None] * d)) ** 2).sum(axis=1)) - radii
        hit.update(int(i) for i in np.nonzero(gap <= 0.0)[0])
    return sorted(hit)


def _fence(
    spec: MapSpec,
    points: Sequence[tuple[float, ...]],
    warnings: list[str],
    simplify: bool = False,
) -> list[MissionItem]:
    """Bounds -> one inclusion polygon (first); polygons and corridors -> exclusion polygons
    (see :mod:`mavmission.mission.fence`); circles -> exclusion circles (inflated)."""
    origin = spec.origin
    out: list[MissionItem] = []

    def polygon_items(rings: Sequence[Sequence[tuple[float, float]]], command: int) -> None:
        flat = [v for ring in rings for v in ring]
        geo = enu_to_geodetic_many(
            [v[0] for v in flat], [v[1] for v in flat], np.zeros(len(flat)), origin
        )
        at = 0
        for ring in rings:
            for lat, lon, _ in geo[at : at + len(ring)]:
                out.append(
                    MissionItem(
                        seq=0,
                        frame=MavFrame.GLOBAL_INT,
                        command=command,
                        param1=float(len(ring)),
                        x=deg_to_e7(lat, limit=90.0),
                        y=deg_to_e7(lon),
                        mission_type=MissionType.FENCE,
                    )
                )
            at += len(ring)

    if spec.bounds is not None:
        if spec.bounds.polygon is not None:
            ring: Sequence[tuple[float, float]] = spec.bounds.polygon
        else:
            (x0, y0), (x1, y1) = spec.bounds.min[:2], spec.bounds.max[:2]
            ring = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
        polygon_items([ring], MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION)
    low: list[str] = []
    if spec.polygons or spec.corridors:
        polygon_items(
            _exclusion_rings(spec, points, warnings, low, simplify),
            MavCmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
        )
    skipped: list[int] = []
    if spec.dim == 3:
        # A fence circle is a column from the ground up: a 3D path may pass over or under a
        # sphere, so fencing it would trigger a breach on the planned route.
        takeoff_column = [points[0], points[0]]
        skipped = sorted(
            set(_crossed_footprints(spec, points)) | set(_crossed_footprints(spec, takeoff_column))
        )
    radii = spec.inflated_radii() if spec.obstacles else np.zeros(0)
    skip = set(skipped)
    centers = spec.centers()
    geo = enu_to_geodetic_many(centers[:, 0], centers[:, 1], np.zeros(len(radii)), origin)
    for k, (ob, r, (lat, lon, _)) in enumerate(zip(spec.obstacles, radii, geo, strict=True)):
        if k in skip:
            continue
        if spec.flies_over(ob.height):
            low.append(ob.label)
            continue
        x, y = deg_to_e7(lat, limit=90.0), deg_to_e7(lon)
        out.append(
            MissionItem(
                seq=0,
                frame=MavFrame.GLOBAL_INT,
                command=MavCmd.NAV_FENCE_CIRCLE_EXCLUSION,
                param1=round(float(r), 6),
                x=x,
                y=y,
                mission_type=MissionType.FENCE,
            )
        )
    if skipped:
        warnings.append(
            f"{len(skipped)} sphere(s) left out of the geofence because the planned route "
            f"passes over or under them (a fence circle is a full-height column); first: "
            f"{spec.obstacles[skipped[0]].label}"
        )
    if low:
        warnings.append(
            f"{len(low)} obstacle(s) lower than the flight altitude (height + inflation below "
            f"{spec.altitude:g} m) left out of the geofence, which is a full-height column; "
            f"first: {low[0]}"
        )
    return [it.with_seq(i) for i, it in enumerate(out)]


def _exclusion_rings(
    spec: MapSpec,
    points: Sequence[tuple[float, ...]],
    warnings: list[str],
    low: list[str],
    simplify: bool,
) -> list[tuple[tuple[float, float], ...]]:
    """Exclusion polygons for the map's polygons and corridors, each covering its obstacle
    and inside its inflated outline (so the planned path never breaches one)."""
    import shapely

    from mavmission.mission.fence import Shape, exact_zone, simplify_zones

    shapes: list[Shape] = []
    for poly in spec.polygons:
        if spec.flies_over(poly.height):
            low.append(poly.label)
        else:
            shapes.append((poly.vertices, 0.0, poly.label))
    for cor in spec.corridors:
        if spec.flies_over(cor.height):
            low.append(cor.label)
        else:
            shapes.append((cor.points, cor.radius, cor.label))
    if simplify:
        zones = simplify_zones(shapes, spec.inflation)
    else:
        zones = []
        unfenced = []
        for shape in shapes:
            exact = exact_zone(shape, spec.inflation)
            zones.extend(exact)
            if not exact:
                unfenced.append(shape[2])
        if unfenced:
            warnings.append(
                f"{len(unfenced)} corridor(s) left out of the geofence: no polygon fits between "
                f"the corridor and its inflated outline at inflation {spec.inflation:g} m "
                f"(first: {unfenced[0]}); raise the safety margin to fence them"
            )
    track = shapely.LineString([p[:2] for p in points])
    # Only zones whose boxes a leg's box meets can be crossed (an STRtree query per leg).
    boxes = [
        shapely.box(
            min(v[0] for v in z.ring),
            min(v[1] for v in z.ring),
            max(v[0] for v in z.ring),
            max(v[1] for v in z.ring),
        )
        for z in zones
    ]
    legs = [shapely.LineString([a[:2], b[:2]]) for a, b in itertools.pairwise(points)]
    near = set(shapely.STRtree(boxes).query(legs)[1].tolist()) if boxes else set()
    rings = []
    for k, zone in enumerate(zones):
        if k in near and shapely.Polygon(zone.ring).buffer(-1e-6).intersects(track):
            warnings.append(
                f"the planned path crosses the fence polygon of {zone.labels[0]}; left out of "
                "the geofence so the vehicle does not breach it on its own route"
            )
            continue
        rings.append(zone.ring)
    return rings
