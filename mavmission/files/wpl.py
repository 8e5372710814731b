"""``QGC WPL 110`` text files (Mission Planner's ``.waypoints``), written in the strictest form.

Writer: header ``QGC WPL 110``; one line per item, exactly 12 tab-separated columns
``seq current frame command p1 p2 p3 p4 lat lon alt autocontinue``; line 0 is home (command
16, frame 0, current 1, altitude AMSL); latitude/longitude with 8 decimals so degE7 survives
(pymavlink's ``%f`` keeps 6, about 11 cm); params with 8 decimals, altitude with 6; NaN as
``NaN`` (as Mission Planner writes it; MAVProxy's ``nan`` is read too); ``\\n`` line ends,
no comments, no blank lines. Frames are written as QGC and Mission Planner write them
(0/3/10): QGC reads any other global frame as absolute altitude
(mavlink/qgroundcontrol#10596).

Reader: accepts what Mission Planner, MAVProxy and QGroundControl write (CRLF line ends, a
UTF-8 BOM, ``#`` comment and blank lines as pymavlink and MAVSDK allow, Mission Planner's
fallback home with command 0) and rejects anything else naming the line and column. The
format has no firmware field: line 0 is home by definition; for PX4 it is dropped from the
item list (PX4 has no home item) and kept as ``Mission.home``.
"""

from __future__ import annotations

import math
import re
from dataclasses import replace
from typing import NoReturn

from mavmission.errors import MissionFileError
from mavmission.mission.build import flavour_warnings, planned_home
from mavmission.mission.items import Mission, MissionItem
from mavmission.mission.mavlink_enums import GLOBAL_FRAMES, MavCmd, MavFrame, file_frame, wire_frame
from mavmission.world.geodesy import deg_to_e7, e7_to_deg
from mavmission.world.mapfile import FIRMWARES

__all__ = ["HEADER", "from_wpl", "to_wpl"]

HEADER = "QGC WPL 110"
_COLUMNS = (
    "seq",
    "current",
    "frame",
    "command",
    "param1",
    "param2",
    "param3",
    "param4",
    "latitude/x",
    "longitude/y",
    "altitude/z",
    "autocontinue",
)
_INT_RE = re.compile(r"\d+")
# "nan" in any case, but unsigned: QGroundControl (Qt) reads "-nan" as 0.
_FLOAT_RE = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?|nan", re.IGNORECASE)
_ACCEPTED_FRAMES = GLOBAL_FRAMES | {MavFrame.MISSION}


def _f(value: float, decimals: int) -> str:
    if math.isnan(value):
        # Mission Planner writes "NaN" (.NET); .NET Framework may not parse "nan" (unverified);
        # Qt, Python and strtod read it too. MAVProxy's "nan" is accepted on read.
        return "NaN"
    if not math.isfinite(value):
        raise ValueError(f"cannot write {value!r} to a WPL file")
    text = f"{value:.{decimals}f}"
    return "0." + "0" * decimals if text == "-0." + "0" * decimals else text


def _line(item: MissionItem, seq: int, param1: float) -> str:
    if item.frame in GLOBAL_FRAMES:
        x, y = _f(e7_to_deg(item.x), 8), _f(e7_to_deg(item.y), 8)
    else:
        x, y = _f(float(item.x), 8), _f(float(item.y), 8)
    cols = [
        str(seq),
        str(item.current),
        str(file_frame(item.frame)),
        str(item.command),
        _f(param1, 8),
        _f(item.param2, 8),
        _f(item.param3, 8),
        _f(item.param4, 8),
        x,
        y,
        _f(item.z, 6),
        str(item.autocontinue),
    ]
    return "\t".join(cols) + "\n"


def to_wpl(mission: Mission) -> str:
    """The mission list as ``QGC WPL 110`` text. Fence and rally lists are not part of it."""
    lines = [HEADER + "\n"]
    if mission.firmware == "ardupilot":
        for it in mission.items:
            lines.append(_line(it, it.seq, it.param1))
        return "".join(lines)
    lat, lon, alt = planned_home(mission)
    home = MissionItem(
        seq=0,
        frame=MavFrame.GLOBAL,
        command=MavCmd.NAV_WAYPOINT,
        current=1,
        x=deg_to_e7(lat, limit=90.0),
        y=deg_to_e7(lon),
        z=alt,
    )
    lines.append(_line(home, 0, 0.0))
    for it in mission.items:
        # Files count DO_JUMP targets with home at 0; PX4's wire seq has no home.
        p1 = it.param1 + 1 if it.command == MavCmd.DO_JUMP else it.param1
        lines.append(_line(it, it.seq + 1, p1))
    return "".join(lines)


class _Fail:
    def __init__(self, source: str) -> None:
        self.source = source

    def __call__(self, line: int, column: int | None, problem: str) -> NoReturn:
        where = f"{self.source}:{line}"
        if column is not None:
            where += f": column {column} ({_COLUMNS[column - 1]})"
        raise MissionFileError(f"{where}: {problem}")


