#!/usr/bin/env python3
"""Benchmark ``mavmission batch`` against a plain loop of in-process jobs, on the same maps.

    python bench/batch.py [MAPS_DIR] [--maps 40] [--trivial 200] [--rounds 1]

Without MAPS_DIR it writes its own 40 maps of 200-1000 circles into a temporary folder
(seeded uniform fields). In one run, on the same maps:

- ``loop``: ``load_map`` + ``run_job`` (what ``mavmission plan MAP -o .../mission.plan``
  does) for each map in this process, one after the other;
- ``batch --workers 1`` and ``batch --workers 2``: the command, in a fresh process each,
  wall clock from start to exit (Python start-up, cluster start and stop included).

Then the fixed cost (``batch --workers 1`` on one map whose straight line is free) and the
per-map cost of the engine (``--trivial`` such maps, on 1 and 2 workers), which is what
the scheduler's per-task overhead amounts to. It checks that all three give the same cost
and path for every map, and prints Markdown tables with ``uptime`` load and a reference
computation (one map planned in-process) timed before and after.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from mavmission.pipeline import JobOptions, run_job
from mavmission.world.mapfile import load_map

ORIGIN = "{lat: 47.397742, lon: 8.545594, alt: 488.0}"


def field(seed: int, n: int, *, clear_line: bool = False) -> str:
    """A seeded uniform field of ``n`` circles in [0, 100]^2, start (1, 1), goal (99, 99)."""
    rng = random.Random(seed)
    start, goal = (1.0, 1.0), (99.0, 99.0)
    spread = 100.0 / math.sqrt(n)
    lines: list[str] = []
    while len(lines) < n:
        c = (rng.uniform(0, 100), rng.uniform(0, 100))
        r = rng.uniform(0.1, 0.3) * spread
        if min(math.dist(c, p) for p in (start, goal)) <= r + 0.5:
            continue
        if clear_line and abs(c[0] - c[1]) / math.sqrt(2) <= r + 0.5:
            continue
        lines.append(f"  - {{center: [{c[0]:.3f}, {c[1]:.3f}], radius: {r:.3f}}}")
    return (
        f"version: 1\norigin: {ORIGIN}\nstart: [1, 1]\ngoal: [99, 99]\naltitude: 20\n"
        "bounds: {min: [0, 0], max: [100, 100]}\nobstacles:\n" + "\n".join(lines) + "\n"
    )


def make_maps(folder: Path, count: int) -> None:
    for i in range(count):
        n = 200 + (800 * i) // max(1, count - 1)  # 200 ... 1000
        (folder / f"field-{i:03d}-n{n}.yaml").write_text(field(1000 + i, n))


def uptime() -> str:
    with open("/proc/loadavg") as fh:
        return " ".join(fh.read().split()[:3])


def reference(path: Path) -> float:
    """Seconds to plan one map in this process (the machine's speed right now)."""
    spec = load_map(path)
    t = time.perf_counter()
    run_job(spec, JobOptions())
    return time.perf_counter() - t


def loop(maps: list[Path], out: Path) -> tuple[float, dict[str, Any]]:
    results = {}
    t0 = time.perf_counter()
    for path in maps:
        folder = out / path.stem
        folder.mkdir(parents=True)
        report = run_job(load_map(path), JobOptions(plan_file=str(folder / "mission.plan")))
        results[path.stem] = report.to_json()
    return time.perf_counter() - t0, results


def batch(args: list[str], out: Path) -> tuple[float, dict[str, Any]]:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    cmd = [sys.executable, "-m", "mavmission", "batch", *args, "-o", str(out), "--json"]
    t0 = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=3600, env=env)
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        raise SystemExit(f"batch failed ({done.returncode}): {done.stderr[-2000:]}")
    summary = json.loads(done.stdout)
    results = {
        row["name"]: json.loads((out / row["name"] / "result.json").read_text())
        for row in summary["rows"]
    }
    return wall, results


