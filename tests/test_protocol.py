"""The sans-IO mission protocol, driven by a fake clock and scripted exchanges.

One behaviour per test; the transport never appears here.
"""

from __future__ import annotations

from dataclasses import replace

import pytest

from mavmission.errors import InputError, MissionRejected, TransferTimeout
from mavmission.mavlink.protocol import (
    ALL_TYPES,
    Ack,
    ClearAll,
    ClearOp,
    Count,
    Current,
    DownloadOp,
    Item,
    OpState,
    ProtocolError,
    Request,
    RequestList,
    SetCurrent,
    SetCurrentOp,
    Timing,
    UploadOp,
)
from mavmission.mission.items import MissionItem, MissionType


class FakeClock:
    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now

    def advance(self, seconds: float) -> None:
        self.now += seconds


def items(n: int, mission_type: int = MissionType.MISSION) -> list[MissionItem]:
    return [
        MissionItem(seq=i, frame=6, command=16, x=473977420 + i, y=85455940, z=10.0,
                    mission_type=mission_type)
        for i in range(n)
    ]  # fmt: skip


TIMING = Timing(silence_s=5.0, rto_initial_s=0.5, rto_min_s=0.1, rto_max_s=1.0, final_ack_s=1.0)


def upload(n: int = 3, **kw: object) -> tuple[UploadOp, FakeClock]:
    clock = FakeClock()
    op = UploadOp(items(n), timing=TIMING, clock=clock, **kw)  # type: ignore[arg-type]
    return op, clock


def run_until_timeout(op: UploadOp | DownloadOp, clock: FakeClock) -> list[object]:
    """Advance the clock to the operation's next deadline and poll."""
    clock.now = max(clock.now, op.deadline)
    return list(op.poll())


# --------------------------------------------------------------------------- upload


def test_upload_happy_path_sends_count_then_each_requested_item_and_finishes_on_ack() -> None:
    op, _ = upload(3)
    assert op.start() == [Count(3, MissionType.MISSION)]
    for seq in range(3):
        assert op.receive(Request(seq)) == [Item(op.items[seq])]
    assert op.receive(Ack(0)) == []
    assert op.state is OpState.DONE
    assert op.resends == 0
    assert op.last_acknowledged == 2


def test_upload_answers_legacy_mission_request_with_mission_item_int() -> None:
    op, _ = upload(2)
    op.start()
    out = op.receive(Request(0, legacy=True))
    assert out == [Item(op.items[0])]
    assert op.legacy_requests == 1


def test_upload_resends_count_when_no_request_arrives() -> None:
    op, clock = upload(3)
    op.start()
    assert op.poll() == []  # not yet due
    assert run_until_timeout(op, clock) == [Count(3, MissionType.MISSION)]
    assert op.resends == 1


def test_upload_resends_the_awaited_item_when_vehicle_goes_quiet() -> None:
    op, clock = upload(3)
    op.start()
    op.receive(Request(0))
    op.receive(Request(1))
    assert run_until_timeout(op, clock) == [Item(op.items[1])]


def test_upload_backs_off_between_unanswered_resends() -> None:
    op, clock = upload(3)
    op.start()
    t0 = clock.now
    run_until_timeout(op, clock)
    first = clock.now - t0
    t1 = clock.now
    run_until_timeout(op, clock)
    assert clock.now - t1 == pytest.approx(min(2 * first, TIMING.rto_max_s))


def test_upload_retransmission_timeout_follows_measured_round_trip() -> None:
    op, clock = upload(20)
    op.start()
    for seq in range(10):
        clock.advance(0.001)
        op.receive(Request(seq))
    sent_at = clock.now
    run_until_timeout(op, clock)
    assert clock.now - sent_at == pytest.approx(TIMING.rto_min_s)


def test_upload_answers_duplicate_and_earlier_requests_without_losing_progress() -> None:
    op, _ = upload(4)
    op.start()
    op.receive(Request(0))
    op.receive(Request(1))
    op.receive(Request(2))
    assert op.receive(Request(2)) == [Item(op.items[2])]
    assert op.receive(Request(0)) == [Item(op.items[0])]
    assert op.highest_requested == 2
    assert op.progress == (2, 4)


def test_upload_ignores_requests_beyond_the_count() -> None:
    op, _ = upload(2)
    op.start()
    assert op.receive(Request(5)) == []
    assert op.state is OpState.RUNNING


