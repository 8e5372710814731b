"""Helpers for the end-to-end tests: run the installed command, read its files independently.

The .plan and fake-store readers here deliberately do not use mavmission's own readers, so a
bug shared by the writer and the reader cannot hide: the wire items are rebuilt from the
QGroundControl file format (FORMATS.md) by hand.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import socket
import struct
import subprocess
import sys
from pathlib import Path
from typing import Any

from mavmission.mission.items import MissionItem

ROOT = Path(__file__).resolve().parent.parent
MISSIONS = ROOT / "missions"
DEMO = MISSIONS / "demo.yaml"
ORCHARD = MISSIONS / "ardupilot-orchard.yaml"  # firmware: ardupilot
ENCLOSED = MISSIONS / "enclosed-goal.yaml"  # no path exists

#: .plan files hold QGC's non-INT frames; on the wire our items use the _INT twins.
_WIRE_FRAME = {0: 5, 3: 6, 10: 11, 2: 2}
CMD_WAYPOINT = 16
CMD_TAKEOFF = 22
CMD_FENCE_VERTEX = {True: 5001, False: 5002}
CMD_FENCE_CIRCLE = {True: 5003, False: 5004}
FRAME_GLOBAL_INT = 5


def free_udp_port() -> int:
    """A loopback UDP port nobody listens on (bound and released at once)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def mavmission_cmd() -> list[str]:
    return [sys.executable, "-m", "mavmission"]


def console_script() -> str | None:
    """The installed ``mavmission`` entry point next to this interpreter, or on PATH."""
    beside = Path(sys.executable).parent / "mavmission"
    if beside.is_file() and os.access(beside, os.X_OK):
        return str(beside)
    return shutil.which("mavmission")


def run_cli(
    *args: str | os.PathLike[str],
    timeout: float = 60.0,
    cwd: str | os.PathLike[str] | None = None,
    exe: list[str] | None = None,
    env: dict[str, str] | None = None,
) -> subprocess.CompletedProcess[str]:
    """Run the command as a user would; never hangs longer than ``timeout``."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "COLUMNS": "160", **(env or {})}
    env.pop("PYTHONPATH", None)
    return subprocess.run(
        [*(exe or mavmission_cmd()), *map(os.fspath, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=cwd,
        env=env,
        stdin=subprocess.DEVNULL,
    )


def f32(value: float) -> float:
    """What a float becomes on the wire (float32); NaN stays NaN."""
    return float(struct.unpack("<f", struct.pack("<f", value))[0])


def _num(value: Any) -> float:
    return math.nan if value is None else float(value)


def _deg_e7(value: Any) -> int:
    return round(float(value) * 1e7)


def plan_lists(path: str | os.PathLike[str]) -> tuple[list[MissionItem], list[MissionItem]]:
    """The mission and fence lists a QGC-style ground station uploads for a .plan file.

    The mission list is ``mission.items`` (no home: PX4 order); the fence list is each
    polygon's vertices, then each circle, in file order (as QGC's GeoFenceManager sends).
    """
    data = json.loads(Path(path).read_text(encoding="utf-8"))
    mission: list[MissionItem] = []
    for seq, raw in enumerate(data["mission"]["items"]):
        assert raw["type"] == "SimpleItem", raw
        p = raw["params"]
        assert len(p) == 7, raw
        frame = _WIRE_FRAME[raw["frame"]]
        positional = frame != 2
        mission.append(
            MissionItem(
                seq=seq,
                frame=frame,
                command=raw["command"],
                autocontinue=int(bool(raw["autoContinue"])),
                param1=_num(p[0]),
                param2=_num(p[1]),
                param3=_num(p[2]),
                param4=_num(p[3]),
                x=_deg_e7(p[4]) if positional else int(_num(p[4])),
                y=_deg_e7(p[5]) if positional else int(_num(p[5])),
                z=_num(p[6]),
                mission_type=0,
            )
        )
    fence: list[MissionItem] = []
    geofence = data["geoFence"]
    for poly in geofence["polygons"]:
        vertices = poly["polygon"]
        for lat, lon in vertices:
            fence.append(
                MissionItem(
                    seq=len(fence),
                    frame=FRAME_GLOBAL_INT,
                    command=CMD_FENCE_VERTEX[bool(poly["inclusion"])],
                    param1=float(len(vertices)),
                    x=_deg_e7(lat),
                    y=_deg_e7(lon),
                    mission_type=1,
                )
            )
    for circle in geofence["circles"]:
        lat, lon = circle["circle"]["center"]
        fence.append(
            MissionItem(
                seq=len(fence),
                frame=FRAME_GLOBAL_INT,
                command=CMD_FENCE_CIRCLE[bool(circle["inclusion"])],
                param1=float(circle["circle"]["radius"]),
                x=_deg_e7(lat),
                y=_deg_e7(lon),
                mission_type=1,
            )
        )
    return mission, fence


def planned_home(path: str | os.PathLike[str]) -> tuple[float, float, float]:
    lat, lon, alt = json.loads(Path(path).read_text(encoding="utf-8"))["mission"][
        "plannedHomePosition"
    ]
    return float(lat), float(lon), float(alt)


def store_lists(path: str | os.PathLike[str]) -> dict[str, list[MissionItem]]:
    """What the fake autopilot's ``--store`` JSON says it holds, per list name."""
    data = json.loads(Path(path).read_text(encoding="utf-8"))
    assert data["format"] == "mavmission-fake-store"
    out: dict[str, list[MissionItem]] = {}
    for name in ("mission", "fence", "rally"):
        out[name] = [
            MissionItem(**{k: (math.nan if v is None else v) for k, v in raw.items()})
            for raw in data.get(name, [])
        ]
    return out


