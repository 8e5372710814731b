"""``QGC WPL 110`` text files (Mission Planner's ``.waypoints``), written in the strictest form.

Writer: header ``QGC WPL 110``; one line per item, exactly 12 tab-separated columns
``seq current frame command p1 p2 p3 p4 lat lon alt autocontinue``; line 0 is home (command
16, frame 0, current 1, altitude AMSL); latitude/longitude with 8 decimals so degE7 survives
(pymavlink's ``%f`` keeps 6, about 11 cm); params with 8 decimals, altitude with 6; NaN as
``NaN`` (as Mission Planner writes it; MAVProxy's ``nan`` is read too); ``\\n`` line ends,
no comments, no blank lines. Frames are written as QGC and Mission Planner write them
(0/3/10): QGC reads any other global frame as absolute altitude
(mavlink/qgroundcontrol#10596).

Reader: accepts what Mission Planner, MAVProxy, pymavlink and QGroundControl write and read:
columns separated by any whitespace (as pymavlink splits them), CRLF line ends, a UTF-8 BOM,
``#`` comment and blank lines, ``nan`` in any case and sign, Mission Planner's fallback home
with command 0, ``QGC WPL 120`` (no home row), a seq column with gaps (renumbered with a
warning, as pymavlink does), a file without a home row, a header-only file; a file of fence
or rally rows is a fence or rally list (no home row), and so are MAVProxy's old ``lat lon``
fence and ``RALLY`` lists. Everything else is refused naming the line and column. The
format has no firmware field: the home row is seq 0 for ArduPilot; for PX4 it is dropped
from the item list (PX4 has no home item) and kept as ``Mission.home``.
"""

from __future__ import annotations

import math
import re
from dataclasses import replace
from typing import NoReturn

from mavmission.errors import MissionFileError
from mavmission.mission.build import flavour_warnings, home_item, planned_home
from mavmission.mission.items import Mission, MissionItem, MissionType, local_xy
from mavmission.mission.mavlink_enums import (
    GLOBAL_FRAMES,
    MavCmd,
    MavFrame,
    command_name,
    file_frame,
    frame_name,
    wire_frame,
)
from mavmission.world.geodesy import deg_to_e7, e7_to_deg
from mavmission.world.mapfile import FIRMWARES

__all__ = ["HEADER", "from_wpl", "to_wpl", "wpl_list"]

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
# "nan" in any case and sign (pymavlink reads "-nan", which C's printf writes; NaN has no
# sign that matters here). "inf" is refused: no autopilot flies it.
_FLOAT_RE = re.compile(r"[+-]?(?:(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?|nan)", re.IGNORECASE)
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
        fx, fy = item.file_xy or (float(item.x), float(item.y))
        x, y = _f(fx, 8), _f(fy, 8)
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


def wpl_list(mission: Mission) -> tuple[MissionItem, ...]:
    """The list a WPL file of ``mission`` holds: the mission list, or, for a mission that is
    only a fence or only rally points, that list (as MAVProxy's ``fence``/``rally`` save it)."""
    if not mission.items and bool(mission.fence) != bool(mission.rally):
        return mission.fence or mission.rally
    return mission.items


def _check_altitudes(items: tuple[MissionItem, ...]) -> None:
    for it in items:
        if it.frame in GLOBAL_FRAMES and math.isnan(it.z):
            if it.above_terrain is not None:
                raise MissionFileError(
                    f"item {it.seq}: its altitude is QGroundControl's 'calculated above "
                    f"terrain' ({it.above_terrain:g} m above the terrain) and the file holds no "
                    "computed altitude yet; WPL has no such mode. Open the plan in "
                    "QGroundControl with terrain data (or give the item a relative or "
                    "terrain-frame altitude), save it, and convert again"
                )
            raise MissionFileError(f"item {it.seq}: altitude is not a number (NaN)")


def to_wpl(mission: Mission) -> str:
    """The mission list as ``QGC WPL 110`` text (see :func:`wpl_list` for fence-only files).

    Raises :class:`MissionFileError` for an item whose altitude is unknown.
    """
    lines = [HEADER + "\n"]
    listed = wpl_list(mission)
    _check_altitudes(listed)
    if listed is not mission.items or mission.firmware == "ardupilot":
        for it in listed:
            lines.append(_line(it, it.seq, it.param1))
        return "".join(lines)
    # An unknown home altitude (NaN) becomes "0 m above home", frame 3.
    home = home_item(planned_home(mission))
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


#: MAVLink numbers the fence commands from 5000 (5000-5004 in common.xml; ArduPilot's
#: autotest also stores 5005) and the rally point at 5100.
_FENCE_COMMANDS = range(5000, 5100)
_RALLY_COMMAND = int(MavCmd.NAV_RALLY_POINT)
_LEGACY_FENCE_RE = re.compile(r"\s*[-+0-9.]+\s+[-+0-9.]+\s*")


