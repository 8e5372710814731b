"""What an autopilot keeps of a mission item: the item a download returns for one we sent.

Neither ArduPilot nor PX4 stores MISSION_ITEM_INT as it arrives. Each packs a command into
its own storage form and re-emits it on download, so a read-back differs from the upload in
ways that are not errors: frames are mapped, unused and unsupported parameters come back 0,
integer parameters are truncated, NaN becomes a number, ``current`` and ``autocontinue`` are
the vehicle's. :func:`readback` models that, command by command, from what ArduCopter SITL
(4.7.0-dev, ``AP_Mission::mavlink_int_to_mission_cmd`` / ``mission_cmd_to_mavlink_int``) and
PX4 SITL (1.19.0-dev, ``MavlinkMissionManager::parse_mavlink_mission_item`` /
``format_mavlink_mission_item``) were observed to do (docs/protocol.md has the table). It is
used in both directions: read-back verification compares ``readback(sent)`` with what came
back, and the fake autopilot's flavours store and re-emit items through it, so that CI sees
what the real vehicles do.

:func:`dropped_settings` names the values a user set that the vehicle will not keep (the
acceptance radius on ArduCopter, the takeoff pitch on PX4): verification accepts them, the
upload warns once.

Commands the tables do not know keep their parameters (float32), with the flavour's frame and
flag rules; a vehicle that changes them fails verification, which is the safe side.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable, Sequence
from dataclasses import replace

from mavmission.mission.items import MissionItem, MissionType

__all__ = [
    "ARDUPILOT_POSITIONAL",
    "PX4_POSITIONAL",
    "dropped_settings",
    "readback",
    "same_readback",
]

FIRMWARES = ("ardupilot", "px4")

#: Commands ArduPilot stores with a location (frame and x/y/z kept, frame mapped).
ARDUPILOT_POSITIONAL = frozenset({16, 17, 18, 19, 21, 22, 30, 31, 82, 84, 85, 179, 189, 195, 201})
#: Commands PX4 accepts in a global frame (then 0 -> 5 and 3 -> 6); all others need frame 2.
PX4_POSITIONAL = frozenset({16, 17, 19, 21, 22, 31, 84, 85, 195})

Rule = Callable[[float], float]


def _f32(value: float) -> float:
    return float(struct.unpack("<f", struct.pack("<f", value))[0])


def _trunc(value: float) -> int:
    return 0 if not math.isfinite(value) else int(value)


def _wrap(bits: int, signed: bool) -> Rule:
    """C's float -> integer storage as observed: truncated toward 0, then wrapped."""
    mod = 1 << bits

    def rule(value: float) -> float:
        n = _trunc(value) % mod
        if signed and n >= mod // 2:
            n -= mod
        return float(n)

    return rule


KEEP: Rule = _f32
U8, I8, U16, I16 = _wrap(8, False), _wrap(8, True), _wrap(16, False), _wrap(16, True)


def _zero(_v: float) -> float:
    return 0.0


def _int(value: float) -> float:
    return float(_trunc(value))


def _one_unless_negative(value: float) -> float:
    """ArduPilot's direction flags: stored as ``ccw = value < 0``, read back as -1 / +1."""
    return -1.0 if value < 0 else 1.0


def _bool(value: float) -> float:
    return 1.0 if value > 0 else 0.0


def _bool_nonzero(value: float) -> float:
    return 1.0 if math.isfinite(value) and value != 0 else 0.0


def _u8_capped(value: float) -> float:
    n = _trunc(value)
    return float(min(n, 255) if n >= 0 else n % 256)


