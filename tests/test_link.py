"""Connection strings, signing keys, heartbeats and verification of the client transport."""

from __future__ import annotations

import hashlib
import socket
import sys
import threading
from pathlib import Path

import pytest

from mavmission.cli import main
from mavmission.errors import ConnectionStringError, HeartbeatTimeout, InputError
from mavmission.mavlink.connection import connect
from mavmission.mavlink.signing import load_signing_key
from mavmission.mavlink.transfers import compare_lists
from mavmission.mavlink.url import parse_url
from mavmission.mission.items import MissionItem


@pytest.mark.parametrize(
    ("url", "kind", "target"),
    [
        ("udp:127.0.0.1:14550", "udpin", "udpin:127.0.0.1:14550"),
        ("udpin:0.0.0.0:14550", "udpin", "udpin:0.0.0.0:14550"),
        ("udpout:10.0.0.2:14555", "udpout", "udpout:10.0.0.2:14555"),
        ("tcp:127.0.0.1:5760", "tcp", "tcp:127.0.0.1:5760"),
        ("tcpin:0.0.0.0:5760", "tcpin", "tcpin:0.0.0.0:5760"),
        ("/dev/ttyACM0", "serial", "/dev/ttyACM0"),
        ("/dev/ttyUSB0,921600", "serial", "/dev/ttyUSB0"),
        ("COM3,57600", "serial", "COM3"),
    ],
)
def test_connection_strings_as_pymavlink_users_know_them(url: str, kind: str, target: str) -> None:
    ep = parse_url(url)
    assert ep.kind == kind
    assert ep.pymavlink == target


@pytest.mark.parametrize(
    ("url", "words"),
    [
        ("", "empty"),
        ("udp://127.0.0.1:14550", "did you mean udpin:127.0.0.1:14550"),
        ("udpin:127.0.0.1", "needs HOST:PORT"),
        ("udpout:127.0.0.1:99999", "port must be a number 1-65535"),
        ("tcp:host:abc", "port must be a number"),
        ("serial:/dev/ttyUSB0", "unknown scheme 'serial'"),
        ("/dev/ttyUSB0,fast", "baud rate must be a positive number"),
        ("ttyUSB0", "neither a known scheme nor a serial device"),
    ],
)
def test_bad_connection_strings_say_what_is_wrong(url: str, words: str) -> None:
    with pytest.raises(ConnectionStringError, match="connection string") as info:
        parse_url(url)
    assert words in str(info.value)


def test_cli_bad_url_exits_2_without_traceback(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["clear", "udp//nothing"]) == 2
    err = capsys.readouterr().err
    assert "mavmission: error: connection string" in err
    assert "Traceback" not in err


def test_signing_key_hex_and_passphrase(tmp_path: Path) -> None:
    hexkey = tmp_path / "hex.key"
    hexkey.write_text("ab" * 32 + "\n")
    assert load_signing_key(hexkey) == bytes([0xAB]) * 32
    phrase = tmp_path / "phrase.key"
    phrase.write_text("correct horse battery staple\n")
    assert load_signing_key(phrase) == hashlib.sha256(b"correct horse battery staple").digest()


def test_signing_key_missing_or_empty_is_input_error(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="cannot read"):
        load_signing_key(tmp_path / "nope.key")
    empty = tmp_path / "empty.key"
    empty.write_text("  \n")
    with pytest.raises(InputError, match="empty"):
        load_signing_key(empty)


def test_heartbeat_timeout_names_url_and_what_was_heard(udp_peer: socket.socket) -> None:
    port = udp_peer.getsockname()[1]
    with (
        pytest.raises(HeartbeatTimeout) as info,
        connect(f"udpout:127.0.0.1:{port}", heartbeat_timeout_s=0.3),
    ):
        pass
    text = str(info.value)
    assert f"udpout:127.0.0.1:{port}" in text
    assert "heard nothing" in text
    # and we did announce ourselves as a GCS first
    data, _ = udp_peer.recvfrom(1024)
    assert data[0] == 0xFD  # MAVLink 2


def test_garbage_and_ground_station_heartbeats_are_survived_and_reported(
    udp_peer: socket.socket,
) -> None:
    from pymavlink.dialects.v20 import common as mavlink2

    port = udp_peer.getsockname()[1]
    other_gcs = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
    stop = threading.Event()

    def babble() -> None:
        _, addr = udp_peer.recvfrom(1024)  # our first heartbeat tells where we are
        hb = other_gcs.heartbeat_encode(6, 8, 0, 0, 4).pack(other_gcs)
        while not stop.is_set():
            for junk in (b"\xfd\x09garbage", b"\x00" * 300, hb[:7], hb):
                udp_peer.sendto(junk, addr)
            stop.wait(0.02)

    t = threading.Thread(target=babble, daemon=True)
    t.start()
    try:
        with (
            pytest.raises(HeartbeatTimeout) as info,
            connect(f"udpout:127.0.0.1:{port}", heartbeat_timeout_s=0.5),
        ):
            pass
    finally:
        stop.set()
        t.join(5)
    assert "HEARTBEAT from system 255 component 190" in str(info.value)


def test_cli_heartbeat_timeout_exits_4(udp_peer: socket.socket) -> None:
    port = udp_peer.getsockname()[1]
    import subprocess

    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "mavmission",
            "clear",
            f"udpout:127.0.0.1:{port}",
            "--timeout",
            "0.3",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 4
    assert "no autopilot HEARTBEAT" in out.stderr
    assert "Traceback" not in out.stderr


def item(seq: int, **kw: float) -> MissionItem:
    base = dict(frame=6, command=16, x=473977420, y=85455940, z=10.1)
    base.update(kw)
    return MissionItem(seq=seq, **base)  # type: ignore[arg-type]


def test_compare_allows_float32_rounding_and_the_current_flag() -> None:
    import struct

    z32 = struct.unpack("<f", struct.pack("<f", 10.1))[0]
    sent = [item(0), item(1)]
    got = [item(0, z=z32, current=1), item(1, z=z32)]
    assert compare_lists(sent, got) == []


def test_compare_ignores_ardupilot_home_only_when_asked() -> None:
    sent = [item(0), item(1)]
    got = [item(0, x=1), item(1)]
    assert compare_lists(sent, got, home_at_zero=True) == []
    diff = compare_lists(sent, got)
    assert diff == ["seq 0: x: 473977420 != 1 (sent != vehicle)"]


def test_compare_reports_count_and_field_differences_readably() -> None:
    sent = [item(0), item(1), item(2)]
    got = [item(0), item(1, command=21)]
    diff = compare_lists(sent, got)
    assert diff[0] == "sent 3 items, the vehicle holds 2"
    assert "seq 1: command: 16 != 21" in diff[1]
