"""The sans-IO vehicle state machine, message by message, with a fake clock (no sockets)."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink2

from mavmission.mavlink.vehicle import (
    MISSION_RESULTS,
    Vehicle,
    VehicleConfig,
    item_from_message,
    mission_result_code,
)
from mavmission.mission.items import MissionItem, MissionType
from mavmission.mission.readback import readback
from tests.mavgcs import same, waypoint

GCS = (255, 190)
OTHER_GCS = (254, 190)
_PACKER = mavlink2.MAVLink(None)


def wire(msg: Any, src: tuple[int, int] = GCS) -> Any:
    """Pack and decode ``msg`` as if ``src`` had sent it, so the vehicle sees real messages."""
    _PACKER.srcSystem, _PACKER.srcComponent = src
    data = msg.pack(_PACKER)
    decoded = mavlink2.MAVLink(None).decode(bytearray(data))
    return decoded


def count(n: int, mission_type: int = 0, target: int = 1, src: tuple[int, int] = GCS) -> Any:
    return wire(mavlink2.MAVLink_mission_count_message(target, 1, n, mission_type), src)


def item_msg(item: MissionItem, src: tuple[int, int] = GCS) -> Any:
    return wire(
        mavlink2.MAVLink_mission_item_int_message(
            1,
            1,
            item.seq,
            item.frame,
            item.command,
            item.current,
            item.autocontinue,
            item.param1,
            item.param2,
            item.param3,
            item.param4,
            item.x,
            item.y,
            item.z,
            item.mission_type,
        ),
        src,
    )


def kinds(out: list[Any]) -> list[str]:
    return [m.get_type() for m in out]


def acks(out: list[Any]) -> list[int]:
    return [m.type for m in out if m.get_type() == "MISSION_ACK"]


def requests(out: list[Any]) -> list[int]:
    return [m.seq for m in out if m.get_type() in ("MISSION_REQUEST_INT", "MISSION_REQUEST")]


def upload(v: Vehicle, items: list[MissionItem], t: float = 0.0) -> list[Any]:
    """A perfect link: answer each request; returns the vehicle's last answer."""
    out = v.handle(count(len(items), items[0].mission_type if items else 0), t)
    while requests(out):
        out = v.handle(item_msg(items[requests(out)[0]]), t)
    return out


def test_clean_upload_is_vehicle_driven_and_acked() -> None:
    v = Vehicle()
    items = [waypoint(i) for i in range(5)]
    out = v.handle(count(5), 0.0)
    assert kinds(out) == ["MISSION_REQUEST_INT"] and requests(out) == [0]
    assert (out[0].target_system, out[0].target_component) == GCS
    out = upload(v, items)
    assert acks(out) == [mavlink2.MAV_MISSION_ACCEPTED]
    assert same(v.stored(), items)
    assert not v.busy


def test_ardupilot_requests_with_legacy_message_and_serves_home_at_zero() -> None:
    v = Vehicle(VehicleConfig(flavour="ardupilot", home=(-35.36, 149.16, 584.0)))
    assert [d.same_as(v.home_item(), ignore_current=True) for d in v.downloadable()] == [True]
    out = v.handle(count(3), 0.0)
    assert kinds(out) == ["MISSION_REQUEST"]
    items = [waypoint(i) for i in range(3)]
    assert acks(upload(v, items)) == [0]
    assert same(v.stored(), items)  # seq 0 stored as sent ...
    down = v.downloadable()
    assert down[0].same_as(v.home_item(), ignore_current=True)  # ... but read back as home
    assert down[0].x == -353600000
    # ... and the rest in ArduPilot's stored form: frame 6 -> 3, acceptance radius and yaw 0
    assert same(down[1:], [readback(it, "ardupilot") for it in items[1:]])
    assert [(d.frame, d.param2, d.param4) for d in down[1:]] == [(3, 0.0, 0.0)] * 2


def test_no_space_names_the_capacity() -> None:
    v = Vehicle(VehicleConfig(capacity=10))
    out = v.handle(count(11), 0.0)
    assert acks(out) == [mavlink2.MAV_MISSION_NO_SPACE]
    assert any(m.get_type() == "STATUSTEXT" and "10" in m.text for m in out)
    assert not v.busy
    assert acks(upload(v, [waypoint(i) for i in range(10)])) == [0]


