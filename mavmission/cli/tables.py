"""Render a mission as rich tables for ``mavmission show``: seq, command, frame, position."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from rich.console import Console
from rich.table import Table

from mavmission.mission.items import ComplexItem, Mission, MissionItem
from mavmission.mission.mavlink_enums import GLOBAL_FRAMES, command_name, frame_name
from mavmission.world.geodesy import e7_to_deg

if TYPE_CHECKING:
    from mavmission.routes.check import MissionCheck
    from mavmission.routes.reroute import Reroute

__all__ = [
    "RICH_ROWS",
    "check_table",
    "mission_tables",
    "plain_table",
    "print_batch",
    "print_mission",
    "reroute_table",
]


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
        alt = "unknown" if math.isnan(it.z) else f"{it.z:.2f}"
        if it.above_terrain is not None:
            # QGroundControl's "calculated above terrain": AMSL once computed.
            computed = "not computed" if math.isnan(it.z) else alt
            alt = f"terrain+{it.above_terrain:g} ({computed})"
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


def _complex_table(complex_items: tuple[ComplexItem, ...]) -> Table:
    table = Table(
        title="complex items (expanded into their stored waypoints)", title_justify="left"
    )
    for name in ("kind", "items", "boundary (lat, lon)"):
        table.add_column(name, justify="left")
    for c in complex_items:
        corners = "; ".join(f"{lat:.7f}, {lon:.7f}" for lat, lon in c.boundary) or "-"
        table.add_row(c.kind, f"{c.first_seq}-{c.last_seq}", corners)
    return table


def mission_tables(mission: Mission) -> list[Table]:
    """One table for the mission list, one for surveys, and one each for fence and rally
    when present."""
    tables = [_table("mission", mission.items)]
    if mission.complex_items:
        tables.append(_complex_table(mission.complex_items))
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
    if mission.home is None:
        home = "none"
    else:
        lat, lon, alt = mission.home
        height = "altitude unknown" if math.isnan(alt) else f"{alt:.2f} m AMSL"
        home = f"{lat:.7f}, {lon:.7f}, {height}"
    out.print(
        f"{title}: {mission.firmware}, altitude {mission.altitude_frame}, home {home}",
        highlight=False,
    )
    if max(len(mission.items), len(mission.fence), len(mission.rally)) <= RICH_ROWS:
        for table in mission_tables(mission):
            out.print(table)
        return
    lists = [("mission", mission.items), ("geofence", mission.fence)]
    lists.append(("rally points", mission.rally))
    for title, items in lists:
        if title != "mission" and not items:
            continue
        if len(items) > RICH_ROWS:
            out.file.write(plain_table(title, items))
        else:
            out.print(_table(title, items))
        if title == "mission" and mission.complex_items:
            out.print(_complex_table(mission.complex_items))


def _m(value: float | None) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{value:.2f}"


def check_table(check: MissionCheck) -> Table:
    """``mavmission check``: one row per leg, its clearance and the nearest obstacle."""
    table = Table(title="legs", title_justify="left")
    for name in (
        "from",
        "to",
        "commands",
        "length m",
        "clearance m",
        "nearest obstacle",
        "verdict",
    ):
        table.add_column(name, justify="right" if name.endswith(" m") else "left")
    for r in check.legs:
        leg = r.leg
        to = f"home (RTL {leg.rtl_seq})" if leg.kind == "rtl" else f"{leg.b.seq}"
        what = f"{command_name(leg.a.command)} -> " + (
            "home" if leg.kind == "rtl" else command_name(leg.b.command)
        )
        table.add_row(
            str(leg.a.seq),
            to,
            what,
            f"{r.length:.1f}",
            _m(r.clearance),
            r.obstacle or "-",
            "clear" if r.ok else "CROSSES",
        )
    return table


def reroute_table(reroute: Reroute) -> Table:
    """``mavmission reroute``: one row per changed leg."""
    table = Table(title="changed legs", title_justify="left")
    for name in ("from", "to", "crossed", "added waypoints", "extra length m", "extra cost"):
        table.add_column(name, justify="left" if name == "crossed" else "right")
    for c in reroute.changed:
        to = f"home (RTL {c.leg.rtl_seq})" if c.leg.kind == "rtl" else str(c.leg.b.seq)
        seqs = ", ".join(str(s) for s in c.added_seqs)
        table.add_row(
            str(c.leg.a.seq),
            to,
            c.obstacle,
            f"{c.added} (seq {seqs})",
            f"{c.extra_length:.2f}",
            f"{c.extra_cost:.2f}",
        )
    return table


#: A batch table lists every map up to this many; beyond, only the maps without "ok".
BATCH_TABLE_ROWS = 40


def print_batch(rows: Sequence[Any], *, console: Console | None = None) -> None:
    """The batch summary as a table: every map for small batches, the problems for big ones."""
    out = console or Console()
    if console is None and not out.is_terminal:
        out = Console(width=160)
    shown = list(rows)
    title = "batch"
    if len(shown) > BATCH_TABLE_ROWS:
        shown = [r for r in rows if r.status != "ok"][:BATCH_TABLE_ROWS]
        if not shown:
            return
        title = f"batch: the first {len(shown)} maps without status ok (all in summary.csv)"
    table = Table(title=title, title_justify="left")
    for name in ("map", "status", "cost", "turns", "gap", "plan s", "worker", "error"):
        table.add_column(name, justify="left" if name in ("map", "status", "error") else "right")

    def num(v: float | None, spec: str) -> str:
        return "-" if v is None else format(v, spec)

    for r in shown:
        worker = "resumed" if r.resumed else r.worker.removeprefix("tcp://")
        table.add_row(
            r.name,
            r.status,
            num(r.cost, ".2f"),
            "-" if r.turns is None else str(r.turns),
            num(r.gap, ".3f"),
            num(r.plan_s, ".2f"),
            worker,
            r.error,
        )
    out.print(table)
