"""The fake autopilot on real loopback sockets, driven by small pymavlink scripts."""

from __future__ import annotations

import hashlib
import json
import random
import re
import socket
import time
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from mavmission.errors import ConnectionStringError, InputError, MissionFileError
from mavmission.mavlink.fake import FakeAutopilot, load_signing_key, read_store
from mavmission.mavlink.faults import FaultSpec
from mavmission.mission.items import MissionType
from mavmission.mission.readback import readback
from tests.mavgcs import Gcs, same, waypoint

TIMEOUT_S = 60.0


@pytest.fixture
def px4() -> Iterator[FakeAutopilot]:
    with FakeAutopilot(timeout_s=TIMEOUT_S) as fake:
        fake.start("udpin:127.0.0.1:0")
        yield fake


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
@pytest.mark.parametrize("mission_type", list(MissionType))
def test_upload_then_download_each_type(flavour: str, mission_type: MissionType) -> None:
    items = [waypoint(i, mission_type) for i in range(12)]
    with FakeAutopilot(flavour=flavour, timeout_s=TIMEOUT_S) as fake:
        fake.start("udpin:127.0.0.1:0")
        with Gcs(fake.url_for_client) as gcs:
            hb = gcs.hello()
            assert hb is not None
            assert hb.autopilot == (3 if flavour == "ardupilot" else 12)
            assert hb.type == 2
            ack, requested = gcs.upload(items, mission_type)
            assert ack is not None and ack.type == 0 and ack.mission_type == mission_type
            assert requested == list(range(12))
            assert same(fake.stored(mission_type), items)
            got = gcs.download(mission_type)
            assert got is not None
            # what comes back is each item in the flavour's stored form (mission/readback.py)
            kept = [readback(it, flavour) for it in items]
            if flavour == "ardupilot" and mission_type == MissionType.MISSION:
                # seq 0 is home on ArduPilot
                assert got[0].x == round(fake.config.home[0] * 1e7)
                assert got[0].z == fake.config.home[2]
                assert same(got[1:], kept[1:])
                assert {it.frame for it in got[1:]} == {3}  # sent 6 (GLOBAL_RELATIVE_ALT_INT)
            elif mission_type == MissionType.MISSION:
                assert same([replace(it, current=0) for it in got], kept)
            else:
                assert same(got, kept)
            if mission_type == MissionType.FENCE:
                assert {it.autocontinue for it in got} == {0}
            for t in MissionType:  # the three lists are independent
                if t != mission_type:
                    assert fake.stored(t) == []


def test_start_on_port_zero_reports_the_bound_port(px4: FakeAutopilot) -> None:
    assert px4.url is not None and px4.url.scheme == "udpin"
    assert px4.port > 0
    assert px4.url_for_client == f"udpout:127.0.0.1:{px4.port}"


@pytest.mark.parametrize(
    "url",
    ["udpin:0.0.0.0:0", "udpin:192.168.1.5:14550", "tcpin:example.com:5760", "serial:/dev/tty0"],
)
def test_refuses_non_loopback_and_bad_urls(url: str) -> None:
    fake = FakeAutopilot(timeout_s=5)
    with pytest.raises(ConnectionStringError, match=re.escape(url)):
        fake.start(url)
    fake.stop()


def test_nack_no_space_over_the_wire() -> None:
    with FakeAutopilot(capacity=5, timeout_s=TIMEOUT_S) as fake:
        fake.start()
        with Gcs(fake.url_for_client) as gcs:
            assert gcs.hello() is not None
            ack, requested = gcs.upload([waypoint(i) for i in range(6)])
            assert ack is not None and ack.type == 4 and requested == []
            text = gcs.recv(["STATUSTEXT"], 2.0)
            assert text is not None and "Only 5 items" in text.text


def test_second_gcs_gets_denied_over_the_wire() -> None:
    with FakeAutopilot(timeout_s=TIMEOUT_S) as fake:
        fake.start()
        with Gcs(fake.url_for_client) as first, Gcs(fake.url_for_client, sysid=250) as second:
            assert first.hello() is not None and second.hello() is not None
            first.mav.mission_count_send(1, 1, 3, 0)
            assert first.recv(["MISSION_REQUEST_INT"], 2.0) is not None
            second.mav.mission_count_send(1, 1, 2, 0)
            ack = second.recv(["MISSION_ACK"], 2.0)
            assert ack is not None and ack.type == 14
            assert ack.target_system == 250


