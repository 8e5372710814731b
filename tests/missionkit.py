"""Shared helpers for the mission-file tests: example maps, fixed paths, flavour variants."""

from __future__ import annotations

import json
import struct
from dataclasses import replace
from pathlib import Path

from mavmission.mission.build import build_mission
from mavmission.mission.items import Mission
from mavmission.world.mapfile import MapSpec, load_map

ROOT = Path(__file__).resolve().parent.parent
MISSIONS = ROOT / "missions"
GOLDEN = Path(__file__).resolve().parent / "golden"
PATHS: dict[str, list[list[float]]] = {
    k: v
    for k, v in json.loads((GOLDEN / "paths.json").read_text()).items()
    if not k.startswith("_")
}
MAPS = sorted(PATHS)
FIRMWARES = ("px4", "ardupilot")


def spec_for(name: str, firmware: str | None = None) -> MapSpec:
    spec = load_map(MISSIONS / f"{name}.yaml")
    if firmware is not None:
        spec = replace(spec, vehicle=replace(spec.vehicle, firmware=firmware))
    return spec


def mission_for(name: str, firmware: str, fence: bool) -> Mission:
    return build_mission(spec_for(name, firmware), PATHS[name], fence=fence)


def f32(value: float) -> float:
    """What a float becomes in a MISSION_ITEM_INT (float32 on the wire)."""
    return float(struct.unpack("<f", struct.pack("<f", value))[0])
