"""Console-script entry point that survives pymavlink's ``bin/mavmission.py``.

pymavlink installs a tool script called ``mavmission.py`` next to our ``mavmission`` console
script. Python puts the script's directory first on ``sys.path``, so a plain
``from mavmission.cli import main`` would import pymavlink's tool instead of this package.
This top-level module has no twin in ``bin/``; it drops that directory from the path before
importing the real package.
"""

from __future__ import annotations

import os
import sys


def main() -> int:
    script_dir = os.path.dirname(os.path.abspath(sys.argv[0])) if sys.argv and sys.argv[0] else ""
    if script_dir:
        sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != script_dir]
    stray = sys.modules.get("mavmission")
    if stray is not None and not hasattr(stray, "__path__"):
        del sys.modules["mavmission"]
    from mavmission.cli import main as cli_main

    return cli_main()
