"""QGroundControl ``.plan`` files (JSON), written exactly as QGC writes them and read strictly.

Writer: keys sorted and 4-space indented like Qt's ``QJsonDocument``; all of ``mission``,
``geoFence`` and ``rallyPoints`` present with their versions (QGC refuses a plan missing any
of them); SimpleItems only, ``params`` of exactly 7 with NaN as ``null`` (a ``NaN`` literal
is invalid JSON for Qt and MAVSDK); frames as QGC writes them in files (0/3/10, not the
``_INT`` twins); the ``AltitudeMode``/``Altitude``/``AMSLAltAboveTerrain`` trio on items
with an altitude; ``doJumpId`` counted with home at 0 (a DO_JUMP's param1 is the target's
doJumpId). Reader: what QGC's loader takes, read as QGC would upload it (surveys as their
stored items, "calculated above terrain" altitudes kept pending, older item, fence and
rally layouts, QGC 3.0's ``.mission``; see docs/formats.md, "Files from other tools"); what
it refuses raises :class:`MissionFileError` naming the file, the JSON path and the value.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import replace
from typing import Any, NoReturn

from mavmission.errors import MissionFileError
from mavmission.mission.build import flavour_warnings, home_item, planned_home, retarget
from mavmission.mission.items import ComplexItem, Mission, MissionItem, MissionType, local_xy
from mavmission.mission.mavlink_enums import (
    ALTITUDE_COMMANDS,
    FILE_FRAMES,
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
    return item.file_xy or (float(item.x), float(item.y))


def to_plan(mission: Mission) -> str:
    """The mission as ``.plan`` JSON text (ending in a newline).

    ArduPilot's seq-0 home item becomes ``plannedHomePosition`` (QGC and MAVSDK add it back
    when uploading to ArduPilot); every other item is one SimpleItem.
    """
    # A mission without items or home (a fence or rally list on its own) has no home to
    # write: [null, null, null], which QGroundControl loads as "not set".
    nothing = not mission.items and mission.home is None
    home = (math.nan, math.nan, math.nan) if nothing else planned_home(mission)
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
        if it.above_terrain is not None and frame == MavFrame.GLOBAL:
            # QGC's "calculated above terrain": params[6] and AMSLAltAboveTerrain hold the
            # AMSL altitude it computed (null until it has terrain data).
            obj["AltitudeMode"] = _MODE_CALC_TERRAIN
            obj["Altitude"] = _num(it.above_terrain)
            obj["AMSLAltAboveTerrain"] = _num(it.z)
        elif it.command in ALTITUDE_COMMANDS and frame in _FRAME_MODE:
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
    """Parse ``.plan`` text (or QGroundControl's older ``.mission``) into a Mission.

    ``firmware`` ("px4"/"ardupilot") is required when the file's firmwareType is neither
    PX4 (12) nor ArduPilot (3); when it differs from the file's, the mission is converted
    (see :func:`mavmission.mission.build.retarget`). What QGroundControl loads is read the
    way it uploads it (see docs/formats.md, "Files from other tools"); what is odd but
    flyable goes into ``Mission.warnings``. Raises :class:`MissionFileError`.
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
    warnings: list[str] = []
    if isinstance(data, dict) and data.get("fileType") == "GeoFence":
        return _fence_file(r, data, firmware or "ardupilot", warnings)
    if isinstance(data, dict) and "fileType" not in data and "items" in data:
        # QGroundControl 3.0's .mission: the mission section is the whole file (its
        # MissionController::_loadItemsFromJson converts it the same way).
        m = r.obj(data, "", ("version", "firmwareType", "plannedHomePosition", "items"))
        r.integer(m["version"], "version")
        if m["version"] not in (1, 2):
            r.fail("version", "expected 1 or 2 (an old QGroundControl .mission)", m["version"])
        top: dict[str, Any] = {}
        warnings.append(
            f"{source}: read as an old QGroundControl .mission file (no fence or rally)"
        )
    else:
        top = r.obj(
            data,
            "",
            ("fileType", "version", "groundStation", "mission", "geoFence", "rallyPoints"),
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
    where_m = "mission." if top else ""
    fw_type = r.integer(m["firmwareType"], f"{where_m}firmwareType")
    file_firmware = {12: "px4", 3: "ardupilot"}.get(fw_type)
    if file_firmware is None and firmware is None:
        r.fail(
            f"{where_m}firmwareType",
            "neither PX4 (12) nor ArduPilot (3); say which with --firmware px4|ardupilot",
            fw_type,
        )
    for key in ("vehicleType", "cruiseSpeed", "hoverSpeed", "globalPlanAltitudeMode"):
        if key in m:
            r.num(m[key], f"{where_m}{key}")
    home_where = f"{where_m}plannedHomePosition"
    home_raw = m["plannedHomePosition"]
    if isinstance(home_raw, dict) and "coordinate" in home_raw:
        home_raw = home_raw["coordinate"]  # QGroundControl 2.x stored home as an item
        home_where += ".coordinate"
    home_raw = r.arr(home_raw, home_where, 3)
    home: tuple[float, float, float] | None = None
    if home_raw[0] is not None and home_raw[1] is not None:
        hx = r.lat(home_raw[0], f"{home_where}[0]")
        hy = r.lon(home_raw[1], f"{home_where}[1]")
        # QGroundControl loads a null altitude as NaN: the altitude is unknown.
        hz = r.num(home_raw[2], f"{home_where}[2]", null_ok=True)
        home = (e7_to_deg(hx), e7_to_deg(hy), hz)
    else:
        for i, v in enumerate(home_raw):
            if v is not None:
                r.num(v, f"{home_where}[{i}]")
    raw_items = r.arr(m["items"], f"{where_m}items")
    mode = m.get("globalPlanAltitudeMode")
    altitude_frame = "amsl" if mode == _MODE_ABSOLUTE else "relative"

    fw = file_firmware or firmware
    assert fw is not None
    ardupilot = fw == "ardupilot"
    first_seq = 1 if ardupilot else 0
    parsed: list[tuple[MissionItem, float | None, str]] = []
    jump_ids: dict[int, int] = {}
    complex_items: list[ComplexItem] = []
    for i, raw in enumerate(raw_items):
        where = f"{where_m}items[{i}]"
        simple = _expand(r, raw, where)
        seq0 = first_seq + len(parsed)
        if simple.kind is not None:
            complex_items.append(
                ComplexItem(simple.kind, seq0, seq0 + len(simple.objects) - 1, simple.boundary)
            )
        for obj, obj_where in simple.objects:
            seq = first_seq + len(parsed)
            item, jump_target, jump_id = _item(r, obj, obj_where, seq, warnings)
            parsed.append((item, jump_target, obj_where))
            jump_ids.setdefault(jump_id if jump_id is not None else len(parsed), item.seq)
    items: list[MissionItem] = []
    for item, target, obj_where in parsed:
        if target is not None:
            if target != int(target) or int(target) not in jump_ids:
                r.fail(
                    f"{obj_where}.params[0]",
                    "DO_JUMP target: no item has this doJumpId",
                    _num(target),
                )
            item = replace(item, param1=float(jump_ids[int(target)]))
        items.append(item)
    if ardupilot and (items or home is not None):
        if home is None:
            r.fail(
                home_where,
                "ArduPilot missions need a planned home (it becomes item 0)",
                home_raw,
            )
        assert home is not None
        items.insert(0, home_item(home))
    fence: tuple[MissionItem, ...] = ()
    rally: tuple[MissionItem, ...] = ()
    if top:
        fence = _section(r, _read_fence, top["geoFence"], "geoFence", warnings)
        rally = _section(r, _read_rally, top["rallyPoints"], "rallyPoints", warnings)
    mission = Mission(
        firmware=fw,
        items=tuple(items),
        fence=fence,
        rally=rally,
        home=home,
        altitude_frame=altitude_frame,
        complex_items=tuple(complex_items),
    )
    if firmware is not None and firmware != fw:
        if firmware == "ardupilot" and home is None and items:
            r.fail(
                home_where,
                "converting to ArduPilot needs a planned home (it becomes item 0)",
                home_raw,
            )
        mission = retarget(mission, firmware)
    return replace(mission, warnings=(*warnings, *flavour_warnings(mission)))


def _fence_file(r: _Reader, data: dict[str, Any], firmware: str, warnings: list[str]) -> Mission:
    """QGroundControl 3.x's standalone ``.fence``: a version-1 fence plus the FENCE_*
    parameters it set on the vehicle."""
    r.integer(r.obj(data, "", ("version",))["version"], "version", 1)
    fence = _read_fence_v1(r, data, warnings)
    params = data.get("parameters")
    if isinstance(params, list) and params:
        names = [p.get("name") for p in params if isinstance(p, dict)]
        shown = ", ".join(str(n) for n in names[:6]) + (" ..." if len(names) > 6 else "")
        warnings.append(
            f"{r.source}: parameters ({shown}) are vehicle parameters, not fence items; "
            "they were not read: set them on the vehicle"
        )
    warnings[:] = [w.replace("geoFence: ", "") for w in warnings]
    return Mission(firmware=firmware, fence=fence, warnings=tuple(warnings))


def _section(
    r: _Reader,
    reader: Callable[[_Reader, Any, list[str]], tuple[MissionItem, ...]],
    raw: Any,
    name: str,
    warnings: list[str],
) -> tuple[MissionItem, ...]:
    """A fence or rally section; one that cannot be read is left out with a warning."""
    try:
        return reader(r, raw, warnings)
    except MissionFileError as exc:
        warnings.append(
            f"{exc}; the {name} section was left out (the mission itself was read), so "
            f"nothing from it is uploaded or written"
        )
        return ()


#: Complex items whose stored ``TransectStyleComplexItem.Items`` QGroundControl uploads
#: as they are (``_appendLoadedMissionItems``), with the key of their boundary.
_TRANSECT_KINDS = {"survey": "polygon", "CorridorScan": "polyline"}


class _Expanded:
    def __init__(
        self,
        objects: list[tuple[Any, str]],
        kind: str | None = None,
        boundary: tuple[tuple[float, float], ...] = (),
    ) -> None:
        self.objects = objects
        self.kind = kind
        self.boundary = boundary


def _expand(r: _Reader, raw: Any, where: str) -> _Expanded:
    """The simple item objects one entry of ``items`` stands for (a survey: its stored items)."""
    obj = r.obj(raw, where, ("type",))
    if obj["type"] != "ComplexItem":
        return _Expanded([(obj, where)])
    kind = obj.get("complexItemType")
    if not isinstance(kind, str) or kind not in _TRANSECT_KINDS:
        name = kind if isinstance(kind, str) else "(no complexItemType)"
        r.fail(
            f"{where}.complexItemType",
            f"complex item {name!r} stores no waypoints: QGroundControl generates them "
            "when it loads the plan, and mavmission does not. Upload the plan from "
            "QGroundControl and read it back with `mavmission download FILE.plan`",
            kind,
        )
    inner_where = f"{where}.TransectStyleComplexItem"
    inner = obj.get("TransectStyleComplexItem")
    stored = inner.get("Items") if isinstance(inner, dict) else None
    if not isinstance(stored, list) or not stored:
        r.fail(
            f"{inner_where}.Items",
            f"complex item {kind!r} stores no waypoints (QGroundControl refuses such a "
            "file too: 'required keys are missing: Items'); open the plan in "
            "QGroundControl, let it generate the survey, and save it again",
            None,
            False,
        )
    assert isinstance(stored, list)
    boundary: list[tuple[float, float]] = []
    shape = obj.get(_TRANSECT_KINDS[kind])
    if isinstance(shape, list):
        for k, v in enumerate(shape):
            pair = r.arr(v, f"{where}.{_TRANSECT_KINDS[kind]}[{k}]", 2)
            boundary.append(
                (
                    e7_to_deg(r.lat(pair[0], f"{where}.{_TRANSECT_KINDS[kind]}[{k}][0]")),
                    e7_to_deg(r.lon(pair[1], f"{where}.{_TRANSECT_KINDS[kind]}[{k}][1]")),
                )
            )
    objects = [(v, f"{inner_where}.Items[{k}]") for k, v in enumerate(stored)]
    for v, w in objects:
        sub = r.obj(v, w, ("type",))
        if sub["type"] != "SimpleItem":
            r.fail(f"{w}.type", 'expected "SimpleItem" inside a complex item', sub["type"])
    return _Expanded(objects, kind, tuple(boundary))


_MODE_NAMES = {
    0: "mixed (QGroundControl 4.1+) or none (older)",
    1: "relative",
    2: "AMSL",
    3: "calculated above terrain",
    4: "terrain frame",
    5: "none",
}


def _legacy_params(r: _Reader, obj: dict[str, Any], where: str) -> list[Any]:
    """``params`` of 7, converting QGroundControl's older item layouts like its
    ``MissionItem::_convertJsonV1ToV2`` / ``_convertJsonV2ToV3`` do."""
    if "params" not in obj and all(f"param{k}" in obj for k in range(1, 5)):
        params = [obj[f"param{k}"] for k in range(1, 5)]  # V1: param1..param4 keys
    else:
        r.obj(obj, where, ("params",))
        params = obj["params"]
    if "coordinate" in obj:  # V2: params 5-7 in a separate coordinate
        four = r.arr(params, f"{where}.params", 4)
        coord = r.arr(obj["coordinate"], f"{where}.coordinate", 3)
        return [*four, *coord]
    return r.arr(params, f"{where}.params", 7)


def _item(
    r: _Reader, raw: Any, where: str, seq: int, warnings: list[str]
) -> tuple[MissionItem, float | None, int | None]:
    obj = r.obj(raw, where, ("type",))
    kind = obj["type"]
    if kind not in ("SimpleItem", "missionItem"):
        r.fail(f"{where}.type", 'expected "SimpleItem" or "ComplexItem"', kind)
    r.obj(obj, where, ("command", "frame", "autoContinue"))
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
    params = _legacy_params(r, obj, where)
    pw = f"{where}.coordinate" if "coordinate" in obj else f"{where}.params"
    p = [r.num(params[k], f"{where}.params[{k}]", null_ok=True) for k in range(4)]
    is_global = frame in GLOBAL_FRAMES
    trio = [k for k in ("AltitudeMode", "Altitude", "AMSLAltAboveTerrain") if k in obj]
    above_terrain: float | None = None
    file_xy: tuple[float, float] | None = None
    if is_global:
        x = r.lat(params[4], f"{pw}[{4 if pw.endswith('params') else 0}]")
        y = r.lon(params[5], f"{pw}[{5 if pw.endswith('params') else 1}]")
        zw = f"{pw}[{6 if pw.endswith('params') else 2}]"
        z = r.num(params[6], zw, null_ok=True)
        mode: int | None = None
        if trio:
            r.obj(obj, where, ("AltitudeMode", "Altitude", "AMSLAltAboveTerrain"))
            mode = r.integer(obj["AltitudeMode"], f"{where}.AltitudeMode")
            alt = r.num(obj["Altitude"], f"{where}.Altitude", null_ok=True)
            r.num(obj["AMSLAltAboveTerrain"], f"{where}.AMSLAltAboveTerrain", null_ok=True)
            absolute = frame in (MavFrame.GLOBAL, MavFrame.GLOBAL_INT)
            if mode == _MODE_CALC_TERRAIN and absolute:
                # QGC uploads frame 0 with z = terrain + Altitude; params[6] holds that sum
                # once QGC has terrain data, null (NaN) until then.
                if math.isnan(alt):
                    r.fail(
                        f"{where}.Altitude",
                        "a 'calculated above terrain' item needs its height above terrain",
                        obj["Altitude"],
                    )
                above_terrain = alt
            else:
                _trio_warnings(f"{r.source}: {where}", mode, frame, alt, z, warnings)
        if math.isnan(z) and above_terrain is None:
            r.fail(
                zw,
                "altitude is null; only a 'calculated above terrain' item (AltitudeMode 3, "
                "frame 0) may wait for its altitude",
                params[6],
            )
    else:
        xs = r.num(params[4], f"{where}.params[4]", null_ok=True)
        ys = r.num(params[5], f"{where}.params[5]", null_ok=True)
        x, y, file_xy = local_xy(xs, ys)
        z = r.num(params[6], f"{where}.params[6]", null_ok=True)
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
        above_terrain=above_terrain,
        file_xy=file_xy,
    )
    return item, jump_target, jump_id


def _trio_warnings(
    where: str, mode: int, frame: int, alt: float, z: float, warnings: list[str]
) -> None:
    """QGroundControl's loader keeps ``frame`` and ``params[6]`` as the file has them and
    uploads those (``SimpleItem::load`` sets the altitude fields before it connects the
    signals that would reconcile them), so mavmission does the same and says so."""
    name = _MODE_NAMES.get(mode, "unknown")
    if mode in _MODE_FRAMES and frame not in _MODE_FRAMES[mode]:
        warnings.append(
            f"{where}: AltitudeMode {mode} ({name}) contradicts frame {frame}; "
            f"QGroundControl uploads frame {frame}, and so does mavmission"
        )
    elif mode not in _MODE_NAMES:
        warnings.append(
            f"{where}: unknown AltitudeMode {mode}; the item's frame {frame} is used, as "
            "QGroundControl does"
        )
    if not math.isnan(alt) and abs(alt - z) > 1e-6:
        warnings.append(
            f"{where}: Altitude {alt:g} differs from params[6] {z:g}; QGroundControl shows "
            f"{alt:g} but uploads {z:g} until the altitude is edited, and mavmission uses "
            f"{z:g}"
        )


def _read_fence(r: _Reader, raw: Any, warnings: list[str]) -> tuple[MissionItem, ...]:
    g = r.obj(raw, "geoFence", ("version",))
    version = g["version"]
    if version == 1:
        return _read_fence_v1(r, g, warnings)
    if version != 2:
        r.fail("geoFence.version", "expected 1 or 2", version)
    r.obj(g, "geoFence", ("circles", "polygons"))
    out: list[MissionItem] = []
    for i, poly in enumerate(r.arr(g["polygons"], "geoFence.polygons")):
        where = f"geoFence.polygons[{i}]"
        pobj = r.obj(poly, where, ("version", "inclusion", "polygon"))
        r.integer(pobj["version"], f"{where}.version", 1)
        inclusion = r.boolean(pobj["inclusion"], f"{where}.inclusion")
        out.extend(_polygon(r, pobj["polygon"], f"{where}.polygon", inclusion))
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
        out.append(_breach_return(r, g["breachReturn"], (3,)))
    return tuple(it.with_seq(i) for i, it in enumerate(out))


def _polygon(r: _Reader, raw: Any, where: str, inclusion: bool) -> list[MissionItem]:
    vertices = r.arr(raw, where)
    if len(vertices) < 3:
        r.fail(where, "a fence polygon needs at least 3 vertices", len(vertices))
    cmd = (
        MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION
        if inclusion
        else MavCmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION
    )
    out = []
    for k, v in enumerate(vertices):
        vw = f"{where}[{k}]"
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
    return out


def _breach_return(r: _Reader, raw: Any, lengths: tuple[int, ...]) -> MissionItem:
    b = r.arr(raw, "geoFence.breachReturn")
    if len(b) not in lengths:
        r.fail(
            "geoFence.breachReturn",
            f"expected exactly {' or '.join(str(n) for n in lengths)} values, got {len(b)}",
            b,
        )
    return MissionItem(
        seq=0,
        frame=MavFrame.GLOBAL_RELATIVE_ALT_INT,
        command=MavCmd.NAV_FENCE_RETURN_POINT,
        x=r.lat(b[0], "geoFence.breachReturn[0]"),
        y=r.lon(b[1], "geoFence.breachReturn[1]"),
        # Version 1 stored no altitude: 0 m above home, the altitude pymavlink gives the
        # return point of a legacy fence list (a null altitude is read the same way).
        z=_zero_if_nan(r.num(b[2], "geoFence.breachReturn[2]", null_ok=True))
        if len(b) == 3
        else 0.0,
        mission_type=MissionType.FENCE,
    )


def _zero_if_nan(value: float) -> float:
    return 0.0 if math.isnan(value) else value


def _read_fence_v1(r: _Reader, g: dict[str, Any], warnings: list[str]) -> tuple[MissionItem, ...]:
    """QGroundControl 3.x's fence: one inclusion ``polygon`` of [lat, lon] and a 2-value
    ``breachReturn``. Current QGroundControl skips such a section when it loads a plan."""
    r.obj(g, "geoFence", ("polygon",))
    out: list[MissionItem] = []
    if r.arr(g["polygon"], "geoFence.polygon"):
        out.extend(_polygon(r, g["polygon"], "geoFence.polygon", True))
    if "breachReturn" in g:
        out.append(_breach_return(r, g["breachReturn"], (2, 3)))
    if out:
        warnings.append(
            f"{r.source}: geoFence: version 1 (QGroundControl 3.x) read as an inclusion polygon"
            + (" and a return point" if "breachReturn" in g else "")
            + "; current QGroundControl ignores a version-1 fence when it opens the file"
        )
    return tuple(it.with_seq(i) for i, it in enumerate(out))


def _read_rally(r: _Reader, raw: Any, warnings: list[str]) -> tuple[MissionItem, ...]:
    rp = r.obj(raw, "rallyPoints", ("version", "points"))
    version = r.integer(rp["version"], "rallyPoints.version")
    if version not in (1, 2, 3):
        r.fail("rallyPoints.version", "expected 1, 2 or 3", version)
    out = []
    for i, pt in enumerate(r.arr(rp["points"], "rallyPoints.points")):
        where = f"rallyPoints.points[{i}]"
        frame = int(MavFrame.GLOBAL_RELATIVE_ALT)
        if version == 3:  # {"coordinate": [lat, lon, alt], "frame": 0|3|10}
            pobj = r.obj(pt, where, ("coordinate", "frame"))
            frame = r.integer(pobj["frame"], f"{where}.frame")
            if frame not in FILE_FRAMES - {MavFrame.MISSION}:
                r.fail(f"{where}.frame", "expected a global frame (0, 3 or 10)", frame)
            where = f"{where}.coordinate"
            pt = pobj["coordinate"]
        v = r.arr(pt, where, 3)
        out.append(
            MissionItem(
                seq=i,
                frame=wire_frame(frame),
                command=MavCmd.NAV_RALLY_POINT,
                x=r.lat(v[0], f"{where}[0]"),
                y=r.lon(v[1], f"{where}[1]"),
                z=r.num(v[2], f"{where}[2]"),
                mission_type=MissionType.RALLY,
            )
        )
    if version == 1 and out:
        warnings.append(
            f"{r.source}: rallyPoints: version 1 read as version 2 ([lat, lon, alt above "
            "home]); current QGroundControl ignores version-1 rally points when it opens the file"
        )
    return tuple(out)
