"""Reliability of our client against the fake autopilot, on real loopback sockets.

Each case from issue 5: heavy loss, a vehicle that goes silent, NACKs, early ACK, signing,
garbage, the lost final ACK and a read-back that differs. Timeouts are small (via Timing)
so failures are quick; every fake stops by itself after TIMEOUT_S.
"""

from __future__ import annotations

import math
import socket
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import replace
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from mavmission.cli import main
from mavmission.errors import LinkError, MissionRejected, TransferTimeout, VerificationError
from mavmission.files.missionfile import read_mission_file, write_mission_file
from mavmission.mavlink.connection import connect
from mavmission.mavlink.fake import FakeAutopilot
from mavmission.mavlink.protocol import ProtocolError, RequestList, Timing
from mavmission.mavlink.transfers import clear_mission, download_mission, upload_mission
from mavmission.mission.items import Mission, MissionItem, MissionType
from tests.e2e_kit import free_udp_port

TIMEOUT_S = 120.0
QUICK = Timing(silence_s=1.5, final_ack_s=0.5)
HOME = (47.397742, 8.545594, 488.0)


def waypoints(n: int, mission_type: int = MissionType.MISSION) -> tuple[MissionItem, ...]:
    return tuple(
        MissionItem(
            seq=i,
            frame=6 if mission_type == MissionType.MISSION else 0,
            command={0: 16, 1: 5003, 2: 5100}[mission_type],
            param1=2.0 if mission_type == MissionType.FENCE else 0.0,
            x=473977420 + 91 * i,
            y=85455940 - 57 * i,
            z=15.0 + 0.25 * i,
            mission_type=mission_type,
        )
        for i in range(n)
    )


def home_item() -> MissionItem:
    return MissionItem(seq=0, frame=0, command=16, x=473977420, y=85455940, z=488.0)


def fake(**kw: object) -> FakeAutopilot:
    kw.setdefault("timeout_s", TIMEOUT_S)
    f = FakeAutopilot(**kw)  # type: ignore[arg-type]
    f.start("udpin:127.0.0.1:0")
    return f


def exact(a: tuple[MissionItem, ...] | list[MissionItem], b: list[MissionItem]) -> bool:
    return len(a) == len(b) and all(x.same_as(y) for x, y in zip(a, b, strict=True))


# --------------------------------------------------------------------------- heavy loss


@pytest.mark.parametrize(
    ("flavour", "seed", "n"),
    [("px4", 1, 1000), ("px4", 2, 1000), ("ardupilot", 3, 400)],
    ids=["px4-1", "px4-2", "ap-3"],
)
@pytest.mark.timeout(420)
def test_big_missions_through_30pct_loss_dup_and_reorder_arrive_exactly(
    flavour: str, seed: int, n: int
) -> None:
    items = waypoints(n)
    if flavour == "ardupilot":
        items = (home_item(), *items[1:])
    # ArduPilot never re-ACKs a repeated last item (it answers ERROR), so a lost final ACK
    # means a read-back, and its 50 ms retransmission floor makes every loss dearer: 1000
    # items through this link took 80-205 s with the ArduPilot flavour (400: about a third of
    # that), so its fake lives longer than the usual TIMEOUT_S (the "read-back stall" once
    # seen here was that fake stopping by itself at 120 s).
    with (
        fake(
            flavour=flavour,
            capacity=2000,
            loss=0.3,
            dup=0.1,
            reorder=0.1,
            seed=seed,
            timeout_s=360.0,
        ) as f,
        connect(f.url_for_client) as conn,
    ):
        timing = Timing(silence_s=30.0) if flavour == "ardupilot" else None
        report = upload_mission(
            conn, Mission(flavour, items), verify=False, statustext_window_s=0, timing=timing
        )
        # The vehicle's own store is the ground truth (our read-back is tested below).
        assert exact(items, f.stored())
    assert report.lists[0].count == n
    assert report.lists[0].resends > 0  # the loss really happened


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_lossy_upload_with_fence_and_rally_verifies_by_read_back(flavour: str) -> None:
    items = waypoints(120)
    if flavour == "ardupilot":
        items = (home_item(), *items[1:])
    mission = Mission(flavour, items, fence=waypoints(8, 1), rally=waypoints(4, 2))
    with (
        fake(flavour=flavour, loss=0.3, dup=0.1, reorder=0.1, seed=7) as f,
        connect(f.url_for_client) as conn,
    ):
        report = upload_mission(conn, mission, statustext_window_s=0)
        assert exact(items, f.stored())
        assert exact(mission.fence, f.stored(MissionType.FENCE))
        assert exact(mission.rally, f.stored(MissionType.RALLY))
    assert [r.verified for r in report.lists] == [True, True, True]
    assert report.firmware == flavour


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_a_refused_last_item_is_told_as_a_refusal_after_the_read_back(flavour: str) -> None:
    # An ERROR for the last item may answer a duplicate after a lost ACCEPTED (ArduPilot), so
    # the read-back decides; here the vehicle really refused it, and the error says which.
    items = waypoints(6)
    if flavour == "ardupilot":
        items = (home_item(), *items[1:])
    with (
        fake(flavour=flavour, nack=mavlink2.MAV_MISSION_ERROR, nack_seq=5) as f,
        connect(f.url_for_client) as conn,
    ):
        with pytest.raises(MissionRejected, match="MAV_MISSION_ERROR") as info:
            upload_mission(conn, Mission(flavour, items), statustext_window_s=0)
        assert "seq 5" in str(info.value)
        assert not exact(items, f.stored())


