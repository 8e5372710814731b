"""Time ``plot_plan`` on random maps of growing size (PNG and SVG); prints a table.

Usage: ``python bench/plot_speed.py [N ...]`` (default 200 1000 5000). No shared data needed.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from mavmission.files.plot import plot_plan
from mavmission.planning.problem import PlanResult, PlanStatus, Problem


def main(sizes: list[int]) -> None:
    rng = np.random.default_rng(1)
    print(f"{'N':>6} {'dim':>3} {'png s':>7} {'svg s':>7} {'png KB':>8} {'svg KB':>8}")
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            for dim in (2, 3):
                problem = Problem(
                    start=(0.0,) * dim,
                    goal=(100.0,) * dim,
                    centers=rng.uniform(0, 100, size=(n, dim)),
                    radii=rng.uniform(0.3, 1.5, size=n),
                    bounds=((0.0,) * dim, (100.0,) * dim),
                )
                result = PlanResult(
                    "seed",
                    PlanStatus.SOLVED,
                    waypoints=((0.0,) * dim, (30.0,) + (70.0,) * (dim - 1), (100.0,) * dim),
                    lower_bound=100.0,
                )
                raw = problem.radii * 0.8
                times, sizes_kb = [], []
                for suffix in (".png", ".svg"):
                    out = Path(tmp) / f"p{n}_{dim}{suffix}"
                    t0 = time.perf_counter()
                    plot_plan(problem, result, out, raw_radii=raw)
                    times.append(time.perf_counter() - t0)
                    sizes_kb.append(out.stat().st_size / 1024)
                print(
                    f"{n:>6} {dim:>3} {times[0]:>7.2f} {times[1]:>7.2f} "
                    f"{sizes_kb[0]:>8.0f} {sizes_kb[1]:>8.0f}"
                )


if __name__ == "__main__":
    main([int(a) for a in sys.argv[1:]] or [200, 1000, 5000])
