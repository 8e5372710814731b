"""A mission's legs in local metres: what the vehicle flies between its position items.

A *stop* is a position item (takeoff, waypoint, loiters, land, spline waypoint, VTOL takeoff
and land) converted to local east/north metres around the world's origin (pymap3d, at the
item's own altitude, as :func:`~mavmission.mission.build.build_mission` places its
waypoints) with its altitude above the origin. A *leg* joins consecutive stops in list
order; items without a position (DO_ commands, speed changes, DO_JUMP) are skipped, and so
are the legs a DO_JUMP implies. ``NAV_RETURN_TO_LAUNCH`` implies one more leg, from the last
stop straight to home.

Altitudes: AMSL frames (0/5) are metres above sea level; relative frames (3/6) are above
home, whose AMSL altitude is the mission's planned home (ArduPilot: item 0), else assumed to
be the origin's. Terrain frames (10/11) have no known altitude: every obstacle blocks them.
A leg into a landing flies at the altitude it starts at (the vehicle descends at the end);
takeoffs and landings are columns down to the ground. An item at latitude and longitude
0/0 is where the vehicle already is (ArduPilot's rule): the previous stop, or home.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mavmission.errors import InputError
from mavmission.mission.items import Mission, MissionItem
from mavmission.mission.mavlink_enums import GLOBAL_FRAMES, MavCmd, MavFrame, command_name
from mavmission.world.geodesy import e7_to_deg, geodetic_to_enu
from mavmission.world.mapfile import Origin

__all__ = [
    "COLUMN_COMMANDS",
    "LOITER_RADIUS_PARAM",
    "POSITION_COMMANDS",
    "MissionLeg",
    "MissionLegs",
    "Stop",
    "mission_legs",
]

POSITION_COMMANDS = frozenset(
    {
        MavCmd.NAV_WAYPOINT,
        MavCmd.NAV_LOITER_UNLIM,
        MavCmd.NAV_LOITER_TURNS,
        MavCmd.NAV_LOITER_TIME,
        MavCmd.NAV_LAND,
        MavCmd.NAV_TAKEOFF,
        MavCmd.NAV_LOITER_TO_ALT,
        MavCmd.NAV_SPLINE_WAYPOINT,
        MavCmd.NAV_VTOL_TAKEOFF,
        MavCmd.NAV_VTOL_LAND,
    }
)
#: Takeoffs and landings: the vehicle climbs or descends vertically at the point.
COLUMN_COMMANDS = frozenset(
    {MavCmd.NAV_TAKEOFF, MavCmd.NAV_LAND, MavCmd.NAV_VTOL_TAKEOFF, MavCmd.NAV_VTOL_LAND}
)
LAND_COMMANDS = frozenset({MavCmd.NAV_LAND, MavCmd.NAV_VTOL_LAND})
#: Loiter commands and which param (1-based) holds the loiter radius (sign = direction).
LOITER_RADIUS_PARAM = {
    MavCmd.NAV_LOITER_UNLIM: 3,
    MavCmd.NAV_LOITER_TURNS: 3,
    MavCmd.NAV_LOITER_TIME: 3,
    MavCmd.NAV_LOITER_TO_ALT: 2,
}
_AMSL = frozenset({MavFrame.GLOBAL, MavFrame.GLOBAL_INT})
_RELATIVE = frozenset({MavFrame.GLOBAL_RELATIVE_ALT, MavFrame.GLOBAL_RELATIVE_ALT_INT})
_TERRAIN = frozenset({MavFrame.GLOBAL_TERRAIN_ALT, MavFrame.GLOBAL_TERRAIN_ALT_INT})


@dataclass(frozen=True)
class Stop:
    """A position item in local metres (or home, for the leg RTL implies)."""

    #: Index in ``mission.items`` (-1 for home).
    index: int
    seq: int
    command: int
    frame: int
    xy: tuple[float, float]
    #: Metres above the origin; None when unknown (terrain frames).
    height: float | None
    #: Why the position is not the item's own: "" or e.g. "at the previous position (0/0)".
    implied: str = ""

    @property
    def name(self) -> str:
        return "home" if self.index < 0 else f"seq {self.seq}"

    @property
    def ground_height(self) -> float | None:
        """The lowest altitude the vehicle has at this stop: 0 for takeoffs and landings."""
        return 0.0 if self.command in COLUMN_COMMANDS else self.height


@dataclass(frozen=True)
class MissionLeg:
    """The straight line the vehicle flies from stop ``a`` to stop ``b``."""

    a: Stop
    b: Stop
    #: Altitudes above the origin at both ends (a leg into a landing stays at ``a``'s).
    height_a: float | None
    height_b: float | None
    #: Index in ``mission.items`` before which detour waypoints go (the RTL item for RTL).
    insert_at: int
    #: "leg" or "rtl" (the straight line RTL flies home).
    kind: str = "leg"
    #: Seq of the RTL item, for kind "rtl".
    rtl_seq: int = -1

    @property
    def name(self) -> str:
        if self.kind == "rtl":
            return f"seq {self.a.seq} -> home (RTL, seq {self.rtl_seq})"
        return f"seq {self.a.seq} -> seq {self.b.seq}"

    @property
    def lowest(self) -> float | None:
        """The lowest altitude along the leg above the origin; None when unknown."""
        if self.height_a is None or self.height_b is None:
            return None
        return min(self.height_a, self.height_b)

    @property
    def to_seq(self) -> int:
        return self.rtl_seq if self.kind == "rtl" else self.b.seq


@dataclass(frozen=True)
class MissionLegs:
    stops: tuple[Stop, ...]
    legs: tuple[MissionLeg, ...]
    home: Stop | None
    #: What was assumed (home altitude unknown, terrain frames, 0/0 positions, ...).
    notes: tuple[str, ...]
    #: AMSL altitude of home used for relative frames.
    home_amsl: float


def mission_legs(mission: Mission, origin: Origin) -> MissionLegs:
    """The stops and legs of ``mission`` around ``origin`` (see the module docstring)."""
    notes: list[str] = []
    home_amsl, home_latlon = _home(mission, origin, notes)
    home: Stop | None = None
    if home_latlon is not None:
        e, n, _ = geodetic_to_enu(home_latlon[0], home_latlon[1], home_amsl, origin)
        home = Stop(
            -1, -1, MavCmd.NAV_WAYPOINT, MavFrame.GLOBAL_INT, (e, n), home_amsl - origin.alt
        )
    first = 1 if mission.firmware == "ardupilot" and mission.items else 0
    stops: list[Stop] = []
    legs: list[MissionLeg] = []
    previous: Stop | None = None
    terrain: list[int] = []
    zeros: list[int] = []
    for index in range(first, len(mission.items)):
        item = mission.items[index]
        if item.command == MavCmd.NAV_RETURN_TO_LAUNCH:
            if previous is not None and home is not None:
                h = previous.height if previous.command not in LAND_COMMANDS else 0.0
                legs.append(MissionLeg(previous, home, h, h, index, "rtl", item.seq))
            elif previous is not None:
                notes.append(
                    f"seq {item.seq}: RTL's way home is not checked: the mission has no home"
                )
            previous = None  # the vehicle is home (landed); nothing flies on from here
            continue
        if item.command not in POSITION_COMMANDS:
            continue
        stop = _stop(index, item, origin, home_amsl, previous, home)
        if stop is None:
            continue
        if item.frame in _TERRAIN or item.above_terrain is not None:
            terrain.append(item.seq)
        if stop.implied:
            zeros.append(item.seq)
        stops.append(stop)
        if previous is not None:
            ha = 0.0 if previous.command in LAND_COMMANDS else previous.height
            hb = ha if item.command in LAND_COMMANDS else stop.height
            legs.append(MissionLeg(previous, stop, ha, hb, index))
        previous = stop
    if terrain:
        notes.append(
            f"items {terrain} fly terrain-relative altitudes (unknown here): every obstacle "
            "blocks their legs, whatever its height"
        )
    if zeros:
        notes.append(
            f"items {zeros} have latitude/longitude 0/0: taken as where the vehicle already is"
        )
    return MissionLegs(tuple(stops), tuple(legs), home, tuple(notes), home_amsl)


def _home(
    mission: Mission, origin: Origin, notes: list[str]
) -> tuple[float, tuple[float, float] | None]:
    """Home's AMSL altitude (for relative frames) and its latitude/longitude, if known."""
    if mission.home is not None:
        lat, lon, alt = mission.home
        if math.isnan(alt):  # a file's home of unknown altitude (e.g. a frame-3 WPL home row)
            notes.append(
                "the home altitude is unknown: relative altitudes are taken above the origin "
                f"({origin.alt:g} m AMSL)"
            )
            return origin.alt, (lat, lon)
        return alt, (lat, lon)
    if mission.firmware == "ardupilot" and mission.items:
        it = mission.items[0]
        if it.frame in GLOBAL_FRAMES and (it.x, it.y) != (0, 0):
            return it.z, (e7_to_deg(it.x), e7_to_deg(it.y))
    notes.append(
        f"the mission has no home: relative altitudes are taken above the origin "
        f"({origin.alt:g} m AMSL)"
    )
    return origin.alt, None