def same(a: dict[str, Any], b: dict[str, Any]) -> bool:
    return all(a[k]["path"] == b[k]["path"] and a[k]["cost"] == b[k]["cost"] for k in a)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("maps_dir", nargs="?", help="folder of maps (default: generate 40)")
    ap.add_argument("--maps", type=int, default=40, help="maps to generate or take (40)")
    ap.add_argument("--trivial", type=int, default=200, help="straight-line maps (200)")
    ap.add_argument("--rounds", type=int, default=1, help="loop, w1, w2 repeated (1)")
    ap.add_argument("--engine-only", action="store_true", help="only the engine-cost table")
    args = ap.parse_args()

    with tempfile.TemporaryDirectory(prefix="bench-batch-") as tmp_name:
        tmp = Path(tmp_name)
        src = tmp / "maps"
        src.mkdir()
        if args.maps_dir:
            for p in sorted(Path(args.maps_dir).glob("*.yaml"))[: args.maps]:
                (src / p.name).write_bytes(p.read_bytes())
        else:
            make_maps(src, args.maps)
        maps = sorted(src.glob("*.yaml"))
        sizes = [len(load_map(p).obstacles) for p in maps]
        trivial = tmp / "trivial"
        trivial.mkdir()
        for i in range(args.trivial):
            (trivial / f"line-{i:04d}.yaml").write_text(field(i, 5, clear_line=True))

        load0, ref0 = uptime(), reference(maps[0])
        rounds = []
        for k in range(0 if args.engine_only else args.rounds):
            t_loop, r_loop = loop(maps, tmp / f"loop{k}")
            t_w1, r_w1 = batch([str(src), "--workers", "1"], tmp / f"w1-{k}")
            t_w2, r_w2 = batch([str(src), "--workers", "2"], tmp / f"w2-{k}")
            rounds.append(((t_loop, r_loop), (t_w1, r_w1), (t_w2, r_w2)))
        load1, ref1 = uptime(), reference(maps[0])
        t_fixed, _ = batch([str(trivial / "line-0000.yaml"), "--workers", "1"], tmp / "f")
        t_t1, _ = batch([str(trivial), "--workers", "1"], tmp / "t1")
        t_t2, _ = batch([str(trivial), "--workers", "2"], tmp / "t2")
        t_tl, _ = loop(sorted(trivial.glob("*.yaml")), tmp / "tl")
        load2 = uptime()

    n = len(maps)
    ok = all(same(r[0][1], r[1][1]) and same(r[0][1], r[2][1]) for r in rounds) or not rounds
    print(
        f"{n} maps, {min(sizes)}-{max(sizes)} obstacles (median "
        f"{statistics.median(sizes):.0f}); load (1/5/15 min) before {load0}, after the "
        f"runs {load1}, at the end {load2}; reference (one map in-process) "
        f"{ref0:.3f} s before, {ref1:.3f} s after; cpus {os.cpu_count()}"
    )
    print(f"costs and paths identical in every run: {'yes' if ok else 'NO'}\n")
    print("| round | run | wall s | per map s | planner s (sum) | speed-up vs loop | overhead |")
    print("|---:|---|---:|---:|---:|---:|---:|")
    names = ("loop of in-process jobs", "batch --workers 1", "batch --workers 2")
    for k, runs in enumerate(rounds, 1):
        t_loop = runs[0][0]
        for name, (t, results) in zip(names, runs, strict=True):
            planner = sum(r["time_s"] for r in results.values())
            over = "-" if t is t_loop else f"{100 * (t - t_loop) / t_loop:+.1f} %"
            print(
                f"| {k} | {name} | {t:.2f} | {t / n:.3f} | {planner:.2f} | "
                f"{t_loop / t:.2f}x | {over} |"
            )
    k = args.trivial
    e1 = (t_t1 - t_fixed) / max(1, k - 1)
    e2 = (t_t2 - t_fixed) / max(1, k - 1)
    print("\n| engine cost | value |")
    print("|---|---:|")
    print(
        f"| fixed: `batch --workers 1` on one straight-line map, start to exit | {t_fixed:.2f} s |"
    )
    print(f"| per map, {k} straight-line maps (5 circles), 1 worker | {1000 * e1:.1f} ms |")
    print(f"| per map, {k} straight-line maps (5 circles), 2 workers | {1000 * e2:.1f} ms |")
    print(f"| per map, the same {k} maps, loop of in-process jobs | {1000 * t_tl / k:.1f} ms |")


if __name__ == "__main__":
    main()
