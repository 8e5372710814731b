"""Independent importers load our files and give back our items exactly.

MAVSDK's own QGroundControl and Mission Planner importers (``mission_raw``) and pymavlink's
``mavwp.MAVWPLoader`` read every exported .plan / WPL, for both flavours, with and without
fence. mavsdk (v4, native binding) needs a connected system to hand out its MissionRaw
plugin, so a pymavlink heartbeat on UDP loopback plays the autopilot (PX4 or ArduPilot, as
MAVSDK's importers add ArduPilot's home item by the autopilot type).

Compared fields: seq, command, frame, params, degE7 x/y, z, mission_type. Files carry the
non-INT frames QGC writes (0/3/10); the comparison maps them to the wire frames (5/6/11) as
our readers do. Floats are compared as float32, which is what MISSION_ITEM_INT carries.
"""

from __future__ import annotations

import math
import socket
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from mavmission.files.qgcplan import to_plan
from mavmission.files.wpl import to_wpl
from mavmission.mission.items import MissionItem
from mavmission.mission.mavlink_enums import GLOBAL_FRAMES, wire_frame
from mavmission.world.geodesy import deg_to_e7
from tests.missionkit import FIRMWARES, f32, mission_for

mavsdk = pytest.importorskip("mavsdk")
from mavsdk.plugins.mission_raw.mission_raw import MissionRaw  # noqa: E402
from pymavlink import mavutil, mavwp  # noqa: E402

# Small maps keep the module fast; dense-forest (1200 circles) runs once for the fence.
ORACLE_MAPS = ["demo", "ardupilot-orchard", "sphere-field", "bowl-trap"]
_AUTOPILOT = {
    "px4": mavutil.mavlink.MAV_AUTOPILOT_PX4,
    "ardupilot": mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
}


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class _Importer:
    """A MAVSDK instance that sees one fake autopilot of the given type on loopback."""

    def __init__(self, firmware: str) -> None:
        port = _free_udp_port()
        self.mavsdk = mavsdk.Mavsdk(
            mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION)
        )
        self.mavsdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        self.link = mavutil.mavlink_connection(
            f"udpout:127.0.0.1:{port}", source_system=1, source_component=1
        )
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._beat, args=(_AUTOPILOT[firmware],), daemon=True)
        self.thread.start()
        system = self.mavsdk.first_autopilot(timeout_s=10.0)
        if system is None:
            self.close()
            pytest.fail("mavsdk did not see the fake autopilot within 10 s")
        self.raw = MissionRaw(system)

    def _beat(self, autopilot: int) -> None:
        while not self.stop.is_set():
            self.link.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_QUADROTOR, autopilot, 0, 0, 0)
            self.stop.wait(0.2)

    def close(self) -> None:
        self.stop.set()
        self.thread.join(timeout=5)
        self.link.close()
        self.mavsdk.destroy()


@pytest.fixture(scope="module")
def importers() -> Iterator[dict[str, _Importer]]:
    made: dict[str, _Importer] = {}
    try:
        for fw in FIRMWARES:
            made[fw] = _Importer(fw)
        yield made
    finally:
        for imp in made.values():
            imp.close()


def _same(ours: MissionItem, theirs: Any, *, seq: int) -> list[str]:
    """Differences between our item and an importer's (seq given: importers renumber)."""
    out = []

    def cmp(name: str, a: float, b: float) -> None:
        if math.isnan(a) and math.isnan(b):
            return
        if a != b:
            out.append(f"{name}: ours {a!r} != theirs {b!r}")

    cmp("seq", seq, theirs.seq)
    cmp("command", ours.command, theirs.command)
    cmp("frame", ours.frame, wire_frame(theirs.frame))
    cmp("mission_type", ours.mission_type, theirs.mission_type)
    for k in (1, 2, 3, 4):
        cmp(f"param{k}", f32(getattr(ours, f"param{k}")), f32(getattr(theirs, f"param{k}")))
    cmp("x", ours.x, theirs.x)
    cmp("y", ours.y, theirs.y)
    cmp("z", f32(ours.z), f32(theirs.z))
    return out


