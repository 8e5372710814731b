"""The MAV_CMD, MAV_FRAME and MAV_AUTOPILOT values mavmission writes or reads, with names.

Kept free of pymavlink so that file formats do not need a MAVLink stack; a test checks
every value against pymavlink's generated ``mavutil.mavlink`` constants.
"""

from __future__ import annotations

from enum import IntEnum

__all__ = [
    "ALTITUDE_COMMANDS",
    "FILE_FRAMES",
    "GLOBAL_FRAMES",
    "MavAutopilot",
    "MavCmd",
    "MavFrame",
    "MavType",
    "command_name",
    "file_frame",
    "frame_name",
    "wire_frame",
]


class MavCmd(IntEnum):
    """MAV_CMD values (common.xml) that missions commonly contain."""

    NAV_WAYPOINT = 16
    NAV_LOITER_UNLIM = 17
    NAV_LOITER_TURNS = 18
    NAV_LOITER_TIME = 19
    NAV_RETURN_TO_LAUNCH = 20
    NAV_LAND = 21
    NAV_TAKEOFF = 22
    NAV_LOITER_TO_ALT = 31
    NAV_SPLINE_WAYPOINT = 82
    NAV_VTOL_TAKEOFF = 84
    NAV_VTOL_LAND = 85
    NAV_DELAY = 93
    CONDITION_DELAY = 112
    CONDITION_DISTANCE = 114
    CONDITION_YAW = 115
    DO_JUMP = 177
    DO_CHANGE_SPEED = 178
    DO_SET_HOME = 179
    DO_SET_RELAY = 181
    DO_SET_SERVO = 183
    DO_LAND_START = 189
    DO_SET_ROI_LOCATION = 195
    DO_SET_ROI_NONE = 197
    DO_SET_ROI = 201
    DO_DIGICAM_CONTROL = 203
    DO_MOUNT_CONTROL = 205
    DO_SET_CAM_TRIGG_DIST = 206
    DO_FENCE_ENABLE = 207
    DO_GIMBAL_MANAGER_PITCHYAW = 1000
    IMAGE_START_CAPTURE = 2000
    IMAGE_STOP_CAPTURE = 2001
    VIDEO_START_CAPTURE = 2500
    VIDEO_STOP_CAPTURE = 2501
    DO_VTOL_TRANSITION = 3000
    NAV_FENCE_RETURN_POINT = 5000
    NAV_FENCE_POLYGON_VERTEX_INCLUSION = 5001
    NAV_FENCE_POLYGON_VERTEX_EXCLUSION = 5002
    NAV_FENCE_CIRCLE_INCLUSION = 5003
    NAV_FENCE_CIRCLE_EXCLUSION = 5004
    NAV_RALLY_POINT = 5100


class MavFrame(IntEnum):
    """MAV_FRAME values a mission item can carry."""

    GLOBAL = 0
    LOCAL_NED = 1
    MISSION = 2
    GLOBAL_RELATIVE_ALT = 3
    LOCAL_ENU = 4
    GLOBAL_INT = 5
    GLOBAL_RELATIVE_ALT_INT = 6
    GLOBAL_TERRAIN_ALT = 10
    GLOBAL_TERRAIN_ALT_INT = 11


class MavAutopilot(IntEnum):
    """MAV_AUTOPILOT values used as ``firmwareType`` in .plan files."""

    GENERIC = 0
    ARDUPILOTMEGA = 3
    PX4 = 12


class MavType(IntEnum):
    """MAV_TYPE: the vehicle class QGroundControl plans for (``vehicleType``)."""

    FIXED_WING = 1
    QUADROTOR = 2
    GROUND_ROVER = 10


#: Frames whose x/y are latitude/longitude (degE7 on the wire).
GLOBAL_FRAMES = frozenset(
    {
        MavFrame.GLOBAL,
        MavFrame.GLOBAL_RELATIVE_ALT,
        MavFrame.GLOBAL_INT,
        MavFrame.GLOBAL_RELATIVE_ALT_INT,
        MavFrame.GLOBAL_TERRAIN_ALT,
        MavFrame.GLOBAL_TERRAIN_ALT_INT,
    }
)

#: Frames a mission file may contain (files use the non-INT twins, see :func:`file_frame`).
FILE_FRAMES = GLOBAL_FRAMES | {MavFrame.MISSION}

#: Commands whose param7 / z is an altitude (QGC writes the AltitudeMode trio for these).
ALTITUDE_COMMANDS = frozenset(
    {
        MavCmd.NAV_WAYPOINT,
        MavCmd.NAV_LOITER_UNLIM,
        MavCmd.NAV_LOITER_TURNS,
        MavCmd.NAV_LOITER_TIME,
        MavCmd.NAV_LAND,
        MavCmd.NAV_TAKEOFF,
        MavCmd.NAV_LOITER_TO_ALT,
        MavCmd.NAV_SPLINE_WAYPOINT,
        MavCmd.NAV_VTOL_TAKEOFF,
        MavCmd.NAV_VTOL_LAND,
    }
)

_TO_FILE: dict[int, int] = {
    MavFrame.GLOBAL_INT: MavFrame.GLOBAL,
    MavFrame.GLOBAL_RELATIVE_ALT_INT: MavFrame.GLOBAL_RELATIVE_ALT,
    MavFrame.GLOBAL_TERRAIN_ALT_INT: MavFrame.GLOBAL_TERRAIN_ALT,
}
_TO_WIRE: dict[int, int] = {v: k for k, v in _TO_FILE.items()}


def file_frame(frame: int) -> int:
    """The frame as QGroundControl and Mission Planner write it in files (5->0, 6->3, 11->10).

    QGC edits only frames 0/3/10 and treats any other global frame as absolute altitude when
    a file has no ``AltitudeMode`` (mavlink/qgroundcontrol#10596), so files get non-INT frames.
    """
    return int(_TO_FILE.get(frame, frame))


def wire_frame(frame: int) -> int:
    """The frame mavmission sends in MISSION_ITEM_INT (0->5, 3->6, 10->11; others unchanged)."""
    return int(_TO_WIRE.get(frame, frame))


def command_name(command: int) -> str:
    """``NAV_WAYPOINT`` for 16; ``MAV_CMD 31000`` for commands not listed in :class:`MavCmd`."""
    try:
        return MavCmd(command).name
    except ValueError:
        return f"MAV_CMD {command}"


def frame_name(frame: int) -> str:
    """``GLOBAL_RELATIVE_ALT_INT`` for 6; ``MAV_FRAME 8`` for frames not in :class:`MavFrame`."""
    try:
        return MavFrame(frame).name
    except ValueError:
        return f"MAV_FRAME {frame}"
