"""The MAVLink transport of the ground-station side.

:func:`connect` opens a connection string (:mod:`mavmission.mavlink.url`), sends a GCS
HEARTBEAT about once a second and waits for the autopilot's HEARTBEAT.
:meth:`Connection.run` drives one sans-IO operation of :mod:`mavmission.mavlink.protocol`
over the link; :mod:`mavmission.mavlink.transfers` strings those operations into uploads,
downloads and verification. The hot messages of an upload or download skip pymavlink's
generic encoder and decoder (:mod:`mavmission.mavlink.frames`). The library never prints:
progress goes to an optional callback, vehicle STATUSTEXT into the reports.
"""

from __future__ import annotations

import os
import select
import struct
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from typing import Any

from mavmission.errors import (
    HeartbeatTimeout,
    InputError,
    LinkError,
    MissionRejected,
    TransferTimeout,
)
from mavmission.mavlink.frames import (
    SingleFrameParser,
    encode,
    encode_prepared,
    item_int_payload,
    prepare,
)
from mavmission.mavlink.protocol import (
    Ack,
    ClearAll,
    Count,
    Current,
    DownloadOp,
    Item,
    Message,
    Operation,
    OpState,
    Request,
    RequestList,
    SetCurrent,
    UploadOp,
)
from mavmission.mavlink.url import parse_url
from mavmission.mission.items import MissionItem

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # MAVLINK20 must be set first

if mavutil.mavlink.WIRE_PROTOCOL_VERSION != "2.0":  # imported earlier without MAVLINK20
    os.environ["MAVLINK20"] = "1"
    mavutil.set_dialect("common")

__all__ = [
    "DEFAULT_SOURCE_COMPONENT",
    "DEFAULT_SOURCE_SYSTEM",
    "Connection",
    "ProgressCallback",
    "connect",
    "enum_name",
]

#: Our system id: not 255, which QGC and MAVProxy use, so both can talk to one vehicle.
DEFAULT_SOURCE_SYSTEM = 245
#: MAV_COMP_ID_MISSIONPLANNER.
DEFAULT_SOURCE_COMPONENT = 190

#: What pymavlink raises on hostile input.
_PARSE_ERRORS = (mavutil.mavlink.MAVError, struct.error, ValueError, IndexError, TypeError)

MAV_TYPE_GCS = 6
MAV_AUTOPILOT_INVALID = 8
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_PX4 = 12
MAV_STATE_BOOT = 1
MAV_STATE_ACTIVE = 4
IFLAG_SIGNED = 0x01

#: (phase, done, total), e.g. ("upload mission", 41, 100).
ProgressCallback = Callable[[str, int, int], None]

#: Wire field order the hot path relies on, per message (MAVLink 2 common.xml).
_FAST_LAYOUT = {
    "MISSION_REQUEST_INT": ["seq", "target_system", "target_component", "mission_type"],
    "MISSION_REQUEST": ["seq", "target_system", "target_component", "mission_type"],
    "MISSION_ACK": ["target_system", "target_component", "type", "mission_type"],
    "MISSION_ITEM_INT": [
        "param1", "param2", "param3", "param4", "x", "y", "z", "seq", "command",
        "target_system", "target_component", "frame", "current", "autocontinue", "mission_type",
    ],
    "MISSION_COUNT": ["count", "target_system", "target_component", "mission_type"],
}  # fmt: skip
#: Of those, the ones the fast parser decodes (uploads get requests and ACKs, downloads items).
_FAST_IN = ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK", "MISSION_ITEM_INT")


class _Slow:
    """ "Not decoded here: ask pymavlink", as opposed to None ("nothing for us")."""


_SLOW = _Slow()


def _fast_classes(mav: Any) -> dict[str, Any]:
    """The hot messages' classes in the connection's own dialect, by name, for those whose
    layout is the one :mod:`mavmission.mavlink.frames` is used for; {} on MAVLink 1."""
    dialect = sys.modules[type(mav).__module__]
    if getattr(dialect, "WIRE_PROTOCOL_VERSION", "") != "2.0":
        return {}
    out = {}
    for name, layout in _FAST_LAYOUT.items():
        cls = getattr(dialect, f"MAVLink_{name.lower()}_message", None)
        if cls is not None and list(cls.ordered_fieldnames) == layout:
            out[name] = cls
    return out


