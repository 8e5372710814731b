"""Uploads, downloads, clears and set-current over a :class:`Connection`, and read-back
verification: the operations a user asks for, each a sequence of protocol operations.
"""

from __future__ import annotations

import re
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
    MAV_STATE_BOOT,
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
from mavmission.mission.readback import dropped_settings, same_readback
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
    #: Things the pilot should know: values the vehicle does not store, a boot-time wait.
    warnings: tuple[str, ...] = ()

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
    firmware: str | None = None,
    max_lines: int = 12,
) -> list[str]:
    """Readable differences between what we sent and what the vehicle holds; [] if equal.

    With ``firmware`` ("ardupilot" or "px4") each sent item is compared with what that
    autopilot keeps of it (:func:`mavmission.mission.readback.readback`: mapped frames,
    dropped and truncated params, its own flags). Without, only float32 rounding of params
    and z and the ``current`` flag may differ. On ArduPilot's mission list seq 0 (home,
    which the vehicle overwrites) is skipped (``home_at_zero``).
    """
    lines: list[str] = []
    if len(sent) != len(got):
        lines.append(f"sent {len(sent)} items, the vehicle holds {len(got)}")
    for index, (a, b) in enumerate(zip(sent, got, strict=False)):
        if home_at_zero and index == 0:
            continue
        if firmware is not None:
            diffs = same_readback(a, b, firmware)
        else:
            diffs = _normalise(a).differences(_normalise(b))
        if diffs:
            lines.append(f"seq {index}: " + "; ".join(f"{d} (sent != vehicle)" for d in diffs))
    if len(lines) > max_lines:
        lines = [*lines[:max_lines], f"... and {len(lines) - max_lines} more differences"]
    return lines


# --------------------------------------------------------------------------- high level


def _lists_of(mission: Mission) -> list[tuple[int, tuple[MissionItem, ...]]]:
    out: list[tuple[int, tuple[MissionItem, ...]]] = []
    if mission.items or not (mission.fence or mission.rally):
        # A fence or rally file on its own (MAVProxy's `fence list`) leaves the mission alone.
        out.append((MissionType.MISSION, mission.items))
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
    *,
    after_upload: bool = False,
) -> list[MissionItem]:
    # A vehicle that is neither PX4 nor ArduPilot (MAVSDK's server says GENERIC) gets the
    # pointer resync of DownloadOp; PX4 would abort on it, ArduPilot serves any seq.
    resync = conn.autopilot not in (MAV_AUTOPILOT_PX4, MAV_AUTOPILOT_ARDUPILOTMEGA)
    px4 = conn.autopilot == MAV_AUTOPILOT_PX4
    if px4:
        timing = _floor(timing, PX4_DOWNLOAD_RTO_MIN_S)
    op = DownloadOp(
        mission_type,
        timing=timing,
        resync=resync,
        after_upload=after_upload,
        restart_on_error=px4,
    )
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
            return _download_list(conn, op.mission_type, timing, progress, phase, after_upload=True)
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

#: ArduPilot answers an item within 5-6 ms on its TCP port (its 400 Hz loop), with jitter of
#: the same size; a retransmission timer of a few milliseconds fires inside that jitter and
#: every duplicate is NACKed (INVALID_SEQUENCE), or answered with MISSION_ACK ERROR once the
#: upload is over. It re-requests a missing item itself every second.
ARDUPILOT_RTO_MIN_S = 0.05

#: How long a vehicle that refuses uploads while it boots is waited for (ArduPilot: about
#: 3 s from the first connection).
BOOT_WAIT_S = 15.0
_BOOT_RETRY_S = 0.4
_REASON_S = 0.2
#: How long a vehicle busy with another mission transfer is waited for. PX4 answers
#: MISSION_COUNT and MISSION_CLEAR_ALL with MAV_MISSION_ERROR ("WPM: IGN MISSION_COUNT:
#: Busy") until a transfer it is in ends, or its 5 s protocol timeout ends it: after a
#: download whose final ACK was lost, for example (seen on PX4 SITL through a lossy link).
BUSY_WAIT_S = 8.0
_BUSY_RETRY_S = 0.5
_NOT_READY = "Only 0 items are supported"
_LIMIT = re.compile(r"Only (\d+) items are supported")

#: PX4 may serve the previous mission for a few milliseconds after the final ACK (its
#: mission manager re-reads the list the navigator published); a mismatch is read again.
_PX4_REREADS = 4
_PX4_REREAD_S = 0.3


#: PX4 aborts a download when a request older than the one before its pointer arrives. A
#: request we resend before the vehicle got our first copy (held up on the link, e.g. by
#: reordering) arrives late and aborts it: so the download's retransmission timeout on PX4
#: stays above such holds (the relay of the SITL tests holds up to 50 ms).
PX4_DOWNLOAD_RTO_MIN_S = 0.06


