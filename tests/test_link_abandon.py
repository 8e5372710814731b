"""Lossy links never wedge a transfer: a vehicle that abandons a download (as MAVSDK's
``mission_raw_server`` does) gets a new MISSION_REQUEST_LIST, within the timeout budget."""

from __future__ import annotations

import time

from mavmission.mavlink.connection import connect
from mavmission.mavlink.fake import FakeAutopilot
from mavmission.mavlink.protocol import Timing
from mavmission.mavlink.transfers import download_mission, upload_mission
from mavmission.mavlink.vehicle import VehicleConfig
from mavmission.mission.items import Mission, MissionItem, MissionType
from tests.hostile import Exchange, Frames, HostileVehicle
from tests.mavgcs import waypoint


def _items(n: int) -> list[MissionItem]:
    return [waypoint(i) for i in range(n)]


def _same(a: tuple[MissionItem, ...] | list[MissionItem], b: list[MissionItem]) -> bool:
    return len(a) == len(b) and all(
        x.same_as(y, ignore_current=True) for x, y in zip(a, b, strict=True)
    )


def lose_item_5(ex: Exchange) -> Frames:
    """Every answer to a request for item 5 is lost until the vehicle has abandoned the
    transfer once."""
    asked = ex.msg.get_type() == "MISSION_REQUEST_INT" and ex.msg.seq == 5
    if asked and not ex.vehicle.stats["downloads_abandoned"]:
        ex.answer.clear()
    return []


def test_a_download_the_vehicle_abandoned_is_restarted_and_completes() -> None:
    want = _items(12)
    config = VehicleConfig(abandon_download=2, retry_interval_s=0.5)
    timing = Timing(silence_s=6.0, restart_s=1.5)
    with HostileVehicle(lose_item_5, config=config, seed=1) as vehicle:
        vehicle.vehicle.load({MissionType.MISSION: want})
        with connect(vehicle.url_for_client, heartbeat_timeout_s=5) as conn:
            start = time.monotonic()
            got = download_mission(conn, types=(MissionType.MISSION,), timing=timing)
            took = time.monotonic() - start
        assert vehicle.vehicle.stats["downloads_abandoned"] >= 1
    assert _same(got.items, want)
    assert took < timing.silence_s  # restarted inside the budget, not after giving up


def test_upload_with_verification_through_a_lossy_link_to_an_abandoning_fake() -> None:
    """10 % loss, 5 % duplication, 5 % reordering both ways; downloads served as MAVSDK's
    server serves them (in order, abandoned after 5 repeats)."""
    want = _items(150)
    with FakeAutopilot(
        abandon_download=5, loss=0.1, dup=0.05, reorder=0.05, seed=12, timeout_s=90
    ) as fake:
        fake.start("udpin:127.0.0.1:0")
        with connect(fake.url_for_client, heartbeat_timeout_s=10) as conn:
            assert conn.autopilot == 0  # GENERIC, as MAVSDK's server: resync mode
            report = upload_mission(
                conn,
                Mission(firmware="px4", items=tuple(want)),
                timing=Timing(silence_s=10.0),
                statustext_window_s=0,
            )
        assert _same(fake.stored(), want)
    assert report.lists[0].verified