def _lines_of(text: str) -> list[str]:
    if text.startswith("\ufeff"):
        text = text[1:]
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    return [ln[:-1] if ln.endswith("\r") else ln for ln in lines]


def _data_lines(lines: list[str], start: int) -> list[tuple[int, str]]:
    """(1-based line number, text) of the lines that are not blank and not ``#`` comments."""
    return [
        (number, raw)
        for number, raw in enumerate(lines[start:], start=start + 1)
        if raw.strip() and not raw.lstrip().startswith("#")
    ]


def _row(fail: _Fail, number: int, raw: str) -> MissionItem:
    """One 12-column row; seq is the file's seq column (checked by the caller)."""
    # Any run of whitespace separates columns, as in pymavlink (Mission Planner also takes
    # commas; QGroundControl only single tabs).
    cols = raw.split()
    if len(cols) != 12:
        fail(number, None, f"expected 12 columns separated by tabs or spaces, got {len(cols)}")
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
    p1, p2, p3, p4, xf, yf, z = floats
    if frame in GLOBAL_FRAMES:
        if not -90.0 <= xf <= 90.0:
            fail(number, 9, f"latitude must be within [-90, 90] degrees, got {cols[8]}")
        if not -180.0 <= yf <= 180.0:
            fail(number, 10, f"longitude must be within [-180, 180] degrees, got {cols[9]}")
        if math.isnan(z):
            fail(number, 11, "altitude must be a number, got nan")
        x, y = deg_to_e7(xf, limit=90.0), deg_to_e7(yf)
        file_xy = None
    else:
        x, y, file_xy = local_xy(xf, yf)
    return MissionItem(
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
        file_xy=file_xy,
    )


def _lines_text(numbers: list[int]) -> str:
    shown = ", ".join(str(n) for n in numbers[:8])
    more = f" and {len(numbers) - 8} more" if len(numbers) > 8 else ""
    return f"line{'s' if len(numbers) > 1 else ''} {shown}{more}"


def _renumbered(
    rows: list[tuple[int, MissionItem]], first: int, offset: int
) -> tuple[list[MissionItem], dict[int, int], list[int]]:
    """Items numbered ``first``, ``first + 1``, ... in file order.

    Returns the items, the map from the file's seq to the new seq (for DO_JUMP targets) and
    the line numbers whose seq changed by more than ``offset`` (the file's numbering shift).
    """
    out: list[MissionItem] = []
    seq_map: dict[int, int] = {}
    changed: list[int] = []
    for k, (number, it) in enumerate(rows):
        new = first + k
        seq_map.setdefault(it.seq, new)
        if it.seq + offset != new:
            changed.append(number)
        out.append(it.with_seq(new))
    return out, seq_map, changed


def _list_file(
    source: str,
    firmware: str,
    rows: list[tuple[int, MissionItem]],
    mission_type: MissionType,
) -> Mission:
    """A fence or rally list as MAVProxy's ``fence``/``rally`` commands save it: no home row."""
    items, _, changed = _renumbered(rows, 0, 0)
    warnings = []
    name = "fence" if mission_type == MissionType.FENCE else "rally"
    if changed:
        warnings.append(
            f"{source}: {_lines_text(changed)}: the seq column has gaps; the {name} items "
            "were numbered in file order"
        )
    listed = tuple(replace(it, mission_type=mission_type) for it in items)
    if mission_type == MissionType.FENCE:
        return Mission(firmware=firmware, fence=listed, warnings=tuple(warnings))
    return Mission(firmware=firmware, rally=listed, warnings=tuple(warnings))


def _legacy_fence(source: str, firmware: str, lines: list[str], fail: _Fail) -> Mission:
    """MAVProxy's old fence list: ``lat lon`` lines; the return point, the vertices, and a
    closing point equal to the first vertex (as pymavlink's fence loader reads it)."""
    points: list[tuple[int, float, float]] = []
    for number, raw in _data_lines(lines, 0):
        cols = raw.split()
        if len(cols) != 2 or not all(_FLOAT_RE.fullmatch(c) for c in cols):
            fail(number, None, f"expected 'latitude longitude' (a fence point), got {raw[:40]!r}")
        lat, lon = float(cols[0]), float(cols[1])
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            fail(number, None, f"latitude/longitude out of range: {raw[:40]!r}")
        points.append((number, lat, lon))
    vertices = points[1:]
    if len(vertices) >= 2 and vertices[-1][1:] == vertices[0][1:]:
        vertices = vertices[:-1]  # the closing point repeats vertex 1
    if len(vertices) < 3:
        fail(
            points[-1][0],
            None,
            f"a fence list needs a return point and at least 3 vertices, got {len(points)} points",
        )
    _, rlat, rlon = points[0]
    fence = [
        MissionItem(
            seq=0,
            frame=MavFrame.GLOBAL_RELATIVE_ALT_INT,
            command=MavCmd.NAV_FENCE_RETURN_POINT,
            x=deg_to_e7(rlat, limit=90.0),
            y=deg_to_e7(rlon),
            mission_type=MissionType.FENCE,
        )
    ]
    for _, lat, lon in vertices:
        fence.append(
            MissionItem(
                seq=len(fence),
                frame=MavFrame.GLOBAL_INT,
                command=MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                param1=float(len(vertices)),
                x=deg_to_e7(lat, limit=90.0),
                y=deg_to_e7(lon),
                mission_type=MissionType.FENCE,
            )
        )
    note = (
        f"{source}: read as an old MAVProxy fence list: line {points[0][0]} is the return "
        f"point, the other {len(vertices)} points one inclusion polygon"
    )
    return Mission(firmware=firmware, fence=tuple(fence), warnings=(note,))


