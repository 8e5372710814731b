"""Reroute cost and time of the example missions (docs/routes.md), in process.

For every mission file in FOLDER (``.plan``, ``.waypoints``) whose name starts with the stem
of a map there (``cmac-survey.plan`` -> ``cmac.yaml``): legs checked, legs rerouted,
waypoints added, extra length and extra cost (``length + turn_cost x turns``) of the
detours, and the time of ``reroute_mission`` (median of ``--tries``, interleaved with a
reference computation, planning ``missions/demo.yaml``, so machine load shows in both).

Usage: python bench/reroute.py [FOLDER] [--tries 5]    (FOLDER default: missions/routes)
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

from mavmission.files.missionfile import read_mission_file
from mavmission.planning.dispatch import plan
from mavmission.planning.problem import Problem
from mavmission.routes.obstacles import read_obstacles
from mavmission.routes.reroute import reroute_mission
from mavmission.world.mapfile import load_map

ROOT = Path(__file__).resolve().parent.parent


def pairs(folder: Path) -> list[tuple[Path, Path]]:
    maps = {p.stem: p for p in folder.glob("*.yaml")}
    out = []
    for mission in sorted([*folder.glob("*.plan"), *folder.glob("*.waypoints")]):
        stem = next(
            (s for s in sorted(maps, key=len, reverse=True) if mission.name.startswith(s)), None
        )
        if stem is not None:
            out.append((mission, maps[stem]))
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", nargs="?", default=str(ROOT / "missions" / "routes"))
    parser.add_argument("--tries", type=int, default=5)
    args = parser.parse_args()
    cases = pairs(Path(args.folder))
    if not cases:
        raise SystemExit(f"{args.folder}: no mission file with a map of the same prefix")
    reference = Problem.from_map(load_map(ROOT / "missions" / "demo.yaml"))
    times: dict[str, list[float]] = {m.name: [] for m, _ in cases}
    times["reference: plan demo.yaml"] = []
    results = {}
    for _ in range(args.tries):
        t0 = time.perf_counter()
        plan(reference)
        times["reference: plan demo.yaml"].append(time.perf_counter() - t0)
        for mission_file, map_file in cases:
            mission = read_mission_file(mission_file)
            world = read_obstacles([map_file], mission)
            t0 = time.perf_counter()
            result = reroute_mission(mission, world)
            times[mission_file.name].append(time.perf_counter() - t0)
            results[mission_file.name] = result
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    print(
        f"reroute, median of {args.tries} interleaved runs; load average "
        f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores"
    )
    print()
    head = (
        "| mission | items | legs | crossing | rerouted | +waypoints | +length m | +cost | time s |"
    )
    print(head)
    print("|---|---|---|---|---|---|---|---|---|")
    for mission_file, _ in cases:
        r = results[mission_file.name]
        print(
            f"| {mission_file.name} | {len(r.original.items)} -> {len(r.mission.items)} | "
            f"{len(r.before.legs)} | {len(r.before.crossing)} | {len(r.changed)} | "
            f"{sum(c.added for c in r.changed)} | {r.extra_length:.2f} | {r.extra_cost:.2f} | "
            f"{statistics.median(times[mission_file.name]):.3f} |"
        )
    ref = statistics.median(times["reference: plan demo.yaml"])
    print(f"| reference: plan missions/demo.yaml | | | | | | | | {ref:.3f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
