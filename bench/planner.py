#!/usr/bin/env python3
"""Benchmark the planners on a folder of maps and print a Markdown table per family.

    python bench/planner.py [MAPS_DIR] [--quick] [--only optimal,seed,ompl] [--match GLOB]

Methods: ``optimal`` and ``seed`` (time = median of 3 runs, 1 with --quick) and, when the
``bench`` extra is installed (``pip install -e '.[bench]'``), OMPL's RRT*, PRM* and BIT* with
exact motion checks, snapshots after 1 s and 5 s of solving, each simplified
(``PathSimplifier.simplifyMax`` + exact greedy vertex removal). Every path is checked with
the independent checker; cost/LB uses the optimal planner's certified lower bound.
"""

from __future__ import annotations

import argparse
import fnmatch
import math
import os
import re
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from mavmission.errors import InputError
from mavmission.planning.dispatch import plan
from mavmission.planning.geometry import path_cost
from mavmission.planning.polyworld import PolyWorld
from mavmission.planning.problem import PlanResult, Problem
from mavmission.planning.spatial import Obstacles
from mavmission.world.mapfile import load_map


@dataclass
class Row:
    method: str
    time_s: float
    path: tuple[tuple[float, ...], ...]
    note: str = ""
    #: CPU seconds (process time), shown beside the wall time: on a shared, loaded machine
    #: it is what the run would take alone.
    cpu_s: float = 0.0


def median_time(fn: Callable[[], PlanResult], runs: int) -> tuple[PlanResult, float]:
    result, wall, _ = median_times(fn, runs)
    return result, wall


def median_times(fn: Callable[[], PlanResult], runs: int) -> tuple[PlanResult, float, float]:
    """The last result, and the median wall and CPU seconds over ``runs`` runs."""
    times = []
    cpus = []
    result = None
    for _ in range(runs):
        t = time.perf_counter()
        c = time.process_time()
        result = fn()
        times.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
    assert result is not None
    return result, statistics.median(times), statistics.median(cpus)


def run_ompl(problem: Problem, name: str, budgets: Sequence[float]) -> list[Row]:
    from ompl import base as ob
    from ompl import geometric as og

    try:
        from ompl import util as ou

        ou.setLogLevel(ou.LogLevel.LOG_NONE)
    except Exception:
        pass
    dim = problem.dim
    obs: Any = PolyWorld(problem) if problem.has_polygons else Obstacles.from_problem(problem)
    lo, hi = obs.search_lo, obs.search_hi
    space = ob.RealVectorStateSpace(dim)
    bounds = ob.RealVectorBounds(dim)
    for i in range(dim):
        bounds.setLow(i, float(lo[i]))
        bounds.setHigh(i, float(hi[i]))
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)

    class Valid(ob.StateValidityChecker):  # type: ignore[misc]
        def isValid(self, s: Any) -> bool:
            return obs.point_ok([s[i] for i in range(dim)])

    class Motion(ob.MotionValidator):  # type: ignore[misc]
        def checkMotion(self, s1: Any, s2: Any, *rest: Any) -> bool:
            return obs.segment_free([s1[i] for i in range(dim)], [s2[i] for i in range(dim)])

    checker = Valid(si)
    motion = Motion(si)
    si.setStateValidityChecker(checker)
    si.setMotionValidator(motion)
    si.setup()
    start = space.allocState()
    goal = space.allocState()
    for i in range(dim):
        start[i] = float(problem.start[i])
        goal[i] = float(problem.goal[i])
    pdef = ob.ProblemDefinition(si)
    pdef.setStartAndGoalStates(start, goal, 1e-9)
    pdef.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
    planner = getattr(og, name)(si)
    planner.setProblemDefinition(pdef)
    planner.setup()
    rows = []
    spent = 0.0
    t0 = time.perf_counter()
    for budget in budgets:
        planner.solve(max(0.01, budget - spent))
        spent = budget
        path: tuple[tuple[float, ...], ...] = ()
        if pdef.hasExactSolution():
            geo = og.PathGeometric(pdef.getSolutionPath())
            og.PathSimplifier(si).simplifyMax(geo)
            pts = [
                tuple(float(geo.getState(k)[i]) for i in range(dim))
                for k in range(geo.getStateCount())
            ]
            pts[0], pts[-1] = tuple(problem.start), tuple(problem.goal)
            path = tuple(_greedy_drop(pts, obs))
        rows.append(Row(f"{name}@{budget:g}s", time.perf_counter() - t0, path))
    return rows


def _greedy_drop(pts: list[tuple[float, ...]], obs: Any) -> list[tuple[float, ...]]:
    i = 1
    while i < len(pts) - 1:
        if obs.segment_free(pts[i - 1], pts[i + 1]):
            del pts[i]
        else:
            i += 1
    return pts


def fmt(row: Row, problem: Problem, lb: float) -> str:
    cpu = f" (cpu {row.cpu_s:.2f}s)" if row.cpu_s else ""
    if not row.path:
        return f"none{(' (' + row.note + ')') if row.note else ''}, {row.time_s:.2f}s{cpu}"
    ok = problem.check(row.path).ok
    cost = path_cost(row.path, problem.turn_cost)
    gap = f" x{cost / lb:.3f}" if lb > 0 and math.isfinite(lb) else ""
    return f"{cost:.2f} ({len(row.path) - 2}){gap}, {row.time_s:.2f}s{cpu}" + (
        "" if ok else " **INVALID**"
    )


