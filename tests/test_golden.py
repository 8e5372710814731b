"""Golden .plan / .waypoints files for every example map, both flavours, with and without fence.

``pytest --update-golden`` rewrites them; review the diff by eye against
docs/formats.md before committing.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from mavmission.files.qgcplan import from_plan, to_plan
from mavmission.files.wpl import from_wpl, to_wpl
from mavmission.planning.geometry import check_path
from tests.missionkit import FIRMWARES, GOLDEN, MAPS, PATHS, mission_for, spec_for

CASES = [(m, fw, fence) for m in MAPS for fw in FIRMWARES for fence in (True, False)]


def _check(path: Path, text: str, update: bool) -> None:
    if update:
        path.write_text(text, encoding="utf-8", newline="")
    assert path.exists(), f"{path} missing: run pytest --update-golden"
    assert path.read_text(encoding="utf-8") == text, f"{path.name} differs from the golden file"


def _name(m: str, fw: str, fence: bool) -> str:
    return f"{m}.{fw}{'' if fence else '.nofence'}"


@pytest.mark.parametrize(("name", "firmware", "fence"), CASES)
def test_plan_golden_and_round_trip(
    name: str, firmware: str, fence: bool, update_golden: bool
) -> None:
    mission = mission_for(name, firmware, fence)
    text = to_plan(mission)
    _check(GOLDEN / f"{_name(name, firmware, fence)}.plan", text, update_golden)
    back = from_plan(text, "golden")
    assert to_plan(back) == text  # byte-identical round trip
    assert len(back.items) == len(mission.items) and len(back.fence) == len(mission.fence)
    for a, b in zip(mission.items + mission.fence, back.items + back.fence, strict=True):
        assert a.same_as(b), a.differences(b)


@pytest.mark.parametrize(("name", "firmware"), [(m, fw) for m in MAPS for fw in FIRMWARES])
def test_wpl_golden_and_round_trip(name: str, firmware: str, update_golden: bool) -> None:
    mission = mission_for(name, firmware, fence=False)
    text = to_wpl(mission)
    _check(GOLDEN / f"{name}.{firmware}.waypoints", text, update_golden)
    back = from_wpl(text, "golden", firmware=firmware)
    assert to_wpl(back) == text
    assert len(back.items) == len(mission.items)
    for a, b in zip(mission.items, back.items, strict=True):
        # WPL keeps 6 decimals of altitude; positions and params are exact.
        assert a.same_as(b, z_tol=5e-7), a.differences(b)


@pytest.mark.parametrize("name", [m for m in MAPS if m != "enclosed-goal"])
def test_golden_paths_are_collision_free(name: str) -> None:
    spec = spec_for(name)
    result = check_path(PATHS[name], spec.centers(), spec.inflated_radii())
    assert result.ok, result.reason


def test_every_example_map_has_a_golden_path() -> None:
    examples = sorted(p.stem for p in (GOLDEN.parent.parent / "missions").glob("*.yaml"))
    assert examples == MAPS
