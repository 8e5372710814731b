"""The fake autopilot on real loopback sockets, driven by small pymavlink scripts."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from mavmission.fakeautopilot import FakeAutopilot
from mavmission.items import MissionType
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
            if flavour == "ardupilot" and mission_type == MissionType.MISSION:
                # seq 0 is home on ArduPilot; everything after it is as sent
                assert got[0].x == round(fake.config.home[0] * 1e7)
                assert got[0].z == fake.config.home[2]
                assert same(got[1:], items[1:])
            else:
                assert same(got, items)
            for t in MissionType:  # the three lists are independent
                if t != mission_type:
                    assert fake.stored(t) == []
