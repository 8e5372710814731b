"""The upload's hand-rolled MAVLink 2 framing agrees with pymavlink byte for byte, and the
client's fast path hands everything it cannot vouch for back to pymavlink."""

from __future__ import annotations

import os
import socket
import threading
import time
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink2

from mavmission.mavlink.connection import REPLY_SPIN_S, Connection
from mavmission.mavlink.frames import SingleFrameParser, encode, item_int_payload
from mavmission.mavlink.protocol import Ack, Count, Item, Request, UploadOp
from mavmission.mission.items import MissionItem

REQUEST_INT = mavlink2.MAVLink_mission_request_int_message
REQUEST = mavlink2.MAVLink_mission_request_message
ACK = mavlink2.MAVLink_mission_ack_message
ITEM_INT = mavlink2.MAVLink_mission_item_int_message
PARSER = SingleFrameParser([REQUEST_INT, REQUEST, ACK])

u8 = st.integers(0, 255)
f32 = st.floats(width=32, allow_nan=True, allow_infinity=True)
items = st.builds(
    MissionItem,
    seq=st.integers(0, 65535),
    frame=u8,
    command=st.integers(0, 65535),
    current=u8,
    autocontinue=u8,
    param1=f32,
    param2=f32,
    param3=f32,
    param4=f32,
    x=st.integers(-(2**31), 2**31 - 1),
    y=st.integers(-(2**31), 2**31 - 1),
    z=f32,
    mission_type=u8,
)


def pymavlink_pack(
    msg: object, seq: int, sysid: int, compid: int, key: bytes | None = None
) -> bytes:
    mav = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    mav.seq = seq
    if key is not None:
        mav.signing.secret_key = key
        mav.signing.sign_outgoing = True
        mav.signing.link_id = 0
        mav.signing.timestamp = 1
    return bytes(msg.pack(mav))  # type: ignore[attr-defined]


@settings(max_examples=200, deadline=None)
@given(item=items, ts=u8, tc=u8, seq=u8, sysid=u8, compid=u8)
def test_item_frame_is_byte_identical_to_pymavlink(
    item: MissionItem, ts: int, tc: int, seq: int, sysid: int, compid: int
) -> None:
    ours = encode(
        ITEM_INT.id, ITEM_INT.crc_extra, item_int_payload(item, ts, tc), seq, sysid, compid
    )
    theirs = pymavlink_pack(
        ITEM_INT(
            ts, tc, item.seq, item.frame, item.command, item.current, item.autocontinue,
            item.param1, item.param2, item.param3, item.param4, item.x, item.y, item.z,
            item.mission_type,
        ),
        seq, sysid, compid,
    )  # fmt: skip
    assert ours == theirs


@settings(max_examples=100, deadline=None)
@given(
    kind=st.sampled_from([REQUEST_INT, REQUEST, ACK]),
    a=st.integers(0, 65535),
    b=u8,
    c=u8,
    d=u8,
    seq=u8,
    sysid=u8,
    compid=u8,
)
def test_requests_and_acks_parse_as_pymavlink_decodes_them(
    kind: type, a: int, b: int, c: int, d: int, seq: int, sysid: int, compid: int
) -> None:
    # Constructors take the XML order: target_system, target_component, seq or type, ...
    data = pymavlink_pack(kind(b, c, a if kind is not ACK else a % 256, d), seq, sysid, compid)
    parsed = PARSER.parse(data)
    assert parsed is not None
    decoded = mavlink2.MAVLink(None).decode(bytearray(data))
    assert parsed[:3] == (sysid, compid, kind.id)
    assert parsed[3] == tuple(getattr(decoded, name) for name in kind.ordered_fieldnames)


@settings(max_examples=100, deadline=None)
@given(index=st.integers(0, 14), flip=st.integers(1, 255))
def test_any_corrupted_byte_is_left_to_pymavlink(index: int, flip: int) -> None:
    data = bytearray(pymavlink_pack(REQUEST_INT(245, 190, 7, 0), 3, 1, 1))
    assert len(data) == 16  # 10 header + 4 payload (zero mission_type trimmed) + 2 CRC
    data[index] ^= flip
    assert PARSER.parse(bytes(data)) is None


