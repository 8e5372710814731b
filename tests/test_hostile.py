"""Hostile peers: they may make a transfer fail (exit 4, a clear message), but never get a
wrong mission saved or uploaded, and never cause a traceback or a crash.

One test per class of issue 12. The hostile vehicle and ground station are in
``tests/hostile.py`` (seeded, bounded, loopback only); the client is mavmission's own.
"""

from __future__ import annotations

import math
import random
import time
from dataclasses import replace
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from mavmission.cli.commands import main
from mavmission.errors import LinkError
from mavmission.mavlink.connection import connect
from mavmission.mavlink.fake import FakeAutopilot
from mavmission.mavlink.protocol import Timing
from mavmission.mavlink.transfers import download_mission, upload_mission
from mavmission.mission.items import Mission, MissionItem, MissionType
from tests.hostile import (
    IMPOSTOR_COMPID,
    VEHICLE_COMPID,
    Exchange,
    Frames,
    HostileGcs,
    HostileVehicle,
    item_int_message,
    random_frame,
)
from tests.mavgcs import waypoint

QUICK = Timing(silence_s=3.0, final_ack_s=0.5, restart_s=1.0)


def mission(n: int, *, offset: int = 0) -> list[MissionItem]:
    return [replace(waypoint(i), x=waypoint(i).x + offset, current=0) for i in range(n)]


def same(a: list[MissionItem] | tuple[MissionItem, ...], b: list[MissionItem]) -> bool:
    return len(a) == len(b) and all(
        x.same_as(y, ignore_current=True) for x, y in zip(a, b, strict=True)
    )


# ---------------------------------------------------------------------- another component


def impostor_items(ex: Exchange) -> Frames:
    """Compid 191 answers every item request first, with an altered item."""
    if ex.msg.get_type() != "MISSION_REQUEST_INT":
        return []
    out: Frames = []
    for answer in ex.answer:
        if answer.get_type() == "MISSION_ITEM_INT":
            forged = item_int_message(
                MissionItem(
                    seq=answer.seq, frame=answer.frame, command=answer.command, x=answer.x,
                    y=answer.y, z=answer.z,
                ),
                x=answer.x + ex.rng.randrange(1, 10_000),
                z=answer.z + 100.0,
            )  # fmt: skip
            out.append((IMPOSTOR_COMPID, forged))
    return out


def test_items_from_another_component_of_the_vehicle_are_never_stored() -> None:
    honest = mission(30)
    with HostileVehicle(impostor_items, seed=1) as vehicle:
        vehicle.vehicle.load({MissionType.MISSION: honest})
        with connect(vehicle.url_for_client, heartbeat_timeout_s=5) as conn:
            assert conn.vehicle_component == VEHICLE_COMPID  # not the companion's heartbeat
            got = download_mission(conn, types=(MissionType.MISSION,), timing=QUICK)
            assert conn._heard  # the forged items did arrive
        assert vehicle.frames_sent > 60
    assert same(got.items, honest)


def impostor_denied(ex: Exchange) -> Frames:
    """Compid 191 NACKs every count and item with DENIED before the vehicle answers."""
    if ex.msg.get_type() not in ("MISSION_COUNT", "MISSION_ITEM_INT"):
        return []
    ack = mavlink2.MAVLink_mission_ack_message(245, 190, mavlink2.MAV_MISSION_DENIED, 0)
    return [(IMPOSTOR_COMPID, ack)]


def test_a_denied_from_another_component_does_not_abort_a_healthy_upload() -> None:
    items = mission(25)
    with HostileVehicle(impostor_denied, seed=2) as vehicle:
        with connect(vehicle.url_for_client, heartbeat_timeout_s=5) as conn:
            plan = Mission(firmware="px4", items=tuple(items))
            report = upload_mission(conn, plan, timing=QUICK, statustext_window_s=0)
        assert same(vehicle.vehicle.stored(), items)
    assert report.lists[0].verified


# ---------------------------------------------------------------------- a new count


def recount_mid_download(ex: Exchange) -> Frames:
    """After serving item 7 the vehicle's mission changes (another GCS uploaded 12 items)
    and it announces the new MISSION_COUNT in the middle of our download."""
    if ex.msg.get_type() != "MISSION_REQUEST_INT" or ex.msg.seq != 7 or ex.state.get("done"):
        return []
    ex.state["done"] = True
    ex.vehicle.load({MissionType.MISSION: ex.state["second"]})
    count = mavlink2.MAVLink_mission_count_message(245, 190, len(ex.state["second"]), 0)
    ex.answer.append(count)
    return []


