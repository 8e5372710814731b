"""Hostile peers for tests: a scripted hostile vehicle and a hostile ground station.

Both are loopback only, seeded and bounded (a deadline and a frame budget), and stop by
themselves.

:class:`HostileVehicle` is the fake's sans-IO :class:`~mavmission.mavlink.vehicle.Vehicle`
on a UDP socket of its own, with an ``attack`` hook that sees every message the client sent
and what the honest vehicle answers, and may add frames from any component of the same
system (an impostor at compid 191, a companion computer), replace the answer, or change
the vehicle's lists mid-transfer. The client under test is mavmission's own.

:class:`HostileGcs` sends crafted frames (pymavlink messages with any values, or raw
payloads framed with a valid CRC) to a vehicle and reads what comes back.
"""

from __future__ import annotations

import os
import random
import re
import select
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

os.environ.setdefault("MAVLINK20", "1")

from pymavlink.dialects.v20 import common as mavlink2

from mavmission.mavlink.frames import encode
from mavmission.mavlink.vehicle import Vehicle, VehicleConfig

VEHICLE_SYSID = 1
VEHICLE_COMPID = 1
IMPOSTOR_COMPID = 191

#: (component id, message) frames the attack adds, sent *before* the honest answer so
#: that a client which does not check the source component would take them.
Frames = list[tuple[int, Any]]


@dataclass
class Exchange:
    """What the attack hook gets: the client's message, the honest answer (mutable) and
    the vehicle, plus a seeded random generator and a scratch dict for the script."""

    msg: Any
    answer: list[Any]
    vehicle: Vehicle
    rng: random.Random
    state: dict[str, Any] = field(default_factory=dict)


Attack = Callable[[Exchange], Frames]


def no_attack(_: Exchange) -> Frames:
    return []


class HostileVehicle:
    """A vehicle on ``udpin:127.0.0.1:<port>`` whose ``attack`` hook scripts the hostility."""

    def __init__(
        self,
        attack: Attack = no_attack,
        *,
        config: VehicleConfig | None = None,
        seed: int = 0,
        timeout_s: float = 30.0,
        max_frames: int = 200_000,
    ) -> None:
        self.vehicle = Vehicle(config or VehicleConfig())
        self.attack = attack
        self.rng = random.Random(seed)
        self.state: dict[str, Any] = {}
        self.timeout_s = timeout_s
        self.max_frames = max_frames
        self.frames_sent = 0
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.port: int = self.sock.getsockname()[1]
        self._client: tuple[str, int] | None = None
        self._mavs: dict[int, Any] = {}
        self._parser = mavlink2.MAVLink(None, srcSystem=VEHICLE_SYSID)
        self._parser.robust_parsing = True
        self._stop = threading.Event()
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="hostile-vehicle", daemon=True)

    @property
    def url_for_client(self) -> str:
        return f"udpout:127.0.0.1:{self.port}"

    def __enter__(self) -> HostileVehicle:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(5.0)
        self.sock.close()
        if self.error is not None:
            raise self.error

    def send(self, compid: int, msg: Any) -> None:
        """One frame from component ``compid`` of the vehicle's system to the client."""
        if self._client is None or self.frames_sent >= self.max_frames:
            return
        mav = self._mavs.get(compid)
        if mav is None:
            mav = self._mavs[compid] = mavlink2.MAVLink(
                None, srcSystem=VEHICLE_SYSID, srcComponent=compid
            )
        data = msg.pack(mav)
        mav.seq = (mav.seq + 1) % 256
        self.frames_sent += 1
        self.sock.sendto(data, self._client)

    def _run(self) -> None:
        deadline = time.monotonic() + self.timeout_s
        next_beat = 0.0
        try:
            while not self._stop.is_set() and (now := time.monotonic()) < deadline:
                if now >= next_beat and self._client is not None:
                    for msg in self.vehicle.periodic():
                        self.send(VEHICLE_COMPID, msg)
                    # A companion computer's heartbeat from the impostor's component: not an
                    # autopilot (MAV_AUTOPILOT_INVALID), so a client must not lock onto it.
                    hb = mavlink2.MAVLink_heartbeat_message(18, 8, 0, 0, 4, 3)
                    self.send(IMPOSTOR_COMPID, hb)
                    next_beat = now + 0.5
                for msg in self.vehicle.tick(now):
                    self.send(VEHICLE_COMPID, msg)
                due = self.vehicle.next_deadline()
                wait = min(next_beat, deadline, due if due is not None else deadline) - now
                if not select.select([self.sock], [], [], max(0.0, min(wait, 0.05)))[0]:
                    continue
                data, addr = self.sock.recvfrom(65535)
                self._client = addr
                try:
                    messages = self._parser.parse_buffer(data) or []
                except Exception:
                    messages = []
                self._parser.buf = bytearray()
                self._parser.buf_index = 0
                for msg in messages:
                    if msg.get_type() in ("BAD_DATA", "HEARTBEAT"):
                        continue
                    answer = self.vehicle.handle(msg, time.monotonic())
                    ex = Exchange(msg, answer, self.vehicle, self.rng, self.state)
                    for compid, extra in self.attack(ex):
                        self.send(compid, extra)
                    for out in ex.answer:
                        self.send(VEHICLE_COMPID, out)
        except BaseException as exc:
            self.error = exc