@pytest.mark.parametrize("mission_type,cap", [(1, 64), (2, 32)])
def test_fence_and_rally_have_their_own_capacity(mission_type: int, cap: int) -> None:
    v = Vehicle()
    assert acks(v.handle(count(cap + 1, mission_type), 0.0)) == [mavlink2.MAV_MISSION_NO_SPACE]
    assert requests(v.handle(count(cap, mission_type), 0.0)) == [0]


def test_second_gcs_is_denied_mid_upload_and_first_finishes() -> None:
    v = Vehicle()
    items = [waypoint(i) for i in range(3)]
    v.handle(count(3), 0.0)
    v.handle(item_msg(items[0]), 0.0)
    out = v.handle(count(2, src=OTHER_GCS), 0.0)
    assert acks(out) == [mavlink2.MAV_MISSION_DENIED]
    assert (out[0].target_system, out[0].target_component) == OTHER_GCS
    assert acks(v.handle(item_msg(waypoint(1), src=OTHER_GCS), 0.0)) == [14]
    v.handle(item_msg(items[1]), 0.0)
    assert acks(v.handle(item_msg(items[2]), 0.0)) == [0]
    assert same(v.stored(), items)


def test_download_during_upload_is_denied() -> None:
    v = Vehicle()
    v.handle(count(3), 0.0)
    msg = wire(mavlink2.MAVLink_mission_request_list_message(1, 1, 0), OTHER_GCS)
    assert acks(v.handle(msg, 0.0)) == [mavlink2.MAV_MISSION_DENIED]


def test_item_from_the_future_is_invalid_sequence_and_upload_continues() -> None:
    v = Vehicle()
    items = [waypoint(i) for i in range(3)]
    v.handle(count(3), 0.0)
    out = v.handle(item_msg(items[2]), 0.1)
    assert acks(out) == [mavlink2.MAV_MISSION_INVALID_SEQUENCE]
    assert requests(out) == [0]  # PX4 flavour asks again for what it still needs
    assert v.busy
    for it in items:
        out = v.handle(item_msg(it), 0.2)
    assert acks(out) == [0] and same(v.stored(), items)


def test_ardupilot_nacks_a_duplicate_with_invalid_sequence() -> None:
    v = Vehicle(VehicleConfig(flavour="ardupilot"))
    items = [waypoint(i) for i in range(3)]
    v.handle(count(3), 0.0)
    v.handle(item_msg(items[0]), 0.0)
    out = v.handle(item_msg(items[0]), 0.5)
    assert acks(out) == [mavlink2.MAV_MISSION_INVALID_SEQUENCE] and requests(out) == []
    v.handle(item_msg(items[1]), 0.6)
    assert acks(v.handle(item_msg(items[2]), 0.7)) == [0]


def test_px4_duplicate_rerequests_the_expected_item_but_not_in_an_echo() -> None:
    v = Vehicle(VehicleConfig(rerequest_gap_s=0.01))
    items = [waypoint(i) for i in range(4)]
    v.handle(count(4), 0.0)
    assert requests(v.handle(item_msg(items[0]), 0.004)) == [1]
    # an immediate duplicate (injected dup) must not double the request stream
    assert v.handle(item_msg(items[0]), 0.005) == []
    # the GCS resends after silence: its request for 1 was lost, ask again now
    assert requests(v.handle(item_msg(items[0]), 0.1)) == [1]
    # on a slow link (round trip 0.2 s) a duplicate 0.1 s later is an echo, not a resend
    slow = Vehicle(VehicleConfig(rerequest_gap_s=0.01))
    slow.handle(count(4), 0.0)
    assert requests(slow.handle(item_msg(items[0]), 0.2)) == [1]
    assert slow.handle(item_msg(items[0]), 0.3) == []
    assert requests(slow.handle(item_msg(items[0]), 0.55)) == [1]


