"""The public API: what ``import mavmission`` offers, that it is cheap, and that the example
in docs/api.md runs as written."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import mavmission

ROOT = Path(__file__).resolve().parent.parent


def test_every_public_name_resolves_to_what_its_module_defines() -> None:
    for name in mavmission.__all__:
        assert getattr(mavmission, name) is not None, name
    lazy = {n for n in mavmission.__all__ if n in mavmission._LAZY}
    assert lazy == set(mavmission._LAZY)
    assert mavmission.__all__ == sorted(mavmission.__all__)
    with pytest.raises(AttributeError):
        mavmission.no_such_thing  # noqa: B018


def test_importing_the_package_loads_no_stage() -> None:
    code = (
        "import sys, mavmission; heavy = ('numpy', 'mavmission.', 'pymavlink'); "
        "print(sorted(m for m in sys.modules if m.startswith(heavy)))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "['mavmission.errors']"


def test_the_docs_example_runs_as_written(tmp_path: Path) -> None:
    text = (ROOT / "docs" / "api.md").read_text()
    (example,) = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(example.strip().splitlines()) <= 20
    (tmp_path / "missions").mkdir()
    shutil.copy(ROOT / "missions" / "demo.yaml", tmp_path / "missions" / "demo.yaml")
    script = tmp_path / "example.py"
    script.write_text(example)
    out = subprocess.run(
        [sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert re.search(r"cost [0-9.]+ m, \d+ turns", out.stdout)
    assert re.search(r"uploaded and verified \d+ items", out.stdout)
    plan = (tmp_path / "demo.plan").read_text()
    assert '"fileType": "Plan"' in plan