def test_upload_does_not_abort_on_ardupilot_invalid_sequence_nack() -> None:
    op, _ = upload(3)
    op.start()
    op.receive(Request(0))
    op.receive(Request(1))
    op.receive(Ack(13))
    assert op.state is OpState.RUNNING
    assert op.receive(Request(2)) == [Item(op.items[2])]
    op.receive(Ack(0))
    assert op.state is OpState.DONE
    assert op.invalid_sequence_acks == 1


def test_invalid_sequence_answering_our_resend_sends_the_next_item_once() -> None:
    op, clock = upload(5)
    op.start()
    op.receive(Request(0))
    op.receive(Request(1))
    assert run_until_timeout(op, clock) == [Item(op.items[1])]
    # the vehicle NACKs our resend of item 1: it holds 1, its request for 2 was lost
    assert op.receive(Ack(13)) == [Item(op.items[2])]
    assert op.receive(Ack(13)) == []  # once: no NACK/item ping-pong


def test_invalid_sequence_after_a_newer_request_sends_nothing() -> None:
    """The SITL trace: request 47 arrived, our timer resent 46, 46 was NACKed. Sending 48
    unasked then made a duplicate of 48 as soon as its request arrived."""
    op, clock = upload(5)
    op.start()
    op.receive(Request(0))
    op.receive(Request(1))
    run_until_timeout(op, clock)  # resends 1
    op.receive(Request(2))
    assert op.receive(Ack(13)) == []


def test_invalid_sequence_never_starts_a_burst() -> None:
    """ArduPilot (SITL): bursts after INVALID_SEQUENCE made 804 items for 300 requests."""
    op, clock = upload(6)
    op.start()
    op.receive(Request(0))
    op.receive(Request(1))
    assert op.receive(Ack(13)) == []  # a late copy: we had resent nothing
    assert run_until_timeout(op, clock) == [Item(op.items[1])]
    assert op.receive(Request(3)) == [Item(op.items[3])]
    assert run_until_timeout(op, clock) == [Item(op.items[3])]


def test_error_after_a_resent_last_item_leaves_the_verdict_to_the_read_back() -> None:
    """ArduPilot answers an item after its final ACK with ERROR: the ACK was lost."""
    op, clock = upload(3)
    op.start()
    for seq in range(3):
        op.receive(Request(seq))
    assert run_until_timeout(op, clock) == [Item(op.items[2])]
    op.receive(Ack(1))
    assert op.state is OpState.ACK_MISSING


def test_error_after_the_last_item_leaves_the_verdict_to_the_read_back() -> None:
    # ArduPilot answers a copy of the last item that the link duplicated with ERROR, after
    # an ACCEPTED that may be lost: a refusal only if the vehicle's list says so.
    op, _ = upload(3)
    op.start()
    for seq in range(3):
        op.receive(Request(seq))
    op.receive(Ack(1))
    assert op.state is OpState.ACK_MISSING
    assert isinstance(op.refusal, MissionRejected)
    assert "MAV_MISSION_ERROR" in str(op.refusal)


def test_error_before_the_last_item_is_a_refusal() -> None:
    op, _ = upload(3)
    op.start()
    op.receive(Request(0))
    op.receive(Request(1))
    op.receive(Ack(1))
    assert op.state is OpState.FAILED
    assert isinstance(op.error, MissionRejected)


def test_without_invalid_sequence_timeouts_resend_only_the_awaited_item() -> None:
    op, clock = upload(5)
    op.start()
    op.receive(Request(0))
    op.receive(Request(1))
    assert run_until_timeout(op, clock) == [Item(op.items[1])]


def test_ack_after_unrequested_last_item_is_success_not_early_ack() -> None:
    op, clock = upload(3)
    op.start()
    op.receive(Request(0))
    op.receive(Request(1))
    run_until_timeout(op, clock)  # item 1 again
    op.receive(Ack(13))  # it holds 1
    assert run_until_timeout(op, clock) == [Item(op.items[2])]  # item 2, unasked
    op.receive(Ack(0))
    assert op.state is OpState.DONE


def test_resume_after_premature_ack_missing_waits_again() -> None:
    op, clock = upload(2)
    op.start()
    op.receive(Request(0))
    op.receive(Request(1))
    while not op.finished:
        run_until_timeout(op, clock)
    assert op.state is OpState.ACK_MISSING
    op.resume()
    assert op.state is OpState.RUNNING
    op.receive(Ack(0))
    assert op.state is OpState.DONE