def _stop(
    index: int,
    item: MissionItem,
    origin: Origin,
    home_amsl: float,
    previous: Stop | None,
    home: Stop | None,
) -> Stop | None:
    height = height_above_origin(item, home_amsl, origin)
    if item.frame not in GLOBAL_FRAMES or (item.x, item.y) == (0, 0):
        where = previous or home
        if where is None:
            return None
        return Stop(
            index,
            item.seq,
            item.command,
            item.frame,
            where.xy,
            height,
            f"at the previous position ({'0/0' if item.frame in GLOBAL_FRAMES else 'no frame'})",
        )
    lat, lon = e7_to_deg(item.x), e7_to_deg(item.y)
    amsl = origin.alt + (height if height is not None else 0.0)
    e, n, _ = geodetic_to_enu(lat, lon, amsl, origin)
    if not (abs(e) < 1e7 and abs(n) < 1e7):  # pragma: no cover - pymap3d keeps finite
        raise InputError(
            f"seq {item.seq} ({command_name(item.command)}): position is not usable here"
        )
    return Stop(index, item.seq, item.command, item.frame, (e, n), height)


def height_above_origin(item: MissionItem, home_amsl: float, origin: Origin) -> float | None:
    """The item's altitude in metres above the origin; None for terrain (or no) frames."""
    if math.isnan(item.z):  # QGC "calculated above terrain", not computed yet
        return None
    if item.frame in _AMSL:
        return item.z - origin.alt
    if item.frame in _RELATIVE:
        return item.z + home_amsl - origin.alt
    return None


def z_in_frame(height: float, frame: int, home_amsl: float, origin: Origin) -> float:
    """An altitude above the origin written in ``frame`` (AMSL or relative to home)."""
    if frame in _AMSL:
        return height + origin.alt
    if frame in _RELATIVE:
        return height + origin.alt - home_amsl
    raise ValueError(f"frame {frame} has no altitude we can convert to")
