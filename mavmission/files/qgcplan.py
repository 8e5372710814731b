"""QGroundControl ``.plan`` files (JSON), written exactly as QGC writes them and read strictly.

Writer: keys sorted and 4-space indented like Qt's ``QJsonDocument``; all of ``mission``,
``geoFence`` and ``rallyPoints`` present with their versions (QGC refuses a plan missing any
of them); SimpleItems only, ``params`` of exactly 7 with NaN as ``null`` (a ``NaN`` literal
is invalid JSON for Qt and MAVSDK); frames as QGC writes them in files (0/3/10, not the
``_INT`` twins); the ``AltitudeMode``/``Altitude``/``AMSLAltAboveTerrain`` trio on items
with an altitude; ``doJumpId`` counted with home at 0 (a DO_JUMP's param1 is the target's
doJumpId). Reader: the same rules as QGC's and MAVSDK's loaders, and every violation raises
:class:`MissionFileError` naming the file, the JSON path and the value.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from typing import Any, NoReturn

from mavmission.errors import MissionFileError
from mavmission.mission.build import flavour_warnings, planned_home, retarget
from mavmission.mission.items import Mission, MissionItem, MissionType
from mavmission.mission.mavlink_enums import (
    ALTITUDE_COMMANDS,
    GLOBAL_FRAMES,
    MavAutopilot,
    MavCmd,
    MavFrame,
    MavType,
    file_frame,
    wire_frame,
)
from mavmission.world.geodesy import deg_to_e7, e7_to_deg

__all__ = ["from_plan", "to_plan"]

#: QGC's AltitudeFrame enum (values 1/2/4 mean the same before and after QGC PR #9682).
_MODE_RELATIVE, _MODE_ABSOLUTE, _MODE_CALC_TERRAIN, _MODE_TERRAIN = 1, 2, 3, 4
_MODE_FRAMES = {
    _MODE_RELATIVE: {MavFrame.GLOBAL_RELATIVE_ALT, MavFrame.GLOBAL_RELATIVE_ALT_INT},
    _MODE_ABSOLUTE: {MavFrame.GLOBAL, MavFrame.GLOBAL_INT},
    _MODE_CALC_TERRAIN: {MavFrame.GLOBAL, MavFrame.GLOBAL_INT},
    _MODE_TERRAIN: {MavFrame.GLOBAL_TERRAIN_ALT, MavFrame.GLOBAL_TERRAIN_ALT_INT},
}
_FRAME_MODE = {
    MavFrame.GLOBAL: _MODE_ABSOLUTE,
    MavFrame.GLOBAL_RELATIVE_ALT: _MODE_RELATIVE,
    MavFrame.GLOBAL_TERRAIN_ALT: _MODE_TERRAIN,
}
_FIRMWARE_TYPE = {"px4": MavAutopilot.PX4, "ardupilot": MavAutopilot.ARDUPILOTMEGA}
#: QGC's offline defaults for a multirotor.
_DEFAULT_CRUISE, _DEFAULT_HOVER = 15.0, 5.0
_ACCEPTED_FRAMES = GLOBAL_FRAMES | {MavFrame.MISSION}


# --------------------------------------------------------------------------- writer


def _num(value: float) -> float | int | None:
    """JSON number as Qt writes it: integral doubles without ``.0``; NaN as ``null``."""
    if math.isnan(value):
        return None
    if not math.isfinite(value):
        raise ValueError(f"cannot write {value!r} to a .plan file")
    if value == int(value) and abs(value) < 2**53:
        return int(value)
    return value


def _coord(item: MissionItem) -> tuple[float, float]:
    if item.frame in GLOBAL_FRAMES:
        return e7_to_deg(item.x), e7_to_deg(item.y)
    return float(item.x), float(item.y)


def to_plan(mission: Mission) -> str:
    """The mission as ``.plan`` JSON text (ending in a newline).

    ArduPilot's seq-0 home item becomes ``plannedHomePosition`` (QGC and MAVSDK add it back
    when uploading to ArduPilot); every other item is one SimpleItem.
    """
    home = planned_home(mission)
    ardupilot = mission.firmware == "ardupilot"
    items = mission.items[1:] if ardupilot else mission.items
    # doJumpId counts with home at 0, i.e. it is the ArduPilot wire seq.
    jump_offset = 0 if ardupilot else 1
    json_items: list[dict[str, Any]] = []
    speed: float | None = None
    for it in items:
        lat, lon = _coord(it)
        p1 = it.param1
        if it.command == MavCmd.DO_JUMP:
            p1 = it.param1 + jump_offset
        if it.command == MavCmd.DO_CHANGE_SPEED and speed is None and it.param2 > 0:
            speed = it.param2
        frame = file_frame(it.frame)
        obj: dict[str, Any] = {
            "autoContinue": bool(it.autocontinue),
            "command": it.command,
            "doJumpId": it.seq + jump_offset,
            "frame": frame,
            "params": [
                _num(p1),
                _num(it.param2),
                _num(it.param3),
                _num(it.param4),
                _num(lat),
                _num(lon),
                _num(it.z),
            ],
            "type": "SimpleItem",
        }
        if it.command in ALTITUDE_COMMANDS and frame in _FRAME_MODE:
            obj["AltitudeMode"] = _FRAME_MODE[MavFrame(frame)]
            obj["Altitude"] = _num(it.z)
            obj["AMSLAltAboveTerrain"] = None
        json_items.append(obj)

    doc = {
        "fileType": "Plan",
        "geoFence": _fence_json(mission.fence),
        "groundStation": "mavmission",
        "mission": {
            "cruiseSpeed": _num(speed if speed is not None else _DEFAULT_CRUISE),
            "firmwareType": int(_FIRMWARE_TYPE[mission.firmware]),
            "globalPlanAltitudeMode": (
                _MODE_ABSOLUTE if mission.altitude_frame == "amsl" else _MODE_RELATIVE
            ),
            "hoverSpeed": _num(speed if speed is not None else _DEFAULT_HOVER),
            "items": json_items,
            "plannedHomePosition": [_num(home[0]), _num(home[1]), _num(home[2])],
            "vehicleType": int(MavType.QUADROTOR),
            "version": 2,
        },
        "rallyPoints": {
            "points": [
                [_num(e7_to_deg(r.x)), _num(e7_to_deg(r.y)), _num(r.z)] for r in mission.rally
            ],
            "version": 2,
        },
        "version": 1,
    }
    return json.dumps(doc, indent=4, sort_keys=True, allow_nan=False) + "\n"


def _fence_json(fence: tuple[MissionItem, ...]) -> dict[str, Any]:
    polygons: list[dict[str, Any]] = []
    circles: list[dict[str, Any]] = []
    breach: list[Any] | None = None
    i = 0
    while i < len(fence):
        it = fence[i]
        lat, lon = e7_to_deg(it.x), e7_to_deg(it.y)
        if it.command in (
            MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION,
            MavCmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
        ):
            n = int(it.param1)
            group = fence[i : i + n]
            if n < 3 or len(group) != n or any(g.command != it.command for g in group):
                raise ValueError(
                    f"fence item {it.seq}: polygon of {it.param1:g} vertices is incomplete"
                )
            polygons.append(
                {
                    "inclusion": it.command == MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                    "polygon": [[_num(e7_to_deg(g.x)), _num(e7_to_deg(g.y))] for g in group],
                    "version": 1,
                }
            )
            i += n
            continue
        if it.command in (MavCmd.NAV_FENCE_CIRCLE_INCLUSION, MavCmd.NAV_FENCE_CIRCLE_EXCLUSION):
            circles.append(
                {
                    "circle": {"center": [_num(lat), _num(lon)], "radius": _num(it.param1)},
                    "inclusion": it.command == MavCmd.NAV_FENCE_CIRCLE_INCLUSION,
                    "version": 1,
                }
            )
        elif it.command == MavCmd.NAV_FENCE_RETURN_POINT:
            breach = [_num(lat), _num(lon), _num(it.z)]
        else:
            raise ValueError(f"fence item {it.seq}: command {it.command} is not a fence item")
        i += 1
    out: dict[str, Any] = {"circles": circles, "polygons": polygons, "version": 2}
    if breach is not None:
        out["breachReturn"] = breach
    return out


# --------------------------------------------------------------------------- reader


class _Reader:
    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, where: str, problem: str, value: Any = None, has_value: bool = True) -> NoReturn:
        shown = ""
        if has_value:
            text = json.dumps(value) if _jsonable(value) else repr(value)
            shown = f" (got {text if len(text) <= 80 else text[:77] + '...'})"
        location = f"{self.source}: {where}" if where else self.source
        raise MissionFileError(f"{location}: {problem}{shown}")

    def obj(self, value: Any, where: str, required: tuple[str, ...] = ()) -> dict[str, Any]:
        if not isinstance(value, dict):
            self.fail(where, f"expected a JSON object, got {_kind(value)}", value)
        for key in required:
            if key not in value:
                self.fail(
                    f"{where}.{key}" if where else key, "required key is missing", None, False
                )
        return value

    def arr(self, value: Any, where: str, length: int | None = None) -> list[Any]:
        if not isinstance(value, list):
            self.fail(where, f"expected a JSON array, got {_kind(value)}", value)
        if length is not None and len(value) != length:
            self.fail(where, f"expected exactly {length} values, got {len(value)}", value)
        return value

    def num(self, value: Any, where: str, *, null_ok: bool = False) -> float:
        if value is None and null_ok:
            return math.nan
        if isinstance(value, bool) or not isinstance(value, int | float):
            expected = "a number or null" if null_ok else "a number"
            self.fail(where, f"expected {expected}, got {_kind(value)}", value)
        number = float(value)
        if not math.isfinite(number):
            self.fail(where, "number is out of range", value)
        return number

    def integer(self, value: Any, where: str, expected: int | None = None) -> int:
        number = self.num(value, where)
        if number != int(number):
            self.fail(where, "expected an integer", value)
        if expected is not None and int(number) != expected:
            self.fail(where, f"expected {expected}", value)
        return int(number)

    def boolean(self, value: Any, where: str) -> bool:
        if not isinstance(value, bool):
            self.fail(where, f"expected true or false (a JSON boolean), got {_kind(value)}", value)
        return value

    def lat(self, value: Any, where: str) -> int:
        deg = self.num(value, where)
        if not -90.0 <= deg <= 90.0:
            self.fail(where, "latitude must be within [-90, 90] degrees", value)
        return deg_to_e7(deg, limit=90.0)

    def lon(self, value: Any, where: str) -> int:
        deg = self.num(value, where)
        if not -180.0 <= deg <= 180.0:
            self.fail(where, "longitude must be within [-180, 180] degrees", value)
        return deg_to_e7(deg)


def _kind(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int | float):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list):
        return "an array"
    if isinstance(value, dict):
        return "an object"
    return type(value).__name__


def _jsonable(value: Any) -> bool:
    try:
        json.dumps(value, allow_nan=False)
    except (TypeError, ValueError):
        return False
    return True


class _Duplicate(Exception):
    pass


def _pairs(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise _Duplicate(key)
        out[key] = value
    return out


def _no_constants(name: str) -> Any:
    raise ValueError(name)


def from_plan(text: str, source: str = "<plan>", *, firmware: str | None = None) -> Mission:
    """Parse ``.plan`` text into a Mission for the file's ``firmwareType``.

    ``firmware`` ("px4"/"ardupilot") is required when the file's firmwareType is neither
    PX4 (12) nor ArduPilot (3); when it differs from the file's, the mission is converted
    (see :func:`mavmission.mission.build.retarget`). Raises :class:`MissionFileError`.
    """
    r = _Reader(source)
    if not text.strip():
        r.fail("", "file is empty; expected QGroundControl .plan JSON", None, False)
    try:
        data = json.loads(text, object_pairs_hook=_pairs, parse_constant=_no_constants)
    except _Duplicate as exc:
        r.fail("", f"key {exc.args[0]!r} appears twice in one object", None, False)
    except ValueError as exc:
        if isinstance(exc, json.JSONDecodeError):
            r.fail(
                f"line {exc.lineno} column {exc.colno}",
                f"not valid JSON ({exc.msg}); is the file truncated?",
                None,
                False,
            )
        r.fail(
            "",
            f"the literal {exc.args[0]} is not valid JSON (QGroundControl and MAVSDK refuse it); "
            "write null for an unset parameter",
            None,
            False,
        )
    top = r.obj(
        data, "", ("fileType", "version", "groundStation", "mission", "geoFence", "rallyPoints")
    )
    if top["fileType"] != "Plan":
        r.fail("fileType", 'expected "Plan"', top["fileType"])
    r.integer(top["version"], "version", 1)
    if not isinstance(top["groundStation"], str):
        r.fail(
            "groundStation",
            f"expected a string, got {_kind(top['groundStation'])}",
            top["groundStation"],
        )
    m = r.obj(
        top["mission"], "mission", ("version", "firmwareType", "plannedHomePosition", "items")
    )
    r.integer(m["version"], "mission.version", 2)
    fw_type = r.integer(m["firmwareType"], "mission.firmwareType")
    file_firmware = {12: "px4", 3: "ardupilot"}.get(fw_type)
    if file_firmware is None and firmware is None:
        r.fail(
            "mission.firmwareType",
            "neither PX4 (12) nor ArduPilot (3); say which with --firmware px4|ardupilot",
            fw_type,
        )
    for key in ("vehicleType", "cruiseSpeed", "hoverSpeed", "globalPlanAltitudeMode"):
        if key in m:
            r.num(m[key], f"mission.{key}")
    home_raw = r.arr(m["plannedHomePosition"], "mission.plannedHomePosition", 3)
    home: tuple[float, float, float] | None = None
    if all(v is not None for v in home_raw):
        hx = r.lat(home_raw[0], "mission.plannedHomePosition[0]")
        hy = r.lon(home_raw[1], "mission.plannedHomePosition[1]")
        hz = r.num(home_raw[2], "mission.plannedHomePosition[2]")
        home = (e7_to_deg(hx), e7_to_deg(hy), hz)
    else:
        for i, v in enumerate(home_raw):
            if v is not None:
                r.num(v, f"mission.plannedHomePosition[{i}]")
    raw_items = r.arr(m["items"], "mission.items")
    mode = m.get("globalPlanAltitudeMode")
    altitude_frame = "amsl" if mode == _MODE_ABSOLUTE else "relative"

    fw = file_firmware or firmware
    assert fw is not None
    ardupilot = fw == "ardupilot"
    first_seq = 1 if ardupilot else 0
    parsed: list[tuple[MissionItem, float | None]] = []
    jump_ids: dict[int, int] = {}
    for i, raw in enumerate(raw_items):
        item, jump_target, jump_id = _item(r, raw, f"mission.items[{i}]", first_seq + i)
        parsed.append((item, jump_target))
        jump_ids.setdefault(jump_id if jump_id is not None else i + 1, item.seq)
    items: list[MissionItem] = []
    for i, (item, target) in enumerate(parsed):
        if target is not None:
            if target != int(target) or int(target) not in jump_ids:
                r.fail(
                    f"mission.items[{i}].params[0]",
                    "DO_JUMP target: no item has this doJumpId",
                    _num(target),
                )
            item = replace(item, param1=float(jump_ids[int(target)]))
        items.append(item)
    if ardupilot:
        if home is None:
            r.fail(
                "mission.plannedHomePosition",
                "ArduPilot missions need a planned home (it becomes item 0)",
                home_raw,
            )
        assert home is not None
        items.insert(
            0,
            MissionItem(
                seq=0,
                frame=MavFrame.GLOBAL_INT,
                command=MavCmd.NAV_WAYPOINT,
                current=1,
                x=deg_to_e7(home[0], limit=90.0),
                y=deg_to_e7(home[1]),
                z=home[2],
            ),
        )
    fence = _read_fence(r, top["geoFence"])
    rally = _read_rally(r, top["rallyPoints"])
    mission = Mission(
        firmware=fw,
        items=tuple(items),
        fence=fence,
        rally=rally,
        home=home,
        altitude_frame=altitude_frame,
    )
    if firmware is not None and firmware != fw:
        if firmware == "ardupilot" and home is None:
            r.fail(
                "mission.plannedHomePosition",
                "converting to ArduPilot needs a planned home (it becomes item 0)",
                home_raw,
            )
        mission = retarget(mission, firmware)
    return replace(mission, warnings=flavour_warnings(mission))


def _item(
    r: _Reader, raw: Any, where: str, seq: int
) -> tuple[MissionItem, float | None, int | None]:
    obj = r.obj(raw, where, ("type",))
    kind = obj["type"]
    if kind == "ComplexItem":
        r.fail(
            f"{where}.type",
            f"complex item {obj.get('complexItemType')!r} is not supported (QGroundControl "
            "regenerates its waypoints itself); convert it to simple waypoints first",
            kind,
        )
    if kind != "SimpleItem":
        r.fail(f"{where}.type", 'expected "SimpleItem"', kind)
    r.obj(obj, where, ("command", "frame", "autoContinue", "params"))
    command = r.integer(obj["command"], f"{where}.command")
    if not 0 <= command <= 65535:
        r.fail(f"{where}.command", "MAV_CMD must be within 0..65535", command)
    frame = r.integer(obj["frame"], f"{where}.frame")
    if frame not in _ACCEPTED_FRAMES:
        r.fail(
            f"{where}.frame",
            "unsupported frame; expected 0/3/10 (global), 5/6/11 (their _INT twins) or "
            "2 (MAV_FRAME_MISSION)",
            frame,
        )
    auto = r.boolean(obj["autoContinue"], f"{where}.autoContinue")
    params = r.arr(obj["params"], f"{where}.params", 7)
    p = [r.num(params[k], f"{where}.params[{k}]", null_ok=True) for k in range(4)]
    is_global = frame in GLOBAL_FRAMES
    if is_global:
        x = r.lat(params[4], f"{where}.params[4]")
        y = r.lon(params[5], f"{where}.params[5]")
        z = r.num(params[6], f"{where}.params[6]")
    else:
        xs = r.num(params[4], f"{where}.params[4]", null_ok=True)
        ys = r.num(params[5], f"{where}.params[5]", null_ok=True)
        x = 0 if math.isnan(xs) else round(xs)
        y = 0 if math.isnan(ys) else round(ys)
        z = r.num(params[6], f"{where}.params[6]", null_ok=True)
    trio = [k for k in ("AltitudeMode", "Altitude", "AMSLAltAboveTerrain") if k in obj]
    if trio:
        r.obj(obj, where, ("AltitudeMode", "Altitude", "AMSLAltAboveTerrain"))
        mode = r.integer(obj["AltitudeMode"], f"{where}.AltitudeMode")
        alt = r.num(obj["Altitude"], f"{where}.Altitude")
        amsl_terrain = r.num(
            obj["AMSLAltAboveTerrain"], f"{where}.AMSLAltAboveTerrain", null_ok=True
        )
        if command in ALTITUDE_COMMANDS and is_global:
            if mode not in _MODE_FRAMES:
                r.fail(
                    f"{where}.AltitudeMode",
                    "expected 1 (relative), 2 (AMSL), 3 or 4 (terrain)",
                    mode,
                )
            if frame not in _MODE_FRAMES[mode]:
                r.fail(
                    f"{where}.AltitudeMode",
                    f"contradicts frame {frame}; QGroundControl would fly this item in another "
                    "altitude frame",
                    mode,
                )
            expected_z = amsl_terrain if mode == _MODE_CALC_TERRAIN else alt
            if math.isnan(expected_z) or abs(expected_z - z) > 1e-6:
                r.fail(
                    f"{where}.Altitude",
                    f"contradicts params[6] ({z:g}); QGroundControl would fly the Altitude value",
                    obj["Altitude"],
                )
    jump_id: int | None = None
    if "doJumpId" in obj:
        jump_id = r.integer(obj["doJumpId"], f"{where}.doJumpId")
    jump_target = p[0] if command == MavCmd.DO_JUMP else None
    item = MissionItem(
        seq=seq,
        frame=wire_frame(frame),
        command=command,
        autocontinue=1 if auto else 0,
        param1=p[0],
        param2=p[1],
        param3=p[2],
        param4=p[3],
        x=x,
        y=y,
        z=z,
    )
    return item, jump_target, jump_id


def _read_fence(r: _Reader, raw: Any) -> tuple[MissionItem, ...]:
    g = r.obj(raw, "geoFence", ("version",))
    if g["version"] != 2:
        r.fail(
            "geoFence.version",
            "expected 2 (QGroundControl silently ignores a version-1 fence)",
            g["version"],
        )
    r.obj(g, "geoFence", ("circles", "polygons"))
    out: list[MissionItem] = []
    for i, poly in enumerate(r.arr(g["polygons"], "geoFence.polygons")):
        where = f"geoFence.polygons[{i}]"
        pobj = r.obj(poly, where, ("version", "inclusion", "polygon"))
        r.integer(pobj["version"], f"{where}.version", 1)
        inclusion = r.boolean(pobj["inclusion"], f"{where}.inclusion")
        vertices = r.arr(pobj["polygon"], f"{where}.polygon")
        if len(vertices) < 3:
            r.fail(f"{where}.polygon", "a fence polygon needs at least 3 vertices", len(vertices))
        cmd = (
            MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION
            if inclusion
            else MavCmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION
        )
        for k, v in enumerate(vertices):
            vw = f"{where}.polygon[{k}]"
            pair = r.arr(v, vw, 2)
            out.append(
                MissionItem(
                    seq=0,
                    frame=MavFrame.GLOBAL_INT,
                    command=cmd,
                    param1=float(len(vertices)),
                    x=r.lat(pair[0], f"{vw}[0]"),
                    y=r.lon(pair[1], f"{vw}[1]"),
                    mission_type=MissionType.FENCE,
                )
            )
    for i, circ in enumerate(r.arr(g["circles"], "geoFence.circles")):
        where = f"geoFence.circles[{i}]"
        cobj = r.obj(circ, where, ("version", "inclusion", "circle"))
        r.integer(cobj["version"], f"{where}.version", 1)
        inclusion = r.boolean(cobj["inclusion"], f"{where}.inclusion")
        c = r.obj(cobj["circle"], f"{where}.circle", ("center", "radius"))
        center = r.arr(c["center"], f"{where}.circle.center", 2)
        radius = r.num(c["radius"], f"{where}.circle.radius")
        if radius <= 0:
            r.fail(f"{where}.circle.radius", "expected a radius > 0 metres", c["radius"])
        out.append(
            MissionItem(
                seq=0,
                frame=MavFrame.GLOBAL_INT,
                command=(
                    MavCmd.NAV_FENCE_CIRCLE_INCLUSION
                    if inclusion
                    else MavCmd.NAV_FENCE_CIRCLE_EXCLUSION
                ),
                param1=radius,
                x=r.lat(center[0], f"{where}.circle.center[0]"),
                y=r.lon(center[1], f"{where}.circle.center[1]"),
                mission_type=MissionType.FENCE,
            )
        )
    if "breachReturn" in g:
        b = r.arr(g["breachReturn"], "geoFence.breachReturn", 3)
        out.append(
            MissionItem(
                seq=0,
                frame=MavFrame.GLOBAL_RELATIVE_ALT_INT,
                command=MavCmd.NAV_FENCE_RETURN_POINT,
                x=r.lat(b[0], "geoFence.breachReturn[0]"),
                y=r.lon(b[1], "geoFence.breachReturn[1]"),
                z=r.num(b[2], "geoFence.breachReturn[2]"),
                mission_type=MissionType.FENCE,
            )
        )
    return tuple(it.with_seq(i) for i, it in enumerate(out))


def _read_rally(r: _Reader, raw: Any) -> tuple[MissionItem, ...]:
    rp = r.obj(raw, "rallyPoints", ("version", "points"))
    r.integer(rp["version"], "rallyPoints.version", 2)
    out = []
    for i, pt in enumerate(r.arr(rp["points"], "rallyPoints.points")):
        where = f"rallyPoints.points[{i}]"
        v = r.arr(pt, where, 3)
        out.append(
            MissionItem(
                seq=i,
                frame=MavFrame.GLOBAL_RELATIVE_ALT_INT,
                command=MavCmd.NAV_RALLY_POINT,
                x=r.lat(v[0], f"{where}[0]"),
                y=r.lon(v[1], f"{where}[1]"),
                z=r.num(v[2], f"{where}[2]"),
                mission_type=MissionType.RALLY,
            )
        )
    return tuple(out)