def wire(item: MissionItem, *, seq: int | None = None) -> tuple[Any, ...]:
    """The comparable content of an item as it survives the wire (``current`` excluded)."""
    return (
        item.seq if seq is None else seq,
        item.frame,
        item.command,
        item.autocontinue,
        *(("nan" if math.isnan(v) else f32(v)) for v in (*item.params, item.z)),
        item.x,
        item.y,
        item.mission_type,
    )


def assert_same_items(
    expected: list[MissionItem], got: list[MissionItem], *, what: str, seq_offset: int = 0
) -> None:
    """Item-by-item equality; ``seq_offset`` shifts expected seqs (ArduPilot's home at 0)."""
    assert len(got) == len(expected), f"{what}: expected {len(expected)} items, got {len(got)}"
    for a, b in zip(expected, got, strict=True):
        assert wire(a, seq=a.seq + seq_offset) == wire(b), f"{what}: {a} != {b}"


def assert_vehicle_holds_plan(
    store: dict[str, list[MissionItem]],
    plan: str | os.PathLike[str],
    firmware: str,
    *,
    fence: bool,
) -> None:
    """The vehicle's lists equal the .plan's, with ArduPilot's home rule on the mission."""
    mission, fence_items = plan_lists(plan)
    held = store["mission"]
    if firmware == "ardupilot":
        assert held, "ArduPilot holds nothing"
        home = held[0]
        assert (home.seq, home.command) == (0, CMD_WAYPOINT), f"seq 0 is not home: {home}"
        lat, lon, _alt = planned_home(plan)
        assert (home.x, home.y) == (_deg_e7(lat), _deg_e7(lon)), home
        assert held[1].command == CMD_TAKEOFF, f"takeoff swallowed as home: {held[:2]}"
        assert_same_items(mission, held[1:], what="mission", seq_offset=1)
    else:
        assert held and held[0].command == CMD_TAKEOFF, held[:1]
        assert_same_items(mission, held, what="mission")
    if fence:
        assert fence_items, "the .plan has no fence although --fence"
    else:
        assert fence_items == [], "the .plan has a fence although --no-fence"
    assert_same_items(fence_items, store["fence"], what="fence")
    assert store["rally"] == []


def files_in(directory: Path) -> list[str]:
    """Every entry below ``directory`` (hidden temporary files included), sorted."""
    return sorted(str(p.relative_to(directory)) for p in directory.rglob("*"))
