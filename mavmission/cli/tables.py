"""Render a mission as rich tables for ``mavmission show``: seq, command, frame, position."""

from __future__ import annotations

import math

from rich.console import Console
from rich.table import Table

from mavmission.mission.geodesy import e7_to_deg
from mavmission.mission.items import Mission, MissionItem
from mavmission.mission.mavlink_enums import GLOBAL_FRAMES, command_name, frame_name

__all__ = ["RICH_ROWS", "mission_tables", "plain_table", "print_mission"]


def _p(value: float) -> str:
    return "NaN" if math.isnan(value) else f"{value:g}"


_COLUMNS = ("seq", "command", "frame", "lat", "lon", "alt", "p1", "p2", "p3", "p4")
_LEFT = ("command", "frame")
#: Lists longer than this are printed as plain aligned columns, not as a rich table: rich
#: spends about 5,000 Python calls on each table row, so a 65,535-item plan took minutes
#: (``convert`` of the same file takes seconds).
RICH_ROWS = 1000


def _row(it: MissionItem) -> list[str]:
    if it.frame in GLOBAL_FRAMES:
        lat, lon = f"{e7_to_deg(it.x):.7f}", f"{e7_to_deg(it.y):.7f}"
        alt = f"{it.z:.2f}"
    else:
        lat = lon = alt = "-"
    return [
        str(it.seq),
        command_name(it.command),
        frame_name(it.frame),
        lat,
        lon,
        alt,
        *(_p(v) for v in it.params),
    ]


def _table(title: str, items: tuple[MissionItem, ...]) -> Table:
    table = Table(title=title, title_justify="left")
    for name in _COLUMNS:
        table.add_column(name, justify="left" if name in _LEFT else "right")
    for it in items:
        table.add_row(*_row(it))
    return table


def plain_table(title: str, items: tuple[MissionItem, ...]) -> str:
    """The same columns as plain text, aligned, in time linear in the number of items."""
    rows = [list(_COLUMNS), *(_row(it) for it in items)]
    widths = [max(len(r[c]) for r in rows) for c in range(len(_COLUMNS))]
    lines = [title]
    for r in rows:
        cells = [
            v.ljust(w) if name in _LEFT else v.rjust(w)
            for v, w, name in zip(r, widths, _COLUMNS, strict=True)
        ]
        lines.append("  ".join(cells).rstrip())
    return "\n".join(lines) + "\n"


def mission_tables(mission: Mission) -> list[Table]:
    """One table for the mission list, and one each for fence and rally when present."""
    tables = [_table("mission", mission.items)]
    if mission.fence:
        tables.append(_table("geofence", mission.fence))
    if mission.rally:
        tables.append(_table("rally points", mission.rally))
    return tables


def print_mission(mission: Mission, *, title: str, console: Console | None = None) -> None:
    """Print a header line (firmware, home, altitude frame) and the tables to stdout."""
    out = console or Console()
    if console is None and not out.is_terminal:
        out = Console(width=160)  # pipes and files get whole names, not "NAV_WA…"
    home = (
        "none"
        if mission.home is None
        else f"{mission.home[0]:.7f}, {mission.home[1]:.7f}, {mission.home[2]:.2f} m AMSL"
    )
    out.print(
        f"{title}: {mission.firmware}, altitude {mission.altitude_frame}, home {home}",
        highlight=False,
    )
    lists = [("mission", mission.items), ("geofence", mission.fence)]
    lists.append(("rally points", mission.rally))
    for title, items in lists:
        if title != "mission" and not items:
            continue
        if len(items) > RICH_ROWS:
            out.file.write(plain_table(title, items))
        else:
            out.print(_table(title, items))
