"""An independent peer: MAVSDK's own mission_raw client (native mavsdk package) against our fake.

MAVSDK shares no code with mavmission, so "MAVSDK uploaded, our fake stored exactly that, and
MAVSDK downloaded it back" checks the fake against somebody else's reading of the protocol.
"""

from __future__ import annotations

import socket
from collections.abc import Iterator
from dataclasses import replace
from typing import Any

import pytest

from mavmission.mavlink.fake import FakeAutopilot
from mavmission.mission.items import MissionItem, MissionType
from mavmission.mission.readback import readback
from tests.mavgcs import same, waypoint
from tests.mavsdk_kit import from_sdk

mavsdk = pytest.importorskip("mavsdk")
from mavsdk.plugins.mission_raw import (  # noqa: E402
    MissionItem as SdkItem,
)
from mavsdk.plugins.mission_raw import (  # noqa: E402
    MissionRaw,
    MissionRawError,
    MissionRawResult,
)

TIMEOUT_S = 60.0


def to_sdk(item: MissionItem) -> Any:
    return SdkItem(
        seq=item.seq,
        frame=item.frame,
        command=item.command,
        current=item.current,
        autocontinue=item.autocontinue,
        param1=item.param1,
        param2=item.param2,
        param3=item.param3,
        param4=item.param4,
        x=item.x,
        y=item.y,
        z=item.z,
        mission_type=item.mission_type,
    )


class Sdk:
    """A MAVSDK ground station connected to one URL (MAVSDK syntax: udpout://host:port)."""

    def __init__(self, url: str) -> None:
        config = mavsdk.Configuration.create_with_component_type(
            mavsdk.ComponentType.GROUND_STATION
        )
        self.sdk = mavsdk.Mavsdk(config)
        result = self.sdk.add_any_connection(url)
        assert result == mavsdk.ConnectionResult.SUCCESS, result
        system = self.sdk.first_autopilot(10.0)
        assert system is not None, f"MAVSDK found no autopilot on {url}"
        self.system = system
        self.raw = MissionRaw(system)

    def close(self) -> None:
        self.sdk.destroy()


@pytest.fixture
def sdk_and_fake(request: pytest.FixtureRequest) -> Iterator[tuple[Sdk, FakeAutopilot]]:
    options = getattr(request, "param", {})
    with FakeAutopilot(timeout_s=TIMEOUT_S, **options) as fake:
        fake.start("udpin:127.0.0.1:0")
        sdk = Sdk(f"udpout://127.0.0.1:{fake.port}")
        try:
            yield sdk, fake
        finally:
            sdk.close()


@pytest.mark.parametrize("sdk_and_fake", [{"flavour": "px4"}], indirect=True)
def test_mavsdk_uploads_all_three_types_and_downloads_them(
    sdk_and_fake: tuple[Sdk, FakeAutopilot],
) -> None:
    sdk, fake = sdk_and_fake
    assert sdk.system.autopilot_type() == mavsdk.Autopilot.PX4
    plans = {
        t: [waypoint(i, t) for i in range(n)] for t, n in zip(MissionType, (40, 8, 3), strict=True)
    }
    sdk.raw.upload_mission([to_sdk(i) for i in plans[MissionType.MISSION]])
    sdk.raw.upload_geofence([to_sdk(i) for i in plans[MissionType.FENCE]])
    sdk.raw.upload_rally_points([to_sdk(i) for i in plans[MissionType.RALLY]])
    for t, items in plans.items():
        assert same(fake.stored(t), items), t
    down = {
        MissionType.MISSION: sdk.raw.download_mission(),
        MissionType.FENCE: sdk.raw.download_geofence(),
        MissionType.RALLY: sdk.raw.download_rallypoints(),
    }
    for t, items in plans.items():
        # PX4's stored form (mission/readback.py); ``current`` marks PX4's current item
        got = [replace(from_sdk(i), current=0) for i in down[t]]
        assert same(got, [readback(i, "px4") for i in items]), t