def test_what_the_fast_path_refuses() -> None:
    good = pymavlink_pack(ACK(245, 190, 0, 0), 0, 1, 1)
    assert PARSER.parse(good) == (1, 1, ACK.id, (245, 190, 0, 0))
    assert PARSER.parse(good[:-1]) is None  # truncated
    assert PARSER.parse(good + good) is None  # two frames in one datagram
    assert PARSER.parse(b"") is None
    signed = pymavlink_pack(ACK(245, 190, 0, 0), 0, 1, 1, key=bytes(32))
    assert PARSER.parse(signed) is None
    v1 = pymavlink_pack(REQUEST_INT(245, 190, 1, 0), 0, 1, 1)
    v1 = bytes([0xFE]) + v1[1:]
    assert PARSER.parse(v1) is None
    heartbeat = pymavlink_pack(mavlink2.MAVLink_heartbeat_message(2, 12, 0, 0, 0, 3), 0, 1, 1)
    assert PARSER.parse(heartbeat) is None  # not a hot message
    # A newer dialect's longer payload (extension fields we do not know) is left alone.
    longer = encode(ACK.id, ACK.crc_extra, bytes([245, 190, 0, 0, 9]), 0, 1, 1)
    assert longer[1] == 5
    assert mavlink2.MAVLink(None).decode(bytearray(longer)).get_type() == "MISSION_ACK"
    assert PARSER.parse(longer) is None


# ---------------------------------------------------------------------- the client


def _connection(port: int, key: bytes | None = None) -> Connection:
    conn = Connection(f"udpout:127.0.0.1:{port}", signing_key=key)
    conn.target_system, conn.target_component = 1, 1
    conn.vehicle_component = 1
    return conn


def test_client_sends_items_as_pymavlink_would_with_its_sequence_numbers(
    udp_peer: socket.socket,
) -> None:
    conn = _connection(udp_peer.getsockname()[1])
    try:
        mav = conn.master.mav
        first_seq = mav.seq
        wp = MissionItem(seq=3, frame=6, command=16, x=473977420, y=85455940, z=30.0)
        for n in range(3):
            conn.send(Item(wp))
            data, _ = udp_peer.recvfrom(300)
            msg = ITEM_INT(1, 1, 3, 6, 16, 0, 1, 0.0, 0.0, 0.0, 0.0, 473977420, 85455940, 30.0, 0)
            assert data == pymavlink_pack(msg, (first_seq + n) % 256, 245, 190)
        assert mav.seq == (first_seq + 3) % 256
    finally:
        conn.close()


def test_signed_client_sends_signed_items(udp_peer: socket.socket) -> None:
    key = bytes(range(32))
    conn = _connection(udp_peer.getsockname()[1], key=key)
    try:
        conn.send(Item(MissionItem(seq=0, frame=6, command=16)))
        data, _ = udp_peer.recvfrom(300)
    finally:
        conn.close()
    parser = mavlink2.MAVLink(None)
    parser.signing.secret_key = key
    msg = parser.decode(bytearray(data))
    assert data[2] & mavlink2.MAVLINK_IFLAG_SIGNED
    assert msg.get_type() == "MISSION_ITEM_INT"
    assert parser.signing.goodsig_count == 1


def _client_address(conn: Connection, vehicle: socket.socket) -> tuple[str, int]:
    conn.send(
        Item(MissionItem(seq=0, frame=6, command=16))
    )  # udpout: the vehicle learns where we are
    return vehicle.recvfrom(300)[1]  # type: ignore[no-any-return]


