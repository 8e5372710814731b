"""Property tests: valid item lists survive .plan and WPL round trips; mutated files either
parse or fail with a MissionFileError naming the file (never another exception)."""

from __future__ import annotations

import contextlib
import json
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mavmission.errors import MissionFileError
from mavmission.files.missionfile import render_mission
from mavmission.files.qgcplan import from_plan, to_plan
from mavmission.files.wpl import from_wpl, to_wpl
from mavmission.mission.items import Mission, MissionItem
from tests.missionkit import mission_for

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


# --------------------------------------------------------------------------- fuzzing

_GOOD = json.loads(to_plan(mission_for("ardupilot-orchard", "ardupilot", fence=True)))
_GOOD_WPL = to_wpl(mission_for("ardupilot-orchard", "ardupilot", fence=False))

json_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(2**40), 2**40)
    | st.floats(allow_nan=False)
    | st.text(max_size=5),
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=4), inner, max_size=3)
    ),
    max_leaves=8,
)


def _paths(node: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [prefix]
    if isinstance(node, dict):
        for k, v in node.items():
            out.extend(_paths(v, (*prefix, k)))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out.extend(_paths(v, (*prefix, i)))
    return out


_ALL_PATHS = _paths(_GOOD)[1:]


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(_ALL_PATHS), json_values, st.booleans())
def test_mutated_plans_parse_or_fail_cleanly(
    path: tuple[Any, ...], value: Any, delete: bool
) -> None:
    doc = json.loads(json.dumps(_GOOD))
    node = doc
    for key in path[:-1]:
        node = node[key]
    if delete:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    try:
        from_plan(json.dumps(doc), "fuzz.plan")
    except MissionFileError as exc:
        assert str(exc).startswith("fuzz.plan")


# Other tools' files (tests/corpus): surveys, terrain modes, version-1 sections, old items.
_CORPUS = Path(__file__).resolve().parent / "corpus"
_FOREIGN_PLANS = {
    name: json.loads((_CORPUS / name).read_text(encoding="utf-8"))
    for name in (
        "mavsdk/qgroundcontrol_sample_with_survey.plan",
        "handwritten/corridor-scan.plan",
        "qgroundcontrol/PX4SITL-PX4-MultiRotor.plan",
        "handwritten/plan-v1-geofence-rally.plan",
        "qgroundcontrol/SectionTest.plan",
        "qgroundcontrol/OldFileFormat.mission",
        "teams/uci-uav-forge-mission.plan",
    )
}
_FOREIGN_PATHS = [(name, p) for name, doc in _FOREIGN_PLANS.items() for p in _paths(doc)[1:]]
_FOREIGN_WPLS = [
    (_CORPUS / name).read_text(encoding="utf-8")
    for name in (
        "ardupilot-shape/space-separated-spline.txt",
        "ardupilot-shape/seq-gap.txt",
        "ardupilot-shape/fence-list.txt",
        "ardupilot-shape/fence-legacy-latlon.txt",
        "ardupilot-shape/rally-legacy.txt",
        "ardupilot-shape/home-frame3-comments.txt",
        "mavsdk/mission_planner_sample.txt",
        "handwritten/qgc-wpl-120.txt",
    )
]


def _written_or_refused(mission: Mission) -> None:
    """Whatever was read can be written, or is refused with a MissionFileError."""
    for suffix in (".plan", ".waypoints"):
        with contextlib.suppress(MissionFileError):
            render_mission(f"out{suffix}", mission)


@settings(max_examples=400, deadline=None)
@given(st.sampled_from(_FOREIGN_PATHS), json_values, st.booleans())
def test_mutated_foreign_plans_parse_or_fail_cleanly(
    where: tuple[str, tuple[Any, ...]], value: Any, delete: bool
) -> None:
    name, path = where
    doc = json.loads(json.dumps(_FOREIGN_PLANS[name]))
    node = doc
    for key in path[:-1]:
        node = node[key]
    if delete:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    try:
        mission = from_plan(json.dumps(doc), "fuzz.plan")
    except MissionFileError as exc:
        assert str(exc).startswith("fuzz.plan")
        return
    _written_or_refused(mission)


@settings(max_examples=400, deadline=None)
@given(
    st.sampled_from(range(len(_FOREIGN_WPLS))),
    st.integers(0, 12),
    st.integers(0, 13),
    st.text(alphabet="0123456789.-+eEnaifRALY \t#x", max_size=10),
    st.sampled_from(["\n", "\r\n"]),
)
def test_mutated_foreign_wpls_parse_or_fail_cleanly(
    which: int, line: int, column: int, value: str, newline: str
) -> None:
    lines = _FOREIGN_WPLS[which].replace("\r\n", "\n").split("\n")
    line = min(line, len(lines) - 1)
    cols = lines[line].split()
    if cols:
        cols[min(column, len(cols) - 1)] = value
    else:
        cols = [value]
    lines[line] = "\t".join(cols)
    try:
        mission = from_wpl(newline.join(lines), "fuzz.txt", firmware="ardupilot")
    except MissionFileError as exc:
        assert str(exc).startswith("fuzz.txt")
        return
    _written_or_refused(mission)
    with contextlib.suppress(MissionFileError):
        from_wpl(newline.join(lines), "fuzz.txt", firmware="px4")


@settings(max_examples=300, deadline=None)
@given(
    st.integers(0, 7), st.integers(0, 12), st.text(alphabet="0123456789.-+eEnaif \t#x", max_size=8)
)
def test_mutated_wpl_parse_or_fail_cleanly(line: int, column: int, value: str) -> None:
    lines = _GOOD_WPL.split("\n")
    cols = lines[line].split("\t")
    cols[min(column, len(cols) - 1)] = value
    lines[line] = "\t".join(cols)
    try:
        from_wpl("\n".join(lines), "fuzz.waypoints")
    except MissionFileError as exc:
        assert str(exc).startswith("fuzz.waypoints")


@pytest.mark.parametrize("cut", range(0, len(_GOOD_WPL), 37))
def test_truncated_wpl_parses_or_fails_cleanly(cut: int) -> None:
    with contextlib.suppress(MissionFileError):
        from_wpl(_GOOD_WPL[:cut], "cut.waypoints")