@pytest.mark.parametrize("sdk_and_fake", [{"flavour": "ardupilot"}], indirect=True)
def test_mavsdk_against_ardupilot_flavour_sees_home_at_zero(
    sdk_and_fake: tuple[Sdk, FakeAutopilot],
) -> None:
    sdk, fake = sdk_and_fake
    assert sdk.system.autopilot_type() == mavsdk.Autopilot.ARDUPILOT
    items = [waypoint(i) for i in range(20)]
    # MAVSDK answers ArduPilot's legacy MISSION_REQUEST with MISSION_ITEM_INT
    sdk.raw.upload_mission([to_sdk(i) for i in items])
    assert same(fake.stored(), items)
    got = [from_sdk(i) for i in sdk.raw.download_mission()]
    assert got[0].same_as(fake.downloadable()[0]) and got[0].z == fake.config.home[2]
    assert same(got[1:], [readback(i, "ardupilot") for i in items[1:]])


@pytest.mark.parametrize("sdk_and_fake", [{"loss": 0.05, "seed": 11}], indirect=True)
def test_mavsdk_survives_light_loss_thanks_to_the_fakes_rerequests(
    sdk_and_fake: tuple[Sdk, FakeAutopilot],
) -> None:
    sdk, fake = sdk_and_fake
    items = [waypoint(i) for i in range(30)]
    try:
        sdk.raw.upload_mission([to_sdk(i) for i in items])
    except MissionRawError as exc:
        # MAVSDK waits for the final ACK only 5 x 0.5 s and never repeats its last item, so a
        # lost ACK fails it although the vehicle holds everything. That is MAVSDK's weakness.
        assert exc.result == MissionRawResult.TIMEOUT
    assert same(fake.stored(), items)


@pytest.mark.parametrize("sdk_and_fake", [{"capacity": 10}], indirect=True)
def test_mavsdk_reads_our_no_space_nack(sdk_and_fake: tuple[Sdk, FakeAutopilot]) -> None:
    sdk, fake = sdk_and_fake
    with pytest.raises(MissionRawError) as info:
        sdk.raw.upload_mission([to_sdk(waypoint(i)) for i in range(11)])
    assert info.value.result == MissionRawResult.TOO_MANY_MISSION_ITEMS
    assert fake.stored() == []


@pytest.mark.parametrize("sdk_and_fake", [{"unsupported_commands": [183]}], indirect=True)
def test_mavsdk_reads_our_unsupported_nack(sdk_and_fake: tuple[Sdk, FakeAutopilot]) -> None:
    sdk, fake = sdk_and_fake
    items = [waypoint(0), waypoint(1, command=183, frame=2)]
    with pytest.raises(MissionRawError) as info:
        sdk.raw.upload_mission([to_sdk(i) for i in items])
    assert info.value.result == MissionRawResult.UNSUPPORTED
    assert fake.stored() == []


def test_mavsdk_listening_while_the_fake_sends_first() -> None:
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()  # MAVSDK binds it next; a tiny race is acceptable for a free port
    with FakeAutopilot(timeout_s=TIMEOUT_S) as fake:
        config = mavsdk.Configuration.create_with_component_type(
            mavsdk.ComponentType.GROUND_STATION
        )
        raw_sdk = mavsdk.Mavsdk(config)
        try:
            assert raw_sdk.add_any_connection(f"udpin://127.0.0.1:{port}") == (
                mavsdk.ConnectionResult.SUCCESS
            )
            fake.start(f"udpout:127.0.0.1:{port}")
            system = raw_sdk.first_autopilot(10.0)
            assert system is not None
            raw = MissionRaw(system)
            items = [waypoint(i, 2) for i in range(4)]
            raw.upload_rally_points([to_sdk(i) for i in items])
            assert same(fake.stored(2), items)
        finally:
            raw_sdk.destroy()