def item_int_message(item: Any, target: tuple[int, int] = (245, 190), **changes: Any) -> Any:
    """MISSION_ITEM_INT for a MissionItem, with fields changed as given."""
    values = {
        "seq": item.seq,
        "frame": item.frame,
        "command": item.command,
        "current": item.current,
        "autocontinue": item.autocontinue,
        "param1": item.param1,
        "param2": item.param2,
        "param3": item.param3,
        "param4": item.param4,
        "x": item.x,
        "y": item.y,
        "z": item.z,
        "mission_type": item.mission_type,
    }
    values.update(changes)
    return mavlink2.MAVLink_mission_item_int_message(target[0], target[1], **values)


class HostileGcs:
    """A ground station that sends whatever it is told to a vehicle on UDP loopback."""

    def __init__(self, port: int, *, sysid: int = 250, compid: int = 190) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.addr = ("127.0.0.1", port)
        self.mav = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.parser = mavlink2.MAVLink(None)
        self.parser.robust_parsing = True
        self.sysid, self.compid = sysid, compid

    def close(self) -> None:
        self.sock.close()

    def __enter__(self) -> HostileGcs:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def send(self, msg: Any) -> None:
        self.sock.sendto(msg.pack(self.mav), self.addr)
        self.mav.seq = (self.mav.seq + 1) % 256

    def send_raw(self, data: bytes) -> None:
        self.sock.sendto(data, self.addr)

    def receive(self, seconds: float, kinds: tuple[str, ...] = ()) -> list[Any]:
        """Messages (of ``kinds``, or all) that arrive within ``seconds``."""
        out: list[Any] = []
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            if not select.select([self.sock], [], [], left)[0]:
                break
            data = self.sock.recv(65535)
            try:
                msgs = self.parser.parse_buffer(data) or []
            except Exception:
                continue
            out += [m for m in msgs if not kinds or m.get_type() in kinds]
        return out

    def ask(self, msg: Any, kinds: tuple[str, ...], seconds: float = 1.0) -> list[Any]:
        """Send ``msg`` and collect the answers of ``kinds`` for up to ``seconds``; stops at
        the first batch that holds one."""
        self.send(msg)
        end = time.monotonic() + seconds
        got: list[Any] = []
        while not got and (left := end - time.monotonic()) > 0:
            got = self.receive(min(left, 0.2), kinds)
        return got


#: Messages a ground station sends in the mission protocol, for :func:`random_frame`.
GCS_MESSAGES = (
    "mission_count", "mission_item_int", "mission_item", "mission_request_list",
    "mission_request_int", "mission_request", "mission_ack", "mission_clear_all",
    "mission_set_current", "command_long",
)  # fmt: skip
_SPECIAL_FLOATS = (float("nan"), float("inf"), -float("inf"), 0.0, 47.4, 300.0, 214.7483647)


def _value(rng: random.Random, code: str) -> Any:
    if code == "f":
        if rng.random() < 0.5:
            return rng.choice(_SPECIAL_FLOATS)
        return struct_float(rng)
    bits = {"i": 32, "H": 16, "B": 8}[code]
    if rng.random() < 0.6:  # small values: valid seqs, counts, frames, types and ids
        return rng.choice([0, 1, 2, 3, 5, 6, 16, 190, 245]) % (2**bits)
    value = rng.getrandbits(bits)
    return value - 2**31 if code == "i" and value >= 2**31 else value


def struct_float(rng: random.Random) -> float:
    """Any float32, NaN payloads and infinities included."""
    import struct

    return float(struct.unpack("<f", rng.getrandbits(32).to_bytes(4, "little"))[0])


def random_frame(
    rng: random.Random,
    *,
    sysid: int = 250,
    compid: int = 190,
    names: tuple[str, ...] = GCS_MESSAGES,
) -> bytes:
    """A mission-protocol frame with random field values (sometimes one byte changed
    afterwards) and a valid CRC, so that it passes every parser."""
    cls = getattr(mavlink2, f"MAVLink_{rng.choice(names)}_message")
    values: list[Any] = []
    for count, code in re.findall(r"(\d*)([a-zA-Z])", cls.unpacker.format.lstrip("<")):
        if code == "s":
            values.append(rng.randbytes(rng.randrange(int(count) + 1)))
        else:
            values += [_value(rng, code) for _ in range(int(count or 1))]
    for k, name in enumerate(cls.ordered_fieldnames):  # mostly addressed to the vehicle
        if name in ("target_system", "target_component") and rng.random() < 0.9:
            values[k] = 1
    payload = bytearray(cls.unpacker.pack(*values))
    if rng.random() < 0.3:
        payload[rng.randrange(len(payload))] = rng.randrange(256)
    return encode(cls.id, cls.crc_extra, bytes(payload), rng.randrange(256), sysid, compid)
