"""Fixed-wing corners for the ``optimal`` planner: polylines whose *flown* path is valid.

With ``Problem.turn_radius`` R the vehicle flies every corner (heading change theta) as an arc
of radius R tangent to both legs, starting ``t = R tan(theta / 2)`` before the vertex. A path
is usable only if every leg holds the tangent lengths of both its ends and the flown path
(shortened legs + arcs) keeps the clearance; its cost is flown length + turn_cost x turns.

How it is planned (see docs/planner.md, "Turn radius"):

1. A polyline from the ordinary search, first on the true map. An arc never strays more
   than ``R (1 - cos(theta / 2))`` from its corner's legs, so while the flown path is not
   valid, the search runs again with every obstacle grown by what the last path's sharpest
   corner needs (at least 1.5x the last growth); if the grown obstacles close the way, the
   growth goes halfway back (at most ``MAX_ROUNDS`` searches).
2. The first polyline whose flown path is flyable and clear is polished on the true map by
   pattern search on its vertices with the flown cost as objective and exact flown-path
   checks (legs and arcs) as the constraint, dropping vertices when that is cheaper.
3. The bound: the exact shortest length among the obstacles bounds every curve, arcs
   included, + one turn when the straight line is blocked.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np

from mavmission.planning.geometry import Arc, flyability, segments_min_clearance
from mavmission.planning.problem import PLANNING_MARGIN_M, PlanResult, PlanStatus, Problem

Vec = np.ndarray[Any, Any]
#: Polyline searches per plan: the true map, then obstacles grown by what the last path's
#: sharpest corner needs.
MAX_ROUNDS = 5

__all__ = ["plan_flown"]


def plan_flown(
    problem: Problem,
    plan_polyline: Callable[[Problem], PlanResult],
    lower_bound: Callable[[Problem, float], float],
    done: Callable[..., PlanResult],
    deadline: float,
) -> PlanResult:
    """Plan for ``problem.turn_radius``; ``plan_polyline`` is the ordinary planner (called on
    problems without a turn radius), ``lower_bound(problem, deadline)`` its length bound."""
    radius = float(problem.turn_radius or 0.0)
    tc = float(problem.turn_cost)
    start = np.asarray(problem.start, float)
    goal = np.asarray(problem.goal, float)
    plain = replace(problem, turn_radius=None)
    best: list[Vec] | None = None
    best_cost = math.inf
    tried: list[str] = []
    first: PlanResult | None = None
    delta, blocked = 0.0, math.inf
    unclear: list[float] = []  # growths whose polyline was found but not flyable / clear
    for _round in range(MAX_ROUNDS):
        if time.monotonic() > deadline:
            break
        res = plan_polyline(_grown(plain, delta))
        if delta == 0.0:
            first = res
        if not res.found:
            tried.append(f"+{delta:.3g} m: {res.status.value}")
            if delta == 0.0:
                break
            # Grown this much the obstacles close the way: try halfway back.
            blocked = min(blocked, delta)
            delta *= 0.5
            continue
        if len(res.waypoints) == 2:  # the straight line: no corner to fly
            return done(
                PlanStatus.SOLVED,
                [start, goal],
                float(np.linalg.norm(goal - start)),
                "the straight line is free",
            )
        pts = _merge_short_legs([np.asarray(p, float) for p in res.waypoints], radius)
        ok = problem.check([tuple(p) for p in pts]).ok
        if ok:
            pts = refine_flown(pts, problem, deadline)
            if problem.check([tuple(p) for p in pts]).ok:
                c = flown_cost(pts, radius, tc)
                if c < best_cost - 1e-9:
                    best, best_cost = pts, c
                break
        tried.append(f"+{delta:.3g} m: not flyable as planned")
        # Grow by what this path's sharpest corner needs, at least 1.5x the last growth.
        unclear.append(delta)
        sharpest = max(_corner(pts, j, radius)[1] for j in range(1, len(pts) - 1))
        need = radius * (1.0 - math.cos(min(sharpest, math.pi) / 2.0)) + 1e-6
        delta = max(need, 1.5 * delta, 0.02 * radius)
        if delta >= blocked:
            delta = 0.5 * (blocked + max(unclear))
    if best is None:
        if first is None:
            first = plan_polyline(plain)
        if first.status is PlanStatus.NO_PATH:
            return done(PlanStatus.NO_PATH, None, math.inf, first.reason)
        status = PlanStatus.TIMEOUT if time.monotonic() >= deadline else PlanStatus.EXHAUSTED
        return done(
            status,
            None,
            0.0,
            f"no flyable path with turn radius {radius:g} m was found ({'; '.join(tried)})",
        )
    lower = lower_bound(plain, deadline) + tc
    status = PlanStatus.SOLVED if time.monotonic() < deadline else PlanStatus.TIMEOUT
    return done(
        status, best, lower, f"certified gap {best_cost / lower:.3f}", length_bound=lower - tc
    )


def _merge_short_legs(pts: list[Vec], radius: float) -> list[Vec]:
    """Make a polyline flyable where two corners crowd one leg: replace both by the crossing
    of their outer legs (the closest point of the two lines in 3D), or drop the corner next to
    start or goal. The result may collide; the caller checks it."""
    pts = list(pts)
    for _ in range(len(pts)):
        ts = [_corner(pts, j, radius)[0] for j in range(len(pts))]
        bad = [
            j
            for j in range(len(pts) - 1)
            if ts[j] + ts[j + 1] > math.sqrt(float((pts[j + 1] - pts[j]) @ (pts[j + 1] - pts[j])))
        ]
        if not bad:
            return pts
        j = bad[0]
        if j == 0 or j + 1 == len(pts) - 1:
            k = 1 if j == 0 else j
            pts = pts[:k] + pts[k + 1 :]
            continue
        x = _crossing(pts[j - 1], pts[j], pts[j + 2], pts[j + 1])
        if x is None:
            k = j if ts[j] < ts[j + 1] else j + 1
            pts = pts[:k] + pts[k + 1 :]
        else:
            pts = [*pts[:j], x, *pts[j + 2 :]]
    return pts


def _crossing(a: Vec, b: Vec, c: Vec, d: Vec) -> Vec | None:
    """Where ray a->b (beyond b) meets ray c->d (beyond d): the closest points' midpoint."""
    u, v, w = b - a, d - c, a - c
    uu, uv, vv = float(u @ u), float(u @ v), float(v @ v)
    den = uu * vv - uv * uv
    if den <= 1e-12 * uu * vv:
        return None
    s = (uv * float(v @ w) - vv * float(u @ w)) / den
    t = (uu * float(v @ w) - uv * float(u @ w)) / den
    if s < 1.0 or t < 1.0:
        return None
    return np.asarray(0.5 * ((a + s * u) + (c + t * v)))