def test_unsupported_command_and_early_ack_over_the_wire() -> None:
    with FakeAutopilot(unsupported_commands=[201], timeout_s=TIMEOUT_S) as fake:
        fake.start()
        with Gcs(fake.url_for_client) as gcs:
            assert gcs.hello() is not None
            items = [waypoint(0), waypoint(1), waypoint(2, command=201)]
            ack, requested = gcs.upload(items)
            assert ack is not None and ack.type == 3 and requested == [0, 1, 2]
            assert fake.stored() == []
    with FakeAutopilot(early_ack=True, timeout_s=TIMEOUT_S) as fake:
        fake.start()
        with Gcs(fake.url_for_client) as gcs:
            assert gcs.hello() is not None
            ack, requested = gcs.upload([waypoint(i) for i in range(10)])
            assert ack is not None and ack.type == 0 and requested == [0, 1, 2, 3, 4]


def test_silent_after_k_goes_quiet_but_keeps_heartbeat() -> None:
    with FakeAutopilot(silent_after=3, heartbeat_interval_s=0.2, timeout_s=TIMEOUT_S) as fake:
        fake.start()
        with Gcs(fake.url_for_client) as gcs:
            assert gcs.hello() is not None
            ack, requested = gcs.upload([waypoint(i) for i in range(8)], timeout=1.0)
            assert ack is None and requested == [0, 1, 2, 3]
            assert gcs.recv(["HEARTBEAT"], 2.0) is not None


def test_lossy_upload_and_download_complete() -> None:
    items = [waypoint(i) for i in range(100)]
    with FakeAutopilot(loss=0.2, dup=0.1, reorder=0.1, seed=7, timeout_s=TIMEOUT_S) as fake:
        fake.start()
        with Gcs(fake.url_for_client) as gcs:
            assert gcs.hello() is not None
            ack, _ = gcs.upload(items, timeout=40)
            # the final ACK itself may be lost: the stored mission is what counts
            fake.wait_for(lambda f: f.vehicle_stats["uploads_accepted"] > 0, 5.0)
            assert same(fake.stored(), items), ack
            got = gcs.download(timeout=40)
            assert got is not None and same(got, items)
        assert fake.vehicle_stats["rerequests"] > 0  # there was loss to recover from


def test_fault_injection_is_reproducible_by_seed() -> None:
    def decisions(seed: int) -> list[int]:
        line = FaultSpec(loss=0.3, dup=0.2, reorder=0.2, seed=seed).line("x")
        for i in range(200):
            line.submit(i, 0.0)
        return [p for p in line.due(1.0)]

    assert decisions(3) == decisions(3)
    assert decisions(3) != decisions(4)
    got = decisions(3)
    assert 100 < len(got) < 200 and len(set(got)) < len(got)  # lost some, duplicated some
    assert got != sorted(got)  # reordered some


def test_garbage_truncated_and_other_sysid_do_not_crash_it(px4: FakeAutopilot) -> None:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.settimeout(2.0)
    try:
        mav = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
        good = mavlink2.MAVLink_mission_request_list_message(1, 1, 0).pack(mav)
        other = mavlink2.MAVLink_mission_count_message(7, 1, 3, 0).pack(mav)
        rng = random.Random(1)
        junk = [bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300))) for _ in range(50)]
        junk += [b"\xfd", b"\xfd\xff", good[:7], good[:-1], b"\xfe\x05" + bytes(3), other]
        junk += [bytes([0xFD]) + good[1:-2] + b"\x00\x00"]  # bad CRC
        for data in junk:
            sock.sendto(data, ("127.0.0.1", px4.port))
        sock.sendto(good, ("127.0.0.1", px4.port))
        parser = mavlink2.MAVLink(None)
        deadline = time.monotonic() + 5
        count = None
        while count is None and time.monotonic() < deadline:
            data = sock.recv(1024)
            for msg in parser.parse_buffer(data) or []:
                if msg.get_type() == "MISSION_COUNT":
                    count = msg.count
        assert count == 0  # the good request after the garbage was still answered
        assert px4.running
        assert px4.stats["bad_data"] > 0 and px4.stats["other_sysid"] == 1
        assert not px4.vehicle_stats["uploads_accepted"]
    finally:
        sock.close()


