"""End to end against the real autopilots: ArduCopter SITL and PX4 SITL (SIH).

Skipped unless ``MAVMISSION_ARDUPILOT_SITL`` / ``MAVMISSION_PX4_SITL`` name the binaries
(see tests/sitl_kit.py and docs/getting-started.md); ``make sitl-test`` runs them inside a
private network namespace. One SITL per module runs at a time; every CLI run is a new
process, so each test is also a reconnect. The order matters where it says so: the first
ArduPilot test is the first client of a freshly started SITL (the boot-time refusal), and
signing, which stays set on the vehicle, comes last.
"""

from __future__ import annotations

import hashlib
import math
import os
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from mavmission.files.missionfile import read_mission_file, write_mission_file
from mavmission.mavlink.faults import FaultSpec, UdpRelay
from mavmission.mission.items import Mission, MissionItem
from tests.e2e_kit import DEMO, ORCHARD, run_cli
from tests.sitl_kit import (
    ARDUPILOT_ENV,
    ARDUPILOT_URL_SERIAL1,
    HOME,
    LOSSY_RUNS,
    PX4_ENV,
    PX4_URL,
    Sitl,
    TcpFrameRelay,
    ardupilot_sitl,
    binary,
    px4_sitl,
)

pytestmark = pytest.mark.sitl

AP = binary(ARDUPILOT_ENV)
PX4 = binary(PX4_ENV)
needs_ap = pytest.mark.skipif(AP is None, reason=f"{ARDUPILOT_ENV} is not set")
needs_px4 = pytest.mark.skipif(PX4 is None, reason=f"{PX4_ENV} is not set")
#: Items per lossy run (``MAVMISSION_SITL_LOSSY_ITEMS``; the issue's relay target is 500).
LOSSY_ITEMS = int(os.environ.get("MAVMISSION_SITL_LOSSY_ITEMS", "100"))
PASSPHRASE = "mavmission-sitl-test"
#: Each lossy run may take its CLI timeout (200 s); the suite's 300 s would cut a long series.
lossy_timeout = pytest.mark.timeout(60 + 210 * LOSSY_RUNS)


