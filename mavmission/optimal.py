"""The ``optimal`` planner: low ``length + turn_cost x turns`` paths with a certified bound.

2D, in four steps (see docs/planner.md):

1. Proofs first: start/goal inside an obstacle or outside the bounds, or a chain of
   overlapping discs separating them (:func:`lowerbound.enclosure_2d`) -> "no path".
2. Lower bound: exact shortest length among the discs (lazy tangent graph) + turn_cost x
   (1 if the straight segment is blocked).
3. Turn-level beam search over exact ray fans: from every anchor point, cast ``K`` rays
   (free length exact per ray), put candidate turning points along every ray, keep the
   cheapest candidate per grid cell (cost so far = length + turn_cost per turn) and expand the
   most promising cells (cost so far + distance to goal + turn_cost if the goal is not in view)
   one turn level at a time. Anchors that see the goal close a path.
4. Local optimisation of the best few paths: drop vertices whose neighbours see each other,
   merge two vertices into the intersection of their outer segments, and move every vertex
   (pattern search) while the adjacent segments stay free; keep the cheapest.

3D: the same 2D search in several planes through the start-goal line (a sphere cuts a plane
in a disc, so a planar path that avoids those discs is valid in space), then the local
optimisation in 3D.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from mavmission.lowerbound import (
    enclosure_2d,
    enclosure_3d,
    length_bound_2d,
    length_bound_3d,
)
from mavmission.problem import PlanResult, PlanStatus, Point, Problem
from mavmission.spatial import Obstacles

__all__ = ["SearchParams", "plan_optimal", "refine_path", "turn_angles_deg"]


@dataclass(frozen=True)
class SearchParams:
    """Tuning of the fan beam search (defaults scale with the number of obstacles)."""

    rays: int = 720
    beam: int = 80
    levels: int = 14
    #: Dominance cell size as a fraction of the search box's larger side.
    cell_frac: float = 1.0 / 90.0


def turn_angles_deg(path: list[np.ndarray] | tuple[Point, ...]) -> list[float]:
    """Heading change at every interior vertex, degrees."""
    out = []
    for a, b, c in zip(path[:-2], path[1:-1], path[2:], strict=True):
        u = np.asarray(b, float) - np.asarray(a, float)
        v = np.asarray(c, float) - np.asarray(b, float)
        nu, nv = float(np.linalg.norm(u)), float(np.linalg.norm(v))
        if nu == 0 or nv == 0:
            out.append(0.0)
            continue
        cosang = max(-1.0, min(1.0, float(u @ v) / (nu * nv)))
        out.append(math.degrees(math.acos(cosang)))
    return out


def _cost(path: list[np.ndarray], tc: float) -> float:
    length = sum(float(np.linalg.norm(path[i + 1] - path[i])) for i in range(len(path) - 1))
    return length + tc * max(0, len(path) - 2)


def _turn_ok(path: list[np.ndarray], max_turn: float | None, idx: range | None = None) -> bool:
    if max_turn is None or len(path) < 3:
        return True
    lo = 1 if idx is None else max(1, idx.start)
    hi = len(path) - 1 if idx is None else min(len(path) - 1, idx.stop)
    for i in range(lo, hi):
        u = path[i] - path[i - 1]
        v = path[i + 1] - path[i]
        nu, nv = float(np.linalg.norm(u)), float(np.linalg.norm(v))
        if nu == 0 or nv == 0:
            continue
        if float(u @ v) / (nu * nv) < math.cos(math.radians(max_turn)) - 1e-12:
            return False
    return True


# =============================================================================== entry


def plan_optimal(problem: Problem, params: SearchParams | None = None) -> PlanResult:
    """Plan with the ``optimal`` algorithm; never raises for "no path"."""
    t0 = time.monotonic()
    deadline = t0 + max(0.05, problem.time_limit)
    obs = Obstacles.from_problem(problem)
    start = np.asarray(problem.start, float)
    goal = np.asarray(problem.goal, float)
    tc = float(problem.turn_cost)

    def done(
        status: PlanStatus, path: list[np.ndarray] | None, lb: float, reason: str, **stats: object
    ) -> PlanResult:
        wps: tuple[Point, ...] = ()
        if path is not None:
            wps = tuple(tuple(float(v) for v in p) for p in path)
        return PlanResult(
            algorithm="optimal",
            status=status,
            waypoints=wps,
            lower_bound=lb,
            time_s=time.monotonic() - t0,
            reason=reason,
            complete=status in (PlanStatus.SOLVED, PlanStatus.NO_PATH),
            turn_cost=tc,
            stats=dict(stats),
        )

    # ---- trivial proofs
    for name, p in (("start", start), ("goal", goal)):
        inside = obs.containing(p)
        if inside:
            names = ", ".join(problem.label(i) for i in inside[:8])
            return done(PlanStatus.NO_PATH, None, math.inf, f"{name} is inside obstacle {names}")
        if not _in_workspace(problem, p):
            return done(PlanStatus.NO_PATH, None, math.inf, f"{name} is outside the bounds")
    straight = float(np.linalg.norm(goal - start))
    if obs.segment_free(start, goal):
        return done(
            PlanStatus.SOLVED, [start, goal], straight, "the straight line is free", gap=1.0
        )
    if not obs.point_ok(start) or not obs.point_ok(goal):
        return done(
            PlanStatus.EXHAUSTED,
            None,
            0.0,
            "start or goal is closer to an obstacle or the bounds than the planning margin",
        )

    if problem.dim == 2:
        return _plan_2d(problem, obs, start, goal, deadline, params, done)
    return _plan_3d(problem, obs, start, goal, deadline, params, done)


def _in_workspace(problem: Problem, p: np.ndarray) -> bool:
    if problem.bounds is not None:
        lo, hi = problem.bounds
        if not all(a <= v <= b for v, a, b in zip(p, lo, hi, strict=True)):
            return False
    if problem.z_limits is not None and len(p) == 3:
        return bool(problem.z_limits[0] <= p[2] <= problem.z_limits[1])
    return True


def _default_params(n: int, dim: int) -> SearchParams:
    if n <= 200:
        return SearchParams(rays=720, beam=100, levels=14)
    if n <= 1500:
        return SearchParams(rays=720, beam=60, levels=14)
    return SearchParams(rays=720, beam=50, levels=16)


# =============================================================================== 2D


Done = Callable[..., PlanResult]
Vec = np.ndarray[Any, Any]


def _plan_2d(
    problem: Problem,
    obs: Obstacles,
    start: Vec,
    goal: Vec,
    deadline: float,
    params: SearchParams | None,
    done: Done,
) -> PlanResult:
    tc = float(problem.turn_cost)
    enc = enclosure_2d(problem)
    if enc is not None:
        return done(
            PlanStatus.NO_PATH, None, math.inf, enc.reason(problem), certificate="enclosure"
        )
    now = time.monotonic()
    budget = deadline - now
    lb_deadline = now + min(0.35 * budget, 0.25 + 0.0006 * obs.n)
    lbres = length_bound_2d(problem, lb_deadline)
    if not lbres.feasible:
        return done(
            PlanStatus.NO_PATH,
            None,
            math.inf,
            f"the {lbres.discs} discs near the straight line leave no way from start to goal",
            certificate="relaxation",
        )
    lower = lbres.length + tc
    p = params or _default_params(obs.n, 2)
    paths = fan_search(
        obs,
        start,
        goal,
        tc,
        deadline - 0.25 * max(0.0, deadline - time.monotonic()),
        p,
        problem.max_turn_deg,
    )
    best, best_cost = _polish(paths, obs, tc, problem.max_turn_deg, deadline)
    stats = {
        "length_bound": lbres.length,
        "length_bound_exact": lbres.exact,
        "min_turns": 1,
        "relaxation_discs": lbres.discs,
    }
    if best is None:
        why = "no path found within the time limit"
        if problem.max_turn_deg is not None:
            why = f"no path with heading changes <= {problem.max_turn_deg:g} deg was found"
        status = PlanStatus.TIMEOUT if time.monotonic() >= deadline else PlanStatus.EXHAUSTED
        return done(status, None, lower, why, **stats)
    status = PlanStatus.SOLVED if time.monotonic() < deadline else PlanStatus.TIMEOUT
    gap = best_cost / lower
    return done(status, best, lower, f"certified gap {gap:.3f}", **stats)


def _polish(
    paths: list[list[Vec]], obs: Obstacles, tc: float, max_turn: float | None, deadline: float
) -> tuple[list[Vec] | None, float]:
    best: list[Vec] | None = None
    best_cost = math.inf
    for k, path in enumerate(paths):
        if k > 0 and time.monotonic() > deadline:
            break
        ref = refine_path(path, obs, tc, max_turn, deadline)
        if not obs.path_free(ref) or not _turn_ok(ref, max_turn):
            continue
        c = _cost(ref, tc)
        if c < best_cost - 1e-9:
            best, best_cost = ref, c
    return best, best_cost


def fan_search(
    obs: Obstacles,
    start: np.ndarray,
    goal: np.ndarray,
    tc: float,
    deadline: float,
    params: SearchParams,
    max_turn: float | None = None,
    n_paths: int = 4,
) -> list[list[np.ndarray]]:
    """Turn-level beam search over exact ray fans; returns a few cheapest raw paths."""
    lo, hi = obs.search_lo, obs.search_hi
    ext = hi - lo
    cs = float(max(ext) * params.cell_frac)
    shape = np.maximum(1, np.ceil(ext / cs).astype(int))
    best_g = np.full(int(shape[0] * shape[1]), np.inf)
    # Goal fan: a cheap (approximate) "sees the goal" for the heuristic only.
    kg = 4096
    _, gfree = obs.fan(goal, kg)

    def sees_goal_approx(pts: np.ndarray) -> np.ndarray:
        rel = pts - goal
        ang = np.mod(np.arctan2(rel[:, 1], rel[:, 0]), 2 * math.pi)
        k = np.mod(np.rint(ang / (2 * math.pi / kg)).astype(int), kg)
        return np.asarray(np.hypot(rel[:, 0], rel[:, 1]) <= gfree[k])

    node_pts = [start]
    node_parent = [-1]
    node_g = [0.0]
    anchors = np.array([0])
    done_paths: list[tuple[float, int]] = []
    ub = math.inf
    eps = 1e-6
    for _level in range(params.levels):
        if not len(anchors):
            break
        apts = np.array([node_pts[a] for a in anchors])
        ag = np.array([node_g[a] for a in anchors])
        # Anchors that see the goal close a path (exact test).
        vis = obs.visible_from(goal, apts)
        for a, ok, gval, pt in zip(anchors, vis, ag, apts, strict=True):
            if not ok:
                continue
            total = gval + float(np.linalg.norm(goal - pt)) + (tc if a != 0 else 0.0)
            if max_turn is not None and a != 0:
                par = node_parent[a]
                trial = [node_pts[par], pt, goal] if par >= 0 else None
                if trial is not None and not _turn_ok(trial, max_turn):
                    continue
            done_paths.append((total, int(a)))
            ub = min(ub, total)
        if time.monotonic() > deadline:
            break
        cand_p = []
        cand_g = []
        cand_par = []
        for a, gval, pt in zip(anchors, ag, apts, strict=True):
            if time.monotonic() > deadline:
                break
            ang, free = obs.fan(
                pt, params.rays, phase=(_level * 0.37 % 1.0) * 2 * math.pi / params.rays
            )
            dirs = np.stack([np.cos(ang), np.sin(ang)], axis=1)
            if max_turn is not None and a != 0:
                inc = pt - node_pts[node_parent[a]]
                inc = inc / max(1e-12, float(np.linalg.norm(inc)))
                keep = dirs @ inc >= math.cos(math.radians(max_turn)) - 1e-9
                dirs, free = dirs[keep], free[keep]
            usable = free - 10 * eps
            n_s = np.floor(usable / cs).astype(int)
            n_s = np.where(usable > 0.3 * cs, n_s + 1, 0)
            total_s = int(n_s.sum())
            if total_s == 0:
                continue
            ray = np.repeat(np.arange(len(free)), n_s)
            offs = np.arange(total_s) - np.repeat(np.cumsum(n_s) - n_s, n_s)
            last = offs == np.repeat(n_s - 1, n_s)
            t = np.where(last, usable[ray], (offs + 1) * cs)
            t = np.minimum(t, usable[ray])
            pts = pt + t[:, None] * dirs[ray]
            turn = tc if a != 0 else 0.0
            cand_p.append(pts)
            cand_g.append(gval + turn + t)
            cand_par.append(np.full(len(t), a))
        if not cand_p:
            break
        P = np.concatenate(cand_p)
        G = np.concatenate(cand_g)
        PAR = np.concatenate(cand_par)
        h = np.hypot(*(goal - P).T)
        f = G + h + tc * ~sees_goal_approx(P) + tc  # +tc: reaching the goal from a new vertex
        keep = f < ub - 1e-9
        P, G, PAR, f = P[keep], G[keep], PAR[keep], f[keep]
        if not len(P):
            break
        cell = np.clip(((P - lo) / cs).astype(int), 0, shape - 1)
        cid = cell[:, 0] * shape[1] + cell[:, 1]
        order = np.lexsort((G, cid))
        cid_o = cid[order]
        first = np.ones(len(order), bool)
        first[1:] = cid_o[1:] != cid_o[:-1]
        sel = order[first]
        improved = G[sel] < best_g[cid[sel]] - 1e-9
        sel = sel[improved]
        if not len(sel):
            break
        best_g[cid[sel]] = G[sel]
        # Beam: half by f, half by f among one candidate per coarse block (diversity).
        fsel = f[sel]
        order_f = sel[np.argsort(fsel, kind="stable")]
        pick = list(order_f[: params.beam // 2])
        coarse = (cell[order_f, 0] // 4) * (shape[1] // 4 + 1) + cell[order_f, 1] // 4
        _, first_idx = np.unique(coarse, return_index=True)
        diverse = order_f[np.sort(first_idx)]
        chosen = set(int(x) for x in pick)
        for x in diverse:
            if len(chosen) >= params.beam:
                break
            chosen.add(int(x))
        for x in order_f:
            if len(chosen) >= params.beam:
                break
            chosen.add(int(x))
        chosen_l = sorted(chosen, key=lambda x: float(f[x]))
        new_anchors = []
        for x in chosen_l:
            node_pts.append(P[x])
            node_parent.append(int(PAR[x]))
            node_g.append(float(G[x]))
            new_anchors.append(len(node_pts) - 1)
        anchors = np.array(new_anchors)
    done_paths.sort()
    out = []
    for _total, a in done_paths[: n_paths * 3]:
        chain = [goal]
        x = a
        while x >= 0:
            chain.append(node_pts[x])
            x = node_parent[x]
        path = chain[::-1]
        if obs.path_free(path):
            out.append([np.asarray(q, float) for q in path])
        if len(out) >= n_paths:
            break
    return out


# =============================================================================== refine


def refine_path(
    path: list[np.ndarray],
    obs: Obstacles,
    tc: float,
    max_turn: float | None,
    deadline: float,
    rounds: int = 6,
) -> list[np.ndarray]:
    """Drop, merge and move vertices while every segment stays free (and turns allowed)."""
    pts = [np.asarray(p, float).copy() for p in path]
    dim = len(pts[0])
    scale = float(np.max(obs.search_hi - obs.search_lo)) / 90.0
    rng = np.random.default_rng(12345)
    if dim == 2:
        base_dirs = [
            np.array([math.cos(a), math.sin(a)])
            for a in np.linspace(0, 2 * math.pi, 12, endpoint=False)
        ]
    else:
        v = rng.normal(size=(26, 3))
        base_dirs = list(v / np.linalg.norm(v, axis=1)[:, None])
    for _ in range(rounds):
        if time.monotonic() > deadline:
            break
        before = _cost(pts, tc)
        pts = _drop_vertices(pts, obs, max_turn)
        pts = _merge_vertices(pts, obs, tc, max_turn)
        step = scale
        dirs_arr = np.array(base_dirs)
        while step > 1e-4 * scale and time.monotonic() <= deadline:
            moved = False
            for i in range(1, len(pts) - 1):
                a, v, b = pts[i - 1], pts[i], pts[i + 1]
                cur = float(np.linalg.norm(v - a) + np.linalg.norm(b - v))
                grad = _unit(v - a) + _unit(v - b)
                dirs = dirs_arr
                if float(np.linalg.norm(grad)) > 1e-12:
                    dirs = np.vstack([-_unit(grad)[None, :], dirs_arr])
                w = v + step * dirs
                new = np.linalg.norm(w - a, axis=1) + np.linalg.norm(b - w, axis=1)
                better = np.nonzero(new < cur - 1e-12)[0]
                if not len(better):
                    continue
                w = w[better]
                m = len(w)
                free = obs.segments_free(
                    np.vstack([np.repeat(a[None], m, axis=0), w]),
                    np.vstack([w, np.repeat(b[None], m, axis=0)]),
                )
                ok = free[:m] & free[m:]
                for k in np.nonzero(ok)[0][np.argsort(new[better][ok])]:
                    old = pts[i]
                    pts[i] = w[k]
                    if _turn_ok(pts, max_turn, range(i - 1, i + 2)):
                        moved = True
                        break
                    pts[i] = old
            if not moved:
                step *= 0.5
        pts = _drop_vertices(pts, obs, max_turn)
        if _cost(pts, tc) > before - 1e-9:
            break
    return pts


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 0 else v * 0.0


def _drop_vertices(
    pts: list[np.ndarray], obs: Obstacles, max_turn: float | None
) -> list[np.ndarray]:
    changed = True
    while changed and len(pts) > 2:
        changed = False
        best_i, best_gain = -1, 0.0
        for i in range(1, len(pts) - 1):
            gain = float(
                np.linalg.norm(pts[i] - pts[i - 1])
                + np.linalg.norm(pts[i + 1] - pts[i])
                - np.linalg.norm(pts[i + 1] - pts[i - 1])
            )
            if gain < best_gain - 1e9:
                continue
            if obs.segment_free(pts[i - 1], pts[i + 1]):
                trial = pts[:i] + pts[i + 1 :]
                if _turn_ok(trial, max_turn, range(i - 1, i + 1)) and (
                    best_i < 0 or gain > best_gain
                ):
                    best_i, best_gain = i, gain
        if best_i >= 0:
            pts = pts[:best_i] + pts[best_i + 1 :]
            changed = True
    return pts


def _merge_vertices(
    pts: list[np.ndarray], obs: Obstacles, tc: float, max_turn: float | None
) -> list[np.ndarray]:
    """Replace vertices i..j by the crossing of segments (i-1, i) and (j, j+1) when cheaper."""
    if len(pts[0]) != 2:
        return pts
    improved = True
    while improved:
        improved = False
        n = len(pts)
        for span in (2, 3, 4):
            for i in range(1, n - span):
                j = i + span - 1
                if j + 1 >= n:
                    break
                x = _line_intersection(pts[i - 1], pts[i], pts[j + 1], pts[j])
                if x is None:
                    continue
                old = (
                    sum(float(np.linalg.norm(pts[k + 1] - pts[k])) for k in range(i - 1, j + 1))
                    + tc * span
                )
                new = float(np.linalg.norm(x - pts[i - 1]) + np.linalg.norm(pts[j + 1] - x)) + tc
                if new >= old - 1e-9:
                    continue
                if obs.segment_free(pts[i - 1], x) and obs.segment_free(x, pts[j + 1]):
                    trial = [*pts[:i], x, *pts[j + 1 :]]
                    if _turn_ok(trial, max_turn):
                        pts = trial
                        improved = True
                        break
            if improved:
                break
    return pts


def _line_intersection(
    a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray
) -> np.ndarray | None:
    """Point where ray a->b (beyond a) meets ray c->d (beyond c), both forward; else None."""
    r = b - a
    s = d - c
    den = r[0] * s[1] - r[1] * s[0]
    if abs(den) < 1e-12:
        return None
    qp = c - a
    t = (qp[0] * s[1] - qp[1] * s[0]) / den
    u = (qp[0] * r[1] - qp[1] * r[0]) / den
    if t <= 0 or u <= 0:
        return None
    return np.asarray(a + t * r)


# =============================================================================== 3D


def _plan_3d(
    problem: Problem,
    obs: Obstacles,
    start: Vec,
    goal: Vec,
    deadline: float,
    params: SearchParams | None,
    done: Done,
) -> PlanResult:
    tc = float(problem.turn_cost)
    enc = enclosure_3d(problem)
    if enc is not None:
        return done(
            PlanStatus.NO_PATH, None, math.inf, enc.reason(problem), certificate="voxel shell"
        )
    lower = length_bound_3d(problem) + tc
    u = _unit(goal - start)
    e1 = _unit(np.cross(u, np.array([0.0, 0.0, 1.0])))
    if float(np.linalg.norm(e1)) < 0.5:
        e1 = _unit(np.cross(u, np.array([1.0, 0.0, 0.0])))
    e2 = np.cross(u, e1)
    n_planes = 12
    c3 = obs.c
    r3 = obs.r - obs.margin
    ids = obs.ids
    candidates: list[list[np.ndarray]] = []
    t_start = time.monotonic()
    search_end = t_start + 0.7 * max(0.0, deadline - t_start)
    p2 = params or SearchParams(rays=360, beam=30, levels=10)
    for k in range(n_planes):
        now = time.monotonic()
        if now > search_end:
            break
        psi = math.pi * k / n_planes
        w = math.cos(psi) * e1 + math.sin(psi) * e2
        normal = np.cross(u, w)
        dist = (c3 - start) @ normal
        hit = np.abs(dist) < r3
        cc = np.stack([(c3[hit] - start) @ u, (c3[hit] - start) @ w], axis=1)
        rr = np.sqrt(np.maximum(0.0, r3[hit] ** 2 - dist[hit] ** 2))
        basis = np.stack([u, w], axis=1)  # 3x2
        half = None
        if obs.A is not None and obs.b is not None:
            a2 = obs.A @ basis
            b2 = obs.b + obs.margin - obs.A @ start
            keep = np.linalg.norm(a2, axis=1) > 1e-12
            half = (a2[keep], b2[keep])
        corners = _box_corners(obs.search_lo, obs.search_hi) - start
        proj = corners @ basis
        slo, shi = proj.min(axis=0), proj.max(axis=0)
        obs2 = Obstacles(cc, rr, halfplanes=half, search_box=(slo, shi), margin=obs.margin)
        _ = ids
        s2 = np.zeros(2)
        g2 = np.array([float(np.linalg.norm(goal - start)), 0.0])
        budget_end = min(search_end, now + (search_end - now) / max(1, n_planes - k))
        paths2 = fan_search(obs2, s2, g2, tc, budget_end, p2, problem.max_turn_deg, n_paths=2)
        for path2 in paths2:
            path3 = [start + basis @ q for q in path2]
            path3[0], path3[-1] = start.copy(), goal.copy()
            if obs.path_free(path3):
                candidates.append(path3)
    candidates.sort(key=lambda pth: _cost(pth, tc))
    best, best_cost = _polish(candidates[:4], obs, tc, problem.max_turn_deg, deadline)
    stats = {"length_bound": lower - tc, "min_turns": 1, "planes": n_planes}
    if best is None:
        why = "no path found in the search planes within the time limit"
        if problem.max_turn_deg is not None:
            why = f"no path with heading changes <= {problem.max_turn_deg:g} deg was found"
        status = PlanStatus.TIMEOUT if time.monotonic() >= deadline else PlanStatus.EXHAUSTED
        return done(status, None, lower, why, **stats)
    status = PlanStatus.SOLVED if time.monotonic() < deadline else PlanStatus.TIMEOUT
    return done(status, best, lower, f"certified gap {best_cost / lower:.3f}", **stats)


def _box_corners(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return np.array([[(hi if (k >> j) & 1 else lo)[j] for j in range(3)] for k in range(8)])
