"""Run the thesis method (``seed``) on a folder of maps and print one table row per map.

Usage: ``python bench/seed.py SCENARIO_DIR [--time-limit S] [--ray-step DEG] [--depth D]``.
Columns: status, cost (turns), certified lower bound and cost/LB, wall time, DFS expansions,
whether the depth-limited search completed, and the independent checker's verdict.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from mavmission.planning.geometry import check_path
from mavmission.planning.problem import Problem
from mavmission.planning.seed import plan_seed
from mavmission.world.mapfile import load_map


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("folder", type=Path)
    ap.add_argument("--time-limit", type=float, default=5.0)
    ap.add_argument("--ray-step", type=float, default=None)
    ap.add_argument("--depth", type=int, default=None)
    ap.add_argument("--pattern", default="*.yaml")
    args = ap.parse_args()
    print(
        "| map | status | cost (turns) | LB | cost/LB | time s | expansions | complete | valid |\n"
        "|---|---|---|---|---|---|---|---|---|"
    )
    for path in sorted(args.folder.glob(args.pattern), key=_order):
        spec = load_map(path)
        problem = Problem.from_map(
            spec, time_limit=args.time_limit, ray_step_deg=args.ray_step, max_depth=args.depth
        )
        t0 = time.perf_counter()
        result = plan_seed(problem)
        wall = time.perf_counter() - t0
        if result.found:
            ok = check_path(
                result.waypoints,
                problem.centers,
                problem.radii,
                bounds=problem.bounds,
                z_limits=problem.z_limits,
            ).ok
            cost = f"{result.cost:.1f} ({result.turns})"
            gap = f"{result.gap:.3f}"
            valid = "yes" if ok else "NO"
        else:
            cost, gap, valid = "none", "-", "-"
        print(
            f"| {path.stem} | {result.status.value} | {cost} | {result.lower_bound:.1f} | {gap} "
            f"| {wall:.2f} | {result.stats.get('expansions', 0)} | "
            f"{'yes' if result.complete else 'no'} | {valid} |",
            flush=True,
        )


def _order(path: Path) -> tuple[str, int]:
    family, _, n = path.stem.rpartition("_N")
    return family, int(n) if n.isdigit() else 0


if __name__ == "__main__":
    main()
