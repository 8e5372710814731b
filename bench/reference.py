#!/usr/bin/env python3
"""Slow reference search: the optimal planner at many times its work budgets, run once.

    python bench/reference.py MAPS_DIR [--match GLOB] [--out FILE.jsonl]

For each map, the circle planner runs with its default budgets and with long-budget variants
("long": twice the rays, 1.6x the fan beam, 2x the lane discs and lane lines, band mode with a
2.5 m band and 400 band discs on every size, a 3x larger lower-bound work cap; "band": band
mode on every size behind a narrow fan beam; "wide": 3x the lane discs, 4000 lines, beam 300,
600 band discs and the chord search at 20 000 pops); the cheapest valid path of all is the
reference. Each line of the output is one map as JSON: the reference cost, the variant that
found it, every variant's cost and time. Seconds to a minute per map on a quiet machine; run
it once and keep the file (bench/fresh.py reads it). Paths are checked with the independent
checker; an invalid one is never taken.
"""

from __future__ import annotations

import argparse
import contextlib
import fnmatch
import json
import math
import re
import sys
import time
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from mavmission.planning import optimal
from mavmission.planning.geometry import path_cost
from mavmission.planning.optimal import SearchParams, plan_optimal
from mavmission.planning.problem import Problem
from mavmission.world.mapfile import load_map

#: name -> (module constant overrides, fan-search parameters or None for the default)
VARIANTS: dict[str, tuple[dict[str, Any], SearchParams | None]] = {
    "default": ({}, None),
    "long": (
        {
            "LB_WORK": 10_000,
            "LANE_DISCS": 80,
            "LANE_LINES": 2500,
            "LANE_BAND_N": 0,
            "LANE_BAND": 2.5,
            "LANE_BAND_DISCS": 400,
            "LANE_BAND_LINES": 2500,
        },
        SearchParams(rays=720, beam=160, levels=18),
    ),
    # Band mode on a narrow fan beam: a different guide, so a different neighbourhood.
    "band": ({"LANE_BAND_N": 0}, SearchParams(rays=360, beam=60, levels=16)),
    "wide": (
        {
            "LB_WORK": 10_000,
            "LANE_DISCS": 120,
            "LANE_LINES": 4000,
            "LANE_BAND_N": 0,
            "LANE_BAND": 2.5,
            "LANE_BAND_DISCS": 600,
            "LANE_BAND_LINES": 4000,
            "CHORD_MAX_N": 1_000_000,
            "CHORD_POPS": 20_000,
        },
        SearchParams(rays=720, beam=300, levels=18),
    ),
}


@contextlib.contextmanager
def constants(values: dict[str, Any]) -> Iterator[None]:
    old = {k: getattr(optimal, k) for k in values}
    try:
        for k, v in values.items():
            setattr(optimal, k, v)
        yield
    finally:
        for k, v in old.items():
            setattr(optimal, k, v)


def reference(problem: Problem) -> dict[str, Any]:
    runs: dict[str, Any] = {}
    best, best_name, best_path = math.inf, "", None
    for name, (values, params) in VARIANTS.items():
        t = time.perf_counter()
        with constants(values):
            res = plan_optimal(replace(problem, time_limit=1800.0), params)
        dt = time.perf_counter() - t
        cost = math.inf
        if res.found and problem.check(res.waypoints).ok:
            cost = path_cost(res.waypoints, problem.turn_cost)
        runs[name] = {"cost": cost if math.isfinite(cost) else None, "time_s": round(dt, 2)}
        if cost < best:
            best, best_name, best_path = cost, name, res.waypoints
        if res.status.value == "no_path":
            runs[name]["status"] = "no_path"
            break
    return {
        "cost": best if math.isfinite(best) else None,
        "turns": None if best_path is None else len(best_path) - 2,
        "by": best_name,
        "runs": runs,
        "path": None if best_path is None else [list(p) for p in best_path],
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("maps")
    ap.add_argument("--match", default="*.yaml")
    ap.add_argument("--out", default="-", help="JSON lines file (appended), - for stdout")
    args = ap.parse_args()
    done: set[str] = set()
    if args.out != "-" and Path(args.out).exists():
        done = {json.loads(line)["map"] for line in Path(args.out).read_text().splitlines() if line}

    def seed_first(p: Path) -> tuple[int, str]:
        m = re.search(r"_s(\d+)", p.stem)
        return (int(m.group(1)) if m else 0, p.name)

    for path in sorted(Path(args.maps).glob("*.yaml"), key=seed_first):
        if not fnmatch.fnmatch(path.name, args.match) or path.name in done:
            continue
        problem = Problem.from_map(load_map(path))
        row = {"map": path.name, **reference(problem)}
        line = json.dumps(row)
        if args.out == "-":
            print(line, flush=True)
        else:
            with open(args.out, "a") as fh:
                fh.write(line + "\n")
            print(path.name, row["cost"], row["by"], row["runs"], flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
