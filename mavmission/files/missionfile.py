"""Read and write mission files by suffix, and export a planned mission to several files.

``.plan`` is QGroundControl JSON (:mod:`mavmission.files.qgcplan`); ``.waypoints``, ``.wpl`` and
``.txt`` are ``QGC WPL 110`` (:mod:`mavmission.files.wpl`), the suffixes QGroundControl and
Mission Planner use. Every output goes through :func:`mavmission.atomic.write_text_atomic`,
and every output of one call is rendered before the first is written, so bad input never
leaves a file half-written or a set of files half-updated.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from mavmission.atomic import write_text_atomic
from mavmission.errors import MissionFileError
from mavmission.mission.items import Mission
from mavmission.world.mapfile import FIRMWARES, MapSpec

__all__ = [
    "LEGACY_PLAN_SUFFIXES",
    "MAX_MISSION_BYTES",
    "PLAN_SUFFIXES",
    "WPL_SUFFIXES",
    "check_flyable",
    "export_files",
    "file_kind",
    "lost_in",
    "read_mission_file",
    "render_checked",
    "render_mission",
    "write_mission_file",
    "write_output",
]

PLAN_SUFFIXES = (".plan",)
#: QGroundControl 3.x's JSON missions and fences: read (as a .plan), never written.
LEGACY_PLAN_SUFFIXES = (".mission", ".fence")
WPL_SUFFIXES = (".waypoints", ".wpl", ".txt")
#: Refuse mission files larger than this before reading them.
MAX_MISSION_BYTES = 50 * 1024 * 1024


def file_kind(path: str | os.PathLike[str], *, writing: bool = False) -> str:
    """``"plan"`` or ``"wpl"`` from the suffix; :class:`MissionFileError` for anything else.

    ``.mission`` and ``.fence`` (QGroundControl 3.x) read as a .plan; mavmission does not
    write them.
    """
    suffix = Path(path).suffix.lower()
    if suffix in PLAN_SUFFIXES:
        return "plan"
    if suffix in WPL_SUFFIXES:
        return "wpl"
    if suffix in LEGACY_PLAN_SUFFIXES:
        if not writing:
            return "plan"
        raise MissionFileError(
            f"{os.fspath(path)}: mavmission reads QGroundControl's old .mission and .fence "
            "files but writes .plan (which QGroundControl reads); name the output .plan"
        )
    known = PLAN_SUFFIXES + WPL_SUFFIXES + LEGACY_PLAN_SUFFIXES
    raise MissionFileError(
        f"{os.fspath(path)}: unknown mission file type {suffix or '(no suffix)'!r}; "
        f"expected {', '.join(known)}"
    )


def read_mission_file(path: str | os.PathLike[str], *, firmware: str | None = None) -> Mission:
    """Read a .plan or WPL file into a :class:`Mission`.

    ``firmware``: for .plan, converts to that flavour if the file says otherwise (and is
    required when the file's firmwareType is generic); for WPL, says how to read line 0
    (default ``ardupilot``: line 0 is the seq-0 home item; ``px4``: it becomes only
    ``Mission.home``).
    """
    if firmware is not None and firmware not in FIRMWARES:
        raise MissionFileError(f"firmware must be one of {', '.join(FIRMWARES)}, got {firmware!r}")
    source = os.fspath(path)
    kind = file_kind(source)
    try:
        size = os.stat(source).st_size
        if size > MAX_MISSION_BYTES:
            raise MissionFileError(
                f"{source}: file is {size / 1e6:.1f} MB; mission files are limited to "
                f"{MAX_MISSION_BYTES / 1e6:.0f} MB"
            )
        with open(source, "rb") as fh:
            raw = fh.read(MAX_MISSION_BYTES + 1)
    except FileNotFoundError:
        raise MissionFileError(f"{source}: file not found") from None
    except IsADirectoryError:
        raise MissionFileError(f"{source}: is a directory, not a mission file") from None
    except OSError as exc:
        raise MissionFileError(f"{source}: cannot read file: {exc.strerror}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise MissionFileError(
            f"{source}: not UTF-8 text (bad byte at offset {exc.start})"
        ) from None
    if kind == "plan":
        from mavmission.files.qgcplan import from_plan

        return from_plan(text, source, firmware=firmware)
    from mavmission.files.wpl import from_wpl

    return from_wpl(text, source, firmware=firmware or "ardupilot")


def check_flyable(source: str | os.PathLike[str], mission: Mission) -> None:
    """Refuse, before any upload, what a vehicle cannot fly as the file has it.

    Today that is QGroundControl's "calculated above terrain" items whose AMSL altitude the
    file does not hold yet: only QGroundControl computes it, from its terrain data.
    """
    pending = mission.terrain_pending()
    if pending:
        raise MissionFileError(
            f"{os.fspath(source)}: items {pending} are QGroundControl 'calculated above "
            "terrain' altitudes that have not been computed (the file holds null); "
            "mavmission has no terrain data to compute them. Open the plan in "
            "QGroundControl with terrain data and save it (or upload from there), or give "
            "those items a relative or terrain-frame altitude"
        )


def render_mission(path: str | os.PathLike[str], mission: Mission) -> str:
    """The text :func:`write_mission_file` would write to ``path``.

    What the format cannot hold as written (an unknown fence command in a .plan, an
    altitude still waiting for terrain data in WPL) is a :class:`MissionFileError`.
    """
    kind = file_kind(path, writing=True)
    try:
        if kind == "plan":
            from mavmission.files.qgcplan import to_plan

            return to_plan(mission)
        from mavmission.files.wpl import to_wpl

        return to_wpl(mission)
    except MissionFileError as exc:
        raise MissionFileError(f"{os.fspath(path)}: cannot write this mission: {exc}") from None
    except ValueError as exc:
        hint = ""
        if kind == "plan" and str(exc).startswith("fence item"):
            hint = (
                " (a .plan's geoFence holds only polygons, circles and a return point; a WPL "
                "file, .waypoints or .txt, keeps the fence list as it is)"
            )
        raise MissionFileError(
            f"{os.fspath(path)}: cannot write this mission: {exc}{hint}"
        ) from None


def render_checked(path: str | os.PathLike[str], mission: Mission) -> str:
    """:func:`render_mission`, then the text read back with our own reader.

    For lists that come from elsewhere (a vehicle's download): a file mavmission would
    write but then refuse to read is never written. Raises the reader's
    :class:`MissionFileError`, or the writer's ``ValueError`` for a value no file holds.
    """
    text = render_mission(path, mission)
    source = f"{os.fspath(path)} (as it would be written)"
    if file_kind(path) == "plan":
        from mavmission.files.qgcplan import from_plan

        from_plan(text, source)
    else:
        from mavmission.files.wpl import from_wpl

        firmware = mission.firmware if mission.firmware in FIRMWARES else "ardupilot"
        from_wpl(text, source, firmware=firmware)
    return text


def lost_in(path: str | os.PathLike[str], mission: Mission) -> list[str]:
    """What writing ``mission`` to ``path`` leaves out or changes.

    A WPL file holds one list (the mission, or a fence or rally list on its own); a .plan
    holds no complex items of its own making, so surveys are written as their waypoints.
    """
    notes = []
    for c in mission.complex_items:
        notes.append(
            f"the {c.kind} (items {c.first_seq}-{c.last_seq}) is written as its "
            f"{c.last_seq - c.first_seq + 1} waypoints"
            + ("; QGroundControl cannot edit them as a survey" if file_kind(path) == "plan" else "")
        )
    if file_kind(path) == "plan":
        return notes
    from mavmission.files.wpl import wpl_list

    terrain = [it.seq for it in mission.items if it.above_terrain is not None]
    if terrain:
        notes.append(
            f"items {terrain} lose QGroundControl's 'calculated above terrain' mode: WPL keeps "
            "the AMSL altitude QGroundControl computed"
        )

    listed = wpl_list(mission)
    if mission.fence and listed is not mission.fence:
        notes.append(f"the geofence ({len(mission.fence)} items) is not stored in WPL files")
    if mission.rally and listed is not mission.rally:
        notes.append(f"the rally points ({len(mission.rally)}) are not stored in WPL files")
    return notes


def write_output(path: str | os.PathLike[str], text: str) -> None:
    """Atomic write; an unwritable path is a :class:`MissionFileError` naming it."""
    try:
        write_text_atomic(path, text)
    except OSError as exc:
        raise MissionFileError(
            f"{os.fspath(path)}: cannot write file: {exc.strerror or exc}"
        ) from None


def write_mission_file(path: str | os.PathLike[str], mission: Mission) -> None:
    """Write ``mission`` as .plan or WPL (by suffix), atomically."""
    write_output(path, render_mission(path, mission))


def export_files(
    spec: MapSpec,
    path: Sequence[Sequence[float]],
    mission: Mission,
    *,
    plan: str | os.PathLike[str] | None = None,
    wpl: str | os.PathLike[str] | None = None,
    geojson: str | os.PathLike[str] | None = None,
) -> list[str]:
    """Write the requested files (any subset); returns the paths written, in that order.

    The .plan and WPL outputs are written in their own format whatever their suffix.
    """
    # Each writer is imported only when its file is asked for: a bare `plan --json` loads none.
    outputs: list[tuple[str, str]] = []
    if plan is not None:
        from mavmission.files.qgcplan import to_plan

        outputs.append((os.fspath(plan), to_plan(mission)))
    if wpl is not None:
        from mavmission.files.wpl import to_wpl

        outputs.append((os.fspath(wpl), to_wpl(mission)))
    if geojson is not None:
        from mavmission.files.geojson import to_geojson

        outputs.append((os.fspath(geojson), to_geojson(spec, path, mission)))
    for target, text in outputs:
        write_output(target, text)
    return [target for target, _ in outputs]
