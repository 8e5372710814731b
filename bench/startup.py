"""CLI start-up: what a command costs beyond the work it does.

Targets (issue "the house"), measured in one run, interleaved so that machine noise hits all
rows alike, median of ``--tries`` runs each:

- ``mavmission validate MAP`` within 1.5x of ``python -c "import numpy, yaml"``;
- ``mavmission plan MAP --json`` wall time within its own planning time (``time_s``) + 0.35 s.

Python's bytecode cache decides much of a cold start: without ``__pycache__`` every run
compiles our ~20 modules again. ``pip install`` writes that cache, and so does any run unless
``PYTHONDONTWRITEBYTECODE`` is set (as on the development machine). The table says which case
it measured; ``--compile`` writes the cache first, as an install does.

Usage: python bench/startup.py [--map missions/demo.yaml] [--tries 9] [--compile]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def mavmission_cmd() -> list[str]:
    script = Path(sys.executable).with_name("mavmission")
    if script.exists():
        return [str(script)]
    found = shutil.which("mavmission")
    return [found] if found else [sys.executable, "-m", "mavmission"]


def timed(cmd: list[str]) -> tuple[float, str]:
    t0 = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=ROOT)
    wall = time.perf_counter() - t0
    if out.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({out.returncode}): {out.stderr.strip()}")
    return wall, out.stdout


def bytecode_state() -> str:
    """Whether the runs read mavmission from cached bytecode or compiled it each time."""
    import importlib.util

    sources = sorted((ROOT / "mavmission").rglob("*.py"))
    cached = sum(Path(importlib.util.cache_from_source(str(p))).exists() for p in sources)
    writes = (
        "not written (PYTHONDONTWRITEBYTECODE set)"
        if os.environ.get("PYTHONDONTWRITEBYTECODE")
        else "written on first run"
    )
    return f"cached for {cached} of {len(sources)} modules; cache {writes}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map", default="missions/demo.yaml")
    parser.add_argument("--tries", type=int, default=9)
    parser.add_argument(
        "--compile", action="store_true", help="write mavmission's bytecode cache first"
    )
    args = parser.parse_args()
    if args.compile:
        import compileall

        compileall.compile_dir(str(ROOT / "mavmission"), quiet=1)
    cli = mavmission_cmd()
    rows: dict[str, list[float]] = {"reference": [], "validate": [], "plan": [], "planning": []}
    for _ in range(args.tries):
        rows["reference"].append(timed([sys.executable, "-c", "import numpy, yaml"])[0])
        rows["validate"].append(timed([*cli, "validate", args.map])[0])
        wall, out = timed([*cli, "plan", args.map, "--json"])
        rows["plan"].append(wall)
        rows["planning"].append(float(json.loads(out)["time_s"]))
    med = {k: statistics.median(v) for k, v in rows.items()}
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"CLI start-up, {args.map}, median of {args.tries} interleaved runs, load {load:.2f}")
    print(f"mavmission bytecode: {bytecode_state()}")
    print()
    print("| command | wall s | target | met |")
    print("|---|---|---|---|")
    print(f'| `python -c "import numpy, yaml"` (reference) | {med["reference"]:.3f} | | |')
    limit_v = 1.5 * med["reference"]
    print(
        f"| `mavmission validate` | {med['validate']:.3f} | <= 1.5 x reference = {limit_v:.3f} "
        f"| {'yes' if med['validate'] <= limit_v else 'NO'} |"
    )
    # Per run, not from the medians: wall - planning time is the start-up overhead.
    overhead = statistics.median(w - p for w, p in zip(rows["plan"], rows["planning"], strict=True))
    print(
        f"| `mavmission plan --json` | {med['plan']:.3f} (planning {med['planning']:.3f}) "
        f"| overhead <= 0.35 | overhead {overhead:.3f}: {'yes' if overhead <= 0.35 else 'NO'} |"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
