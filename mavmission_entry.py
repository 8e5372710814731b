"""Console-script entry point that survives pymavlink's ``bin/mavmission.py``.

pymavlink installs a tool script called ``mavmission.py`` next to our ``mavmission`` console
script. Python puts the script's directory first on ``sys.path``, so a plain
``from mavmission.cli import main`` would import pymavlink's tool instead of this package.
This top-level module has no twin in ``bin/``; it drops that directory from the path before
importing the real package.

The same trap catches Dask workers started from that ``bin/`` (``dask worker``): they would
unpickle the batch's tasks against pymavlink's script. ``dask worker --preload
mavmission_entry`` runs :func:`dask_setup` in each worker first (docs/batch.md).
"""

from __future__ import annotations

import os
import sys


def _drop_shadow(script_dir: str) -> None:
    if script_dir:
        sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != script_dir]
    stray = sys.modules.get("mavmission")
    if stray is not None and not hasattr(stray, "__path__"):
        del sys.modules["mavmission"]


def main() -> int:
    script_dir = os.path.dirname(os.path.abspath(sys.argv[0])) if sys.argv and sys.argv[0] else ""
    _drop_shadow(script_dir)
    from mavmission.cli import main as cli_main

    return cli_main()


def dask_setup(worker: object) -> None:
    """Dask preload hook: drop every path entry whose ``mavmission.py`` would shadow us."""
    for entry in list(sys.path):
        folder = os.path.abspath(entry or ".")
        shadow = os.path.join(folder, "mavmission.py")
        if os.path.isfile(shadow) and not os.path.isdir(os.path.join(folder, "mavmission")):
            _drop_shadow(folder)
    _undo_malloc_trim()
    # Fail at start-up rather than on the first map, and import the job's stages now: the
    # first map of a fresh worker should not pay them against its --map-timeout.
    import mavmission.batch.engine
    import mavmission.files.missionfile
    import mavmission.mission.build
    import mavmission.pipeline
    import mavmission.planning.dispatch
    import mavmission.planning.optimal  # noqa: F401


def _undo_malloc_trim() -> None:
    """Give glibc back a large mmap threshold when Dask's nanny set ``MALLOC_TRIM_THRESHOLD_``.

    Setting that variable (Dask's default for workers: 65536) freezes glibc's mmap threshold
    at 128 kB, so every numpy array above it is mapped and unmapped again: the planner took
    1.5x the CPU time of a plain process. 32 MiB is glibc's own dynamic maximum on 64-bit.
    """
    if "MALLOC_TRIM_THRESHOLD_" not in os.environ or not sys.platform.startswith("linux"):
        return
    import ctypes

    try:
        libc = ctypes.CDLL(None)
        libc.mallopt(-3, 32 * 1024 * 1024)  # M_MMAP_THRESHOLD
        libc.mallopt(-1, 64 * 1024 * 1024)  # M_TRIM_THRESHOLD
    except (OSError, AttributeError):
        return
