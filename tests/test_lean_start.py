"""Each command imports what its options need, when they need it (CLI start-up).

Not a timing test (``bench/startup.py`` times it): it checks which heavy modules a command
loads, in a fresh interpreter.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
HEAVY = (
    "pymavlink",
    "matplotlib",
    "scipy",
    "scipy.ndimage",
    "rich",
    "mavsdk",
    "pymap3d",
    "shapely",
    "distributed",
    # Our own parsers and writers: only the files a command reads or writes.
    "mavmission.files.qgcplan",
    "mavmission.files.wpl",
    "mavmission.files.geojson",
    "mavmission.world.imports",
)

PROBE = """
import json, sys
from mavmission.cli import main
code = main(sys.argv[1:])
sys.stdout.flush()
heavy = {heavy!r}
loaded = sorted(m for m in heavy if m in sys.modules)
print(json.dumps({{"code": code, "loaded": loaded}}), file=sys.stderr)
"""


def loaded_by(*argv: str) -> list[str]:
    out = subprocess.run(
        [sys.executable, "-c", PROBE.format(heavy=HEAVY), *argv],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    report = json.loads(out.stderr.strip().splitlines()[-1])
    assert report["code"] == 0, out.stderr
    return list(report["loaded"])


def test_validate_loads_nothing_heavy() -> None:
    assert loaded_by("validate", "missions/demo.yaml") == []


def test_plan_json_on_a_small_2d_map_needs_no_scipy_matplotlib_or_pymavlink() -> None:
    # pymap3d converts the path to latitudes and longitudes: the job needs it.
    assert loaded_by("plan", "missions/demo.yaml", "--json") == ["pymap3d"]


def test_plan_writes_load_only_their_own_writer(tmp_path: Path) -> None:
    loaded = loaded_by("plan", "missions/demo.yaml", "-o", str(tmp_path / "m.plan"))
    assert loaded == ["mavmission.files.qgcplan", "pymap3d"]


def test_plan_on_a_polygon_map_needs_no_scipy_ndimage(tmp_path: Path) -> None:
    poly = tmp_path / "block.yaml"
    poly.write_text(
        "version: 1\norigin: {lat: 47.4, lon: 8.5, alt: 400}\nstart: [-30, 0]\n"
        "goal: [30, 0]\naltitude: 30\nobstacles:\n"
        "  - {polygon: [[-5, -5], [5, -5], [5, 5], [-5, 5]], name: block}\n"
    )
    assert "scipy.ndimage" not in loaded_by("plan", str(poly), "--json")


def test_plot_brings_matplotlib_only_when_asked(tmp_path: Path) -> None:
    loaded = loaded_by("plan", "missions/demo.yaml", "--plot", str(tmp_path / "plan.png"))
    assert "matplotlib" in loaded and "pymavlink" not in loaded
