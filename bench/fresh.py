#!/usr/bin/env python3
"""Timing of the optimal planner beside a reference computation, and the fresh-map summary.

    python bench/fresh.py time MAP.yaml... [--runs 3]
    python bench/fresh.py summary REF.jsonl [--ompl OMPL.md ...]

``time``: per map, the planner's time (median of ``--runs``) and, in the same run, the time
of a reference computation on the same map (the exact shortest-path length bound with 10x
the planner's work cap, median of ``--runs``), so that a loaded machine shows in both;
``uptime`` before and after. ``summary``: from bench/reference.py's output, the planner's
cost against the reference per map and the distribution (median, 90th percentile, worst) of
the excess; with ``--ompl`` (bench/planner.py --only ompl tables of the same maps) also the
best OMPL cost per map.
"""

from __future__ import annotations

import argparse
import fnmatch
import json
import math
import os
import re
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from mavmission.planning.dispatch import plan
from mavmission.planning.lowerbound import length_bound_2d, length_bound_3d
from mavmission.planning.problem import Problem
from mavmission.world.mapfile import load_map


def _time(paths: list[str], runs: int) -> None:
    print(os.popen("uptime").read().strip())
    print("\n| map | N | status | cost (turns) | plan time (median) | reference time | ratio |")
    print("|---|---|---|---|---|---|---|")
    for name in paths:
        problem = Problem.from_map(load_map(name))
        pt, rt = [], []
        res = None
        for _ in range(runs):
            t = time.perf_counter()
            res = plan(problem)
            pt.append(time.perf_counter() - t)
            t = time.perf_counter()
            if problem.dim == 2:
                length_bound_2d(problem, time.monotonic() + 600, work=30_000)
            else:
                length_bound_3d(problem)
            rt.append(time.perf_counter() - t)
        assert res is not None
        p, r = statistics.median(pt), statistics.median(rt)
        cost = f"{res.cost:.1f} ({res.turns})" if res.found else "-"
        print(
            f"| {Path(name).stem} | {len(problem.radii)} | {res.status.value} | {cost} | "
            f"{p:.2f} s | {r:.2f} s | {p / r if r > 0 else math.inf:.1f} |",
            flush=True,
        )
    print(os.popen("uptime").read().strip())


def _ompl_rows(md: Path, maps_dir: Path, match: str) -> dict[str, float]:
    """Best OMPL cost per map from a bench/planner.py table (rows in its file order)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from planner import _sort_key  # the same order bench/planner.py printed

    files = sorted(
        (p for p in maps_dir.glob("*.yaml") if fnmatch.fnmatch(p.name, match)), key=_sort_key
    )
    rows = [ln for ln in md.read_text().splitlines() if re.match(r"\| \d+( s\d+)? \|", ln)]
    out = {}
    for path, row in zip(files, rows, strict=False):
        cells = [c.strip() for c in row.strip("|").split("|")]
        costs = [float(m.group(1)) for c in cells[3:] if (m := re.match(r"([\d.]+) \(", c))]
        first = re.match(r"([\d.]+) \(", cells[2])
        out[path.name] = min(costs) if costs else math.inf
        out[path.name + "#optimal"] = float(first.group(1)) if first else math.inf
    return out


def _summary(ref: Path, ompl: list[str]) -> None:
    rows = [json.loads(ln) for ln in ref.read_text().splitlines() if ln.strip()]
    best_ompl: dict[str, float] = {}
    for spec in ompl:
        md, maps_dir, match = spec.split(":")
        best_ompl.update(_ompl_rows(Path(md), Path(maps_dir), match))
    print("| map | reference (turns, by) | optimal (default) | excess | best OMPL | <= OMPL |")
    print("|---|---|---|---|---|---|")
    excess = []
    for r in sorted(rows, key=lambda r: r["map"]):
        if r["cost"] is None:
            print(f"| {r['map']} | no path | - | - | - | - |")
            continue
        d = r["runs"]["default"]["cost"]
        e = (d / r["cost"] - 1.0) * 100.0
        excess.append(e)
        o = best_ompl.get(r["map"], math.nan)
        check = best_ompl.get(r["map"] + "#optimal")
        note = "" if check is None or abs(check - d) < 0.06 else f" (table row says {check})"
        ok = "-" if math.isnan(o) else ("yes" if d <= o + 1e-9 else "**no**")
        print(
            f"| {r['map']} | {r['cost']:.2f} ({r['turns']}, {r['by']}) | {d:.2f} | "
            f"{e:+.2f} % | {o:.1f}{note} | {ok} |"
        )
    if excess:
        excess.sort()
        p90 = excess[min(len(excess) - 1, math.ceil(0.9 * len(excess)) - 1)]
        within2 = sum(1 for e in excess if e <= 2.0)
        print(
            f"\n{len(excess)} solvable maps: excess median {statistics.median(excess):.2f} %, "
            f"90th percentile {p90:.2f} %, worst {excess[-1]:.2f} %; within 2 %: {within2}, "
            f"within 5 %: {sum(1 for e in excess if e <= 5.0)}"
        )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("time")
    t.add_argument("maps", nargs="+")
    t.add_argument("--runs", type=int, default=3)
    s = sub.add_parser("summary")
    s.add_argument("ref")
    s.add_argument("--ompl", action="append", default=[], help="TABLE.md:MAPS_DIR:GLOB")
    args = ap.parse_args()
    if args.cmd == "time":
        _time(args.maps, args.runs)
    else:
        _summary(Path(args.ref), args.ompl)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
