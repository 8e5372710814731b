"""Our client against an independent vehicle: MAVSDK's mission_raw_server on UDP loopback.

MAVSDK listens (udpin) and can answer only after our first datagram, so we connect with
udpout and our GCS heartbeat goes first.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import pytest

from mavmission.mavlink.connection import connect
from mavmission.mavlink.transfers import download_mission, upload_mission
from mavmission.mission.items import Mission, MissionItem
from tests.mavsdk_kit import MavsdkServer, from_sdk, mission_raw_server

mavsdk = pytest.importorskip("mavsdk")


@pytest.fixture
def mavsdk_server() -> Iterator[MavsdkServer]:
    with mission_raw_server() as server:
        yield server


def waypoints(n: int) -> tuple[MissionItem, ...]:
    return tuple(
        MissionItem(
            seq=i,
            frame=6,
            command=16,
            param1=0.0,
            param2=2.5,
            param4=math.nan if i % 2 else 90.0,
            x=473977420 + 37 * i,
            y=-1225455940 + 11 * i,  # negative longitude
            z=10.0 + 0.1 * i,
        )
        for i in range(n)
    )


def test_upload_to_mavsdk_server_delivers_our_items_exactly(mavsdk_server: MavsdkServer) -> None:
    sent = waypoints(25)
    with connect(f"udpout:127.0.0.1:{mavsdk_server.port}", heartbeat_timeout_s=10) as conn:
        report = upload_mission(conn, Mission("px4", sent), statustext_window_s=0)
    assert mavsdk_server.arrived.wait(5)
    result, plan = mavsdk_server.plans[-1]
    assert result == 1  # MissionRawServerResult.SUCCESS
    got = [from_sdk(m) for m in plan.mission_items]
    assert len(got) == len(sent)
    for a, b in zip(sent, got, strict=True):
        assert a.same_as(b, z_tol=1e-5), a.differences(b)
    assert report.lists[0].verified
    assert report.target_system == 1


def test_download_from_mavsdk_server_returns_what_it_holds(mavsdk_server: MavsdkServer) -> None:
    sent = waypoints(7)
    with connect(f"udpout:127.0.0.1:{mavsdk_server.port}", heartbeat_timeout_s=10) as conn:
        upload_mission(conn, Mission("px4", sent), verify=False, statustext_window_s=0)
        got = download_mission(conn, types=(0,))
    assert len(got.items) == 7
    assert all(a.same_as(b, z_tol=1e-5) for a, b in zip(sent, got.items, strict=True))


def test_upload_reports_progress_to_the_callback(mavsdk_server: MavsdkServer) -> None:
    seen: list[tuple[str, int, int]] = []
    with connect(f"udpout:127.0.0.1:{mavsdk_server.port}", heartbeat_timeout_s=10) as conn:
        upload_mission(
            conn,
            Mission("px4", waypoints(5)),
            progress=lambda *a: seen.append(a),
            statustext_window_s=0,
        )
    phases = {p for p, _, _ in seen}
    assert phases == {"upload mission", "verify mission"}
    assert ("upload mission", 5, 5) in seen
    assert ("verify mission", 5, 5) in seen


def test_upload_to_mavsdk_server_through_10pct_loss_completes(mavsdk_server: MavsdkServer) -> None:
    """MAVSDK's server restarts its re-request timer on every item it receives; our quiet
    waits let it ask again (its own client fails this at 10 % loss, PROTOCOL/issue 5)."""
    from mavmission.mavlink.faults import FaultSpec, UdpRelay

    sent = waypoints(200)
    with (
        UdpRelay(mavsdk_server.port, FaultSpec(loss=0.1, seed=11)) as relay,
        connect(f"udpout:127.0.0.1:{relay.port}", heartbeat_timeout_s=10) as conn,
    ):
        report = upload_mission(conn, Mission("px4", sent), statustext_window_s=0)
    assert mavsdk_server.arrived.wait(5)
    result, plan = mavsdk_server.plans[-1]
    assert result == 1
    assert len(plan.mission_items) == 200
    assert [m.x for m in plan.mission_items] == [i.x for i in sent]
    assert report.lists[0].verified