def _grown(problem: Problem, delta: float) -> Problem:
    """The same map with every obstacle (and the workspace edge) ``delta`` larger."""
    if delta == 0.0:
        return problem
    return replace(
        problem,
        radii=problem.radii + delta,
        inflation=problem.inflation + delta,
        corridor_widths=np.asarray(problem.corridor_widths, float) + delta,
        bounds=None
        if problem.bounds is None
        else (
            tuple(v + delta for v in problem.bounds[0]),
            tuple(v - delta for v in problem.bounds[1]),
        ),
    )


# ------------------------------------------------------------------ flown geometry (fast)


def _corner(pts: list[Vec], j: int, radius: float) -> tuple[float, float]:
    """(tangent length, heading change) at vertex ``j``; (0, 0) at the ends."""
    if j <= 0 or j >= len(pts) - 1:
        return 0.0, 0.0
    u = pts[j] - pts[j - 1]
    v = pts[j + 1] - pts[j]
    nu, nv = math.sqrt(float(u @ u)), math.sqrt(float(v @ v))
    if nu == 0.0 or nv == 0.0:
        return 0.0, 0.0
    theta = math.acos(max(-1.0, min(1.0, float(u @ v) / (nu * nv))))
    if theta >= math.pi - 1e-12:
        return math.inf, theta
    return radius * math.tan(theta / 2.0), theta