def test_client_receives_requests_and_acks_meant_for_it(udp_peer: socket.socket) -> None:
    conn = _connection(udp_peer.getsockname()[1])
    try:
        to = _client_address(conn, udp_peer)
        udp_peer.sendto(pymavlink_pack(REQUEST_INT(245, 190, 5, 0), 0, 1, 1), to)
        assert conn.receive(5.0) == Request(5, 0)
        udp_peer.sendto(pymavlink_pack(REQUEST(245, 190, 6, 2), 1, 1, 1), to)
        assert conn.receive(5.0) == Request(6, 2, legacy=True)
        udp_peer.sendto(pymavlink_pack(ACK(245, 190, 4, 0), 2, 1, 1), to)
        assert conn.receive(5.0) == Ack(4, 0)
        # For another ground station, or from another vehicle: heard, not handed on.
        udp_peer.sendto(pymavlink_pack(REQUEST_INT(9, 190, 5, 0), 3, 1, 1), to)
        assert conn.receive(5.0) is None
        udp_peer.sendto(pymavlink_pack(REQUEST_INT(245, 190, 5, 0), 4, 7, 1), to)
        assert conn.receive(5.0) is None
        assert "2x MISSION_REQUEST_INT from system 1 component 1" in conn.heard()
        assert "1x MISSION_REQUEST_INT from system 7 component 1" in conn.heard()
        # A bad CRC goes to pymavlink, which drops and counts it.
        bad = bytearray(pymavlink_pack(REQUEST_INT(245, 190, 8, 0), 5, 1, 1))
        bad[-1] ^= 0xFF
        udp_peer.sendto(bytes(bad), to)
        dropped = conn.dropped
        assert conn.receive(5.0) is None
        assert conn.dropped == dropped + 1
        # Several frames in one datagram: pymavlink splits them, all are delivered.
        two = pymavlink_pack(REQUEST_INT(245, 190, 9, 0), 6, 1, 1) + pymavlink_pack(
            ACK(245, 190, 0, 0), 7, 1, 1
        )
        udp_peer.sendto(two, to)
        assert conn.receive(5.0) == Request(9, 0)
        assert conn.receive(5.0) == Ack(0, 0)
    finally:
        conn.close()


def test_signed_client_refuses_unsigned_requests(udp_peer: socket.socket) -> None:
    conn = _connection(udp_peer.getsockname()[1], key=bytes(range(32)))
    try:
        to = _client_address(conn, udp_peer)
        udp_peer.sendto(pymavlink_pack(REQUEST_INT(245, 190, 5, 0), 0, 1, 1), to)
        assert conn.receive(5.0) is None
        assert conn.rejected_unsigned == 1
    finally:
        conn.close()


# ---------------------------------------------------------------------- early replies

events = st.lists(
    st.one_of(
        st.builds(Request, st.integers(-2, 8), st.sampled_from([0, 1]), st.booleans()),
        st.builds(Ack, st.sampled_from([0, 13, 4]), st.sampled_from([0, 1])),
        st.floats(0.0, 2.0),  # the clock advances and timers fire
    ),
    max_size=40,
)


class Clock:
    now = 0.0

    def __call__(self) -> float:
        return self.now


def _start_upload(conn: Connection, op: UploadOp) -> tuple[threading.Thread, list[BaseException]]:
    """Run the upload in a thread while the test plays the vehicle; its errors are kept."""
    errors: list[BaseException] = []

    def drive() -> None:
        try:
            conn.run(op)
        except BaseException as exc:  # surfaced by the test
            errors.append(exc)

    thread = threading.Thread(target=drive, daemon=True)
    thread.start()
    return thread, errors


def _state(op: UploadOp) -> dict[str, object]:
    return {**vars(op), "_rto": dict(vars(op._rto))}


@settings(max_examples=200, deadline=None)
@given(n=st.integers(0, 6), script=events)
def test_an_early_reply_is_exactly_what_receive_answers(
    n: int, script: list[Request | Ack | float]
) -> None:
    """The transport sends reply_to(msg) before receive(msg) and then skips it: that is
    right only if receive answers with exactly that item, and reply_to changes nothing."""
    clock = Clock()
    sent = [MissionItem(seq=i, frame=6, command=16, x=i) for i in range(n)]
    op = UploadOp(sent, clock=clock)
    op.start()
    for event in script:
        if isinstance(event, float):
            clock.now += event
            op.poll()
            continue
        before = _state(op)
        early = op.reply_to(event)
        assert _state(op) == before
        out = op.receive(event)
        if early is not None:
            assert out == [Item(early)]
            assert early is op.items[event.seq]  # type: ignore[union-attr]
        elif isinstance(event, Request):
            assert out == []  # finished, out of range, or another list's request


# ---------------------------------------------------------------------- a whole upload