def test_retries_then_gives_up_with_operation_cancelled() -> None:
    v = Vehicle(VehicleConfig(retry_interval_s=0.5, max_retries=3))
    old = [waypoint(i) for i in range(2)]
    upload(v, old)
    v.handle(count(4), 10.0)
    assert v.next_deadline() == pytest.approx(10.5)
    assert v.tick(10.4) == []
    times = [10.5, 11.0, 11.5]
    for t in times:
        assert requests(v.tick(t)) == [0]
    out = v.tick(12.0)
    assert acks(out) == [mavlink2.MAV_MISSION_OPERATION_CANCELLED]
    assert any(m.get_type() == "STATUSTEXT" for m in out)
    assert not v.busy and v.next_deadline() is None
    assert same(v.stored(), old)  # PX4 is atomic: the old mission survives


def test_any_message_from_the_partner_resets_the_retry_count() -> None:
    v = Vehicle(VehicleConfig(retry_interval_s=0.5, max_retries=2))
    items = [waypoint(i) for i in range(3)]
    v.handle(count(3), 0.0)
    v.tick(0.5)
    v.tick(1.0)
    v.handle(item_msg(items[0]), 1.2)  # progress: the count starts again
    v.tick(1.7)
    v.tick(2.2)
    assert acks(v.tick(2.7)) == [mavlink2.MAV_MISSION_OPERATION_CANCELLED]


def test_ardupilot_timeout_leaves_a_partial_mission_in_place() -> None:
    v = Vehicle(VehicleConfig(flavour="ardupilot", retry_interval_s=1.0, max_retries=1))
    old = [waypoint(i) for i in range(4)]
    upload(v, old)
    new = [waypoint(i, command=21) for i in range(4)]
    v.handle(count(4), 0.0)
    v.handle(item_msg(new[0]), 0.0)
    v.handle(item_msg(new[1]), 0.0)
    v.tick(1.0)
    assert acks(v.tick(2.0)) == [mavlink2.MAV_MISSION_OPERATION_CANCELLED]
    assert same(v.stored(), [new[0], new[1], old[2], old[3]])  # not atomic, like ArduPilot


def test_repeated_count_before_item_zero_is_a_lost_request() -> None:
    v = Vehicle()
    assert requests(v.handle(count(3), 0.0)) == [0]
    assert requests(v.handle(count(3), 0.3)) == [0]
    v.handle(item_msg(waypoint(0)), 0.4)
    assert requests(v.handle(count(3), 0.5)) == [1]  # same upload: ask for what is missing
    assert requests(v.handle(count(5), 0.6)) == [0]  # a different count restarts


def test_lost_final_ack_is_repeated_when_the_last_item_comes_again() -> None:
    v = Vehicle()
    items = [waypoint(i) for i in range(3)]
    assert acks(upload(v, items)) == [0]
    assert acks(v.handle(item_msg(items[2]), 1.0)) == [0]
    assert v.handle(item_msg(items[1]), 1.0) == []


@pytest.mark.parametrize("name", ["NO_SPACE", "DENIED", "ERROR", "UNSUPPORTED", "INVALID_PARAM5_X"])
def test_forced_nack_on_count(name: str) -> None:
    v = Vehicle(VehicleConfig(nack=mission_result_code(name)))
    assert acks(v.handle(count(3), 0.0)) == [MISSION_RESULTS[name]]
    assert not v.busy


def test_forced_nack_on_an_item_keeps_old_mission() -> None:
    v = Vehicle(VehicleConfig(nack=mission_result_code("INVALID_PARAM1"), nack_seq=1))
    v.handle(count(3), 0.0)
    v.handle(item_msg(waypoint(0)), 0.0)
    out = v.handle(item_msg(waypoint(1)), 0.0)
    assert acks(out) == [mavlink2.MAV_MISSION_INVALID_PARAM1]
    assert v.stored() == [] and not v.busy


def test_unsupported_command_is_refused_at_that_item() -> None:
    v = Vehicle(VehicleConfig(unsupported_commands=frozenset({178})))
    items = [waypoint(0), waypoint(1, command=178), waypoint(2)]
    out = upload(v, items)
    assert acks(out) == [mavlink2.MAV_MISSION_UNSUPPORTED]
    text = next(m.text for m in out if m.get_type() == "STATUSTEXT")
    assert "178" in text and "1" in text


