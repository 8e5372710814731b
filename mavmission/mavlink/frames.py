"""Hand-rolled MAVLink 2 framing for the few messages on the hot path of a mission upload.

An upload is a ping-pong (the vehicle requests, we answer), so every microsecond the ground
station spends per item adds to the transfer time. pymavlink's generic pack and parse cost
tens of microseconds per message in Python; the functions here do the same job for one
unsigned MAVLink 2 frame with two ``struct`` calls and one CRC. They take message ids, CRC
extras and field layouts from the pymavlink message classes they are given (so they follow
the dialect) and use pymavlink's own ``x25crc`` (the C ``fastcrc`` when it is installed,
which pymavlink depends on). Output is byte-identical to pymavlink's ``pack``. Anything
unusual (MAVLink 1, signed frames, several frames in one datagram, unknown messages, longer
payloads from a newer dialect, a bad CRC) is not handled here: callers fall back to
pymavlink's parser, which also counts the bad frames.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable
from typing import Any

from pymavlink.generator import mavcrc

__all__ = [
    "HEADER_LEN",
    "STX_V2",
    "SingleFrameParser",
    "crc_of",
    "encode",
    "encode_prepared",
    "item_int_payload",
    "prepare",
]

STX_V2 = 0xFD
#: Bytes before the payload: STX, len, incompat, compat, seq, sysid, compid, msgid (3).
HEADER_LEN = 10
_CRC_LEN = 2
#: The header after STX, which the CRC covers.
_HEAD = struct.Struct("<BBBBBBHB")
_CRC = struct.Struct("<H")
#: MISSION_ITEM_INT's wire order (largest fields first, as MAVLink sorts them).
_ITEM_INT = struct.Struct("<ffffiifHHBBBBBB")
#: fastcrc's C CRC-16/MCRF4XX as pymavlink imports it; None when fastcrc is missing.
_mcrf4xx = getattr(mavcrc, "mcrf4xx", None)


def crc_of(head: bytes, tail: bytes) -> int:
    """X.25 CRC (CRC-16/MCRF4XX) of ``head + tail``, as MAVLink computes it."""
    if _mcrf4xx is not None:
        return int(_mcrf4xx(tail, _mcrf4xx(head, 0xFFFF)))
    crc = mavcrc.x25crc(head)
    crc.accumulate(tail)
    return int(crc.crc)


def prepare(crc_extra: int, payload: bytes) -> tuple[bytes, bytes]:
    """``(body, tail)`` for :func:`encode_prepared`: the payload with its trailing zero
    bytes trimmed (at least one byte stays, as pymavlink does), and body + CRC extra."""
    body = payload.rstrip(b"\x00") or payload[:1]
    return body, body + bytes((crc_extra,))


def encode_prepared(
    msgid: int, body: bytes, tail: bytes, seq: int, sysid: int, compid: int
) -> bytes:
    """One unsigned MAVLink 2 frame from a :func:`prepare` result (pack once, send often)."""
    head = _HEAD.pack(len(body), 0, 0, seq, sysid, compid, msgid & 0xFFFF, msgid >> 16)
    return b"\xfd" + head + body + _CRC.pack(crc_of(head, tail))


def encode(msgid: int, crc_extra: int, payload: bytes, seq: int, sysid: int, compid: int) -> bytes:
    """One unsigned MAVLink 2 frame, byte-identical to pymavlink's ``pack``."""
    return encode_prepared(msgid, *prepare(crc_extra, payload), seq, sysid, compid)


def item_int_payload(item: Any, target_system: int, target_component: int) -> bytes:
    """MISSION_ITEM_INT's full payload for a :class:`~mavmission.mission.items.MissionItem`."""
    return _ITEM_INT.pack(
        item.param1,
        item.param2,
        item.param3,
        item.param4,
        item.x,
        item.y,
        item.z,
        item.seq,
        item.command,
        target_system,
        target_component,
        item.frame,
        item.current,
        item.autocontinue,
        item.mission_type,
    )


class SingleFrameParser:
    """Decodes a datagram that is exactly one good unsigned MAVLink 2 frame of one of
    ``classes`` (pymavlink message classes); :meth:`parse` says None to anything else."""

    def __init__(self, classes: Iterable[Any]) -> None:
        self._known: dict[int, tuple[bytes, struct.Struct, int]] = {
            cls.id: (bytes((cls.crc_extra,)), cls.unpacker, cls.unpacker.size) for cls in classes
        }

    def parse(self, data: bytes) -> tuple[int, int, int, tuple[Any, ...]] | None:
        """``(sysid, compid, msgid, fields)``, fields in the class's wire order
        (``ordered_fieldnames``); a payload shortened by MAVLink 2's zero trimming is
        padded back, as pymavlink does."""
        n = len(data)
        if n < HEADER_LEN + _CRC_LEN or data[0] != STX_V2 or data[2] != 0:
            return None  # too short, MAVLink 1, or incompat flags (signed)
        plen = data[1]
        if n != HEADER_LEN + plen + _CRC_LEN:
            return None  # truncated, or more than one frame
        msgid = data[7] | data[8] << 8 | data[9] << 16
        spec = self._known.get(msgid)
        if spec is None:
            return None
        extra, unpacker, size = spec
        if plen > size:
            return None  # a newer dialect's extension fields: pymavlink's business
        end = HEADER_LEN + plen
        if crc_of(data[1:end], extra) != data[end] | data[end + 1] << 8:
            return None
        payload = data[HEADER_LEN:end]
        if plen < size:
            payload += bytes(size - plen)
        return data[5], data[6], msgid, unpacker.unpack(payload)
