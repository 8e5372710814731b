"""Time the mission builder and the .plan / WPL writers and readers on maps of growing size.

Usage: python bench/formats.py [MAP_DIR_OR_FILES...]   (default: missions/)

Each map gets its straight start-goal line as the path (this measures the formats, not the
planner) and the full geofence, so the size of the fence follows the obstacle count.
Prints one row per map: median milliseconds over a few repetitions.
"""

from __future__ import annotations

import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

from mavmission.files.qgcplan import from_plan, to_plan
from mavmission.files.wpl import from_wpl, to_wpl
from mavmission.mission.build import build_mission
from mavmission.world.mapfile import load_map

REPEAT = 5


def ms(fn: Callable[[], object]) -> float:
    times = []
    for _ in range(REPEAT):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1000)
    return statistics.median(times)


def maps(args: list[str]) -> list[Path]:
    roots = [Path(a) for a in args] or [Path(__file__).resolve().parent.parent / "missions"]
    out: list[Path] = []
    for r in roots:
        out.extend(sorted(r.glob("*.yaml")) if r.is_dir() else [r])
    return out


def main() -> None:
    print(
        f"{'map':<28} {'obst':>6} {'fence':>6} {'build':>8} {'to_plan':>8} {'from_plan':>9} "
        f"{'to_wpl':>7} {'from_wpl':>8} {'plan KB':>8}"
    )
    for path in maps(sys.argv[1:]):
        spec = load_map(path)
        line = [spec.start, spec.goal]
        mission = build_mission(spec, line)
        plan, wpl = to_plan(mission), to_wpl(mission)
        row = [
            ms(lambda: build_mission(spec, line)),  # noqa: B023
            ms(lambda: to_plan(mission)),  # noqa: B023
            ms(lambda: from_plan(plan, "bench")),  # noqa: B023
            ms(lambda: to_wpl(mission)),  # noqa: B023
            ms(lambda: from_wpl(wpl, "bench")),  # noqa: B023
        ]
        print(
            f"{path.stem:<28} {len(spec.obstacles):>6} {len(mission.fence):>6} "
            f"{row[0]:>8.1f} {row[1]:>8.1f} {row[2]:>9.1f} {row[3]:>7.2f} {row[4]:>8.2f} "
            f"{len(plan) / 1024:>8.0f}"
        )


if __name__ == "__main__":
    main()