# --------------------------------------------------------------------------- connection


def enum_name(enum: str, value: int) -> str:
    """``value`` with its name in MAVLink enum ``enum``, e.g. ``"16 (MAV_CMD_NAV_WAYPOINT)"``."""
    entry = mavutil.mavlink.enums.get(enum, {}).get(value)
    return f"{value} ({entry.name})" if entry is not None else str(value)


class Connection:
    """One open MAVLink link to one vehicle. Use :func:`connect` to get one."""

    def __init__(
        self,
        url: str,
        *,
        signing_key: bytes | None = None,
        source_system: int = DEFAULT_SOURCE_SYSTEM,
        source_component: int = DEFAULT_SOURCE_COMPONENT,
        heartbeat_interval_s: float = 1.0,
    ) -> None:
        self.endpoint = parse_url(url)
        self.url = self.endpoint.url
        self.source_system = source_system
        self.source_component = source_component
        self.heartbeat_interval_s = heartbeat_interval_s
        self.signing = signing_key is not None
        self.target_system = 0
        self.target_component = 0
        #: The component whose HEARTBEAT we locked onto: mission messages count only from
        #: it. Another component of the same system (a companion computer, a hostile
        #: peer using compid 191) must not feed items into a download or NACK an upload.
        self.vehicle_component = 0
        self.autopilot = MAV_AUTOPILOT_INVALID
        self.vehicle_signs = False
        #: MAV_STATE of the vehicle's last HEARTBEAT (ArduPilot says BOOT while starting).
        self.system_status = 0
        self.statustext: list[str] = []
        self.rejected_unsigned = 0
        self.dropped = 0  # garbage, truncated frames, messages not meant for us
        self._heard: dict[tuple[int, int, str], int] = {}
        self._next_heartbeat = 0.0
        self._udp = self.endpoint.kind in ("udpin", "udpout")
        self._queue: list[Any] = []
        #: Until when a reply to what we sent last is polled for (see REPLY_SPIN_S).
        self._reply_due = 0.0
        self._udpout = self.endpoint.kind == "udpout"
        #: id(item) -> (item, the target system and component it was packed for, its
        #: MISSION_ITEM_INT body and tail as :func:`mavmission.mavlink.frames.prepare` makes them).
        self._payloads: dict[int, tuple[MissionItem, int, int, bytes, bytes]] = {}
        #: (item, target system, target component, sequence number, frame): see
        #: :meth:`_prepare_item`.
        self._next_frame: tuple[MissionItem, int, int, int, bytes] | None = None
        try:
            self.master: Any = mavutil.mavlink_connection(
                self.endpoint.pymavlink,
                baud=self.endpoint.baud,
                source_system=source_system,
                source_component=source_component,
                autoreconnect=False,
                retries=1,
            )
        except (OSError, ValueError) as exc:
            raise LinkError(f"cannot open {self.url}: {exc}") from exc
        if signing_key is not None:
            if len(signing_key) != 32:
                raise InputError(f"signing key must be 32 bytes (got {len(signing_key)})")
            self.master.setup_signing(
                signing_key, sign_outgoing=True, allow_unsigned_callback=self._reject_unsigned
            )
        # Hand-rolled framing for the hot messages (mavmission.mavlink.frames); a signed link stays
        # with pymavlink, which signs and checks signatures.
        hooked = self.master.mav.send_callback is not None  # someone watches pymavlink's send
        fast = {} if signing_key is not None or hooked else _fast_classes(self.master.mav)
        self._fast_item: Any = fast.get("MISSION_ITEM_INT")
        self._fast_count: Any = fast.get("MISSION_COUNT")
        self._fast_request: Any = fast.get("MISSION_REQUEST_INT")
        hot_in = [cls for name, cls in fast.items() if name in _FAST_IN]
        self._fast_rx = SingleFrameParser(hot_in) if hot_in else None
        self._fast_kind: dict[int, str] = {
            cls.id: name for name, cls in fast.items() if name in _FAST_IN
        }

    def _reject_unsigned(self, _mav: Any, _msg_id: int) -> bool:
        self.rejected_unsigned += 1
        return False

    @property
    def firmware(self) -> str:
        """``ardupilot`` (home at seq 0) or ``px4`` for everything else."""
        return "ardupilot" if self.autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA else "px4"

    @property
    def autopilot_kind(self) -> str | None:
        """``ardupilot`` or ``px4`` when the heartbeat names that autopilot, else None.

        Read-back verification models what these two store (mission/readback.py); any
        other vehicle (e.g. MAVSDK's mission_raw_server) is expected to keep items as sent.
        """
        if self.autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA:
            return "ardupilot"
        if self.autopilot == MAV_AUTOPILOT_PX4:
            return "px4"
        return None

    def close(self) -> None:
        with suppress(OSError):
            self.master.close()

    # -- raw I/O

    def heartbeat_if_due(self) -> None:
        now = time.monotonic()
        if now >= self._next_heartbeat:
            self._next_heartbeat = now + self.heartbeat_interval_s
            self._send_raw(
                lambda mav: mav.heartbeat_send(
                    MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID, 0, 0, MAV_STATE_ACTIVE
                )
            )

    def _send_raw(self, fn: Callable[[Any], None]) -> None:
        with suppress(OSError):  # a datagram that cannot leave is lost; timers recover
            fn(self.master.mav)

    def send(self, msg: Message) -> None:
        """Encode one protocol message for the target vehicle."""
        ts, tc = self.target_system, self.target_component
        self._reply_due = time.monotonic() + REPLY_SPIN_S
        if isinstance(msg, Item) and self._fast_item is not None:
            self._send_item_fast(msg.item, ts, tc)
        elif isinstance(msg, Item):
            i = msg.item
            self._send_raw(
                lambda mav: mav.mission_item_int_send(
                    ts, tc, i.seq, i.frame, i.command, i.current, i.autocontinue,
                    i.param1, i.param2, i.param3, i.param4, i.x, i.y, i.z, i.mission_type,
                )
            )  # fmt: skip
        elif isinstance(msg, Count) and self._fast_count is not None:
            # The first packet of every upload: pymavlink's pack would add ~40 us to it.
            self._send_packed(self._fast_count, msg.count, ts, tc, msg.mission_type)
        elif isinstance(msg, Request) and self._fast_request is not None:
            # Once per item of a download (and of every verification).
            self._send_packed(self._fast_request, msg.seq, ts, tc, msg.mission_type)
        elif isinstance(msg, Count):
            self._send_raw(lambda mav: mav.mission_count_send(ts, tc, msg.count, msg.mission_type))
        elif isinstance(msg, Request):
            self._send_raw(
                lambda mav: mav.mission_request_int_send(ts, tc, msg.seq, msg.mission_type)
            )
        elif isinstance(msg, Ack):
            self._send_raw(lambda mav: mav.mission_ack_send(ts, tc, msg.result, msg.mission_type))
        elif isinstance(msg, RequestList):
            self._send_raw(lambda mav: mav.mission_request_list_send(ts, tc, msg.mission_type))
        elif isinstance(msg, ClearAll):
            self._send_raw(lambda mav: mav.mission_clear_all_send(ts, tc, msg.mission_type))
        elif isinstance(msg, SetCurrent):
            self._send_raw(lambda mav: mav.mission_set_current_send(ts, tc, msg.seq))

    def _item_frame(self, item: MissionItem, ts: int, tc: int, seq: int) -> bytes:
        """MISSION_ITEM_INT as pymavlink would pack it, its payload packed once per item."""
        cached = self._payloads.get(id(item))
        if cached is None or cached[0] is not item or cached[1] != ts or cached[2] != tc:
            if len(self._payloads) > 100_000:  # ids of items long gone
                self._payloads.clear()
            body, tail = prepare(self._fast_item.crc_extra, item_int_payload(item, ts, tc))
            cached = (item, ts, tc, body, tail)
            self._payloads[id(item)] = cached
        mav = self.master.mav
        return encode_prepared(
            self._fast_item.id, cached[3], cached[4], seq, mav.srcSystem, mav.srcComponent
        )

    def _prepare_item(self, item: MissionItem) -> None:
        """Build the frame for the item the vehicle will most likely ask for next, while it
        is still busy with the last one, so that answering costs only a lookup."""
        ts, tc, seq = self.target_system, self.target_component, self.master.mav.seq
        self._next_frame = (item, ts, tc, seq, self._item_frame(item, ts, tc, seq))

    def _send_item_fast(self, item: MissionItem, ts: int, tc: int) -> None:
        """MISSION_ITEM_INT byte-identical to pymavlink's frame; pymavlink's sequence number
        and counters are kept."""
        mav = self.master.mav
        ready = self._next_frame
        if ready is not None and ready[0] is item and ready[1:4] == (ts, tc, mav.seq):
            frame = ready[4]
        else:
            frame = self._item_frame(item, ts, tc, mav.seq)
        self._next_frame = None
        self._send_frame(frame)
        self._reply_due = time.monotonic() + REPLY_SPIN_S

    def _send_packed(self, cls: Any, *fields: Any) -> None:
        """One message of pymavlink class ``cls``, fields in its wire order, framed here."""
        payload = cls.unpacker.pack(*fields)
        self._send_frame(encode(cls.id, cls.crc_extra, payload, self.master.mav.seq, *self._source))

    def _send_frame(self, frame: bytes) -> None:
        """Send one frame we framed ourselves; pymavlink's sequence number and counters
        are kept."""
        mav, master = self.master.mav, self.master
        try:
            if self._udpout:  # what pymavlink's write() does for udpout, less its checks
                master.port.sendto(frame, master.destination_addr)
            else:
                master.write(frame)
        except OSError:
            pass  # a datagram that cannot leave is lost; timers recover
        mav.seq = (mav.seq + 1) % 256
        mav.total_packets_sent += 1
        mav.total_bytes_sent += len(frame)

    @property
    def _source(self) -> tuple[int, int]:
        mav = self.master.mav
        return int(mav.srcSystem), int(mav.srcComponent)

    def _recv_raw(self, timeout_s: float) -> Any:
        if self._udp:
            if self._queue:
                return self._queue.pop(0)
            data = self._datagram(timeout_s)
            return None if data is None else self._parse_datagram(data)
        try:
            return self.master.recv_match(blocking=True, timeout=max(0.0, timeout_s))
        except _PARSE_ERRORS:
            self.dropped += 1
            return None

    def _datagram(self, timeout_s: float) -> bytes | None:
        """The next UDP datagram that arrives within ``timeout_s``, or None."""
        end = time.monotonic() + max(0.0, timeout_s)
        while True:
            data = self._await_datagram(end - time.monotonic())
            if data is not None:
                return data
            if time.monotonic() >= end:
                return None

    def _await_datagram(self, wait_s: float) -> bytes | None:
        """A UDP datagram if one arrives within ``wait_s``; None when none did, and early
        (without waiting) while a reply is due, so that callers keep their timers.

        While a reply to what we just sent is due (REPLY_SPIN_S), the socket is polled, and
        the CPU offered to whoever else is runnable here, instead of sleeping in select().
        """
        recv = self.master.recv  # pymavlink's: it tracks udpin peers
        if time.monotonic() < self._reply_due:
            data = recv()
            if data:
                return bytes(data)
            _hand_over()
            return None
        if select.select([self.master.port], [], [], max(0.0, wait_s))[0]:
            data = recv()
            if data:
                return bytes(data)
        return None

    def _parse_datagram(self, data: bytes) -> Any:
        """Parse one datagram on its own with pymavlink; return its first message.

        pymavlink's parser carries a partial frame over to the next datagram, so one
        truncated datagram would also swallow the next good one; over UDP every datagram
        holds whole frames, so a leftover is dropped instead.
        """
        mav = self.master.mav
        if mav.buf_len() > 0:
            self.dropped += 1
        mav.buf = bytearray()
        mav.buf_index = 0
        mav.expected_length = mavutil.mavlink.HEADER_LEN_V1 + 2
        try:
            self._queue.extend(mav.parse_buffer(data) or [])
        except _PARSE_ERRORS:
            self.dropped += 1
            return None
        return self._queue.pop(0) if self._queue else None

    def _decode_parsed(
        self, parsed: tuple[int, int, int, tuple[Any, ...]] | None
    ) -> Message | _Slow | None:
        """A datagram the fast parser decoded (MISSION_REQUEST(_INT), MISSION_ACK or
        MISSION_ITEM_INT, see :mod:`mavmission.mavlink.frames`) as a protocol message, None when it
        is not for us; ``_SLOW`` when the parser left it to pymavlink (``parsed`` None)."""
        if parsed is None:
            return _SLOW
        sysid, compid, msgid, f = parsed
        kind = self._fast_kind[msgid]
        key = (sysid, compid, kind)
        self._heard[key] = self._heard.get(key, 0) + 1
        if sysid != self.target_system or compid != self.vehicle_component:
            return None
        if kind == "MISSION_ITEM_INT":
            p1, p2, p3, p4, x, y, z, seq, command, ts, tc, frame, current, cont, mission_type = f
        elif kind == "MISSION_ACK":
            ts, tc, result, mission_type = f
        else:
            seq, ts, tc, mission_type = f
        if ts not in (0, self.source_system) or tc not in (0, self.source_component):
            return None
        if kind == "MISSION_ITEM_INT":
            return Item(
                MissionItem(
                    seq=seq, frame=frame, command=command, current=current, autocontinue=cont,
                    param1=p1, param2=p2, param3=p3, param4=p4, x=x, y=y, z=z,
                    mission_type=mission_type,
                )
            )  # fmt: skip
        if kind == "MISSION_ACK":
            return Ack(result, mission_type)
        return Request(seq, mission_type, legacy=kind == "MISSION_REQUEST")

    def _note(self, raw: Any) -> None:
        key = (raw.get_srcSystem(), raw.get_srcComponent(), raw.get_type())
        self._heard[key] = self._heard.get(key, 0) + 1

    def _for_us(self, raw: Any) -> bool:
        if raw.get_srcSystem() != self.target_system:
            return False
        if raw.get_srcComponent() != self.vehicle_component:
            return False
        ts = getattr(raw, "target_system", 0)
        tc = getattr(raw, "target_component", 0)
        if ts not in (0, self.source_system):
            return False
        return tc in (0, self.source_component)

    def receive(self, timeout_s: float) -> Message | None:
        """Wait up to ``timeout_s`` for one message meant for us, as a protocol message."""
        if self._udp and self._fast_rx is not None and not self._queue:
            data = self._datagram(timeout_s)
            if data is None:
                return None
            return self._from_datagram(data, self._fast_rx.parse(data))
        return self._from_raw(self._recv_raw(timeout_s))

    def _from_datagram(
        self, data: bytes, parsed: tuple[int, int, int, tuple[Any, ...]] | None
    ) -> Message | None:
        """One UDP datagram (``parsed`` by the fast parser, or None) as a protocol message."""
        fast = self._decode_parsed(parsed)
        if not isinstance(fast, _Slow):
            return fast
        return self._from_raw(self._parse_datagram(data))

    def _from_raw(self, raw: Any) -> Message | None:
        if raw is None:
            return None
        kind = raw.get_type()
        if kind in ("BAD_DATA", "UNKNOWN") or kind.startswith("UNKNOWN"):
            self.dropped += 1
            return None
        self._note(raw)
        if not self._for_us(raw):
            return None
        try:
            return self._convert(raw, kind)
        except (AttributeError, ValueError, TypeError):
            self.dropped += 1
            return None

    def _convert(self, raw: Any, kind: str) -> Message | None:
        mission_type = int(getattr(raw, "mission_type", 0))
        if kind == "MISSION_REQUEST_INT":
            return Request(int(raw.seq), mission_type)
        if kind == "MISSION_REQUEST":
            return Request(int(raw.seq), mission_type, legacy=True)
        if kind == "MISSION_COUNT":
            return Count(int(raw.count), mission_type, int(getattr(raw, "opaque_id", 0)))
        if kind == "MISSION_ACK":
            return Ack(int(raw.type), mission_type, int(getattr(raw, "opaque_id", 0)))
        if kind == "MISSION_ITEM_INT":
            return Item(
                MissionItem(
                    seq=int(raw.seq),
                    frame=int(raw.frame),
                    command=int(raw.command),
                    current=int(raw.current),
                    autocontinue=int(raw.autocontinue),
                    param1=float(raw.param1),
                    param2=float(raw.param2),
                    param3=float(raw.param3),
                    param4=float(raw.param4),
                    x=int(raw.x),
                    y=int(raw.y),
                    z=float(raw.z),
                    mission_type=mission_type,
                )
            )
        if kind == "MISSION_CURRENT":
            return Current(int(raw.seq))
        if kind == "HEARTBEAT":
            self.system_status = int(raw.system_status)
            return None
        if kind == "STATUSTEXT":
            text = raw.text
            if isinstance(text, bytes):
                text = text.decode("utf-8", "replace")
            self.statustext.append(str(text).rstrip("\x00"))
        return None

    # -- heartbeat

    def wait_heartbeat(
        self,
        timeout_s: float = 10.0,
        *,
        target_system: int | None = None,
        target_component: int | None = None,
    ) -> None:
        """Wait for an autopilot HEARTBEAT; pick the target ids from it unless overridden."""
        deadline = time.monotonic() + timeout_s
        while True:
            self.heartbeat_if_due()
            now = time.monotonic()
            if now >= deadline:
                break
            raw = self._recv_raw(min(deadline, self._next_heartbeat) - now)
            if raw is None:
                continue
            kind = raw.get_type()
            if kind in ("BAD_DATA",) or kind.startswith("UNKNOWN"):
                self.dropped += 1
                continue
            self._note(raw)
            if kind != "HEARTBEAT":
                continue
            sysid, compid = raw.get_srcSystem(), raw.get_srcComponent()
            if raw.type == MAV_TYPE_GCS or raw.autopilot == MAV_AUTOPILOT_INVALID or sysid == 0:
                continue
            if target_system is not None and sysid != target_system:
                continue
            if target_component is not None and compid != target_component:
                continue
            self.target_system = sysid
            self.vehicle_component = compid
            self.target_component = compid if target_component is None else target_component
            self.autopilot = int(raw.autopilot)
            self.system_status = int(raw.system_status)
            self.vehicle_signs = bool(raw.get_header().incompat_flags & IFLAG_SIGNED)
            return
        raise HeartbeatTimeout(self._heartbeat_error(timeout_s, target_system))

    def heard(self) -> str:
        """What arrived so far, for error messages."""
        if not self._heard:
            return "heard nothing"
        parts = [
            f"{n}x {kind} from system {s} component {c}"
            for (s, c, kind), n in sorted(self._heard.items(), key=lambda kv: -kv[1])[:6]
        ]
        return "heard " + ", ".join(parts)

    def _heartbeat_error(self, timeout_s: float, target_system: int | None) -> str:
        who = "autopilot" if target_system is None else f"autopilot with system id {target_system}"
        msg = f"no {who} HEARTBEAT on {self.url} within {timeout_s:.1f} s; {self.heard()}"
        if self.rejected_unsigned:
            msg += (
                f"; {self.rejected_unsigned} packets were dropped because they were unsigned or "
                "signed with another key: check --signing-key"
            )
        elif not self._heard:
            if self.endpoint.listens:
                msg += f" (is the vehicle sending to port {self.endpoint.port}?)"
            elif self.endpoint.kind == "udpout":
                msg += f" (is an autopilot listening on {self.endpoint.host}:{self.endpoint.port}?)"
            if not self.signing:
                # A signed vehicle drops unsigned packets, so it may never learn we exist.
                msg += "; if the vehicle requires MAVLink 2 signing, pass --signing-key FILE"
        return msg

    # -- running operations

    def run(
        self,
        op: Operation,
        *,
        phase: str = "",
        progress: ProgressCallback | None = None,
        started: bool = False,
    ) -> None:
        """Drive one operation to its end; raise its error (with a signing hint if apt)."""
        first_text = len(self.statustext)
        for out in [] if started else op.start():
            self.send(out)
        fast = self._udp and self._fast_item is not None and self._fast_rx is not None
        if fast and isinstance(op, UploadOp):
            self._drive_upload(op, phase, progress)
        else:
            self._drive(op, phase, progress)
        if op.state is OpState.FAILED:
            assert op.error is not None
            raise self._with_hints(op.error, op, first_text)

    def _drive(self, op: Operation, phase: str, progress: ProgressCallback | None) -> None:
        """The generic loop: timers, then one message at a time through the state machine."""
        shown = (-1, -1)
        while not op.finished:
            now = time.monotonic()
            if now >= self._next_heartbeat:
                self.heartbeat_if_due()
            deadline = op.deadline
            if now >= deadline:  # timers only: poll() has nothing to do before
                for out in op.poll():
                    self.send(out)
            else:
                msg = self.receive(min(deadline, self._next_heartbeat) - now)
                if msg is not None:
                    early = op.reply_to(msg)
                    if early is not None:  # the vehicle waits for it: send before bookkeeping
                        if self._fast_item is not None:
                            self._send_item_fast(early, self.target_system, self.target_component)
                        else:
                            self.send(Item(early))
                    answered = early
                    for out in op.receive(msg):
                        if early is not None and isinstance(out, Item) and out.item is early:
                            early = None  # sent already
                            continue
                        self.send(out)
                    if answered is not None and self._fast_item is not None:
                        after = op.reply_to(Request(answered.seq + 1, answered.mission_type))
                        if after is not None:
                            self._prepare_item(after)
            if progress is not None and op.progress != shown:
                shown = op.progress
                progress(phase, *shown)

    def _drive_upload(self, op: UploadOp, phase: str, progress: ProgressCallback | None) -> None:
        """:meth:`_drive` for an upload on an unsigned UDP link, with the common case inline.

        On one host the vehicle usually runs on our CPU (UDP wake-ups are "sync": the kernel
        puts the woken process where the sender runs), so every microsecond we spend per
        item adds to the round trip, wherever in the loop it is spent. An in-order request
        of our list is therefore answered from a frame built in advance, and accounted with
        :meth:`UploadOp.answer`; everything else (ACKs, NACKs, other messages, garbage,
        several frames in one datagram) goes through the state machine as in :meth:`_drive`.
        """
        assert self._fast_rx is not None and self._fast_item is not None
        parse = self._fast_rx.parse
        requests = {
            i: name == "MISSION_REQUEST"
            for i, name in self._fast_kind.items()
            if name in ("MISSION_REQUEST", "MISSION_REQUEST_INT")
        }
        port = self.master.port
        wait_for = self._await_datagram
        ts, tc, vc = self.target_system, self.target_component, self.vehicle_component
        ok_ts, ok_tc = (0, self.source_system), (0, self.source_component)
        mission_type, count, heard = op.mission_type, op.count, self._heard
        shown = (-1, -1)
        deadline = op.deadline
        while not op.finished:
            msg: Message | None = None
            if self._queue:  # the other frames of a datagram that held several
                msg = self.receive(0.0)
            else:
                now = time.monotonic()
                if now >= self._next_heartbeat:
                    self.heartbeat_if_due()
                if now >= deadline:
                    for out in op.poll():
                        self.send(out)
                    deadline = op.deadline
                    continue
                data = wait_for(min(deadline, self._next_heartbeat) - now)
                if data is None:
                    continue
                parsed = parse(data)
                seq = -1
                if parsed is not None and parsed[2] in requests:
                    sysid, compid, msgid, (asked, p_ts, p_tc, p_type) = parsed
                    if (
                        sysid == ts
                        and compid == vc
                        and p_ts in ok_ts
                        and p_tc in ok_tc
                        and p_type == mission_type
                        and 0 <= asked < count
                    ):
                        seq = asked
                if seq >= 0:
                    self._send_item_fast(op.items[seq], ts, tc)
                    if not select.select([port], [], [], 0)[0]:
                        _hand_over()  # nothing for us yet: let the woken vehicle run first
                    key = (sysid, compid, self._fast_kind[msgid])
                    heard[key] = heard.get(key, 0) + 1
                    op.answer(seq, legacy=requests[msgid])
                    if seq + 1 < count:
                        self._prepare_item(op.items[seq + 1])
                else:
                    msg = self._from_datagram(data, parsed)
            if msg is not None:
                for out in op.receive(msg):
                    self.send(out)
            deadline = op.deadline
            if progress is not None and op.progress != shown:
                shown = op.progress
                progress(phase, *shown)

    def _with_hints(self, error: LinkError, op: Operation, first_text: int) -> LinkError:
        said = self.statustext[first_text:][-3:]
        vehicle_said = f". Vehicle said: {' | '.join(said)}" if said else ""
        if isinstance(error, MissionRejected):
            return MissionRejected(error.result, f"{error}{vehicle_said}") if said else error
        if not isinstance(error, TransferTimeout):
            return error
        never_answered = (
            isinstance(op, UploadOp) and op.highest_requested < 0 and not op.restarts
        ) or (isinstance(op, DownloadOp) and op.count is None)
        text = str(error)
        if never_answered and not self.signing:
            if self.vehicle_signs:
                text += (
                    ". The vehicle signs its packets (MAVLink 2 signing) and drops unsigned ones: "
                    "pass --signing-key FILE with its key"
                )
            else:
                text += ". If the vehicle requires MAVLink 2 signing, pass --signing-key FILE"
        return TransferTimeout(text + vehicle_said)

    def pump(self, seconds: float) -> None:
        """Keep receiving (STATUSTEXT, heartbeats) for ``seconds``."""
        end = time.monotonic() + seconds
        while (now := time.monotonic()) < end:
            self.heartbeat_if_due()
            self.receive(min(end, self._next_heartbeat) - now)


