"""Uploads, downloads, clears and set-current over a :class:`Connection`, and read-back
verification: the operations a user asks for, each a sequence of protocol operations.
"""

from __future__ import annotations

import struct
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

from mavmission.errors import (
    LinkError,
    MissionRejected,
    ProtocolError,
    TransferTimeout,
    VerificationError,
)
from mavmission.mavlink.connection import (
    MAV_AUTOPILOT_ARDUPILOTMEGA,
    MAV_AUTOPILOT_PX4,
    Connection,
    ProgressCallback,
    enum_name,
)
from mavmission.mavlink.protocol import (
    ALL_TYPES,
    ClearOp,
    DownloadOp,
    OpState,
    SetCurrentOp,
    Timing,
    UploadOp,
    type_name,
)
from mavmission.mission.items import Mission, MissionItem, MissionType
from mavmission.mission.validity import problems_in

__all__ = [
    "ListReport",
    "UploadReport",
    "clear_mission",
    "compare_lists",
    "download_mission",
    "set_current",
    "upload_mission",
]


# --------------------------------------------------------------------------- reports


@dataclass(frozen=True)
class ListReport:
    """How the transfer of one list went."""

    mission_type: int
    count: int
    seconds: float
    resends: int
    #: The final MISSION_ACK never came; the read-back decided.
    ack_lost: bool = False
    verified: bool = False
    invalid_sequence_acks: int = 0
    legacy_requests: int = 0


@dataclass(frozen=True)
class UploadReport:
    """What :func:`upload_mission` did; raised errors mean nothing here is a success."""

    url: str
    target_system: int
    target_component: int
    firmware: str
    lists: tuple[ListReport, ...]
    seconds: float
    statustext: tuple[str, ...] = ()

    @property
    def items(self) -> int:
        return sum(r.count for r in self.lists)


def _f32(value: float) -> float:
    return float(struct.unpack("<f", struct.pack("<f", value))[0])


# --------------------------------------------------------------------------- verification


def _normalise(item: MissionItem) -> MissionItem:
    """What survives the wire: float32 params and z; ``current`` is the vehicle's business."""
    return replace(
        item,
        param1=_f32(item.param1),
        param2=_f32(item.param2),
        param3=_f32(item.param3),
        param4=_f32(item.param4),
        z=_f32(item.z),
        current=0,
    )


def compare_lists(
    sent: Sequence[MissionItem],
    got: Sequence[MissionItem],
    *,
    home_at_zero: bool = False,
    max_lines: int = 12,
) -> list[str]:
    """Readable differences between what we sent and what the vehicle holds; [] if equal.

    Allowed differences: float32 rounding of params and z, the ``current`` flag, and on
    ArduPilot's mission list the content of seq 0 (home, which the vehicle overwrites).
    """
    lines: list[str] = []
    if len(sent) != len(got):
        lines.append(f"sent {len(sent)} items, the vehicle holds {len(got)}")
    for index, (a, b) in enumerate(zip(sent, got, strict=False)):
        if home_at_zero and index == 0:
            continue
        diffs = _normalise(a).differences(_normalise(b))
        if diffs:
            lines.append(f"seq {index}: " + "; ".join(f"{d} (sent != vehicle)" for d in diffs))
    if len(lines) > max_lines:
        lines = [*lines[:max_lines], f"... and {len(lines) - max_lines} more differences"]
    return lines


# --------------------------------------------------------------------------- high level


def _lists_of(mission: Mission) -> list[tuple[int, tuple[MissionItem, ...]]]:
    out: list[tuple[int, tuple[MissionItem, ...]]] = [(MissionType.MISSION, mission.items)]
    if mission.fence:
        out.append((MissionType.FENCE, mission.fence))
    if mission.rally:
        out.append((MissionType.RALLY, mission.rally))
    return out


def _download_list(
    conn: Connection,
    mission_type: int,
    timing: Timing | None,
    progress: ProgressCallback | None,
    phase: str,
) -> list[MissionItem]:
    # A vehicle that is neither PX4 nor ArduPilot (MAVSDK's server says GENERIC) gets the
    # pointer resync of DownloadOp; PX4 would abort on it, ArduPilot serves any seq.
    resync = conn.autopilot not in (MAV_AUTOPILOT_PX4, MAV_AUTOPILOT_ARDUPILOTMEGA)
    op = DownloadOp(mission_type, timing=timing, resync=resync)
    conn.run(op, phase=phase, progress=progress)
    return op.items


