"""The batch's files: one folder per map, what ``--resume`` may skip, and the summary.

``OUTDIR/<map name>/`` holds the mission files and ``result.json`` (the ``plan --json``
object plus a ``batch`` record: the map's SHA-256, the options, status, worker). Every file
is written atomically and ``result.json`` last, so a folder with a ``result.json`` is a
finished map whatever happened to the client: that is what ``--resume`` relies on. Maps
that failed (a dead worker, a hard timeout) get no ``result.json`` and are planned again.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from mavmission.atomic import write_bytes_atomic, write_text_atomic
from mavmission.batch.engine import FILE_NAMES, BatchOptions, MapInput, MapOutcome
from mavmission.errors import InputError

__all__ = [
    "RESULT_FILE",
    "SUMMARY_COLUMNS",
    "Row",
    "exit_status",
    "prepare_outdir",
    "previous_outcome",
    "record",
    "write_summary",
]

RESULT_FILE = "result.json"
SUMMARY_COLUMNS = (
    "map",
    "name",
    "status",
    "cost",
    "turns",
    "lower_bound",
    "gap",
    "plan_s",
    "worker",
    "attempts",
    "error",
)
#: Exit code per status; the batch exits with the first of 2, 3, 1 that any map has.
_EXIT = {"ok": 0, "bad_input": 2, "no_path": 3, "failed": 1}
#: Statuses whose result.json is final (planned again on --resume only if map or options
#: changed); the others leave no result.json behind.
_FINAL = ("ok", "timeout", "no_path", "bad_input")


@dataclass(frozen=True)
class Row:
    """One line of ``summary.csv``."""

    map: str
    name: str
    status: str
    cost: float | None
    turns: int | None
    lower_bound: float | None
    gap: float | None
    plan_s: float | None
    worker: str
    attempts: int
    error: str
    #: Taken from an earlier run's result.json (``--resume``); not a column.
    resumed: bool = False
    has_mission: bool = False

    @property
    def exit_code(self) -> int:
        if self.status == "timeout":
            return 0 if self.has_mission else 3
        return _EXIT[self.status]

    def as_dict(self) -> dict[str, Any]:
        out = asdict(self)
        del out["has_mission"]
        return out


def prepare_outdir(outdir: str | os.PathLike[str]) -> Path:
    """Create OUTDIR (and parents) or fail as bad input before any map is planned."""
    path = Path(outdir)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise InputError(f"-o {os.fspath(outdir)}: exists and is not a directory") from None
    except OSError as exc:
        raise InputError(f"-o {os.fspath(outdir)}: cannot create: {exc.strerror}") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise InputError(f"-o {os.fspath(outdir)}: directory is not writable")
    return path


def previous_outcome(outdir: Path, item: MapInput, options: BatchOptions) -> MapOutcome | None:
    """The finished outcome in ``OUTDIR/<name>/result.json``, if it is for this map text and
    these options; ``None`` means plan it (again)."""
    try:
        doc = json.loads((outdir / item.name / RESULT_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    batch = doc.get("batch") if isinstance(doc, dict) else None
    if not isinstance(batch, dict):
        return None
    if batch.get("map_sha256") != item.sha256 or batch.get("options") != options.fingerprint():
        return None
    if batch.get("status") not in _FINAL:
        return None
    result = {k: v for k, v in doc.items() if k != "batch"} or None
    return MapOutcome(
        item.name,
        item.source,
        item.sha256,
        str(batch["status"]),
        result=None if batch["status"] == "bad_input" else result,
        error=str(batch.get("error", "")),
        worker=str(batch.get("worker", "")),
        attempts=int(batch.get("attempts", 1)),
        seconds=float(batch.get("seconds", 0.0)),
        resumed=True,
    )


def record(outdir: Path, outcome: MapOutcome, options: BatchOptions) -> Row:
    """Write one map's folder (unless resumed) and return its summary row."""
    if not outcome.resumed:
        _write_folder(outdir / outcome.name, outcome, options)
    res = outcome.result or {}
    return Row(
        map=outcome.source,
        name=outcome.name,
        status=outcome.status,
        cost=_number(res.get("cost")),
        turns=res.get("turns"),
        lower_bound=_number(res.get("lower_bound")),
        gap=_number(res.get("gap")),
        plan_s=_number(res.get("time_s")),
        worker=outcome.worker,
        attempts=outcome.attempts,
        error=outcome.error,
        resumed=outcome.resumed,
        has_mission=outcome.has_mission,
    )


def _write_folder(folder: Path, outcome: MapOutcome, options: BatchOptions) -> None:
    try:
        folder.mkdir(exist_ok=True)
    except OSError as exc:
        raise InputError(f"{os.fspath(folder)}: cannot create: {exc.strerror}") from None
    # Files of an earlier run that this one does not write would pass for this run's.
    stale = [*FILE_NAMES.values(), RESULT_FILE]
    for name in stale:
        if name not in outcome.files:
            with contextlib.suppress(FileNotFoundError):
                (folder / name).unlink()
    for name, data in outcome.files.items():
        write_bytes_atomic(folder / name, data)
    if outcome.status not in _FINAL:
        return
    doc: dict[str, Any] = dict(outcome.result or {"error": "bad_input"})
    if outcome.has_mission:
        doc["files"] = [os.fspath(folder / n) for n in doc.get("files", [])]
        if doc.get("plot"):
            doc["plot"] = os.fspath(folder / doc["plot"])
    doc["batch"] = {
        "map_sha256": outcome.sha256,
        "options": options.fingerprint(),
        "status": outcome.status,
        "error": outcome.error,
        "worker": outcome.worker,
        "attempts": outcome.attempts,
        "seconds": round(outcome.seconds, 4),
    }
    # result.json last: its presence says the folder is complete.
    write_text_atomic(folder / RESULT_FILE, json.dumps(doc, indent=1, allow_nan=False) + "\n")


def _number(value: Any) -> float | None:
    if isinstance(value, int | float) and math.isfinite(value):
        return float(value)
    return None


def exit_status(rows: Iterable[Row]) -> int:
    """0 when every map got a mission; else 2 (bad input), 3 (no path), 1 (failed), first
    that applies."""
    codes = {r.exit_code for r in rows}
    for code in (2, 3, 1):
        if code in codes:
            return code
    return 0


def write_summary(
    outdir: Path, rows: Sequence[Row], meta: dict[str, Any]
) -> tuple[dict[str, Any], list[str]]:
    """Write ``summary.csv`` and ``summary.json``; returns the JSON document and the paths."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=SUMMARY_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        values = row.as_dict()
        writer.writerow({c: "" if values[c] is None else values[c] for c in SUMMARY_COLUMNS})
    counts = {s: sum(1 for r in rows if r.status == s) for s in ("ok", "timeout", "no_path")}
    counts |= {s: sum(1 for r in rows if r.status == s) for s in ("bad_input", "failed")}
    doc: dict[str, Any] = {
        "maps": len(rows),
        "with_mission": sum(1 for r in rows if r.has_mission),
        "counts": counts,
        "resumed": sum(1 for r in rows if r.resumed),
        "exit_code": exit_status(rows),
        **meta,
        "rows": [r.as_dict() for r in rows],
    }
    csv_path, json_path = outdir / "summary.csv", outdir / "summary.json"
    write_text_atomic(csv_path, buf.getvalue())
    write_text_atomic(json_path, json.dumps(doc, indent=1, allow_nan=False) + "\n")
    return doc, [os.fspath(csv_path), os.fspath(json_path)]
