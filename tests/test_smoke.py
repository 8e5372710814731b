"""The package imports and the console script is ours, not pymavlink's ``mavmission.py``."""

import subprocess
import sys

import mavmission


def test_version_from_console_script() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "mavmission", "--version"], capture_output=True, text=True
    )
    assert out.returncode == 0
    assert out.stdout.strip() == f"mavmission {mavmission.__version__}"