def from_wpl(text: str, source: str = "<wpl>", firmware: str = "ardupilot") -> Mission:
    """Parse ``QGC WPL 110`` text. ``firmware`` says whether line 0 stays as seq 0 (ArduPilot)
    or becomes only ``Mission.home`` (PX4). Raises :class:`MissionFileError`.
    """
    if firmware not in FIRMWARES:
        raise ValueError(f"firmware must be one of {', '.join(FIRMWARES)}, got {firmware!r}")
    fail = _Fail(source)
    if text.startswith("\ufeff"):
        text = text[1:]
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    lines = [ln[:-1] if ln.endswith("\r") else ln for ln in lines]
    if not lines or not lines[0].strip():
        fail(1, None, f"file is empty; expected the header {HEADER!r}")
    header = lines[0].rstrip()
    if header.split(" ") != ["QGC", "WPL", "110"]:
        hint = ""
        if header.startswith("QGC WPL"):
            hint = " (only version 110, whose line 0 is home, is supported)"
        fail(1, None, f"expected the header {HEADER!r}, got {header[:40]!r}{hint}")
    items: list[MissionItem] = []
    for number, raw in enumerate(lines[1:], start=2):
        if not raw.strip() or raw.lstrip().startswith("#"):
            continue
        cols = raw.split("\t")
        if len(cols) != 12:
            tip = " (columns must be separated by tabs)" if len(cols) == 1 and " " in raw else ""
            fail(number, None, f"expected 12 tab-separated columns, got {len(cols)}{tip}")
        ints: list[int] = []
        for c in (0, 1, 2, 3, 11):
            if not _INT_RE.fullmatch(cols[c]):
                fail(number, c + 1, f"expected a whole number, got {cols[c][:30]!r}")
            ints.append(int(cols[c]))
        seq, current, frame, command, auto = ints
        floats: list[float] = []
        for c in range(4, 11):
            if not _FLOAT_RE.fullmatch(cols[c]):
                fail(number, c + 1, f"expected a number, got {cols[c][:30]!r}")
            floats.append(float(cols[c]))
        if seq != len(items):
            fail(number, 1, f"expected seq {len(items)} (items are numbered from 0), got {seq}")
        if current not in (0, 1):
            fail(number, 2, f"expected 0 or 1, got {current}")
        if auto not in (0, 1):
            fail(number, 12, f"expected 0 or 1, got {auto}")
        if frame not in _ACCEPTED_FRAMES:
            fail(
                number,
                3,
                f"unsupported frame {frame}; expected 0/3/10 (global), 5/6/11 (their _INT "
                "twins) or 2 (MAV_FRAME_MISSION)",
            )
        if command > 65535:
            fail(number, 4, f"MAV_CMD must be within 0..65535, got {command}")
        if seq == 0 and command == 0:
            command = MavCmd.NAV_WAYPOINT  # Mission Planner's fallback home line
        p1, p2, p3, p4, xf, yf, z = floats
        if frame in GLOBAL_FRAMES:
            if not -90.0 <= xf <= 90.0:
                fail(number, 9, f"latitude must be within [-90, 90] degrees, got {cols[8]}")
            if not -180.0 <= yf <= 180.0:
                fail(number, 10, f"longitude must be within [-180, 180] degrees, got {cols[9]}")
            if math.isnan(z):
                fail(number, 11, "altitude must be a number, got nan")
            x, y = deg_to_e7(xf, limit=90.0), deg_to_e7(yf)
        else:
            x = 0 if math.isnan(xf) else round(xf)
            y = 0 if math.isnan(yf) else round(yf)
        items.append(
            MissionItem(
                seq=seq,
                frame=wire_frame(frame),
                command=command,
                current=current,
                autocontinue=auto,
                param1=p1,
                param2=p2,
                param3=p3,
                param4=p4,
                x=x,
                y=y,
                z=z,
            )
        )
    if not items:
        fail(len(lines) + 1, None, "no items: line 0 (the home position) is missing")
    first = items[0]
    if first.frame not in GLOBAL_FRAMES:
        fail(2, 3, "line 0 must be the home position in a global frame")
    home = (e7_to_deg(first.x), e7_to_deg(first.y), first.z)
    altitude_frame = (
        "amsl"
        if any(it.frame == MavFrame.GLOBAL_INT for it in items[1:])
        and not any(it.frame == MavFrame.GLOBAL_RELATIVE_ALT_INT for it in items[1:])
        else "relative"
    )
    if firmware == "px4":
        rest = []
        for it in items[1:]:
            if it.command == MavCmd.DO_JUMP:
                it = replace(it, param1=it.param1 - 1)
            rest.append(it.with_seq(it.seq - 1))
        mission = Mission(
            firmware="px4", items=tuple(rest), home=home, altitude_frame=altitude_frame
        )
        return replace(mission, warnings=flavour_warnings(mission))
    return Mission(
        firmware="ardupilot", items=tuple(items), home=home, altitude_frame=altitude_frame
    )