# --------------------------------------------------------------------------- failures


def test_vehicle_silent_mid_upload_times_out_naming_last_acknowledged_item() -> None:
    with (
        fake(silent_after=4) as f,
        connect(f.url_for_client) as conn,
        pytest.raises(TransferTimeout) as info,
    ):
        upload_mission(conn, Mission("px4", waypoints(10)), timing=QUICK)
    text = str(info.value)
    assert "last acknowledged item: seq 3 of 10" in text
    assert "did NOT complete" in text


def test_cli_upload_to_silent_vehicle_exits_4(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plan = tmp_path / "m.plan"
    write_mission_file(plan, Mission("px4", waypoints(10), home=HOME))
    with fake(silent_after=4) as f:
        code = main(["upload", str(plan), f.url_for_client, "--timeout", "1.5"])
    err = capsys.readouterr().err
    assert code == 4
    assert "last acknowledged item: seq 3 of 10" in err
    assert "Traceback" not in err


def test_no_space_names_the_count_sent() -> None:
    with (
        fake(capacity=5) as f,
        connect(f.url_for_client) as conn,
        pytest.raises(MissionRejected) as info,
    ):
        upload_mission(conn, Mission("px4", waypoints(10)), timing=QUICK)
    assert info.value.result == "MAV_MISSION_NO_SPACE"
    # the vehicle's own limit (its STATUSTEXT "Only 5 items are supported") and our count
    assert "no space for 10 mission items: it holds at most 5" in str(info.value)


def test_ardupilot_boot_refusal_is_waited_for_and_said() -> None:
    """ArduCopter SITL: NO_SPACE "Only 0 items are supported" for ~2 s after connecting."""
    items = (home_item(), *waypoints(6)[1:])
    with (
        fake(flavour="ardupilot", boot_s=1.5) as f,
        connect(f.url_for_client) as conn,
    ):
        t0 = time.monotonic()
        report = upload_mission(conn, Mission("ardupilot", items), statustext_window_s=0)
        waited = time.monotonic() - t0
        assert exact(items, f.stored())
    assert waited >= 1.0
    assert report.lists[0].verified
    assert any("still starting" in w for w in report.warnings)


def test_ardupilot_clear_all_is_sent_per_list() -> None:
    with fake(flavour="ardupilot") as f, connect(f.url_for_client) as conn:
        mission = Mission("ardupilot", (home_item(), *waypoints(4)[1:]), fence=waypoints(4, 1))
        upload_mission(conn, mission, statustext_window_s=0)
        clear_mission(conn)
        assert f.stored() == [] and f.stored(MissionType.FENCE) == []


def test_ardupilot_readback_differences_verify_and_dropped_radius_is_warned_once() -> None:
    """The orchard mission as ArduCopter keeps it: frames 6 -> 3, radius and NaN yaw 0."""
    radius_set = [replace(w, param2=0.5, param4=math.nan) for w in waypoints(5)[1:]]
    items = (home_item(), *radius_set)  # frame 6, acceptance radius 0.5, yaw NaN
    with fake(flavour="ardupilot") as f, connect(f.url_for_client) as conn:
        report = upload_mission(conn, Mission("ardupilot", items), statustext_window_s=0)
        got = download_mission(conn, types=(MissionType.MISSION,)).items
    assert report.lists[0].verified
    assert {it.frame for it in got[1:]} == {3} and {it.param2 for it in got[1:]} == {0.0}
    radius = [w for w in report.warnings if "param2" in w]
    assert len(radius) == 1 and "(4 items)" in radius[0]


def test_denied_while_another_ground_station_is_uploading() -> None:
    with fake(flavour="ardupilot") as f:
        other = mavlink2.MAVLink(None, srcSystem=200, srcComponent=190)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            s.settimeout(5)
            s.sendto(other.mission_count_encode(1, 1, 5, 0).pack(other), ("127.0.0.1", f.port))
            assert f.wait_for(lambda fa: fa.vehicle_stats.get("uploads_started", 1) > 0, 5)
            s.recvfrom(1024)  # the fake has answered the other station: its upload is open
            with connect(f.url_for_client) as conn, pytest.raises(MissionRejected) as info:
                upload_mission(conn, Mission("ardupilot", waypoints(3)), timing=QUICK)
    assert info.value.result == "MAV_MISSION_DENIED"
    assert "another ground station is uploading" in str(info.value)


def test_unsupported_command_names_seq_and_command() -> None:
    items = list(waypoints(5))
    items[2] = MissionItem(seq=2, frame=2, command=183, param1=9, param2=1500)
    with (
        fake(unsupported_commands=[183]) as f,
        connect(f.url_for_client) as conn,
        pytest.raises(MissionRejected) as info,
    ):
        upload_mission(conn, Mission("px4", tuple(items)), timing=QUICK)
    text = str(info.value)
    assert info.value.result == "MAV_MISSION_UNSUPPORTED"
    assert "seq 2" in text and "MAV_CMD_DO_SET_SERVO" in text


def test_early_ack_is_not_taken_for_success() -> None:
    with (
        fake(early_ack=True) as f,
        connect(f.url_for_client) as conn,
        pytest.raises(ProtocolError, match="early MISSION_ACK"),
    ):
        upload_mission(conn, Mission("px4", waypoints(10)), timing=QUICK)


def test_ardupilot_invalid_sequence_nacks_do_not_abort_the_upload() -> None:
    items = (home_item(), *waypoints(60)[1:])
    with (
        fake(flavour="ardupilot", dup=0.4, reorder=0.2, seed=5) as f,
        connect(f.url_for_client) as conn,
    ):
        report = upload_mission(conn, Mission("ardupilot", items), statustext_window_s=0)
        assert exact(items, f.stored())
    assert report.lists[0].verified
    assert report.lists[0].legacy_requests > 0  # ArduPilot asks with MISSION_REQUEST


def test_statustext_after_upload_is_reported() -> None:
    with (
        fake(statustext_after_upload="Mission rejected: takeoff missing") as f,
        connect(f.url_for_client) as conn,
    ):
        report = upload_mission(conn, Mission("px4", waypoints(3)), statustext_window_s=0.5)
    assert any("takeoff missing" in t for t in report.statustext)


# --------------------------------------------------------------------------- signing


def test_signed_vehicle_and_unsigned_client_error_suggests_the_key() -> None:
    key = bytes(range(32))
    # The fake ignores an unsigned station altogether, so it may never even hear us.
    with (
        fake(signing_key=key) as f,
        pytest.raises(LinkError) as info,
        connect(f.url_for_client, heartbeat_timeout_s=1.5) as conn,
    ):
        upload_mission(conn, Mission("px4", waypoints(3)), timing=QUICK)
    assert info.value.exit_code == 4
    assert "MAVLink 2 signing" in str(info.value)
    assert "--signing-key" in str(info.value)


def test_signed_vehicle_and_signed_client_upload(tmp_path: Path) -> None:
    key_file = tmp_path / "key"
    key_file.write_text("my shared passphrase\n")
    from mavmission.mavlink.signing import load_signing_key

    key = load_signing_key(key_file)
    with (
        fake(signing_key=key) as f,
        connect(f.url_for_client, signing_key=key) as conn,
    ):
        report = upload_mission(conn, Mission("px4", waypoints(5)), statustext_window_s=0)
        assert exact(waypoints(5), f.stored())
    assert report.lists[0].verified


# --------------------------------------------------------------------------- hostile link


def test_garbage_truncated_frames_and_other_systems_do_not_disturb_an_upload() -> None:
    port = free_udp_port()
    stranger = mavlink2.MAVLink(None, srcSystem=7, srcComponent=1)
    bogus = [
        b"\xfd\x20garbage",
        bytes(range(256)),
        stranger.mission_request_int_encode(245, 190, 3, 0).pack(stranger),
        stranger.mission_ack_encode(245, 190, 4, 0).pack(stranger),
        stranger.heartbeat_encode(2, 12, 0, 0, 4).pack(stranger)[:9],
    ]
    stop = threading.Event()

    def spray() -> None:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            while not stop.is_set():
                for junk in bogus:
                    s.sendto(junk, ("127.0.0.1", port))
                stop.wait(0.002)

    with FakeAutopilot(timeout_s=TIMEOUT_S) as f:
        f.start(f"udpout:127.0.0.1:{port}")
        t = threading.Thread(target=spray, daemon=True)
        t.start()
        try:
            with connect(f"udpin:127.0.0.1:{port}") as conn:
                report = upload_mission(conn, Mission("px4", waypoints(50)), statustext_window_s=0)
                assert conn.dropped > 0
        finally:
            stop.set()
            t.join(5)
        assert exact(waypoints(50), f.stored())
    assert report.lists[0].verified
    assert report.target_system == 1


class Relay:
    """GCS <-> relay <-> vehicle on loopback; ``tamper`` may drop (None) or rewrite packets
    from the vehicle. Stops by itself after TIMEOUT_S."""

    def __init__(self, vehicle_port: int, tamper: Callable[[object], bytes | None]) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.2)
        self.port = int(self.sock.getsockname()[1])
        self.vehicle = ("127.0.0.1", vehicle_port)
        self.tamper = tamper
        self.gcs: tuple[str, int] | None = None
        self.parser = mavlink2.MAVLink(None)
        self.parser.robust_parsing = True
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> Relay:
        self.thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop.set()
        self.thread.join(5)
        self.sock.close()

    def _run(self) -> None:
        deadline = threading.Event()
        timer = threading.Timer(TIMEOUT_S, deadline.set)
        timer.daemon = True
        timer.start()
        while not self.stop.is_set() and not deadline.is_set():
            try:
                data, addr = self.sock.recvfrom(4096)
            except (TimeoutError, OSError):
                continue
            if addr != self.vehicle:
                self.gcs = addr
                self.sock.sendto(data, self.vehicle)
                continue
            if self.gcs is None:
                continue
            msgs = self.parser.parse_buffer(data) or []
            for msg in msgs:
                out = self.tamper(msg)
                if out is not None:
                    self.sock.sendto(out, self.gcs)
        timer.cancel()