def _legacy_rally(source: str, firmware: str, lines: list[str], fail: _Fail) -> Mission:
    """MAVProxy's old rally list: ``RALLY lat lon alt break_alt land_dir flags`` lines."""
    rally: list[MissionItem] = []
    dropped: list[int] = []
    for number, raw in _data_lines(lines, 0):
        cols = raw.split()
        if len(cols) != 7 or cols[0] != "RALLY":
            fail(
                number,
                None,
                "expected 'RALLY lat lon alt break_alt land_dir flags' (7 fields), got "
                f"{raw[:40]!r}",
            )
        values: list[float] = []
        for c in cols[1:]:
            if not _FLOAT_RE.fullmatch(c) or not math.isfinite(float(c)):
                fail(number, None, f"expected a number, got {c[:30]!r}")
            values.append(float(c))
        lat, lon, alt, break_alt, land_dir, flags = values
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            fail(number, None, f"latitude/longitude out of range: {raw[:40]!r}")
        if break_alt or land_dir or flags:
            dropped.append(number)
        rally.append(
            MissionItem(
                seq=len(rally),
                frame=MavFrame.GLOBAL_RELATIVE_ALT_INT,
                command=MavCmd.NAV_RALLY_POINT,
                x=deg_to_e7(lat, limit=90.0),
                y=deg_to_e7(lon),
                z=alt,  # metres above home (pymavlink 2.4.50 multiplies it by 1000: a bug)
                mission_type=MissionType.RALLY,
            )
        )
    if not rally:
        fail(len(lines), None, "no RALLY lines")
    warnings = [f"{source}: read as an old MAVProxy rally list ({len(rally)} points)"]
    if dropped:
        warnings.append(
            f"{source}: {_lines_text(dropped)}: break altitude, landing direction and flags "
            "are not part of a NAV_RALLY_POINT item and were left out (ArduPilot takes them "
            "from RALLY_* parameters)"
        )
    return Mission(firmware=firmware, rally=tuple(rally), warnings=tuple(warnings))


def from_wpl(text: str, source: str = "<wpl>", firmware: str = "ardupilot") -> Mission:
    """Parse a ``QGC WPL 110`` (or 120) file, or MAVProxy's old fence / rally lists.

    ``firmware`` says whether the home row stays as seq 0 (ArduPilot) or becomes only
    ``Mission.home`` (PX4). A file of fence (5000-5099) or rally (5100) rows is a fence or
    rally list, with no home row. Renumbered rows, a missing home row and fence or rally
    rows inside a mission are read and reported in ``Mission.warnings``. Raises
    :class:`MissionFileError` for what cannot be read.
    """
    if firmware not in FIRMWARES:
        raise ValueError(f"firmware must be one of {', '.join(FIRMWARES)}, got {firmware!r}")
    fail = _Fail(source)
    lines = _lines_of(text)
    if not lines or not lines[0].strip():
        fail(1, None, f"file is empty; expected the header {HEADER!r}")
    header = lines[0].strip()
    if header.startswith("RALLY"):
        return _legacy_rally(source, firmware, lines, fail)
    if _LEGACY_FENCE_RE.fullmatch(header):
        return _legacy_fence(source, firmware, lines, fail)
    words = header.split()
    if words not in (["QGC", "WPL", "110"], ["QGC", "WPL", "120"]):
        hint = " (versions 110 and 120 are known)" if words[:2] == ["QGC", "WPL"] else ""
        fail(1, None, f"expected the header {HEADER!r}, got {header[:40]!r}{hint}")
    version = words[2]
    rows = [(number, _row(fail, number, raw)) for number, raw in _data_lines(lines, 1)]
    commands = {it.command for _, it in rows}
    if rows and all(c in _FENCE_COMMANDS for c in commands):
        return _list_file(source, firmware, rows, MissionType.FENCE)
    if rows and commands == {_RALLY_COMMAND}:
        return _list_file(source, firmware, rows, MissionType.RALLY)
    return _mission_file(source, firmware, version == "110", rows)