def main(argv: Sequence[str] | None = None) -> int:
    here = Path(__file__).resolve().parent.parent
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("maps", nargs="?", default=str(here.parent / "shared" / "scenarios"))
    ap.add_argument("--quick", action="store_true", help="1 run per method, OMPL at 1 s only")
    ap.add_argument("--only", default="optimal,seed,ompl", help="methods to run")
    ap.add_argument("--match", default="*.yaml", help="glob on map file names")
    ap.add_argument("--seed-time", type=float, default=5.0, help="seed planner budget (s)")
    ap.add_argument(
        "--time-limit",
        type=float,
        default=None,
        help="optimal planner's safety-net time limit (s), instead of the map's",
    )
    args = ap.parse_args(argv)
    methods = set(args.only.split(","))
    runs = 1 if args.quick else 3
    budgets = [1.0] if args.quick else [1.0, 5.0]
    files = sorted(
        (p for p in Path(args.maps).glob("*.yaml") if fnmatch.fnmatch(p.name, args.match)),
        key=_sort_key,
    )
    if not files:
        print(f"no maps matching {args.match} in {args.maps}", file=sys.stderr)
        return 2
    have_seed = False
    if "seed" in methods:
        try:
            import mavmission.planning.seed  # noqa: F401

            have_seed = True
        except ImportError:
            print("seed: mavmission.planning.seed is not installed; skipped", file=sys.stderr)
    have_ompl = False
    if "ompl" in methods:
        try:
            import ompl.geometric  # noqa: F401

            have_ompl = True
        except ImportError as exc:
            print(f"ompl: cannot import ({exc}); skipped", file=sys.stderr)
    refs = _references(Path(args.maps) / "BASELINES.md")
    current = None
    header: list[str] = []
    for path in files:
        family = _family(path.name)
        problem = Problem.from_map(load_map(path))
        if args.time_limit is not None:
            problem = replace(problem, time_limit=args.time_limit)
        opt, t_opt, c_opt = median_times(lambda p=problem: plan(p, "optimal"), runs)
        lb = opt.lower_bound
        rows = [Row("optimal", t_opt, opt.waypoints, "" if opt.found else opt.status.value, c_opt)]
        if have_seed:
            sp = replace(problem, time_limit=args.seed_time)
            try:
                seed, t_seed = median_time(lambda p=sp: plan(p, "seed"), runs)
                rows.append(
                    Row("seed", t_seed, seed.waypoints, "" if seed.found else seed.status.value)
                )
            except InputError:
                rows.append(Row("seed", 0.0, (), "refused: polygons"))
        if have_ompl:
            for name in ("RRTstar", "PRMstar", "BITstar"):
                rows.extend(run_ompl(problem, name, budgets))
        if family != current:
            current = family
            header = [r.method for r in rows]
            print(f"\n### {family}\n")
            extra = " best ref | <= ref |" if refs else ""
            print("| N | LB | " + " | ".join(header) + " |" + extra)
            print("|---|---|" + "---|" * len(header) + ("---|---|" if refs else ""))
        lb_text = (
            f"{lb:.1f}"
            if math.isfinite(lb)
            else "no path (proved)"
            if opt.status.value == "no_path"
            else "-"
        )
        n = re.search(r"N(\d+)(_s\d+)?", path.name)
        cells = [fmt(r, problem, lb) for r in rows]
        if refs:
            ref = refs.get(path.stem)
            if ref is None:
                cells += ["-", "proved" if opt.status.value == "no_path" else "-"]
            else:
                ok = opt.found and opt.cost <= ref + 0.005
                cells += [f"{ref:.2f}", "yes" if ok else f"NO (+{opt.cost - ref:.2f})"]
        print(
            f"| {(n.group(1) + (n.group(2) or '').replace('_', ' ')) if n else path.stem} "
            f"| {lb_text} | " + " | ".join(cells) + " |",
            flush=True,
        )
    print()
    print(f"cells: cost (turns) xCOST/LB, time (median of {runs}); machine: {os.cpu_count()} cores")
    print(f"reference computation: {reference_seconds():.3f} s; load average: {_load()}")
    return 0


def _references(baselines: Path) -> dict[str, float]:
    """Per map: the cheapest cost any reference method reached, from a BASELINES.md table
    whose header names ``best_known`` (cells ``cost (turns) time``; "better: X" counts)."""
    if not baselines.is_file():
        return {}
    out: dict[str, float] = {}
    in_table = False
    for line in baselines.read_text().splitlines():
        if line.startswith("|") and "best_known" in line:
            in_table = True
            continue
        if not in_table or not line.startswith("|"):
            in_table = in_table and line.startswith("|")
            continue
        cells = [c.strip() for c in line.strip("|").split("|")]
        if len(cells) < 5 or cells[0].startswith("---"):
            continue
        costs = [float(m) for c in cells[4:] for m in re.findall(r"(?:^|better: )([0-9.]+) \(", c)]
        if costs:
            out[cells[0]] = min(costs)
    return out


def reference_seconds() -> float:
    """A fixed numpy workload, timed beside the planners so that loaded runs can be compared."""
    import numpy as np

    rng = np.random.default_rng(0)
    a = rng.random((300, 300))
    t = time.perf_counter()
    for _ in range(20):
        a = np.tanh(a @ a.T / 300.0)
        np.sort(rng.random(200_000))
    return time.perf_counter() - t


def _load() -> str:
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "unknown"


def _family(name: str) -> str:
    m = re.match(r"(.+?)_(\dd)_N\d+", name)
    return f"{m.group(1)}, {m.group(2).upper()}" if m else name


def _sort_key(p: Path) -> tuple[str, int]:
    m = re.search(r"N(\d+)", p.name)
    return (_family(p.name), int(m.group(1)) if m else 0)


if __name__ == "__main__":
    raise SystemExit(main())