def test_a_new_count_mid_download_never_saves_a_splice_of_two_missions() -> None:
    first, second = mission(20), mission(12, offset=5_000_000)
    with HostileVehicle(recount_mid_download, seed=3) as vehicle:
        vehicle.state["second"] = second
        vehicle.vehicle.load({MissionType.MISSION: first})
        with connect(vehicle.url_for_client, heartbeat_timeout_s=5) as conn:
            try:
                got = download_mission(conn, types=(MissionType.MISSION,), timing=QUICK)
            except LinkError as exc:  # failing cleanly is allowed too
                assert "count" in str(exc)
                return
    assert vehicle.state.get("done")
    assert same(got.items, second)  # restarted cleanly with the new list


def recount_forever(ex: Exchange) -> Frames:
    """A vehicle whose count changes with every item it serves."""
    if ex.msg.get_type() != "MISSION_REQUEST_INT" or ex.msg.seq != 3:
        return []
    n = 10 + ex.rng.randrange(1, 10)
    ex.vehicle.load({MissionType.MISSION: mission(n, offset=ex.rng.randrange(10**6))})
    ex.answer.append(mavlink2.MAVLink_mission_count_message(245, 190, n, 0))
    return []


def test_a_count_that_keeps_changing_fails_the_download_with_a_clear_message() -> None:
    with HostileVehicle(recount_forever, seed=4) as vehicle:
        vehicle.vehicle.load({MissionType.MISSION: mission(15)})
        with (
            connect(vehicle.url_for_client, heartbeat_timeout_s=5) as conn,
            pytest.raises(LinkError, match="different item count"),
        ):
            download_mission(conn, types=(MissionType.MISSION,), timing=QUICK)


# ---------------------------------------------------------------------- what cannot be saved

BAD_DOWNLOADS = {
    "inf param": (
        {MissionType.MISSION: [replace(waypoint(0), param2=math.inf), waypoint(1)]},
        "mission seq 0: param2 inf is infinite",
    ),
    "latitude 214.7": (
        {MissionType.MISSION: [waypoint(0), replace(waypoint(1), x=2_147_483_647)]},
        "mission seq 1: x (latitude) 214.7483647 is outside [-90, 90]",
    ),
    "NaN altitude": (
        {MissionType.MISSION: [waypoint(0), waypoint(1), replace(waypoint(2), z=math.nan)]},
        "mission seq 2: z (altitude) nan is not a number",
    ),
    "incomplete fence polygon": (
        {
            MissionType.MISSION: [waypoint(0)],
            MissionType.FENCE: [
                MissionItem(
                    seq=i,
                    frame=5,
                    command=5001,
                    param1=5.0,
                    x=473977420 + i * 1000,
                    y=85455940,
                    mission_type=1,
                )
                for i in range(2)
            ],
        },
        "fence seq 0: polygon of 5 vertices is incomplete",
    ),
}