def test_px4_refuses_terrain_frames_ardupilot_accepts_them() -> None:
    items = [waypoint(0), waypoint(1, frame=11)]
    assert acks(upload(Vehicle(), items)) == [mavlink2.MAV_MISSION_UNSUPPORTED_FRAME]
    assert acks(upload(Vehicle(VehicleConfig(flavour="ardupilot")), items)) == [0]


def test_early_ack_after_half_the_items() -> None:
    v = Vehicle(VehicleConfig(early_ack=True))
    items = [waypoint(i) for i in range(6)]
    out = upload(v, items)
    assert acks(out) == [0]
    assert same(v.stored(), items[:3])


def test_silent_after_item_k() -> None:
    v = Vehicle(VehicleConfig(silent_after=2))
    v.handle(count(5), 0.0)
    for i in range(2):
        assert requests(v.handle(item_msg(waypoint(i)), 0.0)) == [i + 1]
    assert v.handle(item_msg(waypoint(2)), 0.0) == []
    assert v.tick(100.0) == [] and v.next_deadline() is None
    assert v.handle(count(5), 101.0) == []


def test_count_zero_and_clear_all() -> None:
    v = Vehicle()
    for t in MissionType:
        upload(v, [waypoint(i, t) for i in range(2)])
    assert acks(v.handle(count(0, 1), 0.0)) == [0]
    assert v.stored(MissionType.FENCE) == [] and len(v.stored(MissionType.RALLY)) == 2
    clear = wire(mavlink2.MAVLink_mission_clear_all_message(1, 1, 0))
    assert acks(v.handle(clear, 0.0)) == [0]
    assert v.stored() == [] and len(v.stored(MissionType.RALLY)) == 2
    clear_all = wire(mavlink2.MAVLink_mission_clear_all_message(1, 1, 255))
    assert acks(v.handle(clear_all, 0.0)) == [0]
    assert all(v.stored(t) == [] for t in MissionType)


def test_clear_during_upload_is_an_error() -> None:
    v = Vehicle()
    v.handle(count(3), 0.0)
    clear = wire(mavlink2.MAVLink_mission_clear_all_message(1, 1, 0), OTHER_GCS)
    assert acks(v.handle(clear, 0.0)) == [mavlink2.MAV_MISSION_ERROR]


def test_set_current_by_message_and_by_command() -> None:
    v = Vehicle()
    upload(v, [waypoint(i) for i in range(4)])
    out = v.handle(wire(mavlink2.MAVLink_mission_set_current_message(1, 1, 2)), 0.0)
    assert kinds(out) == ["MISSION_CURRENT"] and out[0].seq == 2 and v.current_seq == 2
    out = v.handle(wire(mavlink2.MAVLink_mission_set_current_message(1, 1, 9)), 0.0)
    assert kinds(out) == ["STATUSTEXT"] and v.current_seq == 2
    cmd = mavlink2.MAVLink_command_long_message(1, 1, 224, 0, 3, 0, 0, 0, 0, 0, 0)
    out = v.handle(wire(cmd), 0.0)
    assert kinds(out) == ["COMMAND_ACK", "MISSION_CURRENT"] and out[0].result == 0
    down = v.handle(wire(mavlink2.MAVLink_mission_request_int_message(1, 1, 3, 0)), 0.0)
    assert down[0].current == 1
    other = mavlink2.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
    assert v.handle(wire(other), 0.0)[0].result == mavlink2.MAV_RESULT_UNSUPPORTED


def test_download_answers_int_and_legacy_requests() -> None:
    v = Vehicle()
    items = [waypoint(i) for i in range(3)]
    upload(v, items)
    out = v.handle(wire(mavlink2.MAVLink_mission_request_list_message(1, 1, 0)), 0.0)
    assert kinds(out) == ["MISSION_COUNT"] and out[0].count == 3
    out = v.handle(wire(mavlink2.MAVLink_mission_request_int_message(1, 1, 1, 0)), 0.0)
    assert item_from_message(out[0]).same_as(items[1], ignore_current=True)
    out = v.handle(wire(mavlink2.MAVLink_mission_request_message(1, 1, 1, 0)), 0.0)
    assert kinds(out) == ["MISSION_ITEM"]
    assert out[0].x == pytest.approx(items[1].x / 1e7)
    back = item_from_message(wire(out[0]))
    assert abs(back.x - items[1].x) <= 10  # float32 degrees lose about a decimetre
    out = v.handle(wire(mavlink2.MAVLink_mission_request_int_message(1, 1, 3, 0)), 0.0)
    assert acks(out) == [mavlink2.MAV_MISSION_ERROR]