def flown_cost(pts: list[Vec], radius: float, tc: float) -> float:
    """Flown length + turn_cost x turns (inf when not flyable)."""
    total = 0.0
    ts = [_corner(pts, j, radius) for j in range(len(pts))]
    for j in range(len(pts) - 1):
        leg = math.sqrt(float((pts[j + 1] - pts[j]) @ (pts[j + 1] - pts[j])))
        if ts[j][0] + ts[j + 1][0] > leg:
            return math.inf
        total += leg - ts[j][0] - ts[j + 1][0]
    total += sum(radius * th for _, th in ts)
    return total + tc * max(0, len(pts) - 2)


def _arc(pts: list[Vec], j: int, radius: float) -> Arc | None:
    t, theta = _corner(pts, j, radius)
    if t == 0.0 or not math.isfinite(t):
        return None
    u = pts[j] - pts[j - 1]
    u = u / math.sqrt(float(u @ u))
    v = pts[j + 1] - pts[j]
    v = v / math.sqrt(float(v @ v))
    perp = v - float(u @ v) * u
    pn = math.sqrt(float(perp @ perp))
    if pn == 0.0:
        return None
    n = perp / pn
    s = pts[j] - t * u
    return Arc(j, s + radius * n, radius, -n, u, theta, s, pts[j] + t * v)


class _Clear:
    """Exact local checks of the flown path against the circles near it (+ margin)."""

    def __init__(self, problem: Problem, radius: float) -> None:
        self.problem = problem
        self.radius = radius
        self.c_all = np.asarray(problem.centers, float)
        self.r_all = np.asarray(problem.radii, float) + PLANNING_MARGIN_M
        self.c, self.r = self.c_all, self.r_all
        lo = problem.bounds[0] if problem.bounds is not None else None
        hi = problem.bounds[1] if problem.bounds is not None else None
        self.lo = None if lo is None else np.asarray(lo, float) + PLANNING_MARGIN_M
        self.hi = None if hi is None else np.asarray(hi, float) - PLANNING_MARGIN_M
        self.z = problem.z_limits

    def focus(self, pts: list[Vec], reach: float) -> None:
        """Keep only the circles that a path within ``reach`` of ``pts`` could touch."""
        if not len(self.r_all):
            return
        gap = np.full(len(self.r_all), np.inf)
        for a, b in itertools.pairwise(pts):
            d = b - a
            dd = float(d @ d)
            rel = self.c_all - a
            t = np.zeros(len(rel)) if dd == 0 else np.clip(rel @ d / dd, 0.0, 1.0)
            g = np.sqrt(((rel - t[:, None] * d) ** 2).sum(axis=1)) - self.r_all
            np.minimum(gap, g, out=gap)
        keep = gap < reach
        self.c, self.r = self.c_all[keep], self.r_all[keep]

    def vertex_ok(self, p: Vec) -> bool:
        if (
            self.lo is not None
            and self.hi is not None
            and (bool(np.any(p < self.lo)) or bool(np.any(p > self.hi)))
        ):
            return False
        return self.z is None or len(p) < 3 or self.z[0] <= p[2] <= self.z[1]

    def around(self, pts: list[Vec], i: int) -> bool:
        """Whether moving vertex ``i`` left the flown path valid (legs i-1, i; arcs i-1..i+1)."""
        if not self.vertex_ok(pts[i]):
            return False
        n = len(pts)
        ts = {j: _corner(pts, j, self.radius)[0] for j in range(max(0, i - 2), min(n, i + 3))}
        for j in range(max(0, i - 2), min(n - 1, i + 2)):
            leg = math.sqrt(float((pts[j + 1] - pts[j]) @ (pts[j + 1] - pts[j])))
            if ts[j] + ts[j + 1] > leg:
                return False
        for j in (i - 1, i):
            if j < 0 or j >= n - 1:
                continue
            d = pts[j + 1] - pts[j]
            leg = math.sqrt(float(d @ d))
            u = d / leg if leg > 0 else d
            a, b = pts[j] + ts[j] * u, pts[j + 1] - ts[j + 1] * u
            if len(self.r) and segments_min_clearance(a, b, self.c, self.r)[0] < 0:
                return False
        for j in (i - 1, i, i + 1):
            arc = _arc(pts, j, self.radius) if 0 < j < n - 1 else None
            if arc is None:
                continue
            if len(self.r) and float((arc.point_distances(self.c) - self.r).min()) < 0:
                return False
            if self.lo is not None and self.hi is not None:
                for k in range(len(arc.center)):
                    lo, hi = arc.axis_range(k)
                    if lo < self.lo[k] or hi > self.hi[k]:
                        return False
            if self.z is not None and len(arc.center) == 3:
                lo, hi = arc.axis_range(2)
                if lo < self.z[0] or hi > self.z[1]:
                    return False
        if self.problem.has_polygons:
            return self.problem.check([tuple(p) for p in pts]).ok
        return True