def test_lost_final_ack_is_rescued_by_read_back_even_without_verify() -> None:
    def drop_acks(msg: object) -> bytes | None:
        return None if msg.get_type() == "MISSION_ACK" else msg.get_msgbuf()  # type: ignore[attr-defined]

    with (
        fake() as f,
        Relay(f.port, drop_acks) as relay,
        connect(f"udpout:127.0.0.1:{relay.port}") as conn,
    ):
        report = upload_mission(
            conn, Mission("px4", waypoints(6)), verify=False, timing=QUICK,
            statustext_window_s=0,
        )  # fmt: skip
    (lst,) = report.lists
    assert lst.ack_lost and lst.verified


def test_read_back_that_differs_is_a_verification_error_with_a_diff() -> None:
    vehicle_mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)

    def corrupt_item_2(msg: object) -> bytes | None:
        m: object = msg
        if m.get_type() == "MISSION_ITEM_INT" and m.seq == 2:  # type: ignore[attr-defined]
            m.x += 1  # type: ignore[attr-defined]
            return m.pack(vehicle_mav)  # type: ignore[attr-defined,no-any-return]
        return m.get_msgbuf()  # type: ignore[attr-defined,no-any-return]

    sent = waypoints(5)
    with (
        fake() as f,
        Relay(f.port, corrupt_item_2) as relay,
        connect(f"udpout:127.0.0.1:{relay.port}") as conn,
        pytest.raises(VerificationError) as info,
    ):
        upload_mission(conn, Mission("px4", sent), timing=QUICK, statustext_window_s=0)
    assert f"seq 2: x: {sent[2].x} != {sent[2].x + 1} (sent != vehicle)" in str(info.value)


