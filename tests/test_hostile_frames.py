"""Property: mutated frames with a valid CRC, fed to both sides, never raise and never get
anything wrong stored.

Each frame is a mission-protocol message with arbitrary field values (NaN, infinities,
latitudes of 300°, counts of 65535, any source component), sometimes with one payload byte
changed afterwards, framed with its correct CRC so that it passes every parser. The ground
station side decodes them as mavmission's connection does and feeds them to a download,
an upload, a clear and a set-current; the vehicle side feeds them to the fake's vehicle in
both flavours (and the MAVSDK-like download mode).
"""

from __future__ import annotations

import math
import re
import struct
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink2

from mavmission.files.missionfile import render_checked
from mavmission.mavlink.connection import Connection
from mavmission.mavlink.frames import encode
from mavmission.mavlink.protocol import (
    ClearOp,
    Count,
    DownloadOp,
    Operation,
    OpState,
    SetCurrentOp,
    UploadOp,
)
from mavmission.mavlink.vehicle import Vehicle, VehicleConfig
from mavmission.mission.items import Mission, MissionItem, MissionType
from mavmission.mission.mavlink_enums import GLOBAL_FRAMES
from mavmission.mission.validity import problems_in
from tests.e2e_kit import free_udp_port

_TO_VEHICLE = ("mission_count", "mission_item_int", "mission_item", "mission_request_list",
               "mission_request_int", "mission_request", "mission_ack", "mission_clear_all",
               "mission_set_current", "command_long")  # fmt: skip
_TO_GCS = ("mission_count", "mission_item_int", "mission_item", "mission_ack",
           "mission_request_int", "mission_request", "mission_current", "statustext")  # fmt: skip

_SPECIAL = [math.nan, math.inf, -math.inf, 0.0, 1.0, 47.4, 300.0, 214.7483647, -1e30, 16.0]
_floats = st.one_of(
    st.sampled_from(_SPECIAL), st.floats(width=32, allow_nan=True, allow_infinity=True)
)
_CODES = {
    "f": _floats,
    "i": st.one_of(
        st.sampled_from([0, 473977420, 2_147_483_647, -2_147_483_648, 900_000_001]),
        st.integers(-(2**31), 2**31 - 1),
    ),
    "H": st.one_of(st.integers(0, 12), st.sampled_from([16, 5001, 65535]), st.integers(0, 65535)),
    "B": st.one_of(st.integers(0, 6), st.sampled_from([1, 190, 245, 255]), st.integers(0, 255)),
}


def _payload(cls: Any) -> st.SearchStrategy[bytes]:
    """Field values by the message's struct format; strings get arbitrary bytes."""
    parts: list[st.SearchStrategy[Any]] = []
    for count, code in re.findall(r"(\d*)([a-zA-Z])", cls.unpacker.format.lstrip("<")):
        if code == "s":
            parts.append(st.binary(min_size=0, max_size=int(count)))
        else:
            parts += [_CODES[code]] * int(count or 1)
    return st.tuples(*parts).map(lambda values: cls.unpacker.pack(*values))


@st.composite
def frames(draw: st.DrawFn, names: tuple[str, ...], sources: list[tuple[int, int]]) -> bytes:
    cls = getattr(mavlink2, f"MAVLink_{draw(st.sampled_from(names))}_message")
    payload = bytearray(draw(_payload(cls)))
    if payload and draw(st.booleans()):
        payload[draw(st.integers(0, len(payload) - 1))] = draw(st.integers(0, 255))
    sysid, compid = draw(st.sampled_from(sources))
    return encode(cls.id, cls.crc_extra, bytes(payload), draw(st.integers(0, 255)), sysid, compid)


# ---------------------------------------------------------------------- the ground station


@contextmanager
def _client() -> Iterator[Connection]:
    conn = Connection(f"udpout:127.0.0.1:{free_udp_port()}")
    conn.target_system, conn.target_component, conn.vehicle_component = 1, 1, 1
    try:
        yield conn
    finally:
        conn.close()


def _decode(conn: Connection, data: bytes) -> Any:
    assert conn._fast_rx is not None
    return conn._from_datagram(data, conn._fast_rx.parse(data))


def _item(seq: int) -> MissionItem:
    return MissionItem(seq=seq, frame=6, command=16, x=473977420 + seq, y=85455940, z=30.0)


@settings(max_examples=150, deadline=None)
@given(
    burst=st.lists(frames(_TO_GCS, [(1, 1), (1, 1), (1, 191), (7, 1)]), max_size=40),
    count=st.integers(0, 5),
)
def test_mutated_frames_never_break_our_operations_or_store_a_wrong_list(
    burst: list[bytes], count: int
) -> None:
    with _client() as conn:
        download = DownloadOp(resync=True)
        download.start()
        download.receive(Count(count))  # the vehicle's honest count comes first
        ops: list[Operation] = [
            download,
            UploadOp([_item(i) for i in range(3)]),
            ClearOp(255),
            SetCurrentOp(1),
        ]
        for op in ops[1:]:
            op.start()
        for data in burst:
            msg = _decode(conn, data)
            sysid, compid = data[5], data[6]
            if (sysid, compid) != (1, 1):
                assert msg is None  # never from another system or another component
                continue
            for op in ops:
                op.receive(msg)
                op.poll()
        if download.state is OpState.DONE:
            got = download.items
            assert [i.seq for i in got] == list(range(len(got)))
            assert download.count == len(got)
            assert all(i.mission_type == MissionType.MISSION for i in got)
            mission = Mission(firmware="px4", items=tuple(got))
            if not problems_in(mission):
                # What passes the check is what the files can hold, and read back.
                render_checked("x.plan", mission)
                render_checked("x.waypoints", mission)


# ---------------------------------------------------------------------- the vehicle

_PARSER = mavlink2.MAVLink(None)
_PARSER.robust_parsing = True
_PACKER = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
_CONFIGS = [
    VehicleConfig(),
    VehicleConfig(flavour="ardupilot"),
    VehicleConfig(abandon_download=3),
]


def _holdable(item: MissionItem) -> bool:
    if item.frame in GLOBAL_FRAMES:
        return abs(item.x) <= 900_000_000 and abs(item.y) <= 1_800_000_000 and math.isfinite(item.z)
    return True


@settings(max_examples=150, deadline=None)
@given(
    burst=st.lists(frames(_TO_VEHICLE, [(245, 190), (245, 190), (246, 191)]), max_size=40),
    config=st.sampled_from(_CONFIGS),
)
def test_mutated_frames_never_break_the_fakes_vehicle_or_store_what_it_cannot_send(
    burst: list[bytes], config: VehicleConfig
) -> None:
    vehicle = Vehicle(config)
    now = 0.0
    for data in burst:
        now += 0.05
        messages = _PARSER.parse_buffer(data) or []
        _PARSER.buf, _PARSER.buf_index = bytearray(), 0
        for msg in messages:
            if msg.get_type() == "BAD_DATA":
                continue
            for out in vehicle.handle(msg, now) + vehicle.tick(now):
                out.pack(_PACKER)  # whatever it answers can be sent
    for mission_type in MissionType:
        assert all(_holdable(i) for i in vehicle.stored(mission_type))
        for item in vehicle.downloadable(mission_type):
            struct.pack("<ii", item.x, item.y)  # fits MISSION_ITEM_INT
    for out in vehicle.periodic():
        out.pack(_PACKER)