def _loiter_radius(value: float) -> float:
    """LOITER_TURNS radius: one byte, in units of 10 m above 255 m; sign kept."""
    n = abs(_trunc(value))
    kept = n if n <= 255 else min(n // 10, 255) * 10
    return float(-kept if value < 0 else kept)


def _px4_yaw(value: float) -> float:
    """Yaw in degrees, wrapped into [0, 360) (PX4 stores radians; NaN stays NaN)."""
    if math.isnan(value):
        return value
    return _f32(value % 360.0) if math.isfinite(value) else 0.0


def _nan_to_zero(rule: Rule) -> Rule:
    def wrapped(value: float) -> float:
        return 0.0 if math.isnan(value) else rule(value)

    return wrapped


Z = _zero
#: ArduCopter: param rules by command (p1, p2, p3, p4). Missing: keep all four.
_AP_PARAMS: dict[int, tuple[Rule, Rule, Rule, Rule]] = {
    16: (U16, Z, Z, Z),  # hold s; acceptance radius and yaw dropped (Copter)
    17: (Z, Z, _int, Z),
    18: (_u8_capped, Z, _loiter_radius, _bool_nonzero),
    19: (U16, Z, _one_unless_negative, _bool_nonzero),
    20: (Z, Z, Z, Z),
    21: (U16, Z, Z, _one_unless_negative),
    22: (U16, Z, Z, Z),  # pitch kept, yaw dropped
    30: (U16, Z, Z, Z),
    31: (Z, _int, Z, _bool_nonzero),
    82: (U16, Z, Z, Z),
    84: (Z, Z, Z, Z),
    85: (U16, Z, Z, Z),
    93: (KEEP, I8, I8, I8),
    112: (KEEP, Z, Z, Z),
    114: (KEEP, Z, Z, Z),
    115: (KEEP, KEEP, I8, U8),
    177: (U16, I16, Z, Z),
    178: (U8, KEEP, KEEP, Z),
    179: (U16, Z, Z, Z),
    181: (U8, U8, Z, Z),
    183: (U8, U16, Z, Z),
    189: (Z, Z, Z, Z),
    195: (U16, Z, Z, Z),
    197: (U16, Z, Z, Z),
    201: (U16, Z, Z, Z),
    205: (KEEP, KEEP, KEEP, Z),
    206: (KEEP, Z, U8, Z),
    211: (U8, U8, Z, Z),
    3000: (U8, Z, Z, Z),
}

_N0 = _nan_to_zero(KEEP)  # a reserved parameter: PX4 refuses non-zero, NaN reads back 0
_YAW = _px4_yaw
#: PX4: param rules by command. Missing: keep all four (frame-2 commands keep params[0..3]).
_PX4_PARAMS: dict[int, tuple[Rule, Rule, Rule, Rule]] = {
    16: (KEEP, KEEP, _N0, _YAW),
    17: (_N0, _N0, KEEP, _YAW),
    19: (KEEP, _bool, KEEP, _bool),
    20: (_N0, _N0, _N0, _N0),
    21: (KEEP, _nan_to_zero(U16), _N0, _YAW),
    22: (Z, _N0, _N0, _YAW),  # the pitch is not stored
    31: (_bool, KEEP, _N0, _bool),
    84: (_N0, _N0, _N0, _YAW),
    85: (_N0, _N0, Z, _YAW),
    112: (KEEP, _N0, _N0, _N0),
    177: (_int, _nan_to_zero(U16), _N0, _N0),
    178: (KEEP, KEEP, KEEP, _N0),
    189: (_N0, _N0, _N0, _N0),
    195: (_N0, _N0, _N0, _N0),
    197: (KEEP, _N0, _N0, _N0),
    211: (KEEP, KEEP, _N0, _N0),
    3000: (KEEP, KEEP, _N0, _N0),
}

_AP_FRAMES = {0: 0, 2: 0, 5: 0, 3: 3, 6: 3, 10: 10, 11: 10}
_PX4_FRAMES = {0: 5, 3: 6}
_MOUNT_CONTROL = 205
_PX4_FLOAT_XY = frozenset({179, 189})  # DO_SET_HOME, DO_LAND_START: x/y through a float


def _ap_z(z: float) -> float:
    """ArduPilot stores an altitude as int32 centimetres (``packet.z * 100.0f``, truncated)."""
    cm = _f32(_f32(z) * _f32(100.0))
    return _f32(_trunc(cm) / 100.0)


_F32 = struct.Struct("<4f")


def _f32x4(a: float, b: float, c: float, d: float) -> tuple[float, float, float, float]:
    out: tuple[float, float, float, float] = _F32.unpack(_F32.pack(a, b, c, d))
    return out


def _item(
    item: MissionItem,
    frame: int,
    autocontinue: int,
    params: tuple[float, float, float, float],
    x: int,
    y: int,
    z: float,
) -> MissionItem:
    """One construction (``replace`` costs several times as much; downloads call this)."""
    p1, p2, p3, p4 = _f32x4(*params)
    return MissionItem(
        seq=item.seq,
        frame=frame,
        command=item.command,
        current=0,
        autocontinue=autocontinue,
        param1=p1,
        param2=p2,
        param3=p3,
        param4=p4,
        x=x,
        y=y,
        z=z,
        mission_type=item.mission_type,
    )


def _apply(
    rules: Sequence[Rule] | None, p: tuple[float, float, float, float]
) -> tuple[float, float, float, float]:
    if rules is None:
        return p
    return (rules[0](p[0]), rules[1](p[1]), rules[2](p[2]), rules[3](p[3]))


_NO_PARAMS = (0.0, 0.0, 0.0, 0.0)


def _ardupilot(item: MissionItem) -> MissionItem:
    if item.mission_type == MissionType.FENCE:
        return _item(item, 0, 0, (item.param1, 0.0, 0.0, 0.0), item.x, item.y, 0.0)
    if item.mission_type == MissionType.RALLY:
        frame = _AP_FRAMES.get(item.frame, item.frame)
        z = float(_trunc(_f32(item.z)))  # int16 metres
        return _item(item, frame, 0, _NO_PARAMS, item.x, item.y, z)
    params = _apply(_AP_PARAMS.get(item.command), item.params)
    if item.command in ARDUPILOT_POSITIONAL:
        frame = _AP_FRAMES.get(item.frame, item.frame)
        return _item(item, frame, 1, params, item.x, item.y, _ap_z(item.z))
    z = 2.0 if item.command == _MOUNT_CONTROL else 0.0
    return _item(item, 0, 1, params, 0, 0, z)


def _px4(item: MissionItem) -> MissionItem:
    z = _f32(item.z)
    if item.mission_type == MissionType.FENCE:
        return _item(item, 5, 0, (item.param1, 0.0, 0.0, 0.0), item.x, item.y, z)
    if item.mission_type == MissionType.RALLY:
        frame = _PX4_FRAMES.get(item.frame, item.frame)
        return _item(item, frame, item.autocontinue, _NO_PARAMS, item.x, item.y, z)
    params = _apply(_PX4_PARAMS.get(item.command), item.params)
    frame, x, y = item.frame, item.x, item.y
    if item.command in PX4_POSITIONAL:
        frame = _PX4_FRAMES.get(frame, frame)
    elif item.command in _PX4_FLOAT_XY:
        x, y = round(_f32(float(x))), round(_f32(float(y)))
    return _item(item, frame, item.autocontinue, params, x, y, z)


def readback(item: MissionItem, firmware: str) -> MissionItem:
    """The item ``firmware``'s autopilot returns on download after storing ``item``.

    ``current`` is always 0 here: it is vehicle state (the current item), never compared.
    ArduPilot's seq 0 of the mission is home, which the vehicle replaces: callers skip it.
    """
    if firmware == "ardupilot":
        return _ardupilot(item)
    if firmware == "px4":
        return _px4(item)
    raise ValueError(f"firmware must be one of {FIRMWARES}, got {firmware!r}")


def _canon(item: MissionItem, firmware: str) -> MissionItem:
    """Rounding that no model reproduces bit for bit: PX4's yaw goes through radians."""
    if firmware != "px4" or item.mission_type != MissionType.MISSION:
        return replace(item, current=0)
    rules = _PX4_PARAMS.get(item.command)
    if rules is None or rules[3] is not _YAW or math.isnan(item.param4):
        return replace(item, current=0)
    return replace(item, current=0, param4=round(item.param4 % 360.0, 3) % 360.0)


def same_readback(sent: MissionItem, got: MissionItem, firmware: str) -> list[str]:
    """Differences between what ``firmware`` should hold for ``sent`` and ``got``; [] if equal."""
    expected = _canon(readback(sent, firmware), firmware)
    return expected.differences(_canon(replace(got, z=_f32(got.z)), firmware))


#: Human names of parameters that users set and a vehicle may drop.
_PARAM_NAMES = {
    (16, 2): "acceptance radius",
    (16, 4): "yaw",
    (16, 3): "pass radius",
    (22, 1): "pitch",
    (22, 4): "yaw",
    (21, 4): "yaw",
    (17, 4): "yaw",
    (85, 3): "approach altitude",
    (31, 1): "heading required",
}


def dropped_settings(
    items: Sequence[MissionItem], firmware: str, *, command_name: Callable[[int], str] = str
) -> list[str]:
    """One line per (command, parameter) whose user-set value the vehicle stores as 0.

    A value the vehicle drops is not an upload error (verification accepts it), but the
    pilot should know that it will not be used. NaN and 0 mean "unset" and are not reported.
    """
    seen: dict[tuple[int, int], list[MissionItem]] = {}
    for item in items:
        if firmware == "ardupilot" and item.seq == 0 and item.mission_type == MissionType.MISSION:
            continue  # home, replaced by the vehicle
        kept = readback(item, firmware)
        for index, (sent, got) in enumerate(zip(item.params, kept.params, strict=True), start=1):
            if math.isfinite(sent) and sent != 0.0 and got == 0.0:
                seen.setdefault((item.command, index), []).append(item)
    who = {"ardupilot": "ArduPilot", "px4": "PX4"}[firmware]
    out = []
    for (command, index), hit in seen.items():
        name = _PARAM_NAMES.get((command, index))
        what = f"param{index} ({name})" if name else f"param{index}"
        values = sorted({it.params[index - 1] for it in hit})
        shown = ", ".join(f"{v:g}" for v in values[:3]) + (", ..." if len(values) > 3 else "")
        out.append(
            f"{who} does not store {command_name(command)} {what} = {shown} "
            f"({len(hit)} item{'s' if len(hit) != 1 else ''}): it reads back 0 and the "
            "vehicle uses its own setting instead"
        )
    return out