# --------------------------------------------------------------------------- CLI round trip


@pytest.fixture
def px4_fake() -> Iterator[FakeAutopilot]:
    with fake() as f:
        yield f


def test_cli_upload_download_clear_round_trip(
    tmp_path: Path, px4_fake: FakeAutopilot, capsys: pytest.CaptureFixture[str]
) -> None:
    plan = tmp_path / "m.plan"
    mission = Mission("px4", waypoints(8), fence=waypoints(4, 1), home=HOME)
    write_mission_file(plan, mission)
    url = px4_fake.url_for_client
    assert main(["upload", str(plan), url, "--timeout", "3"]) == 0
    captured = capsys.readouterr()
    out = captured.out
    assert "uploaded 8 mission, 4 fence items to system 1 (px4)" in out
    # stderr is not a terminal here: plain progress lines instead of a bar
    assert "mavmission: upload mission: 8/8" in captured.err
    assert "mavmission: verify fence: 4/4" in captured.err
    assert "verified by read-back" in out
    assert exact(waypoints(8), px4_fake.stored())

    back = tmp_path / "back.plan"
    assert main(["download", url, "-o", str(back), "--timeout", "3"]) == 0
    got = read_mission_file(back, firmware="px4")
    assert [(i.x, i.y, i.command) for i in got.items] == [
        (i.x, i.y, i.command) for i in waypoints(8)
    ]
    assert len(got.fence) == 4

    assert main(["clear", url, "--timeout", "3"]) == 0
    assert px4_fake.stored() == []
    assert px4_fake.stored(MissionType.FENCE) == []


