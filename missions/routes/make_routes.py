"""Write the example missions of docs/routes.md as the ground stations write them.

Run ``python missions/routes/make_routes.py`` to regenerate them (deterministic). Each
mission is drawn in local east/north metres around its map's origin and written the way its
ground station saves it: QGroundControl ``.plan`` (keys sorted, 4-space indent, frames
0/2/3, the AltitudeMode trio, ``doJumpId`` with home at 0, DO_JUMP's param1 a doJumpId) and
MAVProxy's ``QGC WPL 110`` (``%u\\t...%f``: 6 decimals, home row AMSL, a takeoff at 0/0,
DO_ commands in frame 3 as Mission Planner uploads them). Their obstacles (``*.yaml``) lie
across some of their legs; some are low enough to be flown over.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pymap3d

HERE = Path(__file__).resolve().parent

CMAC = (-35.363261, 149.165230, 584.0)  # ArduPilot SITL's default home
ZURICH = (47.397742, 8.545594, 488.0)  # PX4 SITL's default home


def latlon(origin: tuple[float, float, float], e: float, n: float) -> tuple[float, float]:
    lat, lon, _ = pymap3d.enu2geodetic(e, n, 0.0, *origin, deg=True)
    return round(float(lat), 7), round(float(lon), 7)


def simple(
    command: int,
    frame: int,
    params: list[Any],
    jump_id: int,
    altitude: float | None = None,
    mode: int | None = None,
) -> dict[str, Any]:
    item: dict[str, Any] = {
        "autoContinue": True,
        "command": command,
        "doJumpId": jump_id,
        "frame": frame,
        "params": params,
        "type": "SimpleItem",
    }
    if mode is not None:
        item.update({"AltitudeMode": mode, "Altitude": altitude, "AMSLAltAboveTerrain": None})
    return item


def plan_file(
    firmware: int, home: tuple[float, float, float], items: list[dict[str, Any]], mode: int
) -> str:
    doc = {
        "fileType": "Plan",
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "groundStation": "QGroundControl",
        "mission": {
            "cruiseSpeed": 15,
            "firmwareType": firmware,
            "globalPlanAltitudeMode": mode,
            "hoverSpeed": 5,
            "items": items,
            "plannedHomePosition": list(home),
            "vehicleType": 2,
            "version": 2,
        },
        "rallyPoints": {"points": [], "version": 2},
        "version": 1,
    }
    return json.dumps(doc, indent=4, sort_keys=True) + "\n"


def cmac_survey() -> str:
    """ArduPilot copter, relative altitudes with one AMSL waypoint, a loiter, a DO_JUMP
    that repeats the field pass twice, RTL at the end; as QGroundControl saves it."""
    o = CMAC
    rel, amsl = 3, 0
    items = []

    def wp(cmd: int, e: float, n: float, alt: float, frame: int = rel, p: Any = None) -> None:
        lat, lon = latlon(o, e, n)
        params = (p or [0, 0, 0, None]) + [lat, lon, alt]
        mode = 1 if frame == rel else 2
        items.append(simple(cmd, frame, params, len(items) + 1, alt, mode))

    home_lat, home_lon = latlon(o, 0, 0)
    items.append(
        simple(22, rel, [0, 0, 0, None, home_lat, home_lon, 25], 1, 25, 1)
    )  # takeoff above home
    items.append(simple(178, 2, [1, 6, -1, 0, 0, 0, 0], 2))  # DO_CHANGE_SPEED 6 m/s
    wp(16, 160, 0, 30)  # 3
    wp(16, 160, 220, 30)  # 4: crosses the tower at (160, 110)
    wp(19, 0, 220, 40, p=[15, 0, 0, None])  # 5 LOITER_TIME 15 s; flies over the low shed
    items.append(simple(177, 2, [3, 2, 0, 0, 0, 0, 0], len(items) + 1))  # 6 DO_JUMP to 3, x2
    wp(16, -120, 120, o[2] + 35, frame=amsl)  # 7 AMSL: crosses the silo at (-60, 170)
    items.append(simple(20, 2, [0, 0, 0, 0, 0, 0, 0], len(items) + 1))  # 8 RTL: mast
    home = (home_lat, home_lon, o[2])
    return plan_file(3, home, items, 1)


def zurich_inspection() -> str:
    """PX4 multicopter, AMSL altitudes, a camera trigger, a loiter with a radius, LAND."""
    o = ZURICH
    items: list[dict[str, Any]] = []

    def wp(cmd: int, e: float, n: float, alt: float, p: Any = None) -> None:
        lat, lon = latlon(o, e, n)
        z = o[2] + alt
        params = (p or [0, 0, 0, None]) + [lat, lon, z]
        items.append(simple(cmd, 0, params, len(items) + 1, z, 2))

    wp(22, 0, 0, 20)  # 1 takeoff
    items.append(simple(206, 2, [5, 0, 1, 0, 0, 0, 0], 2))  # DO_SET_CAM_TRIGG_DIST 5 m
    wp(16, 300, 40, 35)  # 3: crosses two trees
    wp(18, 380, 200, 35, p=[2, 0, 20, 0])  # 4 LOITER_TURNS 2 turns, radius 20 m
    items.append(simple(206, 2, [0, 0, 1, 0, 0, 0, 0], len(items) + 1))  # trigger off
    wp(16, 100, 260, 35)  # 6: crosses the crane
    wp(21, 20, 20, 0)  # 7 LAND: its approach crosses the antenna
    home_lat, home_lon = latlon(o, 0, 0)
    return plan_file(12, (home_lat, home_lon, o[2]), items, 2)


def wpl_line(seq: int, current: int, frame: int, cmd: int, p: list[float], xyz: Any) -> str:
    # MAVProxy's MAVWPLoader.save format, exactly.
    return "%u\t%u\t%u\t%u\t%f\t%f\t%f\t%f\t%f\t%f\t%f\t%u\n" % (  # noqa: UP031
        seq,
        current,
        frame,
        cmd,
        *p,
        *xyz,
        1,
    )


def cmac_mavproxy() -> str:
    """ArduPilot, as MAVProxy's ``wp save`` writes it: home row (AMSL), takeoff at 0/0,
    DO_CHANGE_SPEED in frame 3 with zeros, a spline leg, LOITER_TURNS, DO_JUMP, LAND."""
    o = CMAC
    lines = ["QGC WPL 110\n"]
    lines.append(wpl_line(0, 1, 0, 16, [0, 0, 0, 0], (*latlon(o, 0, 0), 584.09)))
    lines.append(wpl_line(1, 0, 3, 22, [0, 0, 0, 0], (0, 0, 20)))
    lines.append(wpl_line(2, 0, 3, 178, [0, 8, 0, 0], (0, 0, 0)))
    lines.append(wpl_line(3, 0, 3, 16, [0, 0, 0, 0], (*latlon(o, -200, 20), 30)))
    lines.append(wpl_line(4, 0, 3, 82, [0, 0, 0, 0], (*latlon(o, -200, -180), 30)))
    lines.append(wpl_line(5, 0, 3, 18, [2, 0, 25, 1], (*latlon(o, -40, -200), 30)))
    lines.append(wpl_line(6, 0, 3, 177, [3, 1, 0, 0], (0, 0, 0)))
    lines.append(wpl_line(7, 0, 3, 16, [0, 0, 0, 0], (*latlon(o, 60, -60), 25)))
    lines.append(wpl_line(8, 0, 3, 21, [0, 0, 0, 0], (*latlon(o, 5, 5), 0)))
    return "".join(lines)


def main() -> None:
    (HERE / "cmac-survey.plan").write_text(cmac_survey())
    (HERE / "zurich-inspection.plan").write_text(zurich_inspection())
    (HERE / "cmac-mavproxy.waypoints").write_text(cmac_mavproxy())


if __name__ == "__main__":
    main()