def test_upload_gives_up_after_silence_naming_last_acknowledged_item() -> None:
    op, clock = upload(10)
    op.start()
    for seq in range(5):
        op.receive(Request(seq))
    while not op.finished:
        run_until_timeout(op, clock)
    assert op.state is OpState.FAILED
    assert isinstance(op.error, TransferTimeout)
    text = str(op.error)
    assert "last acknowledged item: seq 3 of 10" in text
    assert "asked for seq 4" in text
    assert "NOT complete" in text


def test_upload_silence_before_first_request_says_nothing_was_acknowledged() -> None:
    op, clock = upload(4)
    op.start()
    while not op.finished:
        run_until_timeout(op, clock)
    assert isinstance(op.error, TransferTimeout)
    assert "never requested an item" in str(op.error)


def test_repeated_requests_for_the_same_item_are_not_progress() -> None:
    op, clock = upload(4)
    op.start()
    op.receive(Request(0))
    op.receive(Request(1))
    for _ in range(100):
        clock.advance(0.25)
        op.receive(Request(1))
        op.poll()
        if op.finished:
            break
    assert isinstance(op.error, TransferTimeout)
    assert "seq 0 of 4" in str(op.error)


@pytest.mark.parametrize(
    ("result", "words"),
    [
        (4, "no space for 3 items"),
        (14, "another ground station is uploading"),
        (3, "does not support the command at item seq 1 (command 16"),
        (2, "does not support the frame at item seq 1"),
        (1, "generic error"),
        (15, "partly overwritten"),
        (11, "y (longitude) as invalid at item seq 1"),
    ],
)
def test_upload_nack_is_rejection_in_words(result: int, words: str) -> None:
    op, _ = upload(3)
    op.start()
    if result not in (4, 14):
        op.receive(Request(0))
        op.receive(Request(1))
    op.receive(Ack(result))
    assert op.state is OpState.FAILED
    assert isinstance(op.error, MissionRejected)
    assert words in str(op.error)
    assert op.error.result.startswith("MAV_MISSION_")


def test_upload_nack_names_commands_with_the_given_namer() -> None:
    op, _ = upload(2, command_name=lambda v: f"CMD{v}")
    op.start()
    op.receive(Request(0))
    op.receive(Ack(3))
    assert "command CMD16" in str(op.error)


def test_upload_early_accepted_ack_is_a_protocol_error_not_success() -> None:
    op, _ = upload(5)
    op.start()
    op.receive(Request(0))
    op.receive(Request(1))
    op.receive(Ack(0))
    assert op.state is OpState.FAILED
    assert isinstance(op.error, ProtocolError)
    assert "only 1 of 5" in str(op.error)


def test_upload_ignores_stale_accepted_ack_before_first_request() -> None:
    op, _ = upload(2)
    op.start()
    op.receive(Ack(0))
    assert op.state is OpState.RUNNING
    assert op.receive(Request(0)) == [Item(op.items[0])]


def test_upload_ignores_messages_of_another_mission_type() -> None:
    op, _ = upload(2)
    op.start()
    assert op.receive(Request(0, MissionType.FENCE)) == []
    op.receive(Request(0))
    op.receive(Request(1))
    op.receive(Ack(4, MissionType.FENCE))
    assert op.state is OpState.RUNNING


def test_upload_lost_final_ack_ends_in_ack_missing_for_read_back() -> None:
    op, clock = upload(2)
    op.start()
    op.receive(Request(0))
    op.receive(Request(1))
    resent = []
    while not op.finished:
        resent += run_until_timeout(op, clock)
    assert op.state is OpState.ACK_MISSING
    assert op.error is None
    assert resent and all(m == Item(op.items[1]) for m in resent)


def test_upload_final_ack_after_resend_of_last_item_completes() -> None:
    op, clock = upload(2)
    op.start()
    op.receive(Request(0))
    op.receive(Request(1))
    assert run_until_timeout(op, clock) == [Item(op.items[1])]
    op.receive(Ack(0))
    assert op.state is OpState.DONE


def test_upload_of_empty_list_completes_on_ack() -> None:
    op, _ = upload(0)
    assert op.start() == [Count(0, MissionType.MISSION)]
    op.receive(Ack(0))
    assert op.state is OpState.DONE


def test_upload_sets_the_transfer_mission_type_on_items() -> None:
    op = UploadOp(items(2), MissionType.FENCE, timing=TIMING, clock=FakeClock())
    assert op.start() == [Count(2, MissionType.FENCE)]
    (out,) = op.receive(Request(0, MissionType.FENCE))
    assert isinstance(out, Item) and out.item.mission_type == MissionType.FENCE


