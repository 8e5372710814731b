"""Whether a mission that came from elsewhere (a vehicle's download) is one we can keep.

A vehicle, or a hostile peer pretending to be one, can send any value the wire holds: a
latitude of 214.7°, an infinite parameter, a NaN altitude, a fence polygon with two of its
five vertices. Such a list must never be saved: the writers would either fail half-way or
write a file that mavmission's own readers (and QGroundControl) refuse. :func:`problems_in`
lists what is wrong, naming the list, the seq and the field, so that the download can fail
with a clear message before anything is written.
"""

from __future__ import annotations

import math

from mavmission.mission.items import Mission, MissionItem
from mavmission.mission.mavlink_enums import GLOBAL_FRAMES, MavCmd

__all__ = ["FILE_FRAMES", "problems_in"]

#: Frames the mission files hold: global (0/3/10 and their _INT twins 5/6/11) and 2.
FILE_FRAMES = GLOBAL_FRAMES | {2}
_LAT_E7 = 900_000_000
_LON_E7 = 1_800_000_000
_POLYGON = (MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION, MavCmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION)
_FENCE_OTHER = (
    MavCmd.NAV_FENCE_CIRCLE_INCLUSION,
    MavCmd.NAV_FENCE_CIRCLE_EXCLUSION,
    MavCmd.NAV_FENCE_RETURN_POINT,
)


def _item_problems(where: str, item: MissionItem) -> list[str]:
    out = []
    at = f"{where} seq {item.seq}"
    if item.frame not in FILE_FRAMES:
        out.append(f"{at}: frame {item.frame} is not a frame mission files hold (0/2/3/5/6/10/11)")
    for name in ("current", "autocontinue"):
        value = getattr(item, name)
        if value not in (0, 1):
            out.append(f"{at}: {name} {value} is not 0 or 1")
    for k, value in enumerate(item.params, start=1):
        if math.isinf(value):
            out.append(f"{at}: param{k} {value} is infinite")
    if item.frame in GLOBAL_FRAMES:
        if not -_LAT_E7 <= item.x <= _LAT_E7:
            out.append(f"{at}: x (latitude) {item.x / 1e7:.7f} is outside [-90, 90] degrees")
        if not -_LON_E7 <= item.y <= _LON_E7:
            out.append(f"{at}: y (longitude) {item.y / 1e7:.7f} is outside [-180, 180] degrees")
        if not math.isfinite(item.z):
            out.append(f"{at}: z (altitude) {item.z} is not a number")
    elif math.isinf(item.z):
        out.append(f"{at}: z {item.z} is infinite")
    return out


def _fence_problems(fence: tuple[MissionItem, ...]) -> list[str]:
    out = []
    i = 0
    while i < len(fence):
        it = fence[i]
        if it.command in _POLYGON:
            n = int(it.param1) if math.isfinite(it.param1) and it.param1 >= 0 else 0
            group = fence[i : i + n]
            if n < 3 or len(group) != n or any(g.command != it.command for g in group):
                out.append(
                    f"fence seq {it.seq}: polygon of {it.param1:g} vertices is incomplete "
                    f"({sum(1 for _ in group)} follow, all of one kind needed)"
                )
                i += 1
                continue
            i += n
            continue
        if it.command not in _FENCE_OTHER:
            out.append(f"fence seq {it.seq}: command {it.command} is not a fence item")
        i += 1
    return out


def problems_in(mission: Mission, *, limit: int = 8) -> list[str]:
    """What makes ``mission`` unfit to be kept (at most ``limit`` lines); [] when fine."""
    out: list[str] = []
    for where, items in (("mission", mission.items), ("fence", mission.fence)):
        for item in items:
            out += _item_problems(where, item)
            if len(out) > limit:
                return [*out[:limit], "..."]
    for item in mission.rally:
        out += _item_problems("rally", item)
    out += _fence_problems(mission.fence)
    if len(out) > limit:
        return [*out[:limit], "..."]
    return out