def _assert_lists(ours: tuple[MissionItem, ...], theirs: list[Any], what: str) -> None:
    assert len(theirs) == len(ours), f"{what}: {len(theirs)} items imported, {len(ours)} written"
    for i, (a, b) in enumerate(zip(ours, theirs, strict=True)):
        diff = _same(a, b, seq=i)
        assert not diff, f"{what} item {i}: {diff}"


CASES = [(m, fw, fence) for m in ORACLE_MAPS for fw in FIRMWARES for fence in (True, False)]
CASES.append(("dense-forest", "px4", True))


@pytest.mark.parametrize(("name", "firmware", "fence"), CASES)
def test_mavsdk_imports_our_plan(
    name: str, firmware: str, fence: bool, importers: dict[str, _Importer], tmp_path: Path
) -> None:
    mission = mission_for(name, firmware, fence)
    target = tmp_path / "m.plan"
    target.write_text(to_plan(mission))
    data = importers[firmware].raw.import_qgroundcontrol_mission(str(target))
    # MAVSDK adds plannedHomePosition as seq 0 for ArduPilot, as the vehicle expects.
    _assert_lists(mission.items, data.mission_items, "mission")
    _assert_lists(mission.fence, data.geofence_items, "fence")
    assert data.rally_items == []


@pytest.mark.parametrize(("name", "firmware"), [(m, fw) for m in ORACLE_MAPS for fw in FIRMWARES])
def test_mavsdk_imports_our_wpl(
    name: str, firmware: str, importers: dict[str, _Importer], tmp_path: Path
) -> None:
    mission = mission_for(name, firmware, fence=False)
    target = tmp_path / "m.waypoints"
    target.write_text(to_wpl(mission))
    imported = importers[firmware].raw.import_mission_planner_mission(str(target)).mission_items
    if firmware == "ardupilot":
        # MAVSDK keeps line 0 (home) as an item and, for ArduPilot, inserts a copy of it in
        # front (docs/formats.md); the copy must equal our home exactly.
        assert _same(mission.items[0], imported[0], seq=0) == []
        imported = imported[1:]
        for i, it in enumerate(imported):
            it.seq = i
        _assert_lists(mission.items, imported, "mission")
    else:
        home = imported[0]
        assert mission.home is not None
        assert (home.x, home.y) == (deg_to_e7(mission.home[0]), deg_to_e7(mission.home[1]))
        assert f32(home.z) == f32(mission.home[2])
        rest = imported[1:]
        for i, it in enumerate(rest):
            it.seq = i
        _assert_lists(mission.items, rest, "mission")


@pytest.mark.parametrize(("name", "firmware"), [(m, fw) for m in ORACLE_MAPS for fw in FIRMWARES])
def test_pymavlink_loads_our_wpl(name: str, firmware: str, tmp_path: Path) -> None:
    mission = mission_for(name, firmware, fence=False)
    target = tmp_path / "m.waypoints"
    target.write_text(to_wpl(mission))
    loader = mavwp.MAVWPLoader()
    count = loader.load(str(target))
    wps = [loader.wp(i) for i in range(count)]
    ours = mission.items
    if firmware == "px4":
        wps = wps[1:]  # line 0 is home; PX4 has no home item
    assert len(wps) == len(ours)
    for i, (a, w) in enumerate(zip(ours, wps, strict=True)):
        global_frame = w.frame in GLOBAL_FRAMES
        x = deg_to_e7(w.x, limit=90.0) if global_frame else round(w.x)
        y = deg_to_e7(w.y) if global_frame else round(w.y)
        got = MissionItem(
            seq=i,
            frame=wire_frame(w.frame),
            command=w.command,
            param1=w.param1,
            param2=w.param2,
            param3=w.param3,
            param4=w.param4,
            x=x,
            y=y,
            z=w.z,
        )
        assert not _same(a, got, seq=i), f"item {i}: {_same(a, got, seq=i)}"