def _mission_file(
    source: str, firmware: str, home_row_format: bool, rows: list[tuple[int, MissionItem]]
) -> Mission:
    warnings: list[str] = []
    odd = [n for n, it in rows if it.command in _FENCE_COMMANDS or it.command == _RALLY_COMMAND]
    if odd:
        # pymavlink and QGroundControl keep them as mission items too; an autopilot refuses
        # them in the mission list.
        warnings.append(
            f"{source}: {_lines_text(odd)}: fence or rally commands among mission items; "
            "they stay mission items (a fence or rally file holds nothing else)"
        )
    if not rows:
        warnings.append(f"{source}: the file holds no mission items")
        return Mission(firmware=firmware, warnings=tuple(warnings))

    number0, first = rows[0]
    has_home = (
        home_row_format
        and first.seq == 0
        and first.command in (0, MavCmd.NAV_WAYPOINT)
        and first.frame in GLOBAL_FRAMES
    )
    if has_home:
        if first.command == 0:
            first = replace(first, command=MavCmd.NAV_WAYPOINT)  # Mission Planner's fallback
        home_row = first
        lat, lon = e7_to_deg(first.x), e7_to_deg(first.y)
        if first.frame in (MavFrame.GLOBAL, MavFrame.GLOBAL_INT):
            home: tuple[float, float, float] | None = (lat, lon, first.z)
        else:
            home = (lat, lon, math.nan)
            warnings.append(
                f"{source}:{number0}: the home row is in frame {file_frame(first.frame)} "
                f"({frame_name(file_frame(first.frame))}), so its altitude {first.z:g} is "
                "not a height above sea level; the home altitude is unknown"
            )
        if first.x == 0 and first.y == 0:
            warnings.append(
                f"{source}:{number0}: the home row is at latitude 0, longitude 0 (Mission "
                "Planner writes this when it knows no home); ArduPilot replaces it with the "
                "vehicle's home, a .plan file would show home there"
            )
        body, seq_map, changed = _renumbered(rows[1:], 1, 0)
        offset = 0
    else:
        if not home_row_format:
            why = "QGC WPL 120 files have no home row"
            offset = 1  # their seq (and DO_JUMP targets) count without home
        elif first.seq == 0:
            why = (
                f"row 0 is {command_name(first.command)} in frame {frame_name(first.frame)}, "
                "not a home position (NAV_WAYPOINT in a global frame)"
            )
            offset = 1
        else:
            why = f"the first row is seq {first.seq}, not 0 (the home row)"
            offset = 0
        body, seq_map, changed = _renumbered(rows, 1, offset)
        anchor = next((it for it in body if it.frame in GLOBAL_FRAMES), None)
        lat = e7_to_deg(anchor.x) if anchor else 0.0
        lon = e7_to_deg(anchor.y) if anchor else 0.0
        home = (lat, lon, math.nan) if anchor else None
        home_row = home_item((lat, lon, math.nan))
        placeholder = (
            "a placeholder home at the first position is item 0 (ArduPilot replaces item 0 "
            "with the vehicle's home)"
            if firmware == "ardupilot"
            else "PX4 needs no home item"
        )
        warnings.append(
            f"{source}:{number0}: no home row ({why}): every row is a mission item; " + placeholder
        )
    if changed:
        warnings.append(
            f"{source}: {_lines_text(changed)}: the seq column has gaps or repeats; these "
            "rows were renumbered in file order (as pymavlink does), and DO_JUMP targets "
            "follow them"
        )
    items = [home_row]
    for it in body:
        if it.command == MavCmd.DO_JUMP and it.param1 == int(it.param1):
            target = int(it.param1)
            new = 0 if has_home and target == 0 else seq_map.get(target, target + offset)
            it = replace(it, param1=float(new))
        items.append(it)
    rest = items[1:]
    altitude_frame = (
        "amsl"
        if any(it.frame == MavFrame.GLOBAL_INT for it in rest)
        and not any(it.frame == MavFrame.GLOBAL_RELATIVE_ALT_INT for it in rest)
        else "relative"
    )
    mission = Mission(
        firmware="ardupilot",
        items=tuple(items),
        home=home,
        altitude_frame=altitude_frame,
        warnings=tuple(warnings),
    )
    if firmware == "px4":
        px4_items = []
        for it in rest:
            if it.command == MavCmd.DO_JUMP:
                it = replace(it, param1=it.param1 - 1)
            px4_items.append(it.with_seq(it.seq - 1))
        mission = replace(mission, firmware="px4", items=tuple(px4_items))
        return replace(mission, warnings=(*warnings, *flavour_warnings(mission)))
    return mission
