"""A tiny pymavlink ground station for driving the fake autopilot in tests.

Deliberately independent of ``mavmission.mavlink.connection`` (the real client is tested
against the fake, so the fake must be tested with something else): raw pymavlink sends and
receives, with a simple resend-on-silence loop so that it also works through injected loss.
"""

from __future__ import annotations

import math
import os
import time
from typing import Any

# pymavlink speaks MAVLink 1 unless told otherwise; fence, rally and signing need MAVLink 2.
os.environ["MAVLINK20"] = "1"

from pymavlink import mavutil

from mavmission.mission.items import MissionItem

GCS_SYSID = 255
GCS_COMPID = 190


def waypoint(seq: int, mission_type: int = 0, *, command: int = 16, frame: int = 6) -> MissionItem:
    """A distinct, valid-looking item per seq (negative longitude on purpose)."""
    return MissionItem(
        seq=seq,
        frame=frame,
        command=command,
        current=1 if seq == 0 else 0,
        autocontinue=1,
        param1=float(seq % 7),
        param2=0.5,
        param3=0.0,
        param4=math.nan,
        x=473977420 + 1000 * seq,
        y=-85455940 - 7 * seq,
        z=20.0 + seq / 4,
        mission_type=mission_type,
    )


class Gcs:
    """One pymavlink connection acting as a ground station."""

    def __init__(
        self,
        url: str,
        *,
        sysid: int = GCS_SYSID,
        compid: int = GCS_COMPID,
        target: int = 1,
        signing_key: bytes | None = None,
    ) -> None:
        self.conn: Any = mavutil.mavlink_connection(
            url, source_system=sysid, source_component=compid, dialect="common"
        )
        self.mav = self.conn.mav
        self.target = target
        if signing_key is not None:
            self.conn.setup_signing(signing_key, sign_outgoing=True)

    def close(self) -> None:
        self.conn.close()

    def __enter__(self) -> Gcs:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def hello(self, timeout: float = 5.0) -> Any:
        """Send a GCS heartbeat and wait for the autopilot's."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.mav.heartbeat_send(6, 8, 0, 0, 0)
            hb = self.conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.3)
            if hb is not None and hb.get_srcSystem() == self.target:
                return hb
        return None

    def recv(self, types: list[str], timeout: float) -> Any:
        """Next message of ``types`` addressed to us (or broadcast), or None."""
        deadline = time.monotonic() + timeout
        while (left := deadline - time.monotonic()) > 0:
            msg = self.conn.recv_match(type=types, blocking=True, timeout=left)
            if msg is None:
                return None
            if getattr(msg, "target_system", self.mav.srcSystem) in (0, self.mav.srcSystem):
                return msg
        return None

    def send_item(self, item: MissionItem, *, legacy: bool = False) -> None:
        send = self.mav.mission_item_send if legacy else self.mav.mission_item_int_send
        x: float = item.x
        y: float = item.y
        if legacy:
            x, y = item.x / 1e7, item.y / 1e7
        send(
            self.target,
            1,
            item.seq,
            item.frame,
            item.command,
            item.current,
            item.autocontinue,
            item.param1,
            item.param2,
            item.param3,
            item.param4,
            x,
            y,
            item.z,
            item.mission_type,
        )

    def upload(
        self,
        items: list[MissionItem],
        mission_type: int = 0,
        *,
        timeout: float = 20.0,
        resend_s: float = 0.05,
    ) -> tuple[Any, list[int]]:
        """Vehicle-driven upload; returns (final MISSION_ACK or None, seqs requested in order)."""
        self.mav.mission_count_send(self.target, 1, len(items), mission_type)
        requested: list[int] = []
        last: MissionItem | None = None
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            msg = self.recv(["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], resend_s)
            if msg is None:  # silence: resend what the vehicle may have missed
                if last is None:
                    self.mav.mission_count_send(self.target, 1, len(items), mission_type)
                else:
                    self.send_item(last)
                continue
            if msg.get_type() == "MISSION_ACK":
                if msg.type == 13:  # INVALID_SEQUENCE: not fatal
                    continue
                return msg, requested
            if msg.mission_type != mission_type or not 0 <= msg.seq < len(items):
                continue
            requested.append(msg.seq)
            last = items[msg.seq]
            self.send_item(last)
        return None, requested

    def download(
        self, mission_type: int = 0, *, timeout: float = 20.0, resend_s: float = 0.05
    ) -> list[MissionItem] | None:
        """Strictly sequential download with MISSION_REQUEST_INT; None on timeout or NACK."""
        deadline = time.monotonic() + timeout
        count = None
        while count is None and time.monotonic() < deadline:
            self.mav.mission_request_list_send(self.target, 1, mission_type)
            msg = self.recv(["MISSION_COUNT", "MISSION_ACK"], resend_s * 4)
            if msg is not None and msg.get_type() == "MISSION_ACK":
                return None
            if msg is not None and msg.mission_type == mission_type:
                count = msg.count
        if count is None:
            return None
        items: list[MissionItem] = []
        while len(items) < count and time.monotonic() < deadline:
            self.mav.mission_request_int_send(self.target, 1, len(items), mission_type)
            wait_until = time.monotonic() + resend_s
            while (left := wait_until - time.monotonic()) > 0:  # duplicates do not re-request
                msg = self.recv(["MISSION_ITEM_INT", "MISSION_ACK"], left)
                if msg is not None and msg.get_type() == "MISSION_ACK":
                    return None
                if msg is not None and msg.seq == len(items) and msg.mission_type == mission_type:
                    items.append(_item(msg))
                    break
        if len(items) < count:
            return None
        self.mav.mission_ack_send(self.target, 1, 0, mission_type)
        return items


def _item(msg: Any) -> MissionItem:
    return MissionItem(
        seq=msg.seq,
        frame=msg.frame,
        command=msg.command,
        current=msg.current,
        autocontinue=msg.autocontinue,
        param1=msg.param1,
        param2=msg.param2,
        param3=msg.param3,
        param4=msg.param4,
        x=msg.x,
        y=msg.y,
        z=msg.z,
        mission_type=msg.mission_type,
    )


def same(a: list[MissionItem], b: list[MissionItem]) -> bool:
    """Item lists equal field by field, NaN == NaN (plain == on NaN params is False)."""
    return len(a) == len(b) and all(x.same_as(y) for x, y in zip(a, b, strict=True))