@pytest.mark.parametrize("heartbeat_between", [False, True])
def test_upload_over_the_fast_path_sends_pymavlinks_frames_in_sequence(
    udp_peer: socket.socket, heartbeat_between: bool
) -> None:
    """A scripted vehicle drives a whole upload; every item frame must be exactly what
    pymavlink packs, with consecutive sequence numbers, also when a heartbeat slips in
    between an item prepared in advance and the request for it."""
    sent = [
        MissionItem(seq=i, frame=6, command=16, param4=float(i), x=473977420 + i, z=30.0)
        for i in range(6)
    ]
    conn = _connection(udp_peer.getsockname()[1])
    conn.heartbeat_interval_s = 0.002 if heartbeat_between else 1.0
    op = UploadOp(sent)

    parser = mavlink2.MAVLink(None)
    last_seq: list[int] = []

    def next_frame() -> tuple[bytes, Any, tuple[str, int]]:
        data, addr = udp_peer.recvfrom(300)
        if last_seq:
            assert data[4] == (last_seq[-1] + 1) % 256  # no gap, no repeat
        last_seq.append(data[4])
        return data, parser.decode(bytearray(data)), addr

    def next_mission_frame() -> tuple[bytes, Any, tuple[str, int]]:
        while True:
            data, msg, addr = next_frame()
            if msg.get_type() != "HEARTBEAT":
                return data, msg, addr

    thread, errors = _start_upload(conn, op)
    try:
        _, count, to = next_mission_frame()
        assert count.get_type() == "MISSION_COUNT" and count.count == 6
        for i in range(6):
            if heartbeat_between:  # the item for i is prepared; let a heartbeat pass first
                while next_frame()[1].get_type() != "HEARTBEAT":
                    pass
            udp_peer.sendto(pymavlink_pack(REQUEST_INT(245, 190, i, 0), i, 1, 1), to)
            while True:
                # A loaded machine may delay our request past the client's resend timer: a
                # resent earlier item is legal, and must be byte-exact as well.
                data, msg, _ = next_mission_frame()
                assert msg.get_type() == "MISSION_ITEM_INT" and msg.seq <= i
                w = sent[msg.seq]
                expected = ITEM_INT(
                    1, 1, w.seq, w.frame, w.command, w.current, w.autocontinue,
                    w.param1, w.param2, w.param3, w.param4, w.x, w.y, w.z, 0,
                )  # fmt: skip
                assert data == pymavlink_pack(expected, data[4], 245, 190)
                if msg.seq == i:
                    break
        udp_peer.sendto(pymavlink_pack(ACK(245, 190, 0, 0), 6, 1, 1), to)
        thread.join(5.0)
        assert not thread.is_alive() and not errors
        assert op.state.name == "DONE"
    finally:
        conn.close()
        thread.join(5.0)


def test_upload_survives_what_the_fast_path_hands_to_the_state_machine(
    udp_peer: socket.socket,
) -> None:
    """Mid-upload, a scripted vehicle packs two messages into one datagram (PX4 batches its
    UDP output), asks for another list's item, for an item we never announced, and sends as
    another system: every real request is still answered with its item, the rest is
    ignored, the STATUSTEXT is kept, and the upload ends on the ACK."""
    statustext = mavlink2.MAVLink_statustext_message
    sent = [MissionItem(seq=i, frame=6, command=16, x=473977420 + i, z=30.0) for i in range(5)]
    conn = _connection(udp_peer.getsockname()[1])
    op = UploadOp(sent)

    parser = mavlink2.MAVLink(None)

    def next_mission_frame() -> tuple[Any, tuple[str, int]]:
        while True:
            data, addr = udp_peer.recvfrom(300)
            msg = parser.decode(bytearray(data))
            if msg.get_type() != "HEARTBEAT":
                return msg, addr

    thread, errors = _start_upload(conn, op)
    try:
        count, to = next_mission_frame()
        assert count.get_type() == "MISSION_COUNT"
        for i in range(5):
            req = pymavlink_pack(REQUEST_INT(245, 190, i, 0), i, 1, 1)
            if i == 2:
                text = statustext(6, b"batched with a request".ljust(50, b"\0"))
                req += pymavlink_pack(text, 50, 1, 1)  # two frames in one datagram
            if i == 3:
                for noise in (
                    pymavlink_pack(REQUEST_INT(245, 190, 0, 1), 60, 1, 1),  # the fence list
                    pymavlink_pack(REQUEST_INT(245, 190, 99, 0), 61, 1, 1),  # never announced
                    pymavlink_pack(REQUEST_INT(245, 190, 1, 0), 62, 7, 1),  # another system
                ):
                    udp_peer.sendto(noise, to)
            udp_peer.sendto(req, to)
            item, _ = next_mission_frame()
            assert item.get_type() == "MISSION_ITEM_INT" and item.seq == i and item.x == sent[i].x
        udp_peer.sendto(pymavlink_pack(ACK(245, 190, 0, 0), 6, 1, 1), to)
        thread.join(5.0)
        assert not thread.is_alive() and not errors
        assert op.state.name == "DONE" and op.highest_requested == 4
        assert "batched with a request" in conn.statustext
    finally:
        conn.close()