def test_cli_upload_over_tcp(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    plan = tmp_path / "m.waypoints"
    write_mission_file(plan, Mission("px4", waypoints(5), home=HOME))
    with FakeAutopilot(timeout_s=TIMEOUT_S) as f:
        f.start("tcpin:127.0.0.1:0")
        assert main(["upload", str(plan), f.url_for_client, "--timeout", "3"]) == 0
        assert exact(waypoints(5), f.stored())


def test_cli_bad_mission_file_exits_2_before_connecting(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.plan"
    bad.write_text("{not json")
    assert main(["upload", str(bad), "udpout:127.0.0.1:9", "--timeout", "0.2"]) == 2
    assert "bad.plan" in capsys.readouterr().err


def test_upload_waits_while_px4_is_busy_with_an_unfinished_download() -> None:
    # Another ground station (or our own download whose final ACK was lost) left PX4 in
    # its SENDLIST state: MISSION_COUNT gets ERROR until its 5 s timeout; we wait it out.
    items = waypoints(5)
    with fake(flavour="px4") as f, connect(f.url_for_client) as conn:
        upload_mission(conn, Mission("px4", waypoints(3)), statustext_window_s=0)
        conn.send(RequestList(MissionType.MISSION))
        t0 = time.monotonic()
        report = upload_mission(conn, Mission("px4", items), statustext_window_s=0)
        waited = time.monotonic() - t0
        assert exact(items, f.stored())
    assert [r.verified for r in report.lists] == [True]
    assert any("busy with another mission transfer" in w for w in report.warnings)
    assert 4.0 < waited < 10.0