def test_messages_for_other_systems_are_ignored() -> None:
    v = Vehicle()
    assert v.handle(count(3, target=2), 0.0) == []
    assert not v.busy and v.stats["ignored_other_target"] == 1
    msg = mavlink2.MAVLink_mission_count_message(1, 5, 3, 0)  # another component of ours
    assert v.handle(wire(msg), 0.0) == []


def test_mission_result_code_parsing() -> None:
    assert mission_result_code("no_space") == 4
    assert mission_result_code("MAV_MISSION_DENIED") == 14
    assert mission_result_code("13") == 13
    with pytest.raises(ValueError, match="unknown"):
        mission_result_code("NOPE")
    with pytest.raises(ValueError, match="does not exist"):
        mission_result_code(99)


@settings(max_examples=40, deadline=None)
@given(
    n=st.integers(1, 40),
    losses=st.lists(st.booleans(), min_size=0, max_size=400),
    flavour=st.sampled_from(["px4", "ardupilot"]),
)
def test_upload_through_any_loss_pattern_stores_exactly_what_was_sent(
    n: int, losses: list[bool], flavour: str
) -> None:
    """Whatever packets get lost, a resending GCS ends with the vehicle holding its items.

    Scripted: each packet in either direction is dropped when the next entry of ``losses``
    is True; the GCS resends its last packet after 0.1 s of silence, until the vehicle says
    the upload is over (ACCEPTED, or on ArduPilot an ERROR for an item after its final ACK).
    """
    v = Vehicle(VehicleConfig(flavour=flavour, max_retries=1000))
    items = [waypoint(i) for i in range(n)]
    drops = iter(losses)

    def lost() -> bool:
        return next(drops, False)

    t = 0.0
    last = count(n)
    inbox: list[Any] = []
    for _ in range(20 * n + 500):
        if not inbox:  # silence: the GCS resends, and the vehicle's own timer may fire
            t += 0.1
            inbox = [m for m in v.tick(t) if not lost()]
            if not inbox and not lost():
                inbox = [m for m in v.handle(last, t) if not lost()]
            continue
        msg = inbox.pop(0)
        if msg.get_type() == "MISSION_ACK" and msg.type == mavlink2.MAV_MISSION_ACCEPTED:
            break
        if (
            flavour == "ardupilot"
            and msg.get_type() == "MISSION_ACK"
            and msg.type == mavlink2.MAV_MISSION_ERROR
        ):
            # ArduPilot answers an item resent after its final ACK (which was lost) with
            # ERROR: no upload in progress. A GCS then reads the list back to decide.
            break
        if msg.get_type() in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            last = item_msg(items[msg.seq])
            if not lost():
                inbox += [m for m in v.handle(last, t) if not lost()]
    else:
        pytest.fail("upload did not finish")
    assert same(v.stored(), items)


def test_periodic_streams_mission_current_once_there_is_a_mission() -> None:
    v = Vehicle()
    assert kinds(v.periodic()) == ["HEARTBEAT"]
    upload(v, [waypoint(i) for i in range(3)])
    out = v.periodic()
    assert kinds(out) == ["HEARTBEAT", "MISSION_CURRENT"] and out[1].total == 3
    ap = Vehicle(VehicleConfig(flavour="ardupilot"))
    assert kinds(ap.periodic()) == ["HEARTBEAT", "MISSION_CURRENT"]  # home is always there


@pytest.mark.parametrize("mode", ["ignore", "ignore-refresh"])
def test_duplicate_modes_that_stay_quiet(mode: str) -> None:
    """``ignore``: the timer still re-requests; ``ignore-refresh`` (MAVSDK's server): a GCS
    that keeps resending its last item pushes the re-request back for ever."""
    v = Vehicle(VehicleConfig(duplicates=mode, retry_interval_s=0.5))
    items = [waypoint(i) for i in range(3)]
    v.handle(count(3), 0.0)
    v.handle(item_msg(items[0]), 0.0)  # the request for 1 is "lost"
    out: list[Any] = []
    for k in range(1, 10):
        assert v.handle(item_msg(items[0]), 0.1 * k) == []
        out += v.tick(0.1 * k + 0.05)
    if mode == "ignore":
        assert requests(out) == [1]  # at 0.55 s, from the timer
    else:
        assert requests(out) == []
    assert requests(v.tick(2.0)) == [1]  # once the resends stop, the timer fires


