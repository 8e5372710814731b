"""Our MAV_CMD / MAV_FRAME / MAV_AUTOPILOT values equal pymavlink's generated constants."""

from __future__ import annotations

import pytest
from pymavlink import mavutil

from mavmission.mission.mavlink_enums import (
    MavAutopilot,
    MavCmd,
    MavFrame,
    MavType,
    command_name,
    file_frame,
    frame_name,
    wire_frame,
)

M = mavutil.mavlink


@pytest.mark.parametrize(
    ("enum", "prefix"),
    [
        (MavCmd, "MAV_CMD_"),
        (MavFrame, "MAV_FRAME_"),
        (MavAutopilot, "MAV_AUTOPILOT_"),
        (MavType, "MAV_TYPE_"),
    ],
)
def test_values_equal_pymavlink(enum: type, prefix: str) -> None:
    for member in enum:  # type: ignore[attr-defined]
        assert getattr(M, prefix + member.name) == member.value, member


def test_names_for_show() -> None:
    assert command_name(16) == "NAV_WAYPOINT"
    assert command_name(31999) == "MAV_CMD 31999"
    assert frame_name(6) == "GLOBAL_RELATIVE_ALT_INT"
    assert frame_name(99) == "MAV_FRAME 99"


def test_file_and_wire_frames_are_inverse_twins() -> None:
    assert [file_frame(f) for f in (5, 6, 11, 2, 0, 3)] == [0, 3, 10, 2, 0, 3]
    assert [wire_frame(f) for f in (0, 3, 10, 2, 5)] == [5, 6, 11, 2, 5]
    for f in MavFrame:
        assert file_frame(wire_frame(f)) == file_frame(f)