def test_signing_drops_unsigned_and_accepts_signed() -> None:
    key = hashlib.sha256(b"correct horse").digest()
    with FakeAutopilot(signing_key=key, timeout_s=TIMEOUT_S) as fake:
        fake.start()
        with Gcs(fake.url_for_client) as unsigned:
            unsigned.mav.mission_request_list_send(1, 1, 0)
            # It learns the peer (so the GCS can tell a key is needed) but answers nothing:
            # only signed heartbeats come back.
            beat = unsigned.recv(["HEARTBEAT"], 3.0)
            assert beat is not None and beat.get_header().incompat_flags & 1  # signed
            assert unsigned.recv(["MISSION_COUNT"], 1.0) is None
            fake.wait_for(lambda f: f.stats["unsigned_dropped"] > 0, 2.0)
            assert fake.stats["unsigned_dropped"] >= 1 and fake.stats["packets_in"] == 0
        with Gcs(fake.url_for_client, signing_key=key) as signed:
            assert signed.hello() is not None
            ack, _ = signed.upload([waypoint(i) for i in range(4)])
            assert ack is not None and ack.type == 0
            assert signed.conn.mav.signing.goodsig_count > 0  # the fake signs its packets too
        with Gcs(fake.url_for_client, signing_key=bytes(32)) as wrong:
            wrong.mav.mission_request_list_send(1, 1, 0)
            assert wrong.recv(["MISSION_COUNT"], 1.0) is None


def test_load_signing_key_hex_and_passphrase(tmp_path: Path) -> None:
    hexkey = tmp_path / "hex.key"
    hexkey.write_text("ab" * 32 + "\n")
    assert load_signing_key(hexkey) == bytes([0xAB]) * 32
    phrase = tmp_path / "phrase.key"
    phrase.write_text("my secret passphrase\n")
    assert load_signing_key(phrase) == hashlib.sha256(b"my secret passphrase").digest()
    empty = tmp_path / "empty.key"
    empty.write_text("\n")
    with pytest.raises(InputError, match="empty"):
        load_signing_key(empty)


def test_tcpin_upload() -> None:
    with FakeAutopilot(timeout_s=TIMEOUT_S) as fake:
        fake.start("tcpin:127.0.0.1:0")
        assert fake.url_for_client.startswith("tcp:127.0.0.1:")
        with Gcs(fake.url_for_client) as gcs:
            assert gcs.hello() is not None
            items = [waypoint(i, 2) for i in range(5)]
            ack, _ = gcs.upload(items, 2)
            assert ack is not None and ack.type == 0 and same(fake.stored(2), items)


def test_udpout_sends_first() -> None:
    with Gcs("udpin:127.0.0.1:0") as gcs:
        port = gcs.conn.port.getsockname()[1]
        with FakeAutopilot(timeout_s=TIMEOUT_S) as fake:
            fake.start(f"udpout:127.0.0.1:{port}")
            assert fake.url_for_client == f"udpin:127.0.0.1:{port}"
            hb = gcs.recv(["HEARTBEAT"], 3.0)  # the fake spoke first
            assert hb is not None and hb.get_srcSystem() == 1
            ack, _ = gcs.upload([waypoint(0)])
            assert ack is not None and ack.type == 0


def test_store_json_is_written_and_reloaded(tmp_path: Path) -> None:
    store = tmp_path / "missions.json"
    items = [waypoint(i) for i in range(3)]
    with FakeAutopilot(store=store, timeout_s=TIMEOUT_S) as fake:
        fake.start()
        assert store.exists()  # written at start, then on every change
        with Gcs(fake.url_for_client) as gcs:
            assert gcs.hello() is not None
            gcs.upload(items)
            gcs.upload([waypoint(0, 1)], 1)
    data = json.loads(store.read_text())
    assert data["format"] == "mavmission-fake-store" and data["flavour"] == "px4"
    assert data["mission"][0]["param4"] is None  # NaN is stored as null
    held = read_store(store)
    assert same(held[0], items) and len(held[1]) == 1 and held[2] == []
    with FakeAutopilot(store=store, timeout_s=TIMEOUT_S) as again:
        assert same(again.stored(), items)  # a restarted fake still holds its mission
    store.write_text('{"format": "mavmission-fake-store", "mission": [{"seq": "x"}]}')
    with pytest.raises(MissionFileError, match=r"mission\[0\]"):
        read_store(store)