@given(
    kind=st.sampled_from(["count", "request"]),
    value=st.integers(0, 65535),
    mission_type=st.sampled_from([0, 1, 2]),
    seq=u8,
)
def test_count_and_request_frames_are_byte_identical_to_pymavlink(
    kind: str, value: int, mission_type: int, seq: int
) -> None:
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    peer.bind(("127.0.0.1", 0))
    peer.settimeout(5.0)
    conn = _connection(peer.getsockname()[1])
    try:
        conn.master.mav.seq = seq
        if kind == "count":
            conn.send(Count(value, mission_type))
            msg: Any = mavlink2.MAVLink_mission_count_message(1, 1, value, mission_type)
        else:
            conn.send(Request(value, mission_type))
            msg = REQUEST_INT(1, 1, value, mission_type)
        data, _ = peer.recvfrom(300)
        assert data == pymavlink_pack(msg, seq, 245, 190)
        assert conn.master.mav.seq == (seq + 1) % 256
    finally:
        conn.close()
        peer.close()


@settings(max_examples=200, deadline=None)
@given(item=items, to_us=st.sampled_from([(245, 190), (0, 0), (245, 0), (9, 190)]))
def test_downloaded_items_decode_as_through_pymavlink(
    item: MissionItem, to_us: tuple[int, int]
) -> None:
    """A download's MISSION_ITEM_INT decoded by the fast parser is exactly what pymavlink's
    decoding makes of it (NaN and -0.0 included), or dropped alike when not for us."""
    conn = _connection(9)  # nothing is sent
    try:
        data = pymavlink_pack(
            ITEM_INT(
                *to_us, item.seq, item.frame, item.command, item.current, item.autocontinue,
                item.param1, item.param2, item.param3, item.param4, item.x, item.y, item.z,
                item.mission_type,
            ),
            0, 1, 1,
        )  # fmt: skip
        parsed = conn._fast_rx.parse(data) if conn._fast_rx is not None else None
        assert parsed is not None
        fast = conn._decode_parsed(parsed)
        slow = conn._from_raw(mavlink2.MAVLink(None).decode(bytearray(data)))
        assert repr(fast) == repr(slow)
        if to_us[0] == 9:
            assert fast is None
        else:
            assert isinstance(fast, Item) and repr(fast.item) == repr(item)
    finally:
        conn.close()


def test_a_reply_is_caught_while_polling_for_it_and_after_the_polling_window(
    udp_peer: socket.socket,
) -> None:
    """Right after a send the client polls instead of sleeping (REPLY_SPIN_S); that must
    change when a reply is seen, never whether, and must keep every timeout."""
    conn = _connection(udp_peer.getsockname()[1])
    ack = pymavlink_pack(ACK(245, 190, 0, 0), 0, 1, 1)
    try:
        before = time.monotonic()
        conn.send(Request(0, 0))
        assert before + REPLY_SPIN_S <= conn._reply_due <= time.monotonic() + REPLY_SPIN_S
        _, client = udp_peer.recvfrom(300)
        udp_peer.sendto(ack, client)
        assert conn.receive(2.0) == Ack(0, 0)

        conn.send(Request(1, 0))
        udp_peer.recvfrom(300)
        start = time.monotonic()
        assert conn.receive(0.02) is None  # nothing came: the whole timeout was waited
        assert time.monotonic() - start >= 0.02
        assert conn.receive(0.0) is None

        conn.send(Request(2, 0))
        udp_peer.recvfrom(300)
        late = threading.Timer(20 * REPLY_SPIN_S, udp_peer.sendto, (ack, client))
        late.start()  # long after the polling window: select() must still see it
        try:
            assert conn.receive(2.0) == Ack(0, 0)
        finally:
            late.cancel()
    finally:
        conn.close()
