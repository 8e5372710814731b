"""Each stage knows only its neighbour's data: one import rule per subpackage, on the source.

The data flows one way: world -> planning -> mission -> files | mavlink, with the job
(``pipeline``), the batch engine on top of the job, and the CLI on top. Walks every import
in a module, lazy ones inside functions included (``docs/architecture.md`` draws the picture).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parent.parent / "mavmission"

SOCKETS = {"socket", "selectors", "serial", "asyncio"}
WIRE = SOCKETS | {"pymavlink", "mavsdk"}
STAGES = ("world", "planning", "mission", "files", "mavlink", "batch", "routes", "cli")
SHARED = {"mavmission.errors", "mavmission.atomic"}


def own(*stages: str) -> set[str]:
    return {f"mavmission.{s}" for s in stages}


#: What each subpackage may import from mavmission besides itself and SHARED, and which
#: outside packages it must not import.
RULES: dict[str, tuple[set[str], set[str]]] = {
    "world": (set(), WIRE | {"pymap3d", "matplotlib", "rich"}),
    # The planner knows nothing of MAVLink, geodesy or mission files.
    "planning": (own("world"), WIRE | {"pymap3d", "matplotlib", "rich"}),
    "mission": (own("world", "planning"), WIRE | {"matplotlib", "rich"}),
    # Exporters turn data into text and back: no sockets, no planner (only its data types).
    "files": (own("world", "mission") | {"mavmission.planning.problem"}, WIRE | {"rich"}),
    "mavlink": (own("mission"), {"mavsdk", "matplotlib", "rich"}),
    # Existing missions against obstacles: mission items and the planner, no link, no printing.
    "routes": (own("world", "planning", "mission", "files"), WIRE | {"matplotlib", "rich"}),
    # Many maps through the one job: no second planning path, no vehicle, no terminal.
    "batch": (
        own("world", "planning", "mission", "files") | {"mavmission.pipeline"},
        WIRE | {"rich", "matplotlib", "mavmission.mavlink"},
    ),
    "cli": (own(*STAGES) | {"mavmission", "mavmission.pipeline"}, {"mavsdk"}),
}
#: Outside packages single modules may import although their stage may not: the geodesy
#: helpers are the one place pymap3d is used (obstacle files are geodetic, so they sit with
#: the world; see test_only_the_geodesy_module_imports_pymap3d).
EXCEPTIONS: dict[tuple[str, str], set[str]] = {("world", "geodesy.py"): {"pymap3d"}}
#: The sans-IO state machines and the frame codec touch no socket; the ground-station side
#: not even pymavlink (the vehicle builds pymavlink messages, the codec uses its CRC).
SANS_IO = {"protocol": WIRE, "frames": SOCKETS, "vehicle": SOCKETS}


def modules_of(stage: str) -> list[Path]:
    return sorted((PKG / stage).glob("*.py"))


def imports_of(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
    return found


def under(name: str, prefixes: set[str]) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def test_every_module_lives_in_a_stage() -> None:
    top = {p.stem for p in PKG.glob("*.py")}
    assert top == {"__init__", "__main__", "errors", "atomic", "pipeline"}
    assert {p.name for p in PKG.iterdir() if p.is_dir() and p.name != "__pycache__"} == set(STAGES)


@pytest.mark.parametrize("stage", STAGES)
def test_import_rules(stage: str) -> None:
    allowed, banned = RULES[stage]
    allowed = allowed | own(stage) | SHARED
    for path in modules_of(stage):
        names = imports_of(path)
        ours = sorted(n for n in names if under(n, {"mavmission"}) and not under(n, allowed))
        excepted = EXCEPTIONS.get((stage, path.name), set())
        theirs = sorted(n for n in names if under(n, banned) and not under(n, excepted))
        assert not ours, f"mavmission/{stage}/{path.name} must not import {ours}"
        assert not theirs, f"mavmission/{stage}/{path.name} must not import {theirs}"


@pytest.mark.parametrize("module", sorted(SANS_IO))
def test_sans_io(module: str) -> None:
    path = PKG / "mavlink" / f"{module}.py"
    bad = sorted(n for n in imports_of(path) if under(n, SANS_IO[module]))
    assert not bad, f"mavmission/mavlink/{module}.py must stay sans-IO, imports {bad}"


def test_only_the_transport_and_the_fake_open_sockets() -> None:
    users = {
        str(p.relative_to(PKG))
        for p in PKG.rglob("*.py")
        if any(under(n, SOCKETS) for n in imports_of(p))
    }
    assert users <= {"mavlink/connection.py", "mavlink/fake.py", "mavlink/faults.py"}


def test_only_the_geodesy_module_imports_pymap3d() -> None:
    users = {
        str(p.relative_to(PKG))
        for p in PKG.rglob("*.py")
        if any(under(n, {"pymap3d"}) for n in imports_of(p))
    }
    assert users == {"world/geodesy.py"}


def test_shared_modules_import_no_stage() -> None:
    for name in ("errors", "atomic"):
        bad = sorted(n for n in imports_of(PKG / f"{name}.py") if under(n, own(*STAGES)))
        assert not bad, f"mavmission/{name}.py must not import {bad}"


def test_the_job_does_not_import_the_cli() -> None:
    bad = sorted(n for n in imports_of(PKG / "pipeline.py") if under(n, own("cli", "batch")))
    assert not bad


def test_only_the_batch_package_imports_dask() -> None:
    users = {
        str(p.relative_to(PKG))
        for p in PKG.rglob("*.py")
        if any(under(n, {"distributed", "dask"}) for n in imports_of(p))
    }
    assert users <= {"batch/engine.py", "batch/job.py"}


def _prints(path: Path) -> bool:
    for node in ast.walk(ast.parse(path.read_text())):
        calls_print = (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Name)
            and node.func.id in ("print", "input")
        )
        uses_std = (
            isinstance(node, ast.Attribute)
            and node.attr in ("stdout", "stderr")
            and isinstance(node.value, ast.Name)
            and node.value.id == "sys"
        )
        if calls_print or uses_std:
            return True
    return False


def test_only_the_cli_prints() -> None:
    printing = sorted(
        str(p.relative_to(PKG)) for p in PKG.rglob("*.py") if p.parent.name != "cli" and _prints(p)
    )
    assert not printing, f"only mavmission/cli prints; these do too: {printing}"