def test_upload_rejects_misnumbered_items() -> None:
    bad = [items(2)[1]]
    with pytest.raises(InputError, match="seq is 1, expected 0"):
        UploadOp(bad)


def test_timing_rejects_nonpositive_values() -> None:
    with pytest.raises(InputError, match="silence_s"):
        Timing(silence_s=0)


# --------------------------------------------------------------------------- download


def download() -> tuple[DownloadOp, FakeClock]:
    clock = FakeClock()
    return DownloadOp(timing=TIMING, clock=clock), clock


def test_download_requests_items_strictly_in_order_and_acks() -> None:
    op, _ = download()
    assert op.start() == [RequestList(MissionType.MISSION)]
    assert op.receive(Count(2)) == [Request(0)]
    want = items(2)
    assert op.receive(Item(want[0])) == [Request(1)]
    assert op.receive(Item(want[1])) == [Ack(0, MissionType.MISSION)]
    assert op.state is OpState.DONE
    assert op.items == want


def test_download_ignores_out_of_order_items_and_rerequests_the_expected_one() -> None:
    op, clock = download()
    op.start()
    op.receive(Count(3))
    want = items(3)
    assert op.receive(Item(want[1])) == []
    assert run_until_timeout(op, clock) == [Request(0)]
    assert op.items == []


def test_download_resends_request_list_until_count_arrives() -> None:
    op, clock = download()
    op.start()
    assert run_until_timeout(op, clock) == [RequestList(MissionType.MISSION)]


def test_download_of_empty_list_acks_immediately() -> None:
    op, _ = download()
    op.start()
    assert op.receive(Count(0)) == [Ack(0, MissionType.MISSION)]
    assert op.state is OpState.DONE


def test_download_ignores_duplicate_count() -> None:
    op, _ = download()
    op.start()
    op.receive(Count(2))
    assert op.receive(Count(2)) == []


def test_download_nack_is_rejection() -> None:
    op, _ = download()
    op.start()
    op.receive(Ack(14))
    assert isinstance(op.error, MissionRejected)
    assert "another ground station" in str(op.error)


def test_download_silence_says_how_many_items_arrived() -> None:
    op, clock = download()
    op.start()
    op.receive(Count(3))
    op.receive(Item(items(3)[0]))
    while not op.finished:
        run_until_timeout(op, clock)
    assert isinstance(op.error, TransferTimeout)
    assert "received 1 of 3 items" in str(op.error)


# --------------------------------------------------------------------------- clear, set current


def test_clear_all_finishes_on_ack() -> None:
    op = ClearOp(ALL_TYPES, timing=TIMING, clock=FakeClock())
    assert op.start() == [ClearAll(ALL_TYPES)]
    op.receive(Ack(0, MissionType.MISSION))
    assert op.state is OpState.DONE


def test_clear_resends_and_reports_refusal() -> None:
    clock = FakeClock()
    op = ClearOp(MissionType.FENCE, timing=TIMING, clock=clock)
    op.start()
    clock.advance(TIMING.rto_initial_s)
    assert op.poll() == [ClearAll(MissionType.FENCE)]
    op.receive(Ack(1, MissionType.MISSION))  # for another list: not ours
    assert op.state is OpState.RUNNING
    op.receive(Ack(1, MissionType.FENCE))
    assert isinstance(op.error, MissionRejected)


def test_set_current_waits_for_mission_current_with_that_seq() -> None:
    clock = FakeClock()
    op = SetCurrentOp(3, timing=TIMING, clock=clock)
    assert op.start() == [SetCurrent(3)]
    op.receive(Current(0))
    assert op.state is OpState.RUNNING
    clock.advance(TIMING.rto_initial_s)
    assert op.poll() == [SetCurrent(3)]
    op.receive(Current(3))
    assert op.state is OpState.DONE


def test_set_current_times_out_with_clear_error() -> None:
    clock = FakeClock()
    op = SetCurrentOp(2, timing=TIMING, clock=clock)
    op.start()
    while not op.finished:
        clock.now = op.deadline
        op.poll()
    assert isinstance(op.error, TransferTimeout)
    assert "seq 2" in str(op.error)


def test_download_ignores_leftover_invalid_sequence_nack_of_an_upload() -> None:
    op, _ = download()
    op.start()
    op.receive(Count(1))
    op.receive(Ack(13))
    assert op.state is OpState.RUNNING


