#!/usr/bin/env python3
"""Generate polygon benchmark maps of the families in ../shared/scenarios-polygons/.

    python bench/polygon_maps.py --seeds 2-4 --out DIR [--sizes 10,100,1000,5000]

Families (as that folder's README describes them; sizes and densities calibrated on its
public seed-1 maps): ``city`` (street grid of 2x2-lot blocks, 10 m lots, 6 m streets, about
80 % of the lots built with a rectangle or an L, sides 2-8 m), ``rocks`` (random convex
polygons, 3-9 vertices on a random ellipse), ``concave`` (a big U around the start opening
away from the goal, plus U-, L- and C-shaped walls 0.4-1 m thick outside the trap),
``mixed`` (half circles, half rocks) and ``unsolvable`` (the goal inside a ring of
overlapping quadrilaterals, rocks elsewhere). Start and goal keep r + 0.5 m from everything.
Every map is written with the same fields as the public ones (map format v1).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from mavmission.world.obstacles import point_polygon_distance

R = 0.5
Poly = list[tuple[float, float]]
Circle = tuple[tuple[float, float], float]


def _side(n: int) -> float:
    return 100.0 if n <= 100 else 100.0 * math.sqrt(n / 100.0)


def _rock(rng: np.random.Generator, c: np.ndarray, scale: float = 1.0) -> Poly:
    k = int(rng.integers(3, 10))
    a, b = rng.uniform(1.5, 4.5) * scale, rng.uniform(1.0, 3.5) * scale
    rot = rng.uniform(0, 2 * math.pi)
    t = np.sort(rng.uniform(0, 2 * math.pi, k))
    while k >= 3 and np.min(np.diff(np.concatenate([t, [t[0] + 2 * math.pi]]))) < 0.15:
        t = np.sort(rng.uniform(0, 2 * math.pi, k))
    x, y = a * np.cos(t), b * np.sin(t)
    pts = np.stack(
        [x * math.cos(rot) - y * math.sin(rot), x * math.sin(rot) + y * math.cos(rot)], 1
    )
    return [(round(float(p[0] + c[0]), 3), round(float(p[1] + c[1]), 3)) for p in pts]


def _clear(p: np.ndarray, polys: list[Poly], circles: list[Circle], gap: float) -> bool:
    if any(point_polygon_distance(p, q) < gap for q in polys):
        return False
    return all(math.dist(p, c) - r >= gap for c, r in circles)


def _keep_clear(
    start: np.ndarray, goal: np.ndarray, polys: list[Poly], circles: list[Circle]
) -> tuple[list[Poly], list[Circle]]:
    gap = R + 0.5 + 1e-3
    polys = [q for q in polys if _clear(start, [q], [], gap) and _clear(goal, [q], [], gap)]
    circles = [c for c in circles if _clear(start, [], [c], gap) and _clear(goal, [], [c], gap)]
    return polys, circles


def city(
    n: int, rng: np.random.Generator
) -> tuple[float, np.ndarray, np.ndarray, list[Poly], list[Circle]]:
    k = {10: 2, 100: 6, 1000: 18, 5000: 40}.get(n, max(2, round(math.sqrt(n / 3.2))))
    side = k * 26.0 + 6.0
    polys: list[Poly] = []
    for bx in range(k):
        for by in range(k):
            for lx in range(2):
                for ly in range(2):
                    if rng.random() > 0.8:
                        continue
                    x0 = 6.0 + bx * 26.0 + lx * 10.0
                    y0 = 6.0 + by * 26.0 + ly * 10.0
                    w, h = rng.uniform(2, 8), rng.uniform(2, 8)
                    ox, oy = x0 + rng.uniform(0, 10 - w), y0 + rng.uniform(0, 10 - h)
                    if rng.random() < 0.65:
                        ring = [(ox, oy), (ox + w, oy), (ox + w, oy + h), (ox, oy + h)]
                    else:
                        cw, ch = rng.uniform(0.3, 0.7) * w, rng.uniform(0.3, 0.7) * h
                        ring = [
                            (ox, oy),
                            (ox + w, oy),
                            (ox + w, oy + h - ch),
                            (ox + w - cw, oy + h - ch),
                            (ox + w - cw, oy + h),
                            (ox, oy + h),
                        ]
                    polys.append([(round(x, 3), round(y, 3)) for x, y in ring])
    rng.shuffle(polys)  # type: ignore[arg-type]
    start, goal = np.array([3.0, 3.0]), np.array([side - 3.0, side - 3.0])
    return side, start, goal, polys[:n], []


def rocks(
    n: int, rng: np.random.Generator
) -> tuple[float, np.ndarray, np.ndarray, list[Poly], list[Circle]]:
    side = _side(n)
    start, goal = np.array([0.05 * side] * 2), np.array([0.95 * side] * 2)
    polys = [_rock(rng, rng.uniform(0, side, 2)) for _ in range(n)]
    polys, _ = _keep_clear(start, goal, polys, [])
    while len(polys) < n:
        more, _ = _keep_clear(start, goal, [_rock(rng, rng.uniform(0, side, 2))], [])
        polys += more
    return side, start, goal, polys, []


def mixed(
    n: int, rng: np.random.Generator
) -> tuple[float, np.ndarray, np.ndarray, list[Poly], list[Circle]]:
    side = _side(n)
    start, goal = np.array([0.05 * side] * 2), np.array([0.95 * side] * 2)
    polys: list[Poly] = []
    circles: list[Circle] = []
    while len(polys) + len(circles) < n:
        c = rng.uniform(0, side, 2)
        if len(circles) < n // 2:
            cand_c = [
                (
                    (round(float(c[0]), 3), round(float(c[1]), 3)),
                    round(float(rng.uniform(1.5, 4.0)), 3),
                )
            ]
            circles += _keep_clear(start, goal, [], cand_c)[1]
        else:
            polys += _keep_clear(start, goal, [_rock(rng, c)], [])[0]
    return side, start, goal, polys, circles


def _wall(rng: np.random.Generator, c: np.ndarray) -> Poly:
    """A U, L or C wall (0.4-1 m thick, 3-8 m across), randomly rotated."""
    t = rng.uniform(0.4, 1.0)
    w, h = rng.uniform(3, 8), rng.uniform(3, 8)
    kind = rng.choice(["U", "L", "C"])
    if kind == "L":
        ring = [(0, 0), (w, 0), (w, t), (t, t), (t, h), (0, h)]
    else:  # U (opening up) and C (opening right) are the same shape rotated
        ring = [(0, 0), (w, 0), (w, h), (w - t, h), (w - t, t), (t, t), (t, h), (0, h)]
        if kind == "C":
            ring = [(y, -x + w) for x, y in ring][::-1]
            ring = ring[::-1]
    rot = rng.uniform(0, 2 * math.pi)
    cs, sn = math.cos(rot), math.sin(rot)
    pts = [(c[0] + x * cs - y * sn, c[1] + x * sn + y * cs) for x, y in ring]
    area = sum(a[0] * b[1] - b[0] * a[1] for a, b in zip(pts, pts[1:] + pts[:1], strict=True))
    if area < 0:
        pts = pts[::-1]
    return [(round(x, 3), round(y, 3)) for x, y in pts]


def concave(
    n: int, rng: np.random.Generator
) -> tuple[float, np.ndarray, np.ndarray, list[Poly], list[Circle]]:
    side = _side(n)
    # Trap proportions measured on the public maps (N <= 100: fixed size; above: scaled).
    if side <= 100:
        half, depth, off, sx = 11.5, 22.0, 6.5, 0.285 * side
    else:
        half, depth, sx = 0.103 * side, 0.22 * side, 0.297 * side
        off = 0.24 * depth
    sy = 0.5 * side
    start = np.array([sx, sy])
    goal = np.array([0.9 * side, sy + rng.uniform(-0.03, 0.03) * side])
    t = 1.5
    x1 = sx + off
    x0 = x1 - depth
    y0, y1 = sy - half, sy + half
    trap = [
        (x0, y0),
        (x1, y0),
        (x1, y1),
        (x0, y1),
        (x0, y1 - t),
        (x1 - t, y1 - t),
        (x1 - t, y0 + t),
        (x0, y0 + t),
    ]
    polys: list[Poly] = [[(round(x, 3), round(y, 3)) for x, y in trap]]
    box = (x0 - 2, y0 - 2, x1 + 2, y1 + 2)
    while len(polys) < n:
        c = rng.uniform(0, side, 2)
        wall = _wall(rng, c)
        xs, ys = [p[0] for p in wall], [p[1] for p in wall]
        if max(xs) > box[0] and min(xs) < box[2] and max(ys) > box[1] and min(ys) < box[3]:
            continue
        polys += _keep_clear(start, goal, [wall], [])[0]
    return side, start, goal, polys, []


def unsolvable(
    n: int, rng: np.random.Generator
) -> tuple[float, np.ndarray, np.ndarray, list[Poly], list[Circle]]:
    side = _side(n)
    start = np.array([0.05 * side] * 2)
    goal = rng.uniform(0.4, 0.8, 2) * side
    m = int(rng.integers(8, 13))
    rad = max(5.0, 0.05 * side) * rng.uniform(0.9, 1.1)
    ring: list[Poly] = []
    for k in range(m):
        a0 = 2 * math.pi * k / m - 0.1
        a1 = 2 * math.pi * (k + 1) / m + 0.1
        quad = [
            (goal[0] + rad * math.cos(a0), goal[1] + rad * math.sin(a0)),
            (goal[0] + (rad + 2.0) * math.cos(a0), goal[1] + (rad + 2.0) * math.sin(a0)),
            (goal[0] + (rad + 2.0) * math.cos(a1), goal[1] + (rad + 2.0) * math.sin(a1)),
            (goal[0] + rad * math.cos(a1), goal[1] + rad * math.sin(a1)),
        ]
        ring.append([(round(x, 3), round(y, 3)) for x, y in quad])
    polys = list(ring)
    while len(polys) < n:
        c = rng.uniform(0, side, 2)
        if math.dist(c, goal) < rad + 8:
            continue
        polys += _keep_clear(start, goal, [_rock(rng, c)], [])[0]
    return side, start, goal, polys, []


FAMILIES: dict[
    str,
    Callable[
        [int, np.random.Generator], tuple[float, np.ndarray, np.ndarray, list[Poly], list[Circle]]
    ],
] = {
    "city": city,
    "rocks": rocks,
    "concave": concave,
    "mixed": mixed,
    "unsolvable": unsolvable,
}


def write_map(
    path: Path,
    name: str,
    side: float,
    start: np.ndarray,
    goal: np.ndarray,
    polys: list[Poly],
    circles: list[Circle],
) -> None:
    lines = [
        "version: 1",
        f"name: {name}",
        "origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}",
        f"start: [{start[0]:.3f}, {start[1]:.3f}]",
        f"goal: [{goal[0]:.3f}, {goal[1]:.3f}]",
        "altitude: 30",
        f"bounds: {{min: [0.0, 0.0], max: [{side:.3f}, {side:.3f}]}}",
        "vehicle: {radius: 0.0, firmware: px4}",
        f"safety_margin: {R}",
        "planner: {algorithm: optimal, turn_cost: 10}",
        "obstacles:",
    ]
    items: list[str] = []
    for k, q in enumerate(polys, start=1):
        pts = ", ".join(f"[{x}, {y}]" for x, y in q)
        items.append(f"  - {{polygon: [{pts}], name: p{k}}}")
    for c, r in circles:
        items.append(f"  - {{center: [{c[0]}, {c[1]}], radius: {r}}}")
    order = np.random.default_rng(len(items)).permutation(len(items))
    lines += [items[i] for i in order]
    path.write_text("\n".join(lines) + "\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--seeds", default="2-4", help="seed or range, e.g. 2-4")
    ap.add_argument("--sizes", default="10,100,1000,5000")
    ap.add_argument("--families", default=",".join(FAMILIES))
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    lo, _, hi = args.seeds.partition("-")
    seeds = range(int(lo), int(hi or lo) + 1)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for seed in seeds:
        for fam in args.families.split(","):
            for n in (int(x) for x in args.sizes.split(",")):
                rng = np.random.default_rng([seed, n, sorted(FAMILIES).index(fam)])
                side, start, goal, polys, circles = FAMILIES[fam](n, rng)
                name = f"{fam}_2d_N{n}_s{seed}"
                write_map(out / f"{name}.yaml", name, side, start, goal, polys, circles)
                print(out / f"{name}.yaml")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
