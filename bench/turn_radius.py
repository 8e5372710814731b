#!/usr/bin/env python3
"""Fixed-wing corners on a folder of maps: cost with turn radii against the polyline plan.

    python bench/turn_radius.py [MAPS_DIR] [--radii 2,5] [--match GLOB]

Per map: the optimal plan without a turn radius (cost, and whether that polyline is flyable
and clear when flown with arcs of radius R), then the optimal plan with ``turn_radius`` R
(flown cost, turns, time, and the independent checker's verdict on the flown path).
"""

from __future__ import annotations

import argparse
import fnmatch
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from mavmission.planning.dispatch import plan
from mavmission.planning.problem import Problem
from mavmission.world.mapfile import load_map


def main() -> int:
    here = Path(__file__).resolve().parent.parent
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("maps", nargs="?", default=str(here.parent / "shared" / "scenarios"))
    ap.add_argument("--radii", default="2,5")
    ap.add_argument("--match", default="*.yaml")
    ap.add_argument(
        "--time-limit", type=float, default=None, help="override the maps' time_limit (s)"
    )
    args = ap.parse_args()
    radii = [float(r) for r in args.radii.split(",")]
    print(os.popen("uptime").read().strip())
    head = " | ".join(
        f"R={r:g}: cost (turns), time, valid | plain flyable at R={r:g}" for r in radii
    )
    print(f"\n| map | no radius: cost (turns), time | {head} |")
    print("|---|---|" + "---|---|" * len(radii))
    tally = {r: [0, 0, 0] for r in radii}  # solvable, plain not flyable/clear, radius path valid
    for path in sorted(Path(args.maps).glob("*.yaml")):
        if not fnmatch.fnmatch(path.name, args.match):
            continue
        problem = Problem.from_map(load_map(path))
        if args.time_limit:
            problem = replace(problem, time_limit=args.time_limit)
        t = time.perf_counter()
        base = plan(problem)
        t_base = time.perf_counter() - t
        if not base.found:
            print(f"| {path.stem} | {base.status.value}, {t_base:.2f}s |" + " - | - |" * len(radii))
            continue
        cells = [f"{base.cost:.1f} ({base.turns}), {t_base:.2f}s"]
        for r in radii:
            fw = replace(problem, turn_radius=r)
            plain_ok = fw.check(base.waypoints).ok
            t = time.perf_counter()
            res = plan(fw)
            dt = time.perf_counter() - t
            valid = res.found and fw.check(res.waypoints).ok
            tally[r][0] += 1
            tally[r][1] += 0 if plain_ok else 1
            tally[r][2] += 1 if valid else 0
            if res.found:
                d = (res.cost / base.cost - 1) * 100
                cells.append(
                    f"{res.cost:.1f} ({res.turns}) {d:+.1f} %, {dt:.2f}s, "
                    f"{'valid' if valid else '**INVALID**'}"
                )
            else:
                cells.append(f"none ({res.status.value}: {res.reason[:60]}), {dt:.2f}s")
            cells.append("yes" if plain_ok else "**no**")
        print(f"| {path.stem} | " + " | ".join(cells) + " |", flush=True)
    print()
    for r, (n, bad, ok) in tally.items():
        print(
            f"R={r:g}: {ok}/{n} solvable maps planned with a valid flown path; the polyline "
            f"planned without a radius is not flyable/clear at R={r:g} on {bad}/{n}"
        )
    print(os.popen("uptime").read().strip())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