def test_unanswered_resends_widen_into_an_in_order_burst() -> None:
    op, clock = upload(6)
    op.start()
    op.receive(Request(0))
    op.receive(Request(1))
    assert run_until_timeout(op, clock) == [Item(op.items[1])]
    # still nothing: maybe it holds 1 and its request for 2 was lost
    assert run_until_timeout(op, clock) == [Item(op.items[1]), Item(op.items[2])]
    op.receive(Request(2))
    assert run_until_timeout(op, clock) == [Item(op.items[2])]


def test_a_full_fence_store_says_how_to_fit_the_fence() -> None:
    clock = FakeClock()
    fence = items(70, MissionType.FENCE)
    op = UploadOp(fence, timing=TIMING, clock=clock, mission_type=MissionType.FENCE)
    op.start()
    op.receive(Ack(4, mission_type=MissionType.FENCE))
    assert isinstance(op.error, MissionRejected)
    text = str(op.error)
    assert "no space for 70 fence items" in text and "--fence-simplify" in text


# --------------------------------------------------------------------------- download restarts


def test_download_met_by_silence_mid_transfer_restarts_and_keeps_what_it_has() -> None:
    """A vehicle that abandoned the transfer ignores its requests: after ``restart_s`` of
    silence the download asks for the list again, from seq 0 (PX4 and MAVSDK serve a new
    transfer only from 0), checking what comes again against what it already has."""
    clock = FakeClock()
    op = DownloadOp(timing=replace(TIMING, restart_s=2.0), clock=clock)
    want = items(4)
    op.start()
    op.receive(Count(4))
    op.receive(Item(want[0]))
    op.receive(Item(want[1]))
    resent = []
    while not resent or resent[-1] != RequestList(MissionType.MISSION):
        resent += run_until_timeout(op, clock)
    assert set(resent[:-1]) == {Request(2)} and op.restarts == 1
    assert clock.now - 1000.0 < TIMING.silence_s  # within the silence budget
    assert op.progress == (2, 4)
    assert op.receive(Count(4)) == [Request(0)]
    assert op.receive(Item(want[0])) == [Request(1)]
    assert op.progress == (2, 4)  # kept: the bar does not go back
    for k in range(1, 4):
        op.receive(Item(want[k]))
    assert op.state is OpState.DONE and op.items == want


def test_download_restart_that_finds_a_changed_list_drops_the_old_items() -> None:
    clock = FakeClock()
    op = DownloadOp(timing=replace(TIMING, restart_s=1.0), clock=clock)
    old, new = items(3), [replace(i, x=i.x + 99) for i in items(3)]
    op.start()
    op.receive(Count(3))
    op.receive(Item(old[0]))
    op.receive(Item(old[1]))
    while RequestList(MissionType.MISSION) not in run_until_timeout(op, clock):
        pass
    op.receive(Count(3))
    for k in range(3):
        op.receive(Item(new[k]))
    assert op.state is OpState.DONE and op.items == new


def test_a_different_count_mid_download_starts_over_and_never_splices() -> None:
    op, _ = download()
    first, second = items(5), [replace(i, x=i.x + 7) for i in items(3)]
    op.start()
    op.receive(Count(5))
    op.receive(Item(first[0]))
    op.receive(Item(first[1]))
    assert op.receive(Count(3)) == [Request(0)]
    assert op.receive(Item(first[2])) == []  # a late item of the old list: not seq 0
    for k in range(3):
        op.receive(Item(second[k]))
    assert op.state is OpState.DONE and op.items == second


def test_a_count_that_keeps_changing_fails_the_download() -> None:
    op, _ = download()
    op.start()
    op.receive(Count(5))
    for n in range(6, 6 + DownloadOp.MAX_RESTARTS + 1):
        op.receive(Count(n))
    assert op.state is OpState.FAILED
    assert "different item count" in str(op.error)


def test_resync_walks_a_vehicle_whose_pointer_went_back() -> None:
    """MAVSDK's server answers a late request for k with item k and then ignores anything
    but k+1: an old item arriving mid-download makes the download walk it forward."""
    op = DownloadOp(timing=TIMING, clock=FakeClock(), resync=True)
    want = items(8)
    op.start()
    op.receive(Count(8))
    for k in range(6):
        op.receive(Item(want[k]))
    assert op.receive(Item(want[2])) == [Request(3)]
    assert op.receive(Item(want[3])) == [Request(4)]
    assert op.receive(Item(want[5])) == [Request(6)]  # caught up: ask for what we need
    assert op.receive(Item(want[6])) == [Request(7)]
    assert op.walked == 3