def _floor(timing: Timing | None, rto_min_s: float) -> Timing:
    base = timing or Timing()
    if base.rto_min_s >= rto_min_s:
        return base
    return replace(base, rto_min_s=rto_min_s, rto_max_s=max(base.rto_max_s, rto_min_s))


def _timing_for(conn: Connection, timing: Timing | None) -> Timing | None:
    if conn.firmware != "ardupilot":
        return timing
    return _floor(timing, ARDUPILOT_RTO_MIN_S)


def _upload_list(
    conn: Connection,
    items: Sequence[MissionItem],
    mission_type: int,
    timing: Timing | None,
    progress: ProgressCallback | None,
    notes: list[str],
) -> UploadOp:
    """One list's upload, waiting out a vehicle that is still booting.

    ArduPilot answers MISSION_COUNT with NO_SPACE and "Only 0 items are supported" for about
    two seconds after the first connection (its mission storage is not initialised yet),
    then ignores COUNT for a moment, then serves: that NO_SPACE is "not ready", not "too
    many items". A real NO_SPACE names the vehicle's limit, which the error repeats.
    """
    name = type_name(mission_type)
    t0 = time.monotonic()
    while True:
        op = UploadOp(
            items,
            mission_type,
            timing=timing,
            command_name=lambda v: enum_name("MAV_CMD", v),
            frame_name=lambda v: enum_name("MAV_FRAME", v),
        )
        first_text = len(conn.statustext)
        try:
            conn.run(op, phase=f"upload {name}", progress=progress)
            return op
        except MissionRejected as exc:
            if exc.result == "MAV_MISSION_ERROR" and op.highest_requested < 0:
                _wait_while_busy(conn, exc, t0, first_text, f"the {name} list", notes)
                continue
            if exc.result != "MAV_MISSION_NO_SPACE" or op.highest_requested >= 0:
                raise
            # ArduPilot sends its reason as STATUSTEXT right after the ACK: collect it.
            conn.pump(_REASON_S)
            said = conn.statustext[first_text:]
            waited = time.monotonic() - t0
            # The STATUSTEXT may be lost on a lossy link; ArduPilot's heartbeat then still
            # says BOOT (until ~0.3 s after it starts serving).
            booting = any(_NOT_READY in t for t in said) or conn.system_status == MAV_STATE_BOOT
            if booting and waited < BOOT_WAIT_S:
                if not any("still starting" in n for n in notes):
                    notes.append(
                        "the vehicle was still starting (it answered NO_SPACE while booting, "
                        f'"{_NOT_READY}"); waited for it and retried'
                    )
                conn.pump(_BOOT_RETRY_S)
                continue
            if booting:
                raise MissionRejected(
                    exc.result,
                    f"upload failed: the vehicle still refused the {name} list after "
                    f'{waited:.0f} s with "{_NOT_READY}" (MAV_MISSION_NO_SPACE): it has not '
                    "finished starting (its mission storage is not ready); try again later",
                ) from exc
            limit = next((m for t in said if (m := _LIMIT.search(t))), None)
            if limit is None:
                raise
            home = (
                " (the count includes home at seq 0)"
                if conn.firmware == "ardupilot" and mission_type == MissionType.MISSION
                else ""
            )
            advice = (
                "plan with --fence-simplify, fly with --no-fence, or merge obstacles"
                if mission_type == MissionType.FENCE
                else "simplify the path (fewer, longer legs) or split the mission"
            )
            raise MissionRejected(
                exc.result,
                f"upload failed: the vehicle has no space for {len(items)} {name} items: it "
                f'holds at most {limit.group(1)} (it said "{limit.group(0)}", '
                f"MAV_MISSION_NO_SPACE){home}; {advice}",
            ) from exc


