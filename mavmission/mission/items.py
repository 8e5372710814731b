"""The raw MISSION_ITEM_INT item that the mission builder, the file formats and the link share.

Fields are exactly the wire fields (x/y are latitude/longitude in degE7 for global frames),
so that what is written to a file, sent on the wire and read back can be compared field by
field. Parameters may be NaN ("unset", e.g. yaw); :meth:`MissionItem.same_as` treats NaN as
equal to NaN, which plain ``==`` on floats does not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from enum import IntEnum

__all__ = ["WIRE_FIELDS", "ComplexItem", "Mission", "MissionItem", "MissionType", "local_xy"]


class MissionType(IntEnum):
    """MAV_MISSION_TYPE: the three lists a vehicle holds."""

    MISSION = 0
    FENCE = 1
    RALLY = 2


@dataclass(frozen=True)
class MissionItem:
    """One MISSION_ITEM_INT (message 73) without the target ids."""

    seq: int
    frame: int
    command: int
    current: int = 0
    autocontinue: int = 1
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    mission_type: int = MissionType.MISSION
    #: File-only annotation, not a wire field (ignored by :meth:`same_as`): QGroundControl's
    #: "calculated above terrain" altitude mode (``AltitudeMode`` 3) keeps the height above
    #: the terrain here; ``z`` is then the AMSL altitude QGC computed from terrain data, or
    #: NaN while it has not computed it (such an item cannot be flown or written to WPL).
    above_terrain: float | None = None
    #: File-only annotation, not a wire field: params 5 and 6 of an item in a non-global
    #: frame as a file wrote them, when they are not whole numbers (or NaN). ``x``/``y``
    #: hold them rounded, as MISSION_ITEM_INT carries them; file writers use these.
    file_xy: tuple[float, float] | None = None

    @property
    def params(self) -> tuple[float, float, float, float]:
        return (self.param1, self.param2, self.param3, self.param4)

    def with_seq(self, seq: int) -> MissionItem:
        return replace(self, seq=seq)

    @property
    def terrain_pending(self) -> bool:
        """A "calculated above terrain" item whose AMSL altitude is not computed yet."""
        return self.above_terrain is not None and math.isnan(self.z)

    def same_as(
        self, other: MissionItem, *, z_tol: float = 0.0, ignore_current: bool = False
    ) -> bool:
        """Field-by-field equality with NaN == NaN and float32 wire rounding allowed in z."""
        if (self.seq, self.frame, self.command, self.x, self.y, self.mission_type) != (
            other.seq,
            other.frame,
            other.command,
            other.x,
            other.y,
            other.mission_type,
        ):
            return False
        if not ignore_current and self.current != other.current:
            return False
        if self.autocontinue != other.autocontinue:
            return False
        for a, b in zip(self.params, other.params, strict=True):
            if not _float_eq(a, b, 0.0):
                return False
        return _float_eq(self.z, other.z, z_tol)

    def differences(self, other: MissionItem) -> list[str]:
        """Names and values of the fields that differ, for readable verification diffs."""
        out = []
        for name in WIRE_FIELDS:
            a, b = getattr(self, name), getattr(other, name)
            if isinstance(a, float) or isinstance(b, float):
                if not _float_eq(float(a), float(b), 0.0):
                    out.append(f"{name}: {a!r} != {b!r}")
            elif a != b:
                out.append(f"{name}: {a!r} != {b!r}")
        return out


#: The MISSION_ITEM_INT fields of :class:`MissionItem`; the others are file annotations.
WIRE_FIELDS = (
    "seq",
    "frame",
    "command",
    "current",
    "autocontinue",
    "param1",
    "param2",
    "param3",
    "param4",
    "x",
    "y",
    "z",
    "mission_type",
)


def local_xy(xs: float, ys: float) -> tuple[int, int, tuple[float, float] | None]:
    """x/y of a non-global item from a file's params 5/6: rounded for the wire (NaN as 0),
    and the file's values when rounding changed them (see ``MissionItem.file_xy``)."""
    x = 0 if math.isnan(xs) else round(xs)
    y = 0 if math.isnan(ys) else round(ys)
    exact = x == xs and y == ys
    return x, y, None if exact else (xs, ys)


def _float_eq(a: float, b: float, tol: float) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return a == b or abs(a - b) <= tol


@dataclass(frozen=True)
class ComplexItem:
    """A QGroundControl complex item (survey, corridor scan) that a file expanded into items.

    ``first_seq``..``last_seq`` are the seqs of the stored waypoints it became; ``boundary``
    is its polygon (survey) or polyline (corridor scan) as (lat, lon) degrees, kept so that
    ``show`` can say where the survey is.
    """

    kind: str
    first_seq: int
    last_seq: int
    boundary: tuple[tuple[float, float], ...] = ()

    def shifted(self, delta: int) -> ComplexItem:
        return replace(self, first_seq=self.first_seq + delta, last_seq=self.last_seq + delta)


@dataclass(frozen=True)
class Mission:
    """Everything one vehicle gets: the mission, fence and rally lists, as on the wire.

    ``items`` is exactly the MISSION list for ``firmware``: for ArduPilot seq 0 is the home
    item (which the vehicle overwrites), for PX4 there is no home item. ``home`` is the
    planned home position (lat deg, lon deg, alt m AMSL) that files record separately; its
    altitude is NaN when the file did not say it (a WPL home row in a relative frame, a .plan
    home altitude of null).
    """

    firmware: str
    items: tuple[MissionItem, ...] = ()
    fence: tuple[MissionItem, ...] = ()
    rally: tuple[MissionItem, ...] = ()
    home: tuple[float, float, float] | None = None
    #: "relative" (MAV_FRAME_GLOBAL_RELATIVE_ALT_INT) or "amsl" (MAV_FRAME_GLOBAL_INT).
    altitude_frame: str = "relative"
    #: Things a pilot should know (e.g. the fence exceeds the flavour's usual capacity).
    warnings: tuple[str, ...] = ()
    #: Complex items (surveys) that a .plan file held, now expanded into ``items``.
    complex_items: tuple[ComplexItem, ...] = ()

    def items_of(self, mission_type: int) -> tuple[MissionItem, ...]:
        return {
            MissionType.MISSION: self.items,
            MissionType.FENCE: self.fence,
            MissionType.RALLY: self.rally,
        }[MissionType(mission_type)]

    def terrain_pending(self) -> list[int]:
        """Seqs of mission items whose altitude waits for terrain data (see MissionItem)."""
        return [it.seq for it in self.items if it.terrain_pending]
