"""``mavmission fake-autopilot`` as a real process: ready line, --timeout, bad options."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mavmission.mavlink.fake import spawn_fake_autopilot
from tests.mavgcs import Gcs, same, waypoint


def run_cli(*args: str, timeout: float = 30.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "mavmission", "fake-autopilot", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def test_timeout_ends_the_process_by_itself() -> None:
    start = time.monotonic()
    out = run_cli("udpin:127.0.0.1:0", "--timeout", "1")
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("listening on udpin:127.0.0.1:")
    assert "client: udpout:127.0.0.1:" in out.stdout
    assert time.monotonic() - start < 20


@pytest.mark.parametrize(
    "args,needle",
    [
        (["udpin:10.0.0.1:14550"], "not an IPv4 loopback"),
        (["serial:/dev/ttyS0"], "expected udpin:HOST:PORT"),
        (["udpout:127.0.0.1:0"], "port '0'"),
        (["udpin:127.0.0.1:0", "--loss", "1.5"], "--loss"),
        (["udpin:127.0.0.1:0", "--sysid", "0"], "--sysid"),
        (["udpin:127.0.0.1:0", "--timeout", "-1"], "--timeout"),
        (["udpin:127.0.0.1:0", "--nack", "BOGUS"], "--nack"),
        (["udpin:127.0.0.1:0", "--nack-seq", "3"], "--nack-seq"),
        (["udpin:127.0.0.1:0", "--signing-key", "/nonexistent/key"], "/nonexistent/key"),
        (["udpin:127.0.0.1:0", "--flavour", "inav"], "invalid choice"),
    ],
)
def test_bad_options_exit_2_with_a_clear_message(args: list[str], needle: str) -> None:
    out = run_cli(*args, "--timeout", "5") if "--timeout" not in args else run_cli(*args)
    assert out.returncode == 2, (out.stdout, out.stderr)
    assert needle in out.stderr
    assert "Traceback" not in out.stderr
    assert out.stdout == ""


def test_spawned_fake_takes_an_upload_and_stores_json(tmp_path: Path) -> None:
    store = tmp_path / "held.json"
    key = tmp_path / "key.txt"
    key.write_text("a passphrase\n")
    items = [waypoint(i) for i in range(6)]
    import hashlib

    with spawn_fake_autopilot(
        "udpin:127.0.0.1:0",
        "--flavour",
        "ardupilot",
        "--store",
        str(store),
        "--signing-key",
        str(key),
        timeout_s=30,
    ) as proc:
        assert proc.port > 0 and proc.url_for_client == f"udpout:127.0.0.1:{proc.port}"
        with Gcs(proc.url_for_client, signing_key=hashlib.sha256(b"a passphrase").digest()) as gcs:
            hb = gcs.hello()
            assert hb is not None and hb.autopilot == 3
            ack, _ = gcs.upload(items)
            assert ack is not None and ack.type == 0
        proc.process.send_signal(signal.SIGTERM)
        assert proc.process.wait(10) == 0
    data = json.loads(store.read_text())
    assert data["flavour"] == "ardupilot" and len(data["mission"]) == 6
    from mavmission.mavlink.fake import read_store

    assert same(read_store(store)[0], items)