@pytest.mark.parametrize("suffix", [".plan", ".waypoints"])
@pytest.mark.parametrize("case", sorted(BAD_DOWNLOADS))
def test_a_download_that_no_file_can_hold_exits_4_naming_seq_and_field_and_writes_nothing(
    case: str, suffix: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    lists, expected = BAD_DOWNLOADS[case]
    out = tmp_path / f"got{suffix}"
    with HostileVehicle(seed=5) as vehicle:
        vehicle.vehicle.load(lists)  # stored unchecked, as a broken vehicle would hold it
        code = main(["download", vehicle.url_for_client, "-o", str(out), "--timeout", "3"])
    err = capsys.readouterr().err
    assert code == 4, err
    assert expected in err
    assert "Traceback" not in err and "internal error" not in err
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []  # no temporary file left either


# ---------------------------------------------------------------------- the fake must not die


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_the_fake_nacks_invalid_items_and_survives_every_known_killer(flavour: str) -> None:
    with FakeAutopilot(flavour=flavour, timeout_s=30) as fake:
        fake.start("udpin:127.0.0.1:0")
        with HostileGcs(fake.port) as gcs:
            assert gcs.ask(mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3), ("HEARTBEAT",))
            nan = math.nan

            def item(seq: int, x: float, y: float, z: float = 30.0) -> object:
                return mavlink2.MAVLink_mission_item_message(
                    1, 1, seq, 6, 16, 0, 1, 0, 0, 0, 0, x, y, z, 0
                )

            killers = [
                (item(0, nan, nan), mavlink2.MAV_MISSION_INVALID_PARAM5_X),
                (item(0, 47.0, nan), mavlink2.MAV_MISSION_INVALID_PARAM6_Y),
                (item(0, 300.0, 8.0), mavlink2.MAV_MISSION_INVALID_PARAM5_X),
                (item(0, 47.0, 8.0, nan), mavlink2.MAV_MISSION_INVALID_PARAM7),
            ]
            for bad, result in killers:
                # Inside an upload, at the expected seq: the upload ends with the NACK.
                requests = gcs.ask(
                    mavlink2.MAVLink_mission_count_message(1, 1, 2, 0),
                    ("MISSION_REQUEST_INT", "MISSION_REQUEST"),
                )
                assert requests
                acks = gcs.ask(bad, ("MISSION_ACK",))
                assert [a.type for a in acks] == [result]
            # Outside an upload too.
            acks = gcs.ask(item(5, 300.0, 8.0), ("MISSION_ACK",))
            assert [a.type for a in acks] == [mavlink2.MAV_MISSION_INVALID_PARAM5_X]
            # DO_SET_MISSION_CURRENT with a NaN item number is refused, not fatal.
            command = mavlink2.MAVLink_command_long_message(
                1, 1, mavlink2.MAV_CMD_DO_SET_MISSION_CURRENT, 0, nan, 0, 0, 0, 0, 0, 0
            )
            acks = gcs.ask(command, ("COMMAND_ACK",))
            assert [a.result for a in acks] == [mavlink2.MAV_RESULT_DENIED]
        assert fake.running and fake.error is None
        assert fake.stats["handler_errors"] == 0
        assert fake.stored() == []  # nothing invalid was stored
        # And it still does its job.
        items = mission(5)
        with connect(fake.url_for_client, heartbeat_timeout_s=5) as conn:
            upload_mission(conn, Mission(firmware=flavour, items=tuple(items)), timing=QUICK)
        assert same(fake.stored(), items)


def test_a_handler_error_is_logged_and_dropped_not_fatal(caplog: pytest.LogCaptureFixture) -> None:
    """Whatever bug a future handler has, one packet must not end the fake process."""

    def broken(*_: object) -> list[object]:
        raise RuntimeError("a bug")

    with FakeAutopilot(timeout_s=30) as fake:
        fake.start("udpin:127.0.0.1:0")
        fake._vehicle.handle = broken  # type: ignore[method-assign]
        with HostileGcs(fake.port) as gcs:
            gcs.send(mavlink2.MAVLink_mission_request_list_message(1, 1, 0))
            assert gcs.receive(1.5, ("HEARTBEAT",))  # still alive and beating
        assert fake.wait_for(lambda f: f.stats["handler_errors"] >= 1, timeout=5)
        assert fake.running and fake.error is None
    assert "a bug" in fake.last_handler_error


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_the_fake_survives_a_hostile_ground_station_sending_random_mutated_frames(
    flavour: str,
) -> None:
    """Seeded and bounded: 1500 random mission-protocol frames with valid CRCs, addressed
    to the fake (the first of the issue's killers fell to such frames within seconds)."""
    rng = random.Random(f"hostile-gcs/{flavour}")
    with FakeAutopilot(flavour=flavour, timeout_s=60) as fake:
        fake.start("udpin:127.0.0.1:0")
        with HostileGcs(fake.port) as gcs:
            for k in range(1500):
                gcs.send_raw(random_frame(rng))
                if k % 50 == 0:
                    time.sleep(0.002)  # let it keep up; a flood is not the point
            assert gcs.receive(2.0, ("HEARTBEAT",))  # still alive
        assert fake.wait_for(lambda f: f.stats["packets_in"] >= 1000, timeout=10)
        assert fake.running and fake.error is None
        assert fake.stats["handler_errors"] == 0, fake.last_handler_error
        for mission_type in MissionType:
            for item in fake.stored(mission_type):
                if item.frame in (0, 3, 5, 6, 10, 11):
                    assert abs(item.x) <= 900_000_000 and math.isfinite(item.z)
        items = mission(4)
        with connect(fake.url_for_client, heartbeat_timeout_s=5) as conn:
            upload_mission(conn, Mission(firmware=flavour, items=tuple(items)), timing=QUICK)
        assert same(fake.stored(), items)
