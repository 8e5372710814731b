"""Turn a planned local path into the MISSION_ITEM_INT lists PX4 or ArduPilot expects.

The mission is: takeoff (to ``mission.takeoff_altitude``; default the 2D flight
``altitude``, or the z of the path's first vertex in 3D), an optional DO_CHANGE_SPEED, one
NAV_WAYPOINT per path vertex after the start, then the end action (RTL, LAND at the goal, or
nothing). Flavours differ only in the home item: ArduPilot's list starts with home at seq 0
(the vehicle overwrites it with its real home), PX4's has no home item. Commands without a
position (DO_CHANGE_SPEED, RTL) use MAV_FRAME_MISSION on both, because PX4 refuses them in
a global frame. The geofence (exclusion circles for obstacles, an inclusion polygon for the
bounds) is a second line of defence the autopilot enforces in flight.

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
) -> Mission:
    """Mission for ``spec.vehicle.firmware`` flying ``path`` (local ENU, start and goal included).

    ``altitude_frame`` overrides ``spec.mission.altitude_frame`` ("relative" or "amsl").
    ``fence=False`` leaves the fence list empty. Raises ``ValueError`` when the path does
    not fit the map (wrong dimension, fewer than 2 vertices, not from start to goal).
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
                "check the RTL altitude or use end: land"
            )
    elif spec.mission.end == "land":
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
        fence_items = _fence(spec, points, warnings)
        capacity = FENCE_CAPACITY[spec.vehicle.firmware]
        if len(fence_items) > capacity:
            warnings.append(
                f"the geofence has {len(fence_items)} items but {spec.vehicle.firmware} usually "
                f"stores at most {capacity}; the vehicle may reject it (fly with --no-fence, or "
                "merge obstacles)"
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
    if firmware == "ardupilot":
        if mission.home is None:
            raise ValueError("cannot make an ArduPilot mission without a home position")
        lat, lon, alt = mission.home
        home = MissionItem(
            seq=0,
            frame=MavFrame.GLOBAL_INT,
            command=MavCmd.NAV_WAYPOINT,
            current=1,
            x=deg_to_e7(lat, limit=90.0),
            y=deg_to_e7(lon),
            z=alt,
        )
        shifted = [_shift_jump(it, +1).with_seq(it.seq + 1) for it in mission.items]
        items = (home, *shifted)
    else:
        rest = mission.items[1:]
        items = tuple(_shift_jump(it, -1).with_seq(it.seq - 1) for it in rest)
    return Mission(
        firmware=firmware,
        items=items,
        fence=mission.fence,
        rally=mission.rally,
        home=mission.home,
        altitude_frame=mission.altitude_frame,
        warnings=mission.warnings,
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
    for label, want, got in (("start", spec.start, points[0]), ("goal", spec.goal, points[-1])):
        if math.dist(want, got) > 1e-6:
            raise ValueError(
                f"path must begin at the start and end at the goal: {label} {want}, path has {got}"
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
    spec: MapSpec, points: Sequence[tuple[float, ...]], warnings: list[str]
) -> list[MissionItem]:
    """Bounds -> one inclusion polygon (first); obstacles -> exclusion circles (inflated)."""
    origin = spec.origin
    out: list[MissionItem] = []

    def vertex(e: float, n: float) -> tuple[int, int]:
        lat, lon, _ = enu_to_geodetic(e, n, 0.0, origin)
        return deg_to_e7(lat, limit=90.0), deg_to_e7(lon)

    if spec.bounds is not None:
        (x0, y0), (x1, y1) = spec.bounds.min[:2], spec.bounds.max[:2]
        corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
        for e, n in corners:
            x, y = vertex(e, n)
            out.append(
                MissionItem(
                    seq=0,
                    frame=MavFrame.GLOBAL_INT,
                    command=MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                    param1=float(len(corners)),
                    x=x,
                    y=y,
                    mission_type=MissionType.FENCE,
                )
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
    for ob, r, (lat, lon, _) in zip(spec.obstacles, radii, geo, strict=True):
        if ob.index in skip:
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
    return [it.with_seq(i) for i, it in enumerate(out)]