def survey(n: int, *, radius: float = 2.0) -> Mission:
    """A PX4-order mission (no home) of a takeoff and ``n - 1`` waypoints near SITL home."""
    lat, lon, _ = HOME
    items = [
        MissionItem(
            seq=0,
            frame=6,
            command=22,
            param1=15.0,  # pitch: PX4 drops it
            param4=math.nan,
            x=round(lat * 1e7),
            y=round(lon * 1e7),
            z=20.0,
        )
    ]
    for i in range(1, n):
        items.append(
            MissionItem(
                seq=i,
                frame=6,
                command=16,
                param1=0.0,
                param2=radius,  # acceptance radius: ArduCopter drops it
                param4=math.nan,
                x=round(lat * 1e7) + 40 * (i % 50),
                y=round(lon * 1e7) + 40 * (i // 50),
                z=20.0 + (i % 7) * 0.25,
            )
        )
    return Mission("px4", tuple(items), home=HOME)


def write_plan(tmp: Path, n: int) -> Path:
    path = tmp / f"survey-{n}.plan"
    write_mission_file(path, survey(n))
    return path


def lossy_series(
    name: str, plan: Path, relay: Callable[[FaultSpec], tuple[Any, str]], *, seed: int
) -> None:
    """LOSSY_RUNS uploads of ``plan`` through a fresh relay each (10 % loss, 5 % duplication,
    5 % reordering both ways, seeds ``seed``, ``seed + 1``, ...); every one must verify."""
    verified = 0
    for run in range(LOSSY_RUNS):
        link, url = relay(FaultSpec(loss=0.1, dup=0.05, reorder=0.05, seed=seed + run))
        with link:
            t0 = time.monotonic()
            result = run_cli("upload", plan, url.format(port=link.port), timeout=200)
            took = time.monotonic() - t0
            verified += result.returncode == 0 and "verified" in result.stdout
            tail = (result.stdout + result.stderr).strip()[-300:]
            print(f"run {run}: exit {result.returncode} in {took:.1f} s: {tail}")
            print(link.stats)
    print(f"{name} lossy, {LOSSY_ITEMS} items: {verified}/{LOSSY_RUNS} verified")
    assert verified == LOSSY_RUNS


def ok(result: object, *, want: int = 0) -> str:
    out = f"{result.stdout}\n{result.stderr}"  # type: ignore[attr-defined]
    assert "Traceback" not in out, out
    assert result.returncode == want, out  # type: ignore[attr-defined]
    return out


# --------------------------------------------------------------------------- ArduPilot


@pytest.fixture(scope="module")
def ap() -> Iterator[Sitl]:
    assert AP is not None
    with ardupilot_sitl(AP) as sitl:
        yield sitl


@needs_ap
class TestArduPilot:
    def test_plan_upload_right_after_start_waits_for_the_boot_and_verifies(
        self, ap: Sitl, tmp_path: Path
    ) -> None:
        """The first client of a fresh SITL: NO_SPACE ("Only 0 items") for ~2 s, then served."""
        out = ok(
            run_cli("plan", ORCHARD, "-o", tmp_path / "o.plan", "--upload", ap.url, timeout=120)
        )
        assert "verified by read-back" in out
        assert "fence" in out
        # the acceptance radius the map sets is not stored by ArduCopter: said once
        assert out.count("does not store MAV_CMD_NAV_WAYPOINT") <= 1

    def test_upload_300_items_verified(self, ap: Sitl, tmp_path: Path) -> None:
        out = ok(run_cli("upload", write_plan(tmp_path, 300), ap.url, timeout=120))
        assert "301 mission items" in out and "verified by read-back" in out
        assert "acceptance radius" in out

    def test_upload_beyond_capacity_names_the_vehicles_limit(
        self, ap: Sitl, tmp_path: Path
    ) -> None:
        out = ok(run_cli("upload", write_plan(tmp_path, 700), ap.url, timeout=120), want=4)
        assert "no space for 701 mission items: it holds at most 650" in out

    def test_upload_at_capacity_verified(self, ap: Sitl, tmp_path: Path) -> None:
        out = ok(run_cli("upload", write_plan(tmp_path, 649), ap.url, timeout=180))
        assert "650 mission items" in out and "verified by read-back" in out

    def test_download_returns_what_was_uploaded(self, ap: Sitl, tmp_path: Path) -> None:
        ok(run_cli("upload", write_plan(tmp_path, 20), ap.url, timeout=60))
        out = ok(run_cli("download", ap.url, "-o", tmp_path / "down.plan", timeout=60))
        assert "downloaded 21 mission" in out
        got = read_mission_file(tmp_path / "down.plan", firmware="ardupilot")
        assert [it.command for it in got.items[1:3]] == [22, 16]

    def test_set_current(self, ap: Sitl, tmp_path: Path) -> None:
        from mavmission.mavlink.connection import connect
        from mavmission.mavlink.transfers import set_current

        ok(run_cli("upload", write_plan(tmp_path, 6), ap.url, timeout=60))
        with connect(ap.url) as conn:
            set_current(conn, 3)
            set_current(conn, 1)

    def test_clear_clears_every_list(self, ap: Sitl, tmp_path: Path) -> None:
        ok(run_cli("plan", ORCHARD, "-o", tmp_path / "o.plan", "--upload", ap.url, timeout=90))
        ok(run_cli("clear", ap.url, timeout=60))
        out = ok(run_cli("download", ap.url, "-o", tmp_path / "after.plan", timeout=60))
        assert "downloaded 0 mission, 0 fence, 0 rally" in out

    @lossy_timeout
    def test_lossy_link_uploads_verify(self, ap: Sitl, tmp_path: Path) -> None:
        def relay(spec: FaultSpec) -> tuple[TcpFrameRelay, str]:
            r = TcpFrameRelay(5760, spec, timeout_s=240)
            return r, "tcp:127.0.0.1:{port}"

        lossy_series("ArduPilot", write_plan(tmp_path, LOSSY_ITEMS), relay, seed=100)

    def test_signing_key_set_then_required_on_serial1(self, ap: Sitl, tmp_path: Path) -> None:
        """SERIAL0 (5760) always accepts unsigned packets; SERIAL1 (5762) then requires them."""
        key = hashlib.sha256(PASSPHRASE.encode()).digest()
        setup_signing(ap.url, key)
        key_file = tmp_path / "key.txt"
        key_file.write_text(PASSPHRASE + "\n")
        plan = write_plan(tmp_path, 8)
        unsigned = run_cli("upload", plan, ARDUPILOT_URL_SERIAL1, "--timeout", "5", timeout=90)
        assert unsigned.returncode == 4, unsigned.stdout + unsigned.stderr
        assert "signing" in unsigned.stderr + unsigned.stdout
        out = ok(
            run_cli("upload", plan, ARDUPILOT_URL_SERIAL1, "--signing-key", key_file, timeout=90)
        )
        assert "verified by read-back" in out


def setup_signing(url: str, key: bytes) -> None:
    """SETUP_SIGNING as MAVProxy's ``signing setup`` sends it (unsigned, once per second)."""
    os.environ["MAVLINK20"] = "1"
    from pymavlink import mavutil

    m = mavutil.mavlink_connection(url, source_system=245, source_component=190)
    try:
        hb = m.recv_match(type="HEARTBEAT", blocking=True, timeout=20)
        assert hb is not None, "no heartbeat"
        stamp = int((time.time() - 1420070400) * 1e5)
        for _ in range(3):
            m.mav.setup_signing_send(m.target_system, m.target_component, list(key), stamp)
            time.sleep(0.3)
    finally:
        m.close()


# --------------------------------------------------------------------------- PX4


@pytest.fixture(scope="module")
def px4() -> Iterator[Sitl]:
    assert PX4 is not None
    with px4_sitl(PX4) as sitl:
        yield sitl


@needs_px4
class TestPx4:
    def test_plan_upload_right_after_start_with_fence_verifies(
        self, px4: Sitl, tmp_path: Path
    ) -> None:
        out = ok(run_cli("plan", DEMO, "-o", tmp_path / "d.plan", "--upload", px4.url, timeout=120))
        assert "verified by read-back" in out and "fence" in out, px4.log_tail()

    def test_upload_300_items_verified(self, px4: Sitl, tmp_path: Path) -> None:
        out = ok(run_cli("upload", write_plan(tmp_path, 300), px4.url, timeout=120))
        assert "300 mission items" in out and "verified by read-back" in out
        assert "pitch" in out  # PX4 does not store the takeoff pitch: a warning, not a failure

    def test_upload_700_items_verified(self, px4: Sitl, tmp_path: Path) -> None:
        out = ok(run_cli("upload", write_plan(tmp_path, 700), px4.url, timeout=120))
        assert "700 mission items" in out and "verified by read-back" in out

    def test_download_returns_what_was_uploaded(self, px4: Sitl, tmp_path: Path) -> None:
        ok(run_cli("upload", write_plan(tmp_path, 20), px4.url, timeout=60))
        out = ok(run_cli("download", px4.url, "-o", tmp_path / "down.plan", timeout=60))
        assert "downloaded 20 mission" in out

    def test_set_current(self, px4: Sitl, tmp_path: Path) -> None:
        from mavmission.mavlink.connection import connect
        from mavmission.mavlink.transfers import set_current

        ok(run_cli("upload", write_plan(tmp_path, 6), px4.url, timeout=60))
        with connect(px4.url) as conn:
            set_current(conn, 3)
            set_current(conn, 0)

    def test_clear_right_after_an_upload_clears_every_list(self, px4: Sitl, tmp_path: Path) -> None:
        from mavmission.mavlink.connection import connect
        from mavmission.mavlink.transfers import clear_mission, upload_mission

        mission = read_mission_file(write_plan(tmp_path, 5), firmware="px4")
        with connect(px4.url) as conn:
            for _ in range(3):  # PX4 may ACK a clear sent at once and keep the list
                upload_mission(conn, mission, verify=False, statustext_window_s=0)
                clear_mission(conn)
        out = ok(run_cli("download", px4.url, "-o", tmp_path / "after.plan", timeout=60))
        assert "downloaded 0 mission, 0 fence, 0 rally" in out

    @lossy_timeout
    def test_lossy_link_uploads_verify(self, px4: Sitl, tmp_path: Path) -> None:
        def relay(spec: FaultSpec) -> tuple[UdpRelay, str]:
            r = UdpRelay(18570, spec, timeout_s=240, vehicle_side_port=14550)
            return r, "udpout:127.0.0.1:{port}"

        lossy_series("PX4", write_plan(tmp_path, LOSSY_ITEMS), relay, seed=200)

    def test_signing_key_set_then_required(self, px4: Sitl, tmp_path: Path) -> None:
        """PX4 writes the key to its work folder and then ignores unsigned packets."""
        key = hashlib.sha256(PASSPHRASE.encode()).digest()
        setup_signing(PX4_URL, key)
        assert (px4.workdir / "mavlink" / "mavlink-signing-key.bin").exists()
        key_file = tmp_path / "key.txt"
        key_file.write_text(PASSPHRASE + "\n")
        plan = write_plan(tmp_path, 8)
        unsigned = run_cli("upload", plan, px4.url, timeout=90)
        assert unsigned.returncode == 4, unsigned.stdout + unsigned.stderr
        assert "signing" in unsigned.stderr + unsigned.stdout
        out = ok(run_cli("upload", plan, px4.url, "--signing-key", key_file, timeout=90))
        assert "verified by read-back" in out
