"""Our client against an independent vehicle: MAVSDK's mission_raw_server on UDP loopback.

MAVSDK listens (udpin) and can answer only after our first datagram, so we connect with
udpout and our GCS heartbeat goes first.
"""

from __future__ import annotations

import math
import socket
import threading
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import pytest

from mavmission.items import Mission, MissionItem
from mavmission.link import connect, download_mission, upload_mission

mavsdk = pytest.importorskip("mavsdk")
from mavsdk.plugins.mission_raw_server import MissionRawServer  # noqa: E402


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class Server:
    port: int
    plans: list[Any] = field(default_factory=list)
    arrived: threading.Event = field(default_factory=threading.Event)


@pytest.fixture
def mavsdk_server() -> Iterator[Server]:
    cfg = mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.AUTOPILOT)
    sdk = mavsdk.Mavsdk(cfg)
    server = Server(free_udp_port())
    assert sdk.add_any_connection(f"udpin://127.0.0.1:{server.port}") == 0
    plugin = MissionRawServer(sdk.server_component())

    def on_mission(result: Any, plan: Any, _ud: Any) -> None:
        server.plans.append((int(result), plan))
        server.arrived.set()

    plugin.subscribe_incoming_mission(on_mission)
    try:
        yield server
    finally:
        plugin.destroy()
        sdk.destroy()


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


def test_upload_to_mavsdk_server_delivers_our_items_exactly(mavsdk_server: Server) -> None:
    sent = waypoints(25)
    with connect(f"udpout:127.0.0.1:{mavsdk_server.port}", heartbeat_timeout_s=10) as conn:
        report = upload_mission(conn, Mission("px4", sent), statustext_window_s=0)
    assert mavsdk_server.arrived.wait(5)
    result, plan = mavsdk_server.plans[-1]
    assert result == 1  # MissionRawServerResult.SUCCESS
    got = [
        MissionItem(
            seq=m.seq, frame=m.frame, command=m.command, current=m.current,
            autocontinue=m.autocontinue, param1=m.param1, param2=m.param2, param3=m.param3,
            param4=m.param4, x=m.x, y=m.y, z=m.z, mission_type=m.mission_type,
        )
        for m in plan.mission_items
    ]  # fmt: skip
    assert len(got) == len(sent)
    for a, b in zip(sent, got, strict=True):
        assert a.same_as(b, z_tol=1e-5), a.differences(b)
    assert report.lists[0].verified
    assert report.target_system == 1


def test_download_from_mavsdk_server_returns_what_it_holds(mavsdk_server: Server) -> None:
    sent = waypoints(7)
    with connect(f"udpout:127.0.0.1:{mavsdk_server.port}", heartbeat_timeout_s=10) as conn:
        upload_mission(conn, Mission("px4", sent), verify=False, statustext_window_s=0)
        got = download_mission(conn, types=(0,))
    assert len(got.items) == 7
    assert all(a.same_as(b, z_tol=1e-5) for a, b in zip(sent, got.items, strict=True))


def test_upload_reports_progress_to_the_callback(mavsdk_server: Server) -> None:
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