def _verify(
    conn: Connection,
    op: UploadOp,
    timing: Timing | None,
    progress: ProgressCallback | None,
    kind: str | None,
) -> list[str]:
    name = type_name(op.mission_type)
    home_at_zero = conn.firmware == "ardupilot" and op.mission_type == MissionType.MISSION
    tries = _PX4_REREADS if kind == "px4" else 1
    diff: list[str] = []
    for attempt in range(tries):
        if attempt:
            conn.pump(_PX4_REREAD_S)
        got = _read_back(conn, op, timing, progress, f"verify {name}")
        diff = compare_lists(op.items, got, home_at_zero=home_at_zero, firmware=kind)
        if not diff:
            break
    return diff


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

    The mission list is sent (an empty one clears the vehicle's) unless the mission is only
    a fence or rally list; empty fence and rally lists are left alone. When the final ACK
    is lost the list is downloaded and compared even with ``verify=False``: that read-back
    alone decides success. On ArduPilot and PX4 the read-back is compared with what that
    autopilot stores of each item (mission/readback.py); values it drops are reported in
    ``warnings``.
    """
    start = time.monotonic()
    first_text = len(conn.statustext)
    reports = []
    kind = conn.autopilot_kind
    notes: list[str] = []
    timing = _timing_for(conn, timing)
    for mission_type, items in _lists_of(mission):
        name = type_name(mission_type)
        if kind is not None:
            notes += dropped_settings(items, kind, command_name=lambda v: enum_name("MAV_CMD", v))
        t0 = time.monotonic()
        op = _upload_list(conn, items, mission_type, timing, progress, notes)
        ack_lost = op.state is OpState.ACK_MISSING
        verified = False
        if verify or ack_lost:
            diff = _verify(conn, op, timing, progress, kind)
            ack_lost = op.state is OpState.ACK_MISSING
            if diff and op.refusal is not None:
                # The ERROR that answered the last item was a refusal after all.
                raise op.refusal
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
        warnings=tuple(notes),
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


def _wait_while_busy(
    conn: Connection,
    exc: MissionRejected,
    t0: float,
    first_text: int,
    what: str,
    notes: list[str] | None = None,
) -> None:
    """After MAV_MISSION_ERROR to a transfer's first message: pause and let the caller try
    again, for up to BUSY_WAIT_S from ``t0``; then raise, with what the vehicle said."""
    conn.pump(_REASON_S)
    said = [t.strip() for t in conn.statustext[first_text:] if "Busy" in t or "busy" in t]
    waited = time.monotonic() - t0
    quote = f' ("{said[-1]}")' if said else ""
    if waited < BUSY_WAIT_S:
        if notes is not None and not any("busy with another" in n for n in notes):
            notes.append(
                f"the vehicle was busy with another mission transfer (MAV_MISSION_ERROR{quote}); "
                "waited for it and retried"
            )
        conn.pump(_BUSY_RETRY_S)
        return
    raise MissionRejected(
        exc.result,
        f"{exc}; for {waited:.0f} s, every try{quote}: the vehicle is busy with another "
        f"mission transfer (another ground station?) or refuses {what}; try again later",
    ) from exc


def clear_mission(
    conn: Connection, *, mission_type: int = ALL_TYPES, timing: Timing | None = None
) -> None:
    """MISSION_CLEAR_ALL (default: all lists) until the vehicle acknowledges.

    ArduPilot refuses MAV_MISSION_TYPE_ALL (UNSUPPORTED) and clears nothing: it gets one
    clear per list, as does any vehicle that answers 255 with UNSUPPORTED. PX4 may
    acknowledge a clear sent within milliseconds of an upload and keep the list: there the
    cleared lists are read back and cleared again while not empty.
    """
    per_type = [int(t) for t in MissionType]
    types = [mission_type]
    if mission_type == ALL_TYPES and conn.firmware == "ardupilot":
        types = per_type
    for t in types:
        try:
            _clear_one(conn, t, timing)
        except MissionRejected as exc:
            if t != ALL_TYPES or exc.result != "MAV_MISSION_UNSUPPORTED":
                raise
            for each in per_type:
                _clear_one(conn, each, timing)
    if conn.autopilot_kind != "px4":
        return
    check = per_type if mission_type == ALL_TYPES else [mission_type]
    for _ in range(_PX4_REREADS):
        left = [t for t in check if _count_of(conn, t, timing)]
        if not left:
            return
        for t in left:
            _clear_one(conn, t, timing)
    raise VerificationError(
        "clear: the vehicle acknowledged MISSION_CLEAR_ALL but still holds "
        + ", ".join(type_name(t) for t in left)
        + " items"
    )


def _clear_one(conn: Connection, mission_type: int, timing: Timing | None) -> None:
    """One MISSION_CLEAR_ALL until acknowledged, waiting out a vehicle busy with a transfer."""
    t0 = time.monotonic()
    while True:
        first_text = len(conn.statustext)
        try:
            conn.run(ClearOp(mission_type, timing=timing), phase="clear")
            return
        except MissionRejected as exc:
            if exc.result != "MAV_MISSION_ERROR":
                raise
            _wait_while_busy(conn, exc, t0, first_text, "the clear")


def _count_of(conn: Connection, mission_type: int, timing: Timing | None) -> int:
    conn.pump(0.15)
    return len(_download_list(conn, mission_type, timing, None, "check clear"))


def set_current(conn: Connection, seq: int, *, timing: Timing | None = None) -> None:
    """Make ``seq`` the current mission item; done when MISSION_CURRENT reports it."""
    conn.run(SetCurrentOp(seq, timing=timing), phase="set current")