def test_clear_and_set_current_over_the_wire() -> None:
    with FakeAutopilot(heartbeat_interval_s=0.2, timeout_s=TIMEOUT_S) as fake:
        fake.start()
        with Gcs(fake.url_for_client) as gcs:
            assert gcs.hello() is not None
            gcs.upload([waypoint(i) for i in range(5)])
            gcs.mav.mission_set_current_send(1, 1, 3)
            cur = gcs.recv(["MISSION_CURRENT"], 2.0)
            while cur is not None and cur.seq != 3:  # a periodic one may come first
                cur = gcs.recv(["MISSION_CURRENT"], 2.0)
            assert cur is not None and cur.total == 5 and fake.current_seq == 3
            gcs.mav.mission_clear_all_send(1, 1, 255)
            ack = gcs.recv(["MISSION_ACK"], 2.0)
            assert ack is not None and ack.type == 0 and ack.mission_type == 255
            assert fake.stored() == []


def test_mavlink1_mission_upload_is_understood() -> None:
    """A MAVLink 1 ground station (no mission_type field) can still upload a mission."""
    with FakeAutopilot(timeout_s=TIMEOUT_S) as fake:
        fake.start()
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.settimeout(2.0)
        try:
            mav = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
            parser = mavlink2.MAVLink(None)
            item = waypoint(0)

            def send(msg: object) -> None:
                sock.sendto(msg.pack(mav, force_mavlink1=True), ("127.0.0.1", fake.port))  # type: ignore[attr-defined]

            send(mavlink2.MAVLink_mission_count_message(1, 1, 1, 0))
            got: list[str] = []
            deadline = time.monotonic() + 5
            while "MISSION_ACK" not in got and time.monotonic() < deadline:
                for msg in parser.parse_buffer(sock.recv(1024)) or []:
                    got.append(msg.get_type())
                    if msg.get_type() == "MISSION_REQUEST_INT":
                        send(
                            mavlink2.MAVLink_mission_item_int_message(
                                1,
                                1,
                                0,
                                item.frame,
                                item.command,
                                0,
                                1,
                                0,
                                0,
                                0,
                                0,
                                item.x,
                                item.y,
                                item.z,
                                0,
                            )
                        )
            assert "MISSION_ACK" in got
            assert fake.stored()[0].x == item.x
        finally:
            sock.close()


def test_many_garbage_senders_do_not_push_out_the_ground_station() -> None:
    with FakeAutopilot(timeout_s=TIMEOUT_S) as fake:
        fake.start()
        with Gcs(fake.url_for_client) as gcs:
            assert gcs.hello() is not None
            for _ in range(3):  # 3 x 20 throwaway sockets sending junk, more than the peer cap
                socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(20)]
                for s in socks:
                    s.sendto(b"\x00junk", ("127.0.0.1", fake.port))
                    s.close()
            items = [waypoint(i) for i in range(3)]
            ack, _ = gcs.upload(items)
            assert ack is not None and ack.type == 0
            assert same(fake.stored(), items)


def test_signed_fake_heartbeats_are_visible_to_an_unsigned_client() -> None:
    """The hint a client needs: the vehicle is alive and signs, yet ignores our requests."""
    key = bytes(range(32))
    with FakeAutopilot(signing_key=key, timeout_s=TIMEOUT_S) as fake:
        fake.start()
        with Gcs(fake.url_for_client, sysid=251) as gcs:
            # one signed packet from our socket makes the fake send us its heartbeats
            probe = mavlink2.MAVLink(None, srcSystem=251, srcComponent=190)
            probe.signing.secret_key = key
            probe.signing.sign_outgoing = True
            probe.signing.timestamp = int((time.time() - 1420070400) * 100_000)
            data = mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(probe)
            gcs.conn.port.sendto(data, ("127.0.0.1", fake.port))
            hb = gcs.recv(["HEARTBEAT"], 3.0)
            assert hb is not None and hb.get_header().incompat_flags & 0x01  # signed
            gcs.mav.mission_request_list_send(1, 1, 0)  # unsigned: dropped, never answered
            assert gcs.recv(["MISSION_COUNT"], 1.0) is None