def _read_back(
    conn: Connection,
    op: UploadOp,
    timing: Timing | None,
    progress: ProgressCallback | None,
    phase: str,
) -> list[MissionItem]:
    """Download the list just uploaded; after a missing final ACK this decides success.

    A DENIED read-back after ACK_MISSING means the vehicle is still receiving (its last
    request was lost): go back to answering it, a few times, before giving up.
    """
    name = type_name(op.mission_type)
    for _ in range(_RESUMES):
        try:
            return _download_list(conn, op.mission_type, timing, progress, phase)
        except MissionRejected as exc:
            if op.state is not OpState.ACK_MISSING or exc.result != "MAV_MISSION_DENIED":
                raise
            op.resume()
            conn.run(op, phase=f"upload {name}", progress=progress, started=True)
        except LinkError as exc:
            if op.state is OpState.ACK_MISSING:
                raise TransferTimeout(
                    f"upload of the {name} list: all {op.count} items were sent but the "
                    f"final MISSION_ACK never came, and reading the list back failed "
                    f"({exc}); the upload is NOT confirmed"
                ) from exc
            raise
    raise TransferTimeout(
        f"upload of the {name} list: the vehicle neither acknowledged the last item nor "
        "allowed a read-back; the upload is NOT confirmed"
    )


_RESUMES = 5


def upload_mission(
    conn: Connection,
    mission: Mission,
    *,
    verify: bool = True,
    timing: Timing | None = None,
    progress: ProgressCallback | None = None,
    statustext_window_s: float = 1.0,
) -> UploadReport:
    """Upload the mission list (and fence and rally, if any), then verify by read-back.

    The mission list is always sent (an empty one clears the vehicle's); empty fence and
    rally lists are left alone. When the final ACK is lost the list is downloaded and
    compared even with ``verify=False``: that read-back alone decides success.
    """
    start = time.monotonic()
    first_text = len(conn.statustext)
    reports = []
    home_at_zero = conn.firmware == "ardupilot"
    for mission_type, items in _lists_of(mission):
        name = type_name(mission_type)
        t0 = time.monotonic()
        op = UploadOp(
            items,
            mission_type,
            timing=timing,
            command_name=lambda v: enum_name("MAV_CMD", v),
            frame_name=lambda v: enum_name("MAV_FRAME", v),
        )
        conn.run(op, phase=f"upload {name}", progress=progress)
        ack_lost = op.state is OpState.ACK_MISSING
        verified = False
        if verify or ack_lost:
            got = _read_back(conn, op, timing, progress, f"verify {name}")
            ack_lost = op.state is OpState.ACK_MISSING
            diff = compare_lists(
                op.items, got, home_at_zero=home_at_zero and mission_type == MissionType.MISSION
            )
            if diff:
                lead = (
                    "the final MISSION_ACK never came and the vehicle holds a different list"
                    if ack_lost
                    else "the vehicle holds a different list than was uploaded"
                )
                raise VerificationError(
                    f"verification of the {name} list failed: {lead}:\n  " + "\n  ".join(diff)
                )
            verified = True
        reports.append(
            ListReport(
                mission_type=mission_type,
                count=op.count,
                seconds=time.monotonic() - t0,
                resends=op.resends,
                ack_lost=ack_lost,
                verified=verified,
                invalid_sequence_acks=op.invalid_sequence_acks,
                legacy_requests=op.legacy_requests,
            )
        )
    if statustext_window_s > 0:
        conn.pump(statustext_window_s)
    return UploadReport(
        url=conn.url,
        target_system=conn.target_system,
        target_component=conn.target_component,
        firmware=conn.firmware,
        lists=tuple(reports),
        seconds=time.monotonic() - start,
        statustext=tuple(conn.statustext[first_text:]),
    )


@dataclass
class _Collected:
    items: dict[int, tuple[MissionItem, ...]] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)


def download_mission(
    conn: Connection,
    *,
    types: Sequence[int] = (MissionType.MISSION, MissionType.FENCE, MissionType.RALLY),
    timing: Timing | None = None,
    progress: ProgressCallback | None = None,
) -> Mission:
    """Download the lists in ``types``; the mission list must come, fence/rally may fail."""
    got = _Collected()
    for mission_type in types:
        name = type_name(mission_type)
        try:
            got.items[mission_type] = tuple(
                _download_list(conn, mission_type, timing, progress, f"download {name}")
            )
        except LinkError as exc:
            if mission_type == MissionType.MISSION:
                raise
            got.warnings.append(f"the {name} list could not be downloaded: {exc}")
    mission = Mission(
        firmware=conn.firmware,
        items=got.items.get(MissionType.MISSION, ()),
        fence=got.items.get(MissionType.FENCE, ()),
        rally=got.items.get(MissionType.RALLY, ()),
        warnings=tuple(got.warnings),
    )
    problems = problems_in(mission)
    if problems:
        raise ProtocolError(
            f"download from {conn.url}: the vehicle sent items that no mission file can hold, "
            "so nothing was saved:\n  " + "\n  ".join(problems)
        )
    return mission


def clear_mission(
    conn: Connection, *, mission_type: int = ALL_TYPES, timing: Timing | None = None
) -> None:
    """MISSION_CLEAR_ALL (default: all lists) until the vehicle acknowledges."""
    conn.run(ClearOp(mission_type, timing=timing), phase="clear")


def set_current(conn: Connection, seq: int, *, timing: Timing | None = None) -> None:
    """Make ``seq`` the current mission item; done when MISSION_CURRENT reports it."""
    conn.run(SetCurrentOp(seq, timing=timing), phase="set current")
