"""pymavlink's fence and rally loaders (MAVProxy's ``fence load`` / ``rally load``) as an
independent reader of the fence and rally files in tests/corpus, and of the WPL files
mavmission writes from them: both give the same items mavmission reads."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import pytest

from mavmission.files.missionfile import read_mission_file
from mavmission.files.wpl import to_wpl
from mavmission.mission.items import MissionItem
from mavmission.world.geodesy import deg_to_e7

os.environ.setdefault("MAVLINK20", "1")  # the mission-item loaders need MAVLink 2
mavwp = pytest.importorskip("pymavlink.mavwp")

CORPUS = Path(__file__).resolve().parent / "corpus" / "ardupilot-shape"


def _e7(value: float, frame_is_int: bool, limit: float) -> int:
    return int(value) if frame_is_int else deg_to_e7(value, limit=limit)


def _loaded(loader: Any, path: Path) -> list[tuple[int, int, int, float]]:
    loader.load(str(path))
    out = []
    for w in loader.wpoints:
        is_int = type(w).__name__ == "MAVLink_mission_item_int_message"
        out.append((w.command, _e7(w.x, is_int, 90.0), _e7(w.y, is_int, 180.0), w.param1))
    return out


def _ours(items: tuple[MissionItem, ...]) -> list[tuple[int, int, int, float]]:
    return [(it.command, it.x, it.y, it.param1) for it in items]


@pytest.mark.parametrize("name", ["fence-list.txt", "fence-legacy-latlon.txt"])
def test_pymavlink_reads_the_same_fence(name: str, tmp_path: Path) -> None:
    mission = read_mission_file(CORPUS / name)
    assert _loaded(mavwp.MissionItemProtocol_Fence(), CORPUS / name) == _ours(mission.fence)
    rewritten = tmp_path / "fence.txt"
    rewritten.write_text(to_wpl(mission))
    assert _loaded(mavwp.MissionItemProtocol_Fence(), rewritten) == _ours(mission.fence)


@pytest.mark.parametrize("name", ["rally-list.txt", "rally-legacy.txt"])
def test_pymavlink_reads_the_same_rally_points(name: str, tmp_path: Path) -> None:
    mission = read_mission_file(CORPUS / name)
    loader = mavwp.MissionItemProtocol_Rally()
    assert _loaded(loader, CORPUS / name) == _ours(mission.rally)
    z = [w.z for w in loader.wpoints]
    if name == "rally-legacy.txt":
        # pymavlink 2.4.50 multiplies a RALLY line's altitude by 1000 (a bug mavmission
        # does not copy): 60 m becomes 60000.
        assert z == [it.z * 1000 for it in mission.rally]
    else:
        assert z == [it.z for it in mission.rally]
    rewritten = tmp_path / "rally.txt"
    rewritten.write_text(to_wpl(mission))
    again = mavwp.MissionItemProtocol_Rally()
    assert _loaded(again, rewritten) == _ours(mission.rally)
    assert [w.z for w in again.wpoints] == [it.z for it in mission.rally]
