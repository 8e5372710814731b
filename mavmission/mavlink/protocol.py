"""Sans-IO state machines for the ground-station side of the MAVLink mission protocol.

No sockets and no pymavlink here: the transport (``mavmission.mavlink.connection``) turns wire
messages into the small dataclasses below, feeds them to an operation with
:meth:`Operation.receive`, calls :meth:`Operation.poll` when :attr:`Operation.deadline` passes,
and sends whatever messages those calls return. Time comes from an injected clock, so tests
drive every timeout with a fake clock and a scripted exchange.

Design (see docs/protocol.md and PROTOCOL.md §2): the vehicle drives an upload. We answer
each MISSION_REQUEST_INT *and* legacy MISSION_REQUEST with MISSION_ITEM_INT, resend
MISSION_COUNT (before the first request) or the item the vehicle is waiting for when nothing
arrives within a retransmission timeout that adapts to the measured round trip, ignore
ArduPilot's mid-upload INVALID_SEQUENCE, and give up only after ``silence_s`` without
progress. When the final ACK never comes the upload ends in :attr:`OpState.ACK_MISSING`
rather than failing: the caller downloads and compares before deciding.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from enum import Enum

from mavmission.errors import (
    InputError,
    LinkError,
    MissionRejected,
    ProtocolError,
    TransferTimeout,
)
from mavmission.mission.items import MissionItem, MissionType

__all__ = [
    "ALL_TYPES",
    "RESULT_NAMES",
    "Ack",
    "ClearAll",
    "ClearOp",
    "Count",
    "Current",
    "DownloadOp",
    "Item",
    "Message",
    "OpState",
    "Operation",
    "ProtocolError",
    "Request",
    "RequestList",
    "SetCurrent",
    "SetCurrentOp",
    "Timing",
    "UploadOp",
    "describe_result",
    "type_name",
]

#: MAV_MISSION_TYPE_ALL, valid only for MISSION_CLEAR_ALL.
ALL_TYPES = 255

ACCEPTED = 0
ERROR = 1
NO_SPACE = 4
INVALID_SEQUENCE = 13

#: MAV_MISSION_RESULT values by number (common.xml).
RESULT_NAMES: dict[int, str] = {
    0: "MAV_MISSION_ACCEPTED",
    1: "MAV_MISSION_ERROR",
    2: "MAV_MISSION_UNSUPPORTED_FRAME",
    3: "MAV_MISSION_UNSUPPORTED",
    4: "MAV_MISSION_NO_SPACE",
    5: "MAV_MISSION_INVALID",
    6: "MAV_MISSION_INVALID_PARAM1",
    7: "MAV_MISSION_INVALID_PARAM2",
    8: "MAV_MISSION_INVALID_PARAM3",
    9: "MAV_MISSION_INVALID_PARAM4",
    10: "MAV_MISSION_INVALID_PARAM5_X",
    11: "MAV_MISSION_INVALID_PARAM6_Y",
    12: "MAV_MISSION_INVALID_PARAM7",
    13: "MAV_MISSION_INVALID_SEQUENCE",
    14: "MAV_MISSION_DENIED",
    15: "MAV_MISSION_OPERATION_CANCELLED",
}


# --------------------------------------------------------------------------- messages


@dataclass(frozen=True)
class Count:
    """MISSION_COUNT (44)."""

    count: int
    mission_type: int = MissionType.MISSION
    opaque_id: int = 0


@dataclass(frozen=True)
class Request:
    """MISSION_REQUEST_INT (51), or the deprecated MISSION_REQUEST (40) when ``legacy``."""

    seq: int
    mission_type: int = MissionType.MISSION
    legacy: bool = False


@dataclass(frozen=True)
class Item:
    """MISSION_ITEM_INT (73); the mission type travels inside the item."""

    item: MissionItem


@dataclass(frozen=True)
class Ack:
    """MISSION_ACK (47)."""

    result: int
    mission_type: int = MissionType.MISSION
    opaque_id: int = 0


@dataclass(frozen=True)
class RequestList:
    """MISSION_REQUEST_LIST (43)."""

    mission_type: int = MissionType.MISSION


@dataclass(frozen=True)
class ClearAll:
    """MISSION_CLEAR_ALL (45)."""

    mission_type: int = MissionType.MISSION


@dataclass(frozen=True)
class SetCurrent:
    """MISSION_SET_CURRENT (41)."""

    seq: int


@dataclass(frozen=True)
class Current:
    """MISSION_CURRENT (42), which the vehicle broadcasts after a set-current."""

    seq: int


Message = Count | Request | Item | Ack | RequestList | ClearAll | SetCurrent | Current


# --------------------------------------------------------------------------- timing


@dataclass(frozen=True)
class Timing:
    """Timeouts of one transfer, in seconds.

    ``silence_s`` is how long we wait without progress before giving up; it is longer than
    ArduPilot's 1 s re-request interval and its 8 s upload timeout's spirit (PROTOCOL §2).
    The retransmission timeout starts at ``rto_initial_s`` and then follows the measured
    round trip (srtt + 4·rttvar, as TCP does), kept within ``[rto_min_s, rto_max_s]`` and
    doubled (at most to 4x) after each unanswered resend, as long as no answer to a single
    transmission has been timed (Karn's algorithm). ``final_ack_s`` bounds the wait for the final
    MISSION_ACK before the caller falls back to download-and-compare. After four fast
    resends in a row one wait lasts ``quiet_s``, longer than the vehicles' own re-request
    timers (PX4 0.25 s, MAVSDK 0.5 s), so that a vehicle whose request was lost asks again.
    """

    silence_s: float = 10.0
    rto_initial_s: float = 0.5
    rto_min_s: float = 0.005
    rto_max_s: float = 1.5
    final_ack_s: float = 1.5
    quiet_s: float = 0.6
    #: A download that meets this much silence mid-transfer starts again with
    #: MISSION_REQUEST_LIST (MAVSDK's server abandons a download after five unanswered
    #: 0.5 s timeouts and then ignores its requests; PX4 gives up after its own timeout);
    #: an upload whose vehicle stopped asking announces its MISSION_COUNT again.
    restart_s: float = 3.0
    #: The shortest retransmission timeout of a download in resync mode (see DownloadOp):
    #: a resend that overtakes a late request makes such a vehicle move its pointer back,
    #: so resends wait longer than a reordering link holds a packet (tens of ms).
    resync_rto_min_s: float = 0.05

    def __post_init__(self) -> None:
        for name in (
            "silence_s",
            "rto_initial_s",
            "rto_min_s",
            "rto_max_s",
            "final_ack_s",
            "quiet_s",
            "restart_s",
            "resync_rto_min_s",
        ):
            value = getattr(self, name)
            if not value > 0:
                raise InputError(f"timing: {name} must be positive (got {value!r})")
        if self.rto_min_s > self.rto_max_s:
            raise InputError(
                f"timing: rto_min_s {self.rto_min_s} exceeds rto_max_s {self.rto_max_s}"
            )


class _Rto:
    """Retransmission timer: smoothed RTT, capped by the recent minimum, with backoff.

    srtt + 4·rttvar alone (TCP's rule) is inflated by every late, reordered answer; the
    cap ``3·min_rtt + rto_min_s`` over the last 16 samples keeps resends prompt on a
    jittery but fast link. A spurious resend costs one duplicate that every vehicle
    tolerates, a missed one costs a whole timeout.
    """

    WINDOW = 16

    def __init__(self, timing: Timing) -> None:
        self.timing = timing
        self.srtt: float | None = None
        self.rttvar = 0.0
        self.backoff = 1
        self.consecutive = 0
        self._recent: deque[float] = deque(maxlen=self.WINDOW)
        #: Lower bound of the timeout (DownloadOp's resync mode); 0: none.
        self.floor = 0.0
        #: ``value``, computed once per change: it is read on every loop of the transport.
        self._value: float | None = None

    def sample(self, rtt: float) -> None:
        self._value = None
        if self.srtt is None:
            self.srtt, self.rttvar = rtt, rtt / 2
        else:
            self.rttvar = 0.75 * self.rttvar + 0.25 * abs(self.srtt - rtt)
            self.srtt = 0.875 * self.srtt + 0.125 * rtt
        self._recent.append(rtt)
        self.backoff = 1

    @property
    def value(self) -> float:
        if self._value is None:
            self._value = self._compute()
        return self._value

    def _compute(self) -> float:
        t = self.timing
        if self.srtt is None:
            base = t.rto_initial_s
        else:
            base = min(self.srtt + 4 * self.rttvar, 3 * min(self._recent) + t.rto_min_s)
        rto = min(t.rto_max_s, max(t.rto_min_s, self.floor, base) * self.backoff)
        if self.consecutive % (self.FAST + 1) == self.FAST:
            # Go quiet once in a while: a vehicle that restarts its re-request timer on
            # every item it gets (MAVSDK's server) asks again only when we stop talking.
            return max(rto, t.quiet_s)
        return rto

    #: Fast resends in a row before one quiet wait of ``quiet_s``.
    FAST = 4

    def progress(self) -> None:
        self._value = None
        self.consecutive = 0

    def timed_out(self) -> None:
        self._value = None
        self.consecutive += 1
        # Capped low: on a lossy link most timeouts are losses, not congestion, and with
        # 50 % round-trip loss an uncapped doubling makes the expected wait per item diverge.
        self.backoff = min(self.backoff * 2, self.MAX_BACKOFF)

    MAX_BACKOFF = 2


# --------------------------------------------------------------------------- words


def type_name(mission_type: int) -> str:
    """``mission``, ``fence``, ``rally`` or ``all`` for messages."""
    if mission_type == ALL_TYPES:
        return "all"
    try:
        return MissionType(mission_type).name.lower()
    except ValueError:
        return f"type {mission_type}"


def _result_name(result: int) -> str:
    return RESULT_NAMES.get(result, f"MAV_MISSION_RESULT {result}")


NameOf = Callable[[int], str]


def _num(value: int) -> str:
    return str(value)


def describe_result(
    result: int,
    *,
    operation: str,
    mission_type: int,
    count: int | None = None,
    item: MissionItem | None = None,
    command_name: NameOf = _num,
    frame_name: NameOf = _num,
) -> str:
    """A NACK in words: what the vehicle refused, probably why, and what to try."""
    what = f"{operation} of the {type_name(mission_type)} list"
    name = _result_name(result)
    where = ""
    if item is not None:
        where = (
            f" at item seq {item.seq} (command {command_name(item.command)}, "
            f"frame {frame_name(item.frame)})"
        )
    if result == 4 and mission_type == 1:
        n = f"{count} fence items" if count is not None else "the fence items"
        hint = (
            f"the vehicle has no space for {n} ({name}); PX4 stores about 64 fence items by "
            "default, ArduPilot about 84 on a Pixhawk (each polygon vertex is one); plan with "
            "--fence-simplify, fly with --no-fence, or merge obstacles"
        )
    elif result == 4:
        n = f"{count} items" if count is not None else "the items"
        hint = (
            f"the vehicle has no space for {n} ({name}); PX4 boards hold about 500 mission "
            "items by default, ArduPilot about 700 (the count includes home at seq 0); "
            "simplify the path (fewer, longer legs) or split the mission"
        )
    elif result == 14:
        hint = (
            f"the vehicle denied the {what} ({name}): another ground station is uploading, "
            "or a transfer with it is still open; wait about 8 s and retry, and make sure "
            "this tool does not share its system id with another ground station"
        )
        return hint
    elif result == 3:
        hint = f"the vehicle does not support the command{where} ({name})"
        where = ""
    elif result == 2:
        hint = (
            f"the vehicle does not support the frame{where} ({name}); use frame 2 "
            "(MAV_FRAME_MISSION) for DO_* commands and RTL, and no terrain frames on PX4"
        )
        where = ""
    elif 5 <= result <= 12:
        param = {5: "a parameter", 10: "x (latitude)", 11: "y (longitude)", 12: "z (altitude)"}
        which = param.get(result, f"param{result - 5}")
        hint = f"the vehicle rejected {which} as invalid{where} ({name})"
        where = ""
    elif result == 15:
        hint = (
            f"the vehicle cancelled the {what} ({name}); on ArduPilot the stored mission "
            "may now be partly overwritten: upload it again"
        )
    elif result == 1:
        hint = (
            f"the vehicle refused the {what} with a generic error ({name}): it may be busy, "
            "or disliked an item (see its status text)"
        )
    else:
        hint = f"the vehicle refused the {what} ({name})"
    return f"{operation} failed: {hint}{where}"


# --------------------------------------------------------------------------- operations


class OpState(Enum):
    """Where an operation is; DONE, FAILED and ACK_MISSING are final."""

    RUNNING = "running"
    DONE = "done"
    FAILED = "failed"
    #: Upload only: every item was requested and sent, but the final ACK never came.
    ACK_MISSING = "ack_missing"


Clock = Callable[[], float]


class Operation:
    """Common machinery: clock, retransmission timer, stall timer, final state.

    Subclasses implement :meth:`start`, :meth:`receive` and :meth:`_on_timeout`.
    """

    operation = "transfer"

    def __init__(
        self, mission_type: int, *, timing: Timing | None = None, clock: Clock | None = None
    ) -> None:
        self.mission_type = mission_type
        self.timing = timing or Timing()
        self.clock: Clock = clock or time.monotonic
        self.state = OpState.RUNNING
        self.error: LinkError | None = None
        self.resends = 0
        self._rto = _Rto(self.timing)
        now = self.clock()
        self._last_progress = now
        self._last_send = now
        self._sent_at: float | None = None  # first transmission time, for RTT (Karn)

    # -- public API

    @property
    def finished(self) -> bool:
        return self.state is not OpState.RUNNING

    @property
    def deadline(self) -> float:
        """Clock time at which :meth:`poll` has something to do."""
        if self.finished:
            return float("inf")
        return min(self._last_send + self._rto.value, self._last_progress + self.timing.silence_s)

    @property
    def progress(self) -> tuple[int, int]:
        """(items done, items total) for progress bars; total 0 when unknown."""
        return (0, 0)

    def start(self) -> list[Message]:
        raise NotImplementedError

    def receive(self, msg: Message) -> list[Message]:
        raise NotImplementedError

    def reply_to(self, msg: Message) -> MissionItem | None:
        """The item :meth:`receive` will answer ``msg`` with, and nothing else, if it will.

        Changes no state. The transport may send that item *before* calling
        :meth:`receive` (and then skips it in the answer), so the vehicle gets its item
        while the bookkeeping runs: on a fast link that bookkeeping is a large part of the
        round trip.
        """
        return None

    def poll(self) -> list[Message]:
        """Act on expired timers: resend, or give up after ``silence_s`` without progress."""
        if self.finished:
            return []
        now = self.clock()
        if now >= self._last_progress + self.timing.silence_s:
            self._on_silence(now - self._last_progress)
            return []
        if now >= self._last_send + self._rto.value:
            self._rto.timed_out()
            out = self._on_timeout(now)
            if out:
                self.resends += 1
                self._last_send = now
                self._sent_at = None
            return out
        return []

    # -- helpers

    def _sent(self, *, first: bool) -> None:
        now = self.clock()
        self._last_send = now
        self._sent_at = now if first else None

    def _progressed(self) -> None:
        now = self.clock()
        if self._sent_at is not None:
            # Karn: only answers to a single transmission are timed; until one arrives the
            # backed-off timeout stays, so a slow vehicle is not flooded with resends.
            self._rto.sample(now - self._sent_at)
        self._rto.progress()
        self._last_progress = now

    def _fail(self, error: LinkError) -> list[Message]:
        self.state = OpState.FAILED
        self.error = error
        return []

    def _on_timeout(self, now: float) -> list[Message]:
        raise NotImplementedError

    def _on_silence(self, waited: float) -> None:
        self._fail(TransferTimeout(f"{self.operation}: vehicle silent for {waited:.1f} s"))

    def _matches(self, mission_type: int) -> bool:
        return mission_type == self.mission_type


class UploadOp(Operation):
    """Upload one list (mission, fence or rally); the vehicle drives the transfer."""

    operation = "upload"
    WINDOW = 4
    MAX_RESTARTS = 3

    def __init__(
        self,
        items: Sequence[MissionItem],
        mission_type: int = MissionType.MISSION,
        *,
        timing: Timing | None = None,
        clock: Clock | None = None,
        command_name: NameOf = _num,
        frame_name: NameOf = _num,
    ) -> None:
        super().__init__(mission_type, timing=timing, clock=clock)
        checked = []
        for index, item in enumerate(items):
            if item.seq != index:
                raise InputError(
                    f"{type_name(mission_type)} item {index}: seq is {item.seq}, expected "
                    f"{index} (items must be numbered 0, 1, 2, ... in order)"
                )
            same = item.mission_type == mission_type
            checked.append(item if same else replace(item, mission_type=mission_type))
        self.items: tuple[MissionItem, ...] = tuple(checked)
        self.count = len(self.items)
        self.command_name = command_name
        self.frame_name = frame_name
        #: Highest seq the vehicle has requested; -1 before the first request.
        self.highest_requested = -1
        self.opaque_id = 0
        self.invalid_sequence_acks = 0
        self.legacy_requests = 0
        self._all_sent_at: float | None = None
        #: The item the vehicle is believed to wait for: resent on timeouts.
        self._awaited = 0
        #: Timeouts in a row without a new request: each widens the resend by one item, up
        #: to WINDOW (a NACK never does: each surplus item is one more NACK, and after the
        #: final ACK one more MISSION_ACK ERROR).
        self._unanswered = 0
        self._last_resent = -1
        self._last_item_sent = -1
        self._sent_last = False
        #: An ERROR that answered the last item, pending the read-back's verdict.
        self.refusal: MissionRejected | None = None
        #: Times the upload was announced again after the vehicle went silent mid-way,
        #: and the highest seq requested before the last such restart.
        self.restarts = 0
        self._peak = -1

    @property
    def last_acknowledged(self) -> int:
        """Highest seq the vehicle has implicitly confirmed (by requesting the next); -1: none."""
        if self.state is OpState.DONE:
            return self.count - 1
        return max(self.highest_requested, self._peak) - 1

    @property
    def progress(self) -> tuple[int, int]:
        if self.state is OpState.DONE:
            return (self.count, self.count)
        return (max(0, self.highest_requested), self.count)

    @property
    def deadline(self) -> float:
        base = super().deadline
        if self._all_sent_at is not None and not self.finished:
            return min(base, self._all_sent_at + self.timing.final_ack_s)
        return base

    def start(self) -> list[Message]:
        self._sent(first=True)
        return [Count(self.count, self.mission_type)]

    def receive(self, msg: Message) -> list[Message]:
        if self.finished:
            return []
        if isinstance(msg, Request) and self._matches(msg.mission_type):
            return self._on_request(msg)
        if isinstance(msg, Ack) and self._matches(msg.mission_type):
            return self._on_ack(msg)
        return []

    def reply_to(self, msg: Message) -> MissionItem | None:
        # Every in-range request of our list is answered with exactly its item (_on_request).
        if (
            isinstance(msg, Request)
            and not self.finished
            and msg.mission_type == self.mission_type
            and 0 <= msg.seq < self.count
        ):
            return self.items[msg.seq]
        return None

    def poll(self) -> list[Message]:
        if (
            not self.finished
            and self._all_sent_at is not None
            and self.clock() >= self._all_sent_at + self.timing.final_ack_s
        ):
            self.state = OpState.ACK_MISSING
            return []
        return super().poll()

    def answer(self, seq: int, *, legacy: bool = False) -> MissionItem | None:
        """Account for a request for ``seq`` of our list and return the item that answers
        it (None: ignore the request), as :meth:`receive` does for a :class:`Request`.

        For transports that frame the item themselves (no message objects on the hot
        path); such a transport may send the item before calling this, since the item is
        always ``items[seq]`` (see :meth:`reply_to`).
        """
        if self.finished or not 0 <= seq < self.count:
            return None  # a request for an item we never announced: ignore it
        if legacy:
            self.legacy_requests += 1
        if seq > self.highest_requested:
            self.highest_requested = seq
            self._unanswered = 0
            self._progressed()
            first = True
        else:
            first = False  # duplicate or reordered request: answer it, learn no RTT
        if seq >= self.highest_requested:
            self._awaited = seq
        self._sent(first=first)
        self._mark_sent(seq, restart_final=True)
        return self.items[seq]

    def _on_request(self, msg: Request) -> list[Message]:
        item = self.answer(msg.seq, legacy=msg.legacy)
        return [] if item is None else [Item(item)]

    def _mark_sent(self, seq: int, *, restart_final: bool) -> None:
        self._last_item_sent = seq
        if seq == self.count - 1:
            self._sent_last = True
            if restart_final:
                # Restarted on every request for the last item: the vehicle lacks it yet.
                self._all_sent_at = self.clock()

    def _send_item(self, seq: int, *, restart_final: bool) -> list[Message]:
        self._mark_sent(seq, restart_final=restart_final)
        return [Item(self.items[seq])]

    def resume(self) -> None:
        """Back to waiting for the final ACK after ACK_MISSING proved premature.

        Used when the read-back is DENIED because the vehicle is still receiving.
        """
        if self.state is OpState.ACK_MISSING:
            self.state = OpState.RUNNING
            self._all_sent_at = self.clock()

    def _on_ack(self, msg: Ack) -> list[Message]:
        if msg.result == INVALID_SEQUENCE:
            # ArduPilot NACKs a wrong-seq item, carries on, and re-requests only once a
            # second. Only when it answers our resend of the awaited item k, with no newer
            # request since, does it mean "I hold k, my request for k+1 was lost" (on TCP
            # a request for k+1 sent before the NACK arrives before it): then send k+1, once.
            # Any other NACK answers a duplicate or a late copy, and more items would only
            # make more NACKs (and, after the final ACK, MISSION_ACK ERRORs).
            self.invalid_sequence_acks += 1
            k = self.highest_requested
            if 0 <= k < self.count - 1 and self._last_resent == k == self._awaited:
                self._awaited = k + 1
                self._last_resent = k + 1
                self._sent(first=False)
                return self._send_item(k + 1, restart_final=False)
            return []
        if msg.result == ACCEPTED:
            if self.count == 0 or self._sent_last:
                self.state = OpState.DONE
                self.refusal = None  # the ACK came after all: an earlier ERROR was a leftover
                self.opaque_id = msg.opaque_id
                self._last_progress = self.clock()
                return []
            if self.highest_requested < 0:
                return []  # a stale ACK from an earlier transfer: wait for the first request
            return self._fail(
                ProtocolError(
                    f"upload of the {type_name(self.mission_type)} list failed: the vehicle "
                    f"acknowledged after only {self.highest_requested} of {self.count} items "
                    "were transferred (early MISSION_ACK); the vehicle's list is incomplete "
                    "or unknown, so this is not a success"
                )
            )
        item = None
        if self._last_item_sent >= 0 and msg.result not in (4, 14):
            item = self.items[self._last_item_sent]
        refusal = MissionRejected(
            _result_name(msg.result),
            describe_result(
                msg.result,
                operation="upload",
                mission_type=self.mission_type,
                count=self.count,
                item=item,
                command_name=self.command_name,
                frame_name=self.frame_name,
            ),
        )
        if msg.result == ERROR and self._sent_last:
            # ArduPilot answers an item that arrives after the upload ended with ERROR: our
            # resend of the last item, or a copy the link duplicated, after the final ACK was
            # lost (seen on SITL through a 5 % duplicating relay: ERROR, and "Flight plan
            # received"). Only the read-back can tell that from a refusal of the last item,
            # so it decides, as for a lost ACK; `refusal` is the error if the list differs.
            self.refusal = refusal
            self.state = OpState.ACK_MISSING
            return []
        return self._fail(refusal)

    def _on_timeout(self, now: float) -> list[Message]:
        if self.highest_requested < 0:
            return [Count(self.count, self.mission_type)]
        if (
            self._all_sent_at is None
            and now - self._last_progress >= self.timing.restart_s
            and self.restarts < self.MAX_RESTARTS
        ):
            # The vehicle stopped asking in mid-upload: it has given the transfer up
            # (MAVSDK's server after five unanswered re-requests, then ignoring our items).
            # Announce the list again; every vehicle then asks from seq 0.
            self.restarts += 1
            self._peak = max(self._peak, self.highest_requested)
            self.highest_requested = -1
            self._awaited = 0
            self._unanswered = 0
            self._last_resent = -1
            return [Count(self.count, self.mission_type)]
        # Unanswered resends widen the burst too: a vehicle that silently ignores our
        # duplicate of k (and, like MAVSDK's server, restarts its re-request timer on it)
        # holds k and waits for k+1, whose request was lost.
        self._unanswered += 1
        window = min(self.WINDOW, self._unanswered)
        self._last_resent = self._awaited
        out = self._send_item(self._awaited, restart_final=False)
        for seq in range(self._awaited + 1, min(self.count, self._awaited + window)):
            out += self._send_item(seq, restart_final=False)
        return out

    def _on_silence(self, waited: float) -> None:
        if self._all_sent_at is not None:
            self.state = OpState.ACK_MISSING
            return
        what = type_name(self.mission_type)
        highest = max(self.highest_requested, self._peak)
        if highest < 0:
            detail = (
                f"the vehicle never requested an item after MISSION_COUNT({self.count}); "
                "no item was acknowledged"
            )
        else:
            last = highest - 1
            acked = f"seq {last}" if last >= 0 else "none"
            detail = (
                f"last acknowledged item: {acked} of {self.count} "
                f"(the vehicle last asked for seq {highest})"
            )
            if self.restarts:
                detail += f"; MISSION_COUNT was sent again after silence ({self.restarts}x)"
        self._fail(
            TransferTimeout(
                f"upload of the {what} list timed out: no progress for {waited:.1f} s; "
                f"{detail}; the upload did NOT complete"
            )
        )


class DownloadOp(Operation):
    """Download one list with strictly sequential MISSION_REQUEST_INT (PX4 demands order).

    A vehicle may abandon a download half-way (MAVSDK's server after a few unanswered
    timeouts or repeated requests, PX4 after its protocol timeout) and then ignore the rest
    of it. After ``timing.restart_s`` of silence mid-transfer we therefore start again with
    MISSION_REQUEST_LIST, within the silence budget; at most :attr:`MAX_RESTARTS` times in a
    row without a new item (a pass that brings new items earns more).
    PX4 and MAVSDK serve a new transfer only from seq 0, so the items are requested again
    from 0; when the count is unchanged the items already received are kept and every
    re-received item is checked against them (a difference means the list changed: the old
    copy is dropped). A MISSION_COUNT with a *different* count in the middle of a download
    means the vehicle's list changed: the download starts over with the new count, so
    that two missions are never spliced into one.

    ``resync`` is for vehicles that answer an old request by moving their transfer pointer
    back (MAVSDK's server: a late, reordered request for k makes it expect k+1 next and
    ignore anything later). An item older than the one we wait for then tells us where the
    vehicle's pointer is, and we walk it forward (request k+1, k+2, ...). PX4 must not get
    this: it aborts a download on a request older than the one before its pointer.
    """

    operation = "download"
    MAX_RESTARTS = 5
    MAX_ERROR_RESTARTS = 30

    def __init__(
        self,
        mission_type: int = MissionType.MISSION,
        *,
        timing: Timing | None = None,
        clock: Clock | None = None,
        resync: bool = False,
        after_upload: bool = False,
        restart_on_error: bool = False,
    ) -> None:
        super().__init__(mission_type, timing=timing, clock=clock)
        #: PX4 ends a download with MISSION_ACK ERROR ("Req. WP was unexpected") when a
        #: request older than the one before its pointer arrives (a late duplicate or a
        #: reordered packet) and then ignores the rest: restart at once, from seq 0 (PX4
        #: serves a new transfer only from 0), up to MAX_ERROR_RESTARTS times.
        self.restart_on_error = restart_on_error
        self.error_restarts = 0
        self.count: int | None = None
        self.items: list[MissionItem] = []
        self.opaque_id = 0
        self.resync = resync
        self.restarts = 0
        #: Restarts since the download last got an item it did not have; new counts.
        self._fruitless = 0
        self._recounts = 0
        #: Items of an earlier pass with the same count, checked as they arrive again.
        self._kept: list[MissionItem] = []
        #: Waiting for the MISSION_COUNT that answers a restart's MISSION_REQUEST_LIST.
        self._restarting = False
        #: resync: where the vehicle's transfer pointer is believed to be, when behind ours.
        self._behind: int | None = None
        self.walked = 0
        if resync:
            self._rto.floor = self.timing.resync_rto_min_s
        #: A read-back right after an upload: there MISSION_ACK ERROR is
        #: ArduPilot's answer to a duplicate item that arrived after its final ACK (it
        #: answers every item outside an upload so), not a refusal of the download, which
        #: it never answers with ERROR. Ignored then; REQUEST_LIST is resent on timeouts.
        self.after_upload = after_upload
        self.leftover_acks = 0

    @property
    def progress(self) -> tuple[int, int]:
        return (max(len(self.items), len(self._kept)), self.count or 0)

    def start(self) -> list[Message]:
        self._sent(first=True)
        return [RequestList(self.mission_type)]

    def receive(self, msg: Message) -> list[Message]:
        if self.finished:
            return []
        if isinstance(msg, Count) and self._matches(msg.mission_type):
            return self._on_count(msg)
        if isinstance(msg, Item) and self._matches(msg.item.mission_type):
            return self._on_item(msg.item)
        if (
            isinstance(msg, Ack)
            and self._matches(msg.mission_type)
            and msg.result not in (ACCEPTED, INVALID_SEQUENCE)  # leftovers of an upload
        ):
            if (
                self.restart_on_error
                and msg.result == ERROR
                and self.count is not None
                and not self._restarting
                and self.error_restarts < self.MAX_ERROR_RESTARTS
            ):
                self.error_restarts += 1
                self._restarting = True
                self._behind = None
                self._sent(first=False)
                return [RequestList(self.mission_type)]
            if self.after_upload and msg.result == ERROR:
                self.leftover_acks += 1
                return []
            return self._fail(
                MissionRejected(
                    _result_name(msg.result),
                    describe_result(
                        msg.result, operation="download", mission_type=msg.mission_type
                    ),
                )
            )
        return []

    def _on_count(self, msg: Count) -> list[Message]:
        if self.count is None:
            self.count = msg.count
        elif self._restarting:
            if msg.count != self.count:
                self._kept = []
                self.count = msg.count
        elif msg.count == self.count:
            return []  # a duplicate of the count we have
        else:
            # The vehicle's list changed under us (another ground station uploaded, or a
            # hostile peer): never splice two lists; start over with the new count.
            if self._recounts >= self.MAX_RESTARTS:
                return self._fail(self._unsettled())
            self._recounts += 1
            self._kept = []
            self.count = msg.count
            self.items = []
        if self._restarting:
            self._restarting = False
            self._behind = None
            if len(self.items) > len(self._kept):
                self._kept = self.items
            self.items = []
        self.opaque_id = msg.opaque_id
        self._progressed()
        return self._next()

    def _on_item(self, item: MissionItem) -> list[Message]:
        if self.count is None or self._restarting:
            return []
        n = len(self.items)
        if item.seq == n and n < self.count:
            if n < len(self._kept) and not item.same_as(self._kept[n]):
                self._kept = []  # the list changed since the earlier pass
            if n >= len(self._kept):
                self._fruitless = 0  # new ground: this pass was worth its restart
            self.items.append(item)
            self._behind = None
            self._progressed()
            return self._next()
        if self.resync and 0 <= item.seq < n and (item.seq < n - 1 or self._behind is not None):
            # An old item: the vehicle answered a late request and now expects seq + 1.
            self.walked += 1
            after = item.seq + 1
            self._behind = after if after < n else None
            self._sent(first=False)
            return [Request(after, self.mission_type)]
        return []

    def _unsettled(self) -> LinkError:
        return ProtocolError(
            f"download of the {type_name(self.mission_type)} list failed: the vehicle "
            f"announced a different item count {self._recounts + 1} times during the "
            "download; its list keeps changing, so nothing was saved"
        )

    def _next(self) -> list[Message]:
        assert self.count is not None
        n = len(self.items)
        if n >= self.count:
            self.state = OpState.DONE
            self._kept = []
            return [Ack(ACCEPTED, self.mission_type, self.opaque_id)]
        self._sent(first=True)
        return [Request(n, self.mission_type)]

    def _on_timeout(self, now: float) -> list[Message]:
        if self.count is None or self._restarting:
            return [RequestList(self.mission_type)]
        if (
            now - self._last_progress >= self.timing.restart_s
            and self._fruitless < self.MAX_RESTARTS
        ):
            self.restarts += 1
            self._fruitless += 1
            self._restarting = True
            self._behind = None
            return [RequestList(self.mission_type)]
        if self._behind is not None:
            return [Request(self._behind, self.mission_type)]  # the walk's step was lost
        return [Request(len(self.items), self.mission_type)]

    def _on_silence(self, waited: float) -> None:
        what = type_name(self.mission_type)
        if self.count is None:
            detail = "the vehicle never answered MISSION_REQUEST_LIST with MISSION_COUNT"
        else:
            got = max(len(self.items), len(self._kept))
            detail = f"received {got} of {self.count} items"
            if self.restarts:
                detail += f" (the download was restarted {self.restarts} times)"
        self._fail(
            TransferTimeout(
                f"download of the {what} list timed out: no progress for {waited:.1f} s; {detail}"
            )
        )


class ClearOp(Operation):
    """MISSION_CLEAR_ALL for one list or all (255), until the vehicle ACKs."""

    operation = "clear"

    def start(self) -> list[Message]:
        self._sent(first=True)
        return [ClearAll(self.mission_type)]

    def receive(self, msg: Message) -> list[Message]:
        if self.finished or not isinstance(msg, Ack):
            return []
        if self.mission_type != ALL_TYPES and msg.mission_type != self.mission_type:
            return []
        if msg.result == ACCEPTED:
            self.state = OpState.DONE
            return []
        if msg.result == INVALID_SEQUENCE:
            return []  # left over from an upload; not an answer to CLEAR_ALL
        return self._fail(
            MissionRejected(
                _result_name(msg.result),
                describe_result(msg.result, operation="clear", mission_type=self.mission_type),
            )
        )

    def _on_timeout(self, now: float) -> list[Message]:
        return [ClearAll(self.mission_type)]

    def _on_silence(self, waited: float) -> None:
        self._fail(
            TransferTimeout(
                f"clear of the {type_name(self.mission_type)} list timed out: no MISSION_ACK "
                f"within {waited:.1f} s"
            )
        )


class SetCurrentOp(Operation):
    """MISSION_SET_CURRENT until the vehicle broadcasts MISSION_CURRENT with that seq."""

    operation = "set current"

    def __init__(self, seq: int, *, timing: Timing | None = None, clock: Clock | None = None):
        super().__init__(MissionType.MISSION, timing=timing, clock=clock)
        if seq < 0:
            raise InputError(f"set current: seq must be >= 0 (got {seq})")
        self.seq = seq

    def start(self) -> list[Message]:
        self._sent(first=True)
        return [SetCurrent(self.seq)]

    def receive(self, msg: Message) -> list[Message]:
        if self.finished:
            return []
        if isinstance(msg, Current) and msg.seq == self.seq:
            self.state = OpState.DONE
        elif isinstance(msg, Ack) and msg.result not in (ACCEPTED, INVALID_SEQUENCE):
            return self._fail(
                MissionRejected(
                    _result_name(msg.result),
                    describe_result(msg.result, operation="set current", mission_type=0),
                )
            )
        return []

    def _on_timeout(self, now: float) -> list[Message]:
        return [SetCurrent(self.seq)]

    def _on_silence(self, waited: float) -> None:
        self._fail(
            TransferTimeout(
                f"set current to seq {self.seq} timed out: no MISSION_CURRENT with that seq "
                f"within {waited:.1f} s (the vehicle reports a refusal only as status text)"
            )
        )