def test_bad_duplicate_mode_is_refused() -> None:
    with pytest.raises(ValueError, match="duplicates"):
        VehicleConfig(duplicates="sometimes")


# ---------------------------------------------------------------------- MAVSDK-like downloads


def _mavsdk_like(limit: int = 3) -> Vehicle:
    v = Vehicle(VehicleConfig(abandon_download=limit, retry_interval_s=0.5))
    v.load({MissionType.MISSION: [waypoint(i) for i in range(6)]})
    return v


def _request(seq: int) -> Any:
    return wire(mavlink2.MAVLink_mission_request_int_message(1, 1, seq, 0))


def _seqs(out: list[Any]) -> list[int]:
    return [m.seq for m in out if m.get_type() == "MISSION_ITEM_INT"]


def test_abandon_mode_serves_only_inside_a_transfer_and_in_order() -> None:
    v = _mavsdk_like()
    assert v.heartbeat().autopilot == mavlink2.MAV_AUTOPILOT_GENERIC
    assert v.handle(_request(0), 0.0) == []  # no MISSION_REQUEST_LIST yet
    v.handle(wire(mavlink2.MAVLink_mission_request_list_message(1, 1, 0)), 0.0)
    assert _seqs(v.handle(_request(0), 0.0)) == [0]
    assert v.handle(_request(2), 0.0) == []  # ahead of the transfer: ignored
    assert _seqs(v.handle(_request(1), 0.0)) == [1]
    # A late request for 0 is answered and moves the transfer back: 2 is ignored now.
    assert _seqs(v.handle(_request(0), 0.0)) == [0]
    assert v.handle(_request(2), 0.0) == []
    assert _seqs(v.handle(_request(1), 0.0)) == [1]
    assert _seqs(v.handle(_request(2), 0.0)) == [2]
    assert v.stats["requests_ignored"] == 3


def test_abandon_mode_gives_up_after_repeats_and_ignores_the_transfer_until_a_new_list() -> None:
    v = _mavsdk_like(limit=3)
    v.handle(wire(mavlink2.MAVLink_mission_request_list_message(1, 1, 0)), 0.0)
    v.handle(_request(0), 0.0)
    for _ in range(3):
        assert _seqs(v.handle(_request(0), 0.0)) == [0]
    assert v.handle(_request(0), 0.0) == []  # the fourth repeat: abandoned
    assert v.handle(_request(1), 0.0) == []  # and the transfer is gone
    assert v.stats["downloads_abandoned"] == 1
    v.handle(wire(mavlink2.MAVLink_mission_request_list_message(1, 1, 0)), 1.0)
    assert _seqs(v.handle(_request(0), 1.0)) == [0]


def test_abandon_mode_gives_up_after_silence() -> None:
    v = _mavsdk_like(limit=3)
    v.handle(wire(mavlink2.MAVLink_mission_request_list_message(1, 1, 0)), 0.0)
    v.handle(_request(0), 0.0)
    t = 0.0
    while (due := v.next_deadline()) is not None:
        t = due
        v.tick(t)
    assert t == pytest.approx(1.5)  # three 0.5 s intervals without a request
    assert v.stats["downloads_abandoned"] == 1
    assert v.handle(_request(1), t) == []


# ---------------------------------------------------------------------- invalid items


def _float_item(seq: int, x: float, y: float, z: float = 30.0, frame: int = 6) -> Any:
    return wire(
        mavlink2.MAVLink_mission_item_message(1, 1, seq, frame, 16, 0, 1, 0, 0, 0, 0, x, y, z, 0)
    )


