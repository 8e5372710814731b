"""Each stage knows only its neighbour's data: the import rules, checked on the source.

Walks every import in a module, lazy ones inside functions included.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parent.parent / "mavmission"

WIRE = {"pymavlink", "mavsdk", "socket", "serial", "selectors"}
MAVLINK_SIDE = {
    "mavmission.link",
    "mavmission.protocol",
    "mavmission.fakeautopilot",
    "mavmission.vehicle",
    "mavmission.mission",
    "mavmission.items",
    "mavmission.qgcplan",
    "mavmission.wpl",
    "mavmission.geodesy",
    "mavmission.missionfile",
    "mavmission.mavlink_enums",
}
PLANNING = ["geometry", "problem", "planner", "optimal", "seed", "lowerbound", "spatial", "plot"]

RULES: dict[str, set[str]] = {
    # The planner knows nothing of MAVLink, geodesy or files of missions.
    **{m: WIRE | MAVLINK_SIDE | {"pymap3d"} for m in PLANNING},
    # Geodesy is pure functions over pymap3d.
    "geodesy": WIRE | {"mavmission.planner", "mavmission.link", "mavmission.items"},
    # Exporters turn data into text and back: no sockets, no planner.
    **{m: WIRE | {"mavmission.planner", "mavmission.link"} for m in ("qgcplan", "wpl", "geojson")},
    "mission": WIRE | {"mavmission.planner", "mavmission.link"},
    # The protocol state machines are separate from the transport.
    "protocol": WIRE | {"mavmission.link"},
    "items": WIRE | {"mavmission.planner", "numpy"},
    "errors": {"mavmission", "numpy", "pymavlink"},
}


def imports_of(module: str) -> set[str]:
    tree = ast.parse((PKG / f"{module}.py").read_text())
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
    return found


def violates(name: str, banned: set[str]) -> bool:
    return any(name == b or name.startswith(b + ".") for b in banned)


@pytest.mark.parametrize("module", sorted(RULES))
def test_import_rules(module: str) -> None:
    bad = sorted(n for n in imports_of(module) if violates(n, RULES[module]))
    assert not bad, f"mavmission/{module}.py must not import {bad}"


def test_only_link_and_the_fake_open_sockets() -> None:
    users = {
        p.stem
        for p in PKG.glob("*.py")
        if any(violates(n, {"socket", "selectors"}) for n in imports_of(p.stem))
    }
    assert users <= {"link", "fakeautopilot", "faults"}
