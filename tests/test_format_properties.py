"""Property tests: any valid item list survives .plan and WPL round trips."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from mavmission.items import Mission, MissionItem
from mavmission.qgcplan import from_plan, to_plan
from mavmission.wpl import from_wpl, to_wpl

params = st.floats(allow_nan=True, allow_infinity=False, width=32)
lat_e7 = st.integers(-900_000_000, 900_000_000)
lon_e7 = st.integers(-1_800_000_000, 1_800_000_000)
commands = st.integers(0, 65535).filter(lambda c: c != 177)  # DO_JUMP needs a real target


@st.composite
def items(draw: st.DrawFn) -> MissionItem:
    frame = draw(st.sampled_from([2, 5, 6, 11]))
    global_frame = frame != 2
    return MissionItem(
        seq=0,
        frame=frame,
        command=draw(commands),
        autocontinue=draw(st.sampled_from([0, 1])),
        param1=draw(params),
        param2=draw(params),
        param3=draw(params),
        param4=draw(params),
        x=draw(lat_e7) if global_frame else draw(st.integers(-1000, 1000)),
        y=draw(lon_e7) if global_frame else draw(st.integers(-1000, 1000)),
        z=draw(st.floats(-1000, 10000, width=32)),
    )


@st.composite
def missions(draw: st.DrawFn) -> Mission:
    firmware = draw(st.sampled_from(["px4", "ardupilot"]))
    body = draw(st.lists(items(), max_size=8))
    home = (draw(lat_e7) / 1e7, draw(lon_e7) / 1e7, draw(st.floats(-400, 5000, width=32)))
    if firmware == "ardupilot":
        home_item = MissionItem(
            seq=0,
            frame=5,
            command=16,
            current=1,
            x=round(home[0] * 1e7),
            y=round(home[1] * 1e7),
            z=home[2],
        )
        body = [home_item, *body]
    return Mission(
        firmware=firmware, items=tuple(it.with_seq(i) for i, it in enumerate(body)), home=home
    )


@settings(max_examples=150, deadline=None)
@given(missions())
def test_plan_round_trip_keeps_every_field(mission: Mission) -> None:
    text = to_plan(mission)
    back = from_plan(text, "p.plan")
    assert to_plan(back) == text
    assert len(back.items) == len(mission.items)
    for a, b in zip(mission.items, back.items, strict=True):
        assert a.same_as(b, ignore_current=True), a.differences(b)


@settings(max_examples=150, deadline=None)
@given(missions())
def test_wpl_text_round_trip_is_byte_identical(mission: Mission) -> None:
    text = to_wpl(mission)
    back = from_wpl(text, "w.waypoints", firmware=mission.firmware)
    assert to_wpl(back) == text
    assert len(back.items) == len(mission.items)
    for a, b in zip(mission.items, back.items, strict=True):
        assert (a.seq, a.frame, a.command, a.x, a.y, a.autocontinue) == (
            b.seq,
            b.frame,
            b.command,
            b.x,
            b.y,
            b.autocontinue,
        )
