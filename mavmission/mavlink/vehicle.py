"""The vehicle side of the MAVLink mission protocol as a sans-IO state machine.

No sockets and no clock: :meth:`Vehicle.handle` takes one decoded message and the current
time and returns the messages to send; :meth:`Vehicle.tick` fires the vehicle's own
re-request and give-up timers. The transport (:mod:`mavmission.mavlink.fake`) owns the
socket, the fault injection and the heartbeat schedule. Keeping the protocol here lets tests
drive it message by message with a fake clock.

Behaviour follows PX4 and ArduPilot (see ``docs/fake-autopilot.md``): one upload at a time
per vehicle, driven by the vehicle; a second ground station gets ``DENIED``; too many items
get ``NO_SPACE``; wrong-sequence items get ``INVALID_SEQUENCE`` and the upload goes on;
silence is answered by re-requests and, after ``max_retries`` of them, by
``OPERATION_CANCELLED``. In the ``ardupilot`` flavour seq 0 of the mission is home: downloads
return the vehicle's home there, and uploads are written in place (not atomic), as
ArduPilot does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from mavmission.mission.items import MissionItem, MissionType
from mavmission.mission.readback import readback

__all__ = [
    "DUPLICATE_MODES",
    "FLAVOURS",
    "MISSION_RESULTS",
    "InvalidItem",
    "Vehicle",
    "VehicleConfig",
    "item_from_message",
    "mission_result_code",
]

FLAVOURS = ("px4", "ardupilot")
#: PX4's mission protocol timeout: a transfer with no message for this long is abandoned.
PX4_PROTOCOL_TIMEOUT_S = 5.0
DUPLICATE_MODES = ("rerequest", "nack", "ignore", "ignore-refresh")

#: MAV_MISSION_RESULT by short name (NO_SPACE, DENIED, ...).
MISSION_RESULTS: dict[str, int] = {
    name.removeprefix("MAV_MISSION_"): int(entry_value)
    for entry_value, entry in mavlink2.enums["MAV_MISSION_RESULT"].items()
    if (name := entry.name) != "MAV_MISSION_RESULT_ENUM_END"
}

_GLOBAL_FRAMES = frozenset({0, 3, 5, 6, 10, 11})
_LOCAL_FRAMES = frozenset({1, 4, 7, 8, 9, 12, 20, 21})
_TERRAIN_FRAMES = frozenset({10, 11})
_MAV_CMD_NAV_WAYPOINT = 16
_ALL_TYPES = 255

#: Sender identity: (system id, component id).
Partner = tuple[int, int]
Message = Any  # a pymavlink MAVLink_message; pymavlink is untyped


def mission_result_code(text: str | int) -> int:
    """MAV_MISSION_RESULT from a name (``NO_SPACE``, ``MAV_MISSION_DENIED``) or number."""
    if isinstance(text, int):
        code = text
    else:
        key = text.strip().upper().removeprefix("MAV_MISSION_")
        if key in MISSION_RESULTS:
            return MISSION_RESULTS[key]
        try:
            code = int(key)
        except ValueError:
            names = ", ".join(sorted(MISSION_RESULTS, key=MISSION_RESULTS.__getitem__))
            raise ValueError(f"unknown MAV_MISSION_RESULT {text!r} (one of {names})") from None
    if code not in MISSION_RESULTS.values():
        raise ValueError(f"MAV_MISSION_RESULT {code} does not exist (0..15)")
    return code


def _result_name(code: int) -> str:
    for name, value in MISSION_RESULTS.items():
        if value == code:
            return name
    return str(code)


@dataclass(frozen=True)
class VehicleConfig:
    """What kind of vehicle to be, and which faults to commit on purpose (test hooks)."""

    flavour: str = "px4"
    sysid: int = 1
    compid: int = 1
    #: Mission capacity in items; None = flavour default (PX4 SITL 65534, ArduCopter SITL
    #: 650, which includes the home item at seq 0).
    capacity: int | None = None
    fence_capacity: int = 64
    rally_capacity: int = 32
    #: Re-request the expected item after this much silence; None = 0.5 s PX4, 1 s ArduPilot.
    retry_interval_s: float | None = None
    #: Give up (OPERATION_CANCELLED) after this many unanswered re-requests; None = 10 PX4
    #: (5 s, like PX4's protocol timeout), 8 ArduPilot (8 s, like ArduPilot's upload timeout).
    max_retries: int | None = None
    #: A duplicate of an item already stored makes the PX4 flavour re-request the expected
    #: item at once (the ground station's resend says "I heard no request"), but only when
    #: the last request is older than this and than the measured round trip, so that
    #: injected duplicates cannot start an echo of requests and items.
    rerequest_gap_s: float = 0.01
    #: What a duplicate of an item already stored gets: ``rerequest`` (the expected item is
    #: requested again at once), ``nack`` (INVALID_SEQUENCE, as ArduPilot), ``ignore``
    #: (nothing; the re-request timer recovers, as current PX4) or ``ignore-refresh``
    #: (nothing, and the timer starts again, as MAVSDK's mission_raw_server). None = flavour
    #: default: ``rerequest`` for PX4, ``nack`` for ArduPilot.
    duplicates: str | None = None
    home: tuple[float, float, float] = (47.397742, 8.545594, 488.0)
    #: Test hook: after storing the item with this seq, never answer the mission protocol
    #: again (heartbeats go on).
    silent_after: int | None = None
    #: Test hook: answer with this MAV_MISSION_RESULT instead of accepting: to MISSION_COUNT,
    #: or to the item with seq ``nack_seq`` when that is set.
    nack: int | None = None
    nack_seq: int | None = None
    #: Test hook: send MISSION_ACK(ACCEPTED) after only half of the items.
    early_ack: bool = False
    #: Test hook: items with these MAV_CMD values are refused with MAV_MISSION_UNSUPPORTED.
    unsupported_commands: frozenset[int] = frozenset()
    #: Sent as a STATUSTEXT right after an accepted upload (PX4 feasibility-check style).
    statustext_after_upload: str | None = None
    #: Test hook: serve downloads the way MAVSDK's mission_raw_server does. Items are
    #: served only inside a transfer opened by MISSION_REQUEST_LIST, in order: a request
    #: for an item already sent is answered and moves the transfer back to just after it,
    #: one further ahead is ignored. After this many repeated requests in a row, or this
    #: many re-request intervals without a request, the transfer is abandoned, and its
    #: requests are ignored until the next MISSION_REQUEST_LIST. The heartbeat then says
    #: MAV_AUTOPILOT_GENERIC, as MAVSDK's server does.
    abandon_download: int | None = None
    #: Seconds from the first message a ground station sends until uploads are served, as
    #: ArduPilot boots when its first client connects: for the first 62 % of it
    #: MISSION_COUNT gets NO_SPACE and "Only 0 items are supported", then it is ignored
    #: (ArduCopter SITL: 1.85 s and 2.35 s of ~2.7 s). 0: ready at once.
    boot_s: float = 0.0

    def __post_init__(self) -> None:
        if self.flavour not in FLAVOURS:
            raise ValueError(f"flavour must be one of {FLAVOURS}, got {self.flavour!r}")
        if not 1 <= self.sysid <= 255:
            raise ValueError(f"sysid must be 1..255, got {self.sysid}")
        if self.abandon_download is not None and self.abandon_download < 1:
            raise ValueError(f"abandon_download must be >= 1, got {self.abandon_download}")
        if self.duplicates is not None and self.duplicates not in DUPLICATE_MODES:
            raise ValueError(
                f"duplicates must be one of {DUPLICATE_MODES}, got {self.duplicates!r}"
            )

    @property
    def duplicate_mode(self) -> str:
        if self.duplicates is not None:
            return self.duplicates
        return "rerequest" if self.flavour == "px4" else "nack"

    @property
    def mission_capacity(self) -> int:
        if self.capacity is not None:
            return self.capacity
        return 65534 if self.flavour == "px4" else 650

    @property
    def interval_s(self) -> float:
        if self.retry_interval_s is not None:
            return self.retry_interval_s
        return 0.5 if self.flavour == "px4" else 1.0

    @property
    def retries(self) -> int:
        if self.max_retries is not None:
            return self.max_retries
        return 10 if self.flavour == "px4" else 8

    def capacity_of(self, mission_type: int) -> int:
        return {
            MissionType.MISSION: self.mission_capacity,
            MissionType.FENCE: self.fence_capacity,
            MissionType.RALLY: self.rally_capacity,
        }[MissionType(mission_type)]


@dataclass
class _Upload:
    partner: Partner
    mission_type: int
    count: int
    in_place: bool
    expected: int = 0
    buffer: list[MissionItem] = field(default_factory=list)
    next_retry: float = 0.0
    retries: int = 0
    last_request_at: float = -math.inf
    #: Smoothed request -> item round trip (seconds), for the duplicate re-request gap.
    srtt: float = 0.0


@dataclass
class _Download:
    """A download transfer in the MAVSDK-like mode (``abandon_download``)."""

    partner: Partner
    mission_type: int
    last_at: float
    next: int = 0
    repeats: int = 0
    timeouts: int = 0


class InvalidItem(ValueError):
    """An incoming item the vehicle refuses, with the MAV_MISSION_RESULT that says why."""

    def __init__(self, result: int, text: str) -> None:
        super().__init__(text)
        self.result = result


_INT32 = 2**31 - 1


def _scaled(value: float, scale: float, result: int, seq: int, name: str) -> int:
    """A float MISSION_ITEM coordinate as its integer wire form, or InvalidItem."""
    if not math.isfinite(value) or abs(value * scale) > _INT32:
        raise InvalidItem(result, f"Item {seq}: {name} {value!r} invalid")
    return round(value * scale)


def item_from_message(msg: Message) -> MissionItem:
    """MissionItem from MISSION_ITEM_INT, or from the deprecated float MISSION_ITEM.

    Raises :class:`InvalidItem` for coordinates the vehicle cannot hold: a float x/y that
    is not finite or does not fit the integer form, a latitude beyond ±90° or a longitude
    beyond ±180° in a global frame, and a non-finite altitude there (PX4 and ArduPilot
    answer such items with MAV_MISSION_INVALID_PARAM5_X / PARAM6_Y / PARAM7).
    """
    x, y, seq, frame = msg.x, msg.y, msg.seq, msg.frame
    if msg.get_type() == "MISSION_ITEM":
        scale = 1e7 if frame in _GLOBAL_FRAMES else 1e4 if frame in _LOCAL_FRAMES else 1
        x = _scaled(x, scale, mavlink2.MAV_MISSION_INVALID_PARAM5_X, seq, "x")
        y = _scaled(y, scale, mavlink2.MAV_MISSION_INVALID_PARAM6_Y, seq, "y")
    if frame in _GLOBAL_FRAMES:
        if abs(x) > 900_000_000:
            raise InvalidItem(
                mavlink2.MAV_MISSION_INVALID_PARAM5_X, f"Item {seq}: latitude {x / 1e7} invalid"
            )
        if abs(y) > 1_800_000_000:
            raise InvalidItem(
                mavlink2.MAV_MISSION_INVALID_PARAM6_Y, f"Item {seq}: longitude {y / 1e7} invalid"
            )
        if not math.isfinite(msg.z):
            raise InvalidItem(
                mavlink2.MAV_MISSION_INVALID_PARAM7, f"Item {seq}: altitude {msg.z} invalid"
            )
    return MissionItem(
        seq=seq,
        frame=frame,
        command=msg.command,
        current=msg.current,
        autocontinue=msg.autocontinue,
        param1=msg.param1,
        param2=msg.param2,
        param3=msg.param3,
        param4=msg.param4,
        x=int(x),
        y=int(y),
        z=msg.z,
        mission_type=getattr(msg, "mission_type", 0),
    )


class Vehicle:
    """One autopilot's mission, fence and rally lists and its side of the protocol."""

    def __init__(self, config: VehicleConfig | None = None) -> None:
        self.config = config or VehicleConfig()
        self._lists: dict[int, list[MissionItem]] = {t: [] for t in MissionType}
        self._upload: _Upload | None = None
        self._download: _Download | None = None
        #: PX4 flavour: the download being served (partner, type, last request time). PX4
        #: stays in its SENDLIST state until that partner's MISSION_ACK, or until its 5 s
        #: protocol timeout, and answers MISSION_COUNT and CLEAR_ALL with ERROR meanwhile.
        self._sending: tuple[Partner, int, float] | None = None
        #: (partner, type, count) of the last accepted upload, to re-ACK a repeated last item.
        self._last_done: tuple[Partner, int, int] | None = None
        self.current_seq = 0
        self.silent = False
        #: When the first ground-station message arrived (the boot clock starts there).
        self._first_contact: float | None = None
        #: (type, seq) -> (stored item, what a download returns for it): see _download_item.
        self._shown: dict[tuple[int, int], tuple[MissionItem, MissionItem]] = {}
        #: Bumped whenever a stored list changes, so the transport knows when to save.
        self.generation = 0
        self.stats: dict[str, int] = {
            "uploads_accepted": 0,
            "uploads_failed": 0,
            "items_received": 0,
            "items_sent": 0,
            "rerequests": 0,
            "ignored_other_target": 0,
            "downloads_abandoned": 0,
            "requests_ignored": 0,
        }

    # ------------------------------------------------------------------ state queries

    @property
    def is_ardupilot(self) -> bool:
        return self.config.flavour == "ardupilot"

    @property
    def busy(self) -> bool:
        return self._upload is not None

    def stored(self, mission_type: int = MissionType.MISSION) -> list[MissionItem]:
        """The list exactly as the ground station sent it (ArduPilot: including seq 0)."""
        return list(self._lists[MissionType(mission_type)])

    def downloadable(self, mission_type: int = MissionType.MISSION) -> list[MissionItem]:
        """What a download returns: ArduPilot answers seq 0 of the mission with home.

        The mission's ``current`` flag marks the current item (SET_CURRENT), as on both
        autopilots; fence and rally items keep the flag they were sent with.
        """
        mission_type = MissionType(mission_type)
        return [self._download_item(mission_type, s) for s in range(self._count(mission_type))]

    def _count(self, mission_type: int) -> int:
        n = len(self._lists[mission_type])
        if self.is_ardupilot and mission_type == MissionType.MISSION:
            return max(n, 1)  # home is always there
        return n

    def _download_item(self, mission_type: int, seq: int) -> MissionItem:
        """One item as a download sends it (O(1): large lists are downloaded item by item).

        Each item comes back in the flavour's stored form (mission/readback.py: frames
        mapped, dropped params 0, ...), as the real autopilots return it; ArduPilot's
        ``current`` is always 0, PX4's marks the current item.
        """
        if self.is_ardupilot and mission_type == MissionType.MISSION and seq == 0:
            return self.home_item()
        stored = self._lists[mission_type][seq]
        cached = self._shown.get((mission_type, seq))
        if cached is not None and cached[0] is stored:
            item = cached[1]
        else:
            item = readback(stored, self.config.flavour)
            self._shown[(mission_type, seq)] = (stored, item)
        if (
            mission_type == MissionType.MISSION
            and not self.is_ardupilot
            and seq == self.current_seq
        ):
            return replace(item, current=1)
        return item

    def home_item(self) -> MissionItem:
        lat, lon, alt = self.config.home
        return MissionItem(
            seq=0,
            frame=0,
            command=_MAV_CMD_NAV_WAYPOINT,
            current=0,
            autocontinue=1,
            x=round(lat * 1e7),
            y=round(lon * 1e7),
            z=alt,
            mission_type=MissionType.MISSION,
        )

    def load(self, lists: dict[int, list[MissionItem]]) -> None:
        """Replace what the vehicle holds (from a store file), without protocol traffic."""
        for t in MissionType:
            self._lists[t] = list(lists.get(t, []))
        self.generation += 1

    # ------------------------------------------------------------------ outgoing

    def heartbeat(self) -> Message:
        autopilot = (
            mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA
            if self.is_ardupilot
            else mavlink2.MAV_AUTOPILOT_GENERIC
            if self.config.abandon_download is not None
            else mavlink2.MAV_AUTOPILOT_PX4
        )
        return mavlink2.MAVLink_heartbeat_message(
            mavlink2.MAV_TYPE_QUADROTOR,
            autopilot,
            mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            0,
            mavlink2.MAV_STATE_STANDBY,
            3,
        )

    def periodic(self) -> list[Message]:
        """What the vehicle streams about once a second: HEARTBEAT, and MISSION_CURRENT
        while it holds a mission (PX4 streams it; clients learn the current item from it)."""
        out = [self.heartbeat()]
        total = self._count(MissionType.MISSION)
        if total:
            out.append(mavlink2.MAVLink_mission_current_message(self.current_seq, total))
        return out

    def _ack(self, to: Partner, result: int, mission_type: int) -> Message:
        return mavlink2.MAVLink_mission_ack_message(to[0], to[1], result, mission_type)

    def _text(self, text: str, severity: int = mavlink2.MAV_SEVERITY_WARNING) -> Message:
        return mavlink2.MAVLink_statustext_message(severity, text[:50].encode())

    def _request(self, up: _Upload, now: float) -> Message:
        up.last_request_at = now
        up.next_retry = now + self.config.interval_s
        if self.is_ardupilot:  # ArduPilot still requests with the deprecated message
            return mavlink2.MAVLink_mission_request_message(
                up.partner[0], up.partner[1], up.expected, up.mission_type
            )
        return mavlink2.MAVLink_mission_request_int_message(
            up.partner[0], up.partner[1], up.expected, up.mission_type
        )

    # ------------------------------------------------------------------ incoming

    def handle(self, msg: Message, now: float) -> list[Message]:
        """React to one decoded message from ``(msg.get_srcSystem(), msg.get_srcComponent())``."""
        kind = msg.get_type()
        handler = _HANDLERS.get(kind)
        if handler is None:
            return []
        if not self._for_me(msg):
            self.stats["ignored_other_target"] += 1
            return []
        if self.silent:
            return []
        partner: Partner = (msg.get_srcSystem(), msg.get_srcComponent())
        if self._first_contact is None:
            self._first_contact = now
        return handler(self, msg, partner, now)

    def booting(self, now: float) -> str | None:
        """``refuse`` or ``ignore`` while the configured boot lasts, else None."""
        boot = self.config.boot_s
        if boot <= 0 or self._first_contact is None:
            return None
        since = now - self._first_contact
        if since >= boot:
            return None
        return "refuse" if since < 0.62 * boot else "ignore"

    def _for_me(self, msg: Message) -> bool:
        if msg.target_system != self.config.sysid:
            return False
        return msg.target_component in (0, self.config.compid)

    def _busy(self, partner: Partner, mtype: int, what: str) -> list[Message]:
        """PX4's answer to ``what`` while it serves a download: ERROR, and why."""
        return [
            self._ack(partner, mavlink2.MAV_MISSION_ERROR, mtype),
            self._text(f"WPM: IGN {what}: Busy"),
        ]

    def _sending_list(self, now: float) -> bool:
        """PX4 flavour: whether a download is still being served (see ``_sending``)."""
        if self._sending is not None and now - self._sending[2] > PX4_PROTOCOL_TIMEOUT_S:
            self._sending = None
        return self._sending is not None

    def _on_count(self, msg: Message, partner: Partner, now: float) -> list[Message]:
        mtype, count = msg.mission_type, msg.count
        if mtype not in (0, 1, 2):
            return [self._ack(partner, mavlink2.MAV_MISSION_UNSUPPORTED, mtype)]
        if self._sending_list(now):
            return self._busy(partner, mtype, "MISSION_COUNT")
        boot = self.booting(now)
        if boot == "refuse":  # ArduPilot: mission storage not initialised yet
            return [
                self._ack(partner, mavlink2.MAV_MISSION_NO_SPACE, mtype),
                self._text("Only 0 items are supported"),
            ]
        if boot == "ignore":
            return []
        up = self._upload
        if up is not None and up.partner != partner:
            return [
                self._ack(partner, mavlink2.MAV_MISSION_DENIED, mtype),
                self._text("Mission upload denied: another GCS is uploading"),
            ]
        if up is not None and (up.mission_type, up.count) == (mtype, count):
            # The same upload announced again: our request was lost. Ask again.
            up.retries = 0
            return [self._request(up, now)]
        self._upload = None
        cfg = self.config
        if cfg.nack is not None and cfg.nack_seq is None:
            self.stats["uploads_failed"] += 1
            return [self._ack(partner, cfg.nack, mtype)]
        capacity = cfg.capacity_of(mtype)
        if count > capacity:
            self.stats["uploads_failed"] += 1
            return [
                self._ack(partner, mavlink2.MAV_MISSION_NO_SPACE, mtype),
                self._text(f"Only {capacity} items are supported"),
            ]
        if count == 0:
            self._store(mtype, [])
            self._last_done = None
            return [self._ack(partner, mavlink2.MAV_MISSION_ACCEPTED, mtype)]
        in_place = self.is_ardupilot and mtype == MissionType.MISSION
        if in_place:  # ArduPilot truncates at once and overwrites item by item
            self._lists[mtype] = self._lists[mtype][:count]
            self.generation += 1
        up = _Upload(partner=partner, mission_type=mtype, count=count, in_place=in_place)
        self._upload = up
        self._last_done = None
        if cfg.early_ack and count // 2 == 0:
            return self._finish(up, [])
        return [self._request(up, now)]

    def _on_item(self, msg: Message, partner: Partner, now: float) -> list[Message]:
        try:
            item = item_from_message(msg)
        except InvalidItem as exc:
            return self._invalid_item(msg, partner, exc)
        up = self._upload
        if up is None:
            done = self._last_done
            if self.is_ardupilot:
                # ArduPilot answers every item outside an upload with ERROR, also a
                # duplicate that arrives just after its final ACK.
                return [self._ack(partner, mavlink2.MAV_MISSION_ERROR, item.mission_type)]
            if done is not None and done == (partner, item.mission_type, item.seq + 1):
                # The final ACK was lost and the GCS repeats its last item: ACK again (PX4).
                return [self._ack(partner, mavlink2.MAV_MISSION_ACCEPTED, item.mission_type)]
            return []
        if partner != up.partner:
            return [self._ack(partner, mavlink2.MAV_MISSION_DENIED, item.mission_type)]
        if item.mission_type != up.mission_type:
            return [
                self._ack(partner, mavlink2.MAV_MISSION_ERROR, item.mission_type),
                self._text(f"Item type {item.mission_type} in type {up.mission_type} upload"),
            ]
        up.retries = 0
        if item.seq != up.expected:
            return self._out_of_sequence(up, item, partner, now)
        refusal = self._refuse(item)
        if refusal is not None:
            result, text = refusal
            return self._fail(up, result, text)
        self.stats["items_received"] += 1
        sample = now - up.last_request_at
        if 0 <= sample < self.config.interval_s:
            up.srtt = sample if up.srtt == 0.0 else 0.875 * up.srtt + 0.125 * sample
        if up.in_place:
            lst = self._lists[up.mission_type]
            if item.seq < len(lst):
                lst[item.seq] = item
            else:
                lst.append(item)
            self.generation += 1
        else:
            up.buffer.append(item)
        up.expected += 1
        if self.config.silent_after is not None and item.seq >= self.config.silent_after:
            self.silent = True
            return []
        if up.expected >= up.count or (self.config.early_ack and up.expected >= up.count // 2):
            return self._finish(up, [])
        return [self._request(up, now)]

    def _invalid_item(self, msg: Message, partner: Partner, exc: InvalidItem) -> list[Message]:
        """An item with coordinates no vehicle can hold: NACKed, never stored. Inside our
        upload, at the expected seq, it ends the upload as PX4 and ArduPilot do."""
        up, mtype = self._upload, getattr(msg, "mission_type", 0)
        if up is not None and up.partner == partner and msg.seq == up.expected:
            return self._fail(up, exc.result, str(exc))
        if up is not None and up.partner != partner:
            return [self._ack(partner, mavlink2.MAV_MISSION_DENIED, mtype)]
        return [self._ack(partner, exc.result, mtype), self._text(str(exc))]

    def _out_of_sequence(
        self, up: _Upload, item: MissionItem, partner: Partner, now: float
    ) -> list[Message]:
        """An item from the future is always INVALID_SEQUENCE (not fatal); a duplicate is
        handled as ``config.duplicate_mode`` says."""
        mode = self.config.duplicate_mode
        out = []
        if item.seq > up.expected or mode == "nack":
            out.append(self._ack(partner, mavlink2.MAV_MISSION_INVALID_SEQUENCE, up.mission_type))
        if mode == "rerequest":
            gap = max(self.config.rerequest_gap_s, 1.25 * up.srtt)
            if now - up.last_request_at >= gap:
                self.stats["rerequests"] += 1
                out.append(self._request(up, now))
        elif mode == "ignore-refresh":  # MAVSDK's server: any item pushes its timer back
            up.next_retry = now + self.config.interval_s
        return out

    def _refuse(self, item: MissionItem) -> tuple[int, str] | None:
        cfg = self.config
        if cfg.nack is not None and cfg.nack_seq == item.seq:
            return cfg.nack, f"Item {item.seq} refused ({_result_name(cfg.nack)})"
        if item.command in cfg.unsupported_commands:
            return (
                mavlink2.MAV_MISSION_UNSUPPORTED,
                f"Item {item.seq}: command {item.command} unsupported",
            )
        if not self.is_ardupilot and item.frame in _TERRAIN_FRAMES:
            return (
                mavlink2.MAV_MISSION_UNSUPPORTED_FRAME,
                f"Item {item.seq}: frame {item.frame} unsupported",
            )
        return None

    def _finish(self, up: _Upload, out: list[Message]) -> list[Message]:
        self._upload = None
        if not up.in_place:
            self._store(up.mission_type, up.buffer)
        self._last_done = (up.partner, up.mission_type, up.expected)
        self.stats["uploads_accepted"] += 1
        out.append(self._ack(up.partner, mavlink2.MAV_MISSION_ACCEPTED, up.mission_type))
        if self.config.statustext_after_upload:
            out.append(self._text(self.config.statustext_after_upload))
        return out

    def _fail(self, up: _Upload, result: int, text: str) -> list[Message]:
        """End the upload with an error; PX4 keeps the old list, ArduPilot the partial one."""
        self._upload = None
        self.stats["uploads_failed"] += 1
        return [self._ack(up.partner, result, up.mission_type), self._text(text)]

    def _store(self, mission_type: int, items: list[MissionItem]) -> None:
        self._lists[mission_type] = list(items)
        if mission_type == MissionType.MISSION:
            self.current_seq = 0
        self.generation += 1

    def _on_request_list(self, msg: Message, partner: Partner, now: float) -> list[Message]:
        mtype = msg.mission_type
        if mtype not in (0, 1, 2):
            return [self._ack(partner, mavlink2.MAV_MISSION_UNSUPPORTED, mtype)]
        if self._upload is not None:
            return [self._ack(partner, mavlink2.MAV_MISSION_DENIED, mtype)]
        count = self._count(mtype)
        if self.config.abandon_download is not None:
            self._download = _Download(partner, mtype, last_at=now)
        if not self.is_ardupilot and count:
            self._sending = (partner, mtype, now)
        return [mavlink2.MAVLink_mission_count_message(partner[0], partner[1], count, mtype)]

    def _in_transfer(self, partner: Partner, mtype: int, seq: int, now: float) -> bool:
        """MAVSDK-like downloads: whether this request is served (see ``abandon_download``)."""
        limit = self.config.abandon_download
        d = self._download
        if limit is None:
            return True
        if d is None or d.partner != partner or d.mission_type != mtype or seq > d.next:
            self.stats["requests_ignored"] += 1
            return False
        if seq < d.next:
            if d.repeats >= limit:
                self._download = None
                self.stats["downloads_abandoned"] += 1
                return False
            d.repeats += 1
        else:
            d.repeats = 0
        d.next, d.last_at, d.timeouts = seq + 1, now, 0
        return True

    def _on_request(self, msg: Message, partner: Partner, now: float) -> list[Message]:
        mtype, seq = msg.mission_type, msg.seq
        if mtype not in (0, 1, 2):
            return [self._ack(partner, mavlink2.MAV_MISSION_UNSUPPORTED, mtype)]
        if self._upload is not None:
            return [self._ack(partner, mavlink2.MAV_MISSION_DENIED, mtype)]
        count = self._count(mtype)
        if not 0 <= seq < count:
            return [
                self._ack(partner, mavlink2.MAV_MISSION_ERROR, mtype),
                self._text(f"Requested item {seq} of {count}"),
            ]
        if not self._in_transfer(partner, mtype, seq, now):
            return []
        if self._sending is not None and self._sending[:2] == (partner, mtype):
            self._sending = (partner, mtype, now)
        item = self._download_item(mtype, seq)
        self.stats["items_sent"] += 1
        if msg.get_type() == "MISSION_REQUEST":
            return self._legacy_item(partner, item)
        return [
            mavlink2.MAVLink_mission_item_int_message(
                partner[0],
                partner[1],
                item.seq,
                item.frame,
                item.command,
                item.current,
                item.autocontinue,
                item.param1,
                item.param2,
                item.param3,
                item.param4,
                item.x,
                item.y,
                item.z,
                item.mission_type,
            )
        ]

    def _legacy_item(self, partner: Partner, item: MissionItem) -> list[Message]:
        """Both autopilots answer the deprecated MISSION_REQUEST with a float MISSION_ITEM."""
        scale = 1e-7 if item.frame in _GLOBAL_FRAMES else 1e-4 if item.frame in _LOCAL_FRAMES else 1
        out = [
            mavlink2.MAVLink_mission_item_message(
                partner[0],
                partner[1],
                item.seq,
                item.frame,
                item.command,
                item.current,
                item.autocontinue,
                item.param1,
                item.param2,
                item.param3,
                item.param4,
                item.x * scale,
                item.y * scale,
                item.z,
                item.mission_type,
            )
        ]
        if self.is_ardupilot and item.seq == 0:
            out.append(self._text("got MISSION_REQUEST; use MISSION_REQUEST_INT!"))
        return out

    def _on_ack(self, msg: Message, partner: Partner, now: float) -> list[Message]:
        if self._sending is not None and self._sending[:2] == (partner, msg.mission_type):
            self._sending = None  # PX4: SENDLIST -> IDLE on the partner's ACK of that list
        d = self._download
        if d is not None and d.partner == partner and d.mission_type == msg.mission_type:
            self._download = None  # the download is over
        up = self._upload
        if up is not None and up.partner == partner and msg.type != mavlink2.MAV_MISSION_ACCEPTED:
            # The ground station cancelled (e.g. OPERATION_CANCELLED): go idle.
            self._upload = None
            self.stats["uploads_failed"] += 1
        return []

    def _on_clear_all(self, msg: Message, partner: Partner, now: float) -> list[Message]:
        mtype = msg.mission_type
        if self._sending_list(now):
            return self._busy(partner, mtype, "MISSION_CLEAR_ALL")
        if self._upload is not None:
            return [
                self._ack(partner, mavlink2.MAV_MISSION_ERROR, mtype),
                self._text("Cannot clear: mission upload in progress"),
            ]
        if mtype == _ALL_TYPES and self.is_ardupilot:
            # ArduPilot has no protocol object for MAV_MISSION_TYPE_ALL: nothing is cleared.
            return [self._ack(partner, mavlink2.MAV_MISSION_UNSUPPORTED, mtype)]
        if mtype == _ALL_TYPES:
            for t in MissionType:
                self._store(t, [])
        elif mtype in (0, 1, 2):
            self._store(mtype, [])
        else:
            return [self._ack(partner, mavlink2.MAV_MISSION_UNSUPPORTED, mtype)]
        self._last_done = None
        return [self._ack(partner, mavlink2.MAV_MISSION_ACCEPTED, mtype)]

    def _set_current(self, seq: int) -> tuple[bool, list[Message]]:
        total = self._count(MissionType.MISSION)
        if not 0 <= seq < total:
            return False, [self._text(f"Set current: item {seq} out of range (have {total})")]
        self.current_seq = seq
        return True, [mavlink2.MAVLink_mission_current_message(seq, total)]

    def _on_set_current(self, msg: Message, partner: Partner, now: float) -> list[Message]:
        return self._set_current(msg.seq)[1]

    def _on_command_long(self, msg: Message, partner: Partner, now: float) -> list[Message]:
        if msg.command == mavlink2.MAV_CMD_DO_SET_MISSION_CURRENT:
            seq = msg.param1
            if math.isfinite(seq):
                ok, out = self._set_current(round(seq))
            else:
                ok, out = False, [self._text(f"Set current: {seq!r} is not an item number")]
            result = mavlink2.MAV_RESULT_ACCEPTED if ok else mavlink2.MAV_RESULT_DENIED
        else:
            out, result = [], mavlink2.MAV_RESULT_UNSUPPORTED
        ack = mavlink2.MAVLink_command_ack_message(
            msg.command, result, 0, 0, partner[0], partner[1]
        )
        return [ack, *out]

    # ------------------------------------------------------------------ timers

    def next_deadline(self) -> float | None:
        """When :meth:`tick` next has something to do (None: nothing pending)."""
        if self.silent:
            return None
        d = self._download
        due = None if d is None else d.last_at + self.config.interval_s
        if self._upload is None:
            return due
        return self._upload.next_retry if due is None else min(due, self._upload.next_retry)

    def tick(self, now: float) -> list[Message]:
        """Re-request after silence; give up after ``max_retries`` unanswered re-requests."""
        d, limit = self._download, self.config.abandon_download
        if d is not None and limit is not None and now >= d.last_at + self.config.interval_s:
            d.timeouts += 1
            d.last_at = now
            if d.timeouts >= limit:
                self._download = None
                self.stats["downloads_abandoned"] += 1
        up = self._upload
        if up is None or self.silent or now < up.next_retry:
            return []
        if up.retries >= self.config.retries:
            return self._fail(
                up, mavlink2.MAV_MISSION_OPERATION_CANCELLED, "Mission upload timeout"
            )
        up.retries += 1
        self.stats["rerequests"] += 1
        return [self._request(up, now)]


_HANDLERS = {
    "MISSION_COUNT": Vehicle._on_count,
    "MISSION_ITEM_INT": Vehicle._on_item,
    "MISSION_ITEM": Vehicle._on_item,
    "MISSION_REQUEST_LIST": Vehicle._on_request_list,
    "MISSION_REQUEST_INT": Vehicle._on_request,
    "MISSION_REQUEST": Vehicle._on_request,
    "MISSION_ACK": Vehicle._on_ack,
    "MISSION_CLEAR_ALL": Vehicle._on_clear_all,
    "MISSION_SET_CURRENT": Vehicle._on_set_current,
    "COMMAND_LONG": Vehicle._on_command_long,
}
