"""Helpers for the check/reroute tests: missions drawn in local metres, and an independent
reading of a mission's legs (pymap3d and the planner's checker, nothing of routes/)."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pymap3d

from mavmission.mission.items import Mission, MissionItem
from mavmission.mission.mavlink_enums import MavCmd, MavFrame
from mavmission.planning.geometry import check_path
from mavmission.world.mapfile import MapSpec, Origin

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "missions" / "routes"
#: (mission file, its obstacle map) for every example of docs/routes.md.
EXAMPLE_MISSIONS = [
    ("cmac-survey.plan", "cmac.yaml"),
    ("cmac-mavproxy.waypoints", "cmac.yaml"),
    ("zurich-inspection.plan", "zurich.yaml"),
]
NAV = {16, 17, 18, 19, 21, 22, 31, 82, 84, 85}


def e7(origin: Origin, e: float, n: float, up: float = 0.0) -> tuple[int, int]:
    lat, lon, _ = pymap3d.enu2geodetic(e, n, up, origin.lat, origin.lon, origin.alt, deg=True)
    return round(float(lat) * 1e7), round(float(lon) * 1e7)


def nav(
    origin: Origin,
    command: int,
    e: float,
    n: float,
    alt: float,
    frame: int = MavFrame.GLOBAL_RELATIVE_ALT_INT,
    p1: float = 0.0,
    p2: float = 0.0,
    p3: float = 0.0,
) -> MissionItem:
    """A position item at local (e, n); ``alt`` as written in ``frame``."""
    up = alt - origin.alt if frame == MavFrame.GLOBAL_INT else alt
    x, y = e7(origin, e, n, up)
    return MissionItem(0, frame, command, 0, 1, p1, p2, p3, math.nan, x, y, alt)


def do(command: int, p1: float = 0.0, p2: float = 0.0) -> MissionItem:
    return MissionItem(0, MavFrame.MISSION, command, param1=p1, param2=p2)


def mission_of(origin: Origin, items: list[MissionItem], firmware: str = "px4") -> Mission:
    """Numbered items; ArduPilot gets its home item at seq 0 (the origin, AMSL)."""
    out = list(items)
    if firmware == "ardupilot":
        x, y = e7(origin, 0.0, 0.0)
        home = MissionItem(
            0, MavFrame.GLOBAL_INT, MavCmd.NAV_WAYPOINT, current=1, x=x, y=y, z=origin.alt
        )
        out.insert(0, home)
    numbered = tuple(it.with_seq(i) for i, it in enumerate(out))
    return Mission(firmware, numbered, home=(origin.lat, origin.lon, origin.alt))


def local_positions(mission: Mission, origin: Origin) -> list[tuple[int, tuple[float, float]]]:
    """(seq, local east/north) of every position item, home item excluded, in order; an
    item at 0/0 is where the vehicle is (the previous one, or home)."""
    first = 1 if mission.firmware == "ardupilot" else 0
    assert mission.home is not None
    lat0, lon0, alt0 = mission.home
    e0, n0, _ = pymap3d.geodetic2enu(lat0, lon0, alt0, origin.lat, origin.lon, origin.alt, deg=True)
    out: list[tuple[int, tuple[float, float]]] = []
    for it in mission.items[first:]:
        if it.command not in NAV:
            continue
        if (it.x, it.y) == (0, 0):
            out.append((it.seq, out[-1][1] if out else (float(e0), float(n0))))
            continue
        up = it.z - origin.alt if it.frame in (0, 5) else it.z
        e, n, _ = pymap3d.geodetic2enu(
            it.x / 1e7, it.y / 1e7, origin.alt + up, origin.lat, origin.lon, origin.alt, deg=True
        )
        out.append((it.seq, (float(e), float(n))))
    return out


def independent_crossings(mission: Mission, spec: MapSpec) -> list[tuple[int, int]]:
    """Legs (from seq, to seq) between consecutive position items that the planner's
    checker rejects against every obstacle of ``spec`` (footprints, heights ignored)."""
    positions = local_positions(mission, spec.origin)
    centers = spec.centers()[:, :2] if spec.obstacles else np.zeros((0, 2))
    radii = spec.inflated_radii()
    bad = []
    for (sa, a), (sb, b) in itertools.pairwise(positions):
        if not check_path([a, b], centers, radii).ok:
            bad.append((sa, sb))
    return bad