def _hand_over() -> None:
    """Let a process our datagram just woke run before our bookkeeping (and between our
    polls for its reply).

    On one host (SITL, the fake autopilot, a relay) the kernel often wakes the receiver on
    the sender's CPU; it would then wait for our bookkeeping before it can answer. After a
    send it is called only when no datagram waits for us (else the woken side has run
    already, and yielding would put its own bookkeeping before our answer). Measured
    through a loopback relay: 144 -> 106 us for our side of each round trip. A no-op when
    nothing else is runnable here (and on systems without sched_yield).
    """
    if _SCHED_YIELD is not None:
        _SCHED_YIELD()


_SCHED_YIELD: Callable[[], None] | None = getattr(os, "sched_yield", None)

#: How long after sending we poll for the reply instead of sleeping in select(). Waking a
#: sleeping process costs 130-190 us on this class of VM (likely because it has no cpuidle
#: driver: an idle virtual CPU halts, and its wake-up goes through the hypervisor), more
#: than a loopback vehicle takes to answer, so on loopback every round trip paid it. Polling
#: this long, and no longer, bounds the CPU spent per message (spin-then-block); a vehicle
#: on a radio link, which answers in milliseconds, is then waited for with select() as
#: before. In an interleaved A/B with ``bench/upload.py``'s harness: +16-34 % items/s
#: against our fake and MAVSDK's server.
REPLY_SPIN_S = 500e-6


@contextmanager
def connect(
    url: str,
    *,
    signing_key: bytes | None = None,
    heartbeat_timeout_s: float = 10.0,
    target_system: int | None = None,
    target_component: int | None = None,
    source_system: int = DEFAULT_SOURCE_SYSTEM,
    source_component: int = DEFAULT_SOURCE_COMPONENT,
) -> Iterator[Connection]:
    """Open ``url``, wait for the autopilot heartbeat, yield the connection, close it."""
    conn = Connection(
        url,
        signing_key=signing_key,
        source_system=source_system,
        source_component=source_component,
    )
    try:
        conn.wait_heartbeat(
            heartbeat_timeout_s, target_system=target_system, target_component=target_component
        )
        yield conn
    finally:
        conn.close()