@pytest.mark.parametrize(
    ("x", "y", "z", "result"),
    [
        (math.nan, math.nan, 30.0, mavlink2.MAV_MISSION_INVALID_PARAM5_X),
        (47.0, math.inf, 30.0, mavlink2.MAV_MISSION_INVALID_PARAM6_Y),
        (300.0, 8.0, 30.0, mavlink2.MAV_MISSION_INVALID_PARAM5_X),
        (47.0, -181.0, 30.0, mavlink2.MAV_MISSION_INVALID_PARAM6_Y),
        (47.0, 8.0, math.nan, mavlink2.MAV_MISSION_INVALID_PARAM7),
        (1e30, 8.0, 30.0, mavlink2.MAV_MISSION_INVALID_PARAM5_X),
    ],
)
def test_an_item_no_vehicle_can_hold_is_nacked_as_the_autopilots_do(
    x: float, y: float, z: float, result: int
) -> None:
    v = Vehicle(VehicleConfig())
    v.handle(count(2), 0.0)
    out = v.handle(_float_item(0, x, y, z), 0.0)
    assert acks(out) == [result]
    assert not v.busy and v.stored() == []


def test_an_int_item_with_an_impossible_latitude_is_nacked() -> None:
    v = Vehicle(VehicleConfig(flavour="ardupilot"))
    v.handle(count(2), 0.0)
    out = v.handle(item_msg(replace(waypoint(0), x=2_147_483_647)), 0.0)
    assert acks(out) == [mavlink2.MAV_MISSION_INVALID_PARAM5_X]


def test_a_local_frame_float_item_is_scaled_and_checked() -> None:
    v = Vehicle(VehicleConfig())
    v.handle(count(1), 0.0)
    assert acks(v.handle(_float_item(0, math.nan, 0.0, 0.0, frame=1), 0.0)) == [
        mavlink2.MAV_MISSION_INVALID_PARAM5_X
    ]
    v.handle(count(1), 0.0)
    assert acks(v.handle(_float_item(0, 1.5, -2.0, 3.0, frame=1), 0.0)) == [0]
    assert (v.stored()[0].x, v.stored()[0].y) == (15000, -20000)


def test_set_current_by_command_with_a_nan_item_is_denied() -> None:
    v = Vehicle(VehicleConfig())
    cmd = mavlink2.MAVLink_command_long_message(
        1, 1, mavlink2.MAV_CMD_DO_SET_MISSION_CURRENT, 0, math.nan, 0, 0, 0, 0, 0, 0
    )
    out = v.handle(wire(cmd), 0.0)
    assert [m.result for m in out if m.get_type() == "COMMAND_ACK"] == [mavlink2.MAV_RESULT_DENIED]


def test_px4_is_busy_while_it_serves_a_download_until_the_ack_or_its_timeout() -> None:
    """PX4 SITL: after a download whose final MISSION_ACK was lost, MISSION_COUNT and
    CLEAR_ALL get MAV_MISSION_ERROR ("WPM: IGN MISSION_COUNT: Busy") for about 5 s."""
    v = Vehicle()
    upload(v, [waypoint(i) for i in range(3)])
    request_list = wire(mavlink2.MAVLink_mission_request_list_message(1, 1, 0))
    v.handle(request_list, 10.0)
    for seq in range(3):
        v.handle(wire(mavlink2.MAVLink_mission_request_int_message(1, 1, seq, 0)), 10.0)
    out = v.handle(count(2), 10.5)  # the GCS's final ACK never came
    assert acks(out) == [mavlink2.MAV_MISSION_ERROR]
    assert any("Busy" in m.text for m in out if m.get_type() == "STATUSTEXT")
    clear = wire(mavlink2.MAVLink_mission_clear_all_message(1, 1, 0))
    assert acks(v.handle(clear, 11.0)) == [mavlink2.MAV_MISSION_ERROR]
    assert requests(v.handle(count(2), 15.5)) == [0]  # 5 s after the last request: idle
    # The ACK ends it at once; ArduPilot has no such state.
    v = Vehicle()
    upload(v, [waypoint(i) for i in range(3)])
    v.handle(request_list, 0.0)
    v.handle(wire(mavlink2.MAVLink_mission_ack_message(1, 1, 0, 0)), 0.1)
    assert requests(v.handle(count(2), 0.2)) == [0]
    ap = Vehicle(VehicleConfig(flavour="ardupilot"))
    ap.handle(request_list, 0.0)
    assert requests(ap.handle(count(2), 0.1)) == [0]