def test_without_resync_an_old_item_is_ignored() -> None:
    op, _ = download()
    want = items(8)
    op.start()
    op.receive(Count(8))
    for k in range(6):
        op.receive(Item(want[k]))
    assert op.receive(Item(want[2])) == []


def test_an_upload_whose_vehicle_stops_asking_announces_the_count_again() -> None:
    """MAVSDK's server gives an upload up after five unanswered re-requests and then
    ignores its items: after ``restart_s`` without progress the count goes out again, the
    vehicle asks from seq 0, and the upload completes within the silence budget."""
    clock = FakeClock()
    op = UploadOp(items(4), timing=replace(TIMING, restart_s=2.0), clock=clock)
    op.start()
    op.receive(Request(0))
    op.receive(Request(1))
    resent: list[object] = []
    while Count(4) not in resent:
        resent += run_until_timeout(op, clock)
    assert op.restarts == 1 and clock.now - 1000.0 < TIMING.silence_s
    assert op.last_acknowledged == 0  # what the vehicle confirmed before is not forgotten
    for k in range(4):
        assert op.receive(Request(k)) == [Item(op.items[k])]
    op.receive(Ack(0))
    assert op.state is OpState.DONE


def test_an_upload_restarts_a_bounded_number_of_times_then_times_out_naming_the_progress() -> None:
    clock = FakeClock()
    op = UploadOp(items(4), timing=replace(TIMING, restart_s=0.5, silence_s=60.0), clock=clock)
    op.start()
    op.receive(Request(0))
    op.receive(Request(1))
    while not op.finished:
        if Count(4) in run_until_timeout(op, clock) and op.restarts < 10:
            op.receive(Request(0))  # asks again after each count, then falls silent again
    assert op.restarts == UploadOp.MAX_RESTARTS
    assert "last acknowledged item: seq 0 of 4" in str(op.error)
    assert "MISSION_COUNT was sent again after silence (3x)" in str(op.error)


def test_restarts_that_bring_new_items_are_not_limited_fruitless_ones_are() -> None:
    """A vehicle that abandons every pass after two new items still delivers the whole
    list (each pass earns its restart); one that never brings anything new fails."""
    clock = FakeClock()
    n = 2 * (DownloadOp.MAX_RESTARTS + 3)
    want = items(n)
    op = DownloadOp(timing=replace(TIMING, restart_s=1.0), clock=clock)
    op.start()
    out = op.receive(Count(n))
    limit = 2  # this pass serves items below this seq, then the vehicle abandons it
    while not op.finished:
        if out and isinstance(out[0], Request) and out[0].seq < limit:
            out = op.receive(Item(want[out[0].seq]))
            continue
        out = run_until_timeout(op, clock)
        if RequestList(MissionType.MISSION) in out:
            limit = op.progress[0] + 2
            out = op.receive(Count(n))
    assert op.state is OpState.DONE and op.items == want
    assert op.restarts > DownloadOp.MAX_RESTARTS


def test_px4_download_aborted_with_error_restarts_at_once_from_seq_0() -> None:
    """PX4 SITL: a late, reordered request made it answer ERROR ("Req. WP was unexpected")
    and drop the transfer; waiting for silence then cost seconds per abort."""
    op = DownloadOp(timing=TIMING, clock=FakeClock(), restart_on_error=True)
    op.start()
    assert op.receive(Count(3)) == [Request(0)]
    it = items(3)
    assert op.receive(Item(it[0])) == [Request(1)]
    assert op.receive(Ack(1)) == [RequestList(MissionType.MISSION)]
    assert op.receive(Count(3)) == [Request(0)]  # PX4 serves a new transfer only from 0
    for seq in range(3):
        op.receive(Item(it[seq]))
    assert op.state is OpState.DONE and op.error_restarts == 1


def test_leftover_error_after_an_upload_does_not_end_the_read_back() -> None:
    """ArduPilot answers items that arrive after its final ACK with ERROR."""
    op = DownloadOp(timing=TIMING, clock=FakeClock(), after_upload=True)
    op.start()
    assert op.receive(Ack(1)) == []
    assert op.receive(Count(1)) == [Request(0)]
    assert op.state is OpState.RUNNING and op.leftover_acks == 1