def _turns_ok(pts: list[Vec], max_turn: float | None, i: int) -> bool:
    if max_turn is None:
        return True
    lim = math.radians(max_turn) + 1e-9
    return all(_corner(pts, j, 1.0)[1] <= lim for j in (i - 1, i, i + 1) if 0 < j < len(pts) - 1)


def refine_flown(
    path: list[Vec], problem: Problem, deadline: float, rounds: int = 4, min_step: float = 1e-6
) -> list[Vec]:
    """Pattern search on the vertices for the cheapest flown cost with a valid flown path.

    ``path`` must be valid already; every accepted step keeps it valid (exact arc checks)."""
    radius = float(problem.turn_radius or 0.0)
    tc = float(problem.turn_cost)
    pts = [np.asarray(p, float).copy() for p in path]
    dim = len(pts[0])
    span = np.ptp(np.vstack([pts, [problem.start, problem.goal]]), axis=0)
    scale = max(1.0, float(np.max(span))) / 90.0
    if dim == 2:
        dirs = np.array(
            [[math.cos(a), math.sin(a)] for a in np.linspace(0, 2 * math.pi, 16, endpoint=False)]
        )
    else:
        v = np.random.default_rng(12345).normal(size=(26, 3))
        dirs = v / np.linalg.norm(v, axis=1)[:, None]
    clear = _Clear(problem, radius)
    clear.focus(pts, radius + 2.0 * scale)
    for _ in range(rounds):
        before = flown_cost(pts, radius, tc)
        pts = _drop(pts, problem, radius, tc)
        clear.focus(pts, radius + 2.0 * scale)
        step = scale
        while step > min_step and time.monotonic() <= deadline:
            moved = False
            for i in range(1, len(pts) - 1):
                cur = flown_cost(pts, radius, tc)
                old = pts[i]
                trials = []
                for d in dirs:
                    pts[i] = old + step * d
                    c = flown_cost(pts, radius, tc)
                    if c < cur - 1e-12:
                        trials.append((c, pts[i]))
                pts[i] = old
                for _c, w in sorted(trials, key=lambda x: x[0]):
                    pts[i] = w
                    if _turns_ok(pts, problem.max_turn_deg, i) and clear.around(pts, i):
                        moved = True
                        break
                    pts[i] = old
                if moved and step > 0.25 * scale:
                    clear.focus(pts, radius + 2.0 * scale)
            if not moved:
                step *= 0.5
        if flown_cost(pts, radius, tc) > before - 1e-9:
            break
    return pts


def _drop(pts: list[Vec], problem: Problem, radius: float, tc: float) -> list[Vec]:
    """Drop the vertex whose removal saves most while the flown path stays valid; repeat."""
    while len(pts) > 2:
        cur = flown_cost(pts, radius, tc)
        options = []
        for i in range(1, len(pts) - 1):
            trial = pts[:i] + pts[i + 1 :]
            c = flown_cost(trial, radius, tc)
            if c < cur - 1e-9:
                options.append((c, i))
        for _c, i in sorted(options):
            trial = pts[:i] + pts[i + 1 :]
            if _max_turn_ok(trial, problem.max_turn_deg) and _valid(trial, problem):
                pts = trial
                break
        else:
            return pts
    return pts


def _max_turn_ok(pts: list[Vec], max_turn: float | None) -> bool:
    return all(_turns_ok(pts, max_turn, i) for i in range(1, len(pts) - 1))


def _valid(pts: list[Vec], problem: Problem) -> bool:
    """The full check with the planning margin (obstacles a hair larger)."""
    grown = replace(problem, radii=np.asarray(problem.radii, float) + PLANNING_MARGIN_M)
    if flyability([tuple(p) for p in pts], float(problem.turn_radius or 0.0), slack=0.0):
        return False
    return grown.check([tuple(p) for p in pts]).ok
