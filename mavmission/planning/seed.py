"""The thesis method (``algorithm="seed"``): rays, turning points, depth-first search, refining.

Faithful to chapters 3-4 of the seed thesis, with the ambiguities resolved as documented in
``docs/seed-method.md``. From the current point we emit rays at a fixed angular step (one of
them heading straight for the goal) plus rays toward every obstacle's tangent points, walk each
ray to the last free point before it would enter an obstacle, and take the point of that free
stretch closest to the goal as a turning point. A depth-first search over turning points (at
most ``problem.max_depth`` of them) keeps the cheapest path that reaches the goal, then the
refining step tries other points on ray 1 and ray 2 and keeps them only if the cost drops.

It is a baseline, not an optimum: a finished search without a path is ``EXHAUSTED`` (the depth
limit may be what stopped it), never a proof that no path exists. Rays are tested against all
obstacles at once with numpy, nearest obstacles first, so that it stays usable at N = 1000.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mavmission.errors import InputError
from mavmission.planning.geometry import (
    CHECK_SLACK_M,
    check_path,
    path_cost,
    segments_min_clearance,
)
from mavmission.planning.problem import PLANNING_MARGIN_M, PlanResult, PlanStatus, Point, Problem

__all__ = ["REFINE_SAMPLES", "direction_set", "plan_seed", "walk_rays"]

ALGORITHM = "seed"
#: Rays stop where they would come closer than ``radius + _HIT_MARGIN`` to a centre.
_HIT_MARGIN = PLANNING_MARGIN_M
#: Tangent rays aim at a circle this much larger, so they graze without being stopped.
_TANGENT_MARGIN = 2.0 * PLANNING_MARGIN_M
#: Segments checked outside the ray walk (goal leg, refining) need this much clearance.
_SEGMENT_MARGIN = 0.5 * PLANNING_MARGIN_M
#: Turning points closer than this to the current point are no progress and are skipped.
_MIN_STEP_M = 1e-4
#: Turning points closer than this to each other are the same node (deduplication, visited set).
_SAME_POINT_M = 1e-6
#: Points sampled on ray 1 and on ray 2 by the refining step (the thesis's "incremental step").
REFINE_SAMPLES = 48
#: The depth-first search stops at this share of the time budget, leaving the rest for refining.
_DFS_SHARE = 0.9
#: ... and the refining step stops at this share (the final check and result need the rest).
_REFINE_SHARE = 0.97
#: At most this many fixed rays per node, whatever the step (memory stays bounded).
_MAX_RAYS = 20_000
#: Tangent-cone generators per sphere in 3D, evenly spaced; two lie in the point-centre-goal plane.
_CONE_RAYS = 8


class _Timeout(Exception):
    """Internal: the time budget ran out during the search."""


@dataclass
class _Ray:
    """A ray that was walked: origin, unit direction and free length (may be inf)."""

    origin: np.ndarray
    direction: np.ndarray
    free: float


@dataclass
class _Search:
    """State of one depth-first search (kept together so helpers stay small)."""

    problem: Problem
    centers: np.ndarray
    radii: np.ndarray
    goal: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    deadline: float
    cos_max_turn: float | None
    best_cost: float = math.inf
    best_path: list[np.ndarray] = field(default_factory=list)
    best_rays: list[_Ray] = field(default_factory=list)
    limit: int = 0
    visited: dict[tuple[int, ...], tuple[float, int]] = field(default_factory=dict)
    expansions: int = 0
    goal_paths: int = 0
    depth_cut: int = 0
    rays_cast: int = 0


def plan_seed(problem: Problem) -> PlanResult:
    """Plan with the thesis method; always returns a result, "no path" included.

    Raises :class:`InputError` (exit 2) on maps with polygons, corridors or a polygon
    workspace: the thesis defines its rays, tangents and turning points for circles only.
    """
    if problem.has_polygons:
        kinds = [
            (len(problem.polygons), "polygon"),
            (len(problem.corridors), "corridor"),
            (int(problem.workspace is not None), "polygon workspace"),
        ]
        what = ", ".join(f"{n} {k}{'s' if n > 1 else ''}" for n, k in kinds if n)
        raise InputError(
            f"the seed planner (the thesis method) is defined for circles only and this map "
            f"has {what}; use --algorithm optimal"
        )
    t0 = time.perf_counter()
    dim = problem.dim
    centers = np.asarray(problem.centers, float).reshape(-1, dim)
    radii = np.asarray(problem.radii, float).reshape(-1)
    start = np.asarray(problem.start, float)
    goal = np.asarray(problem.goal, float)
    lower_bound = _lower_bound(problem, centers, radii)

    def result(status: PlanStatus, reason: str, **kw: Any) -> PlanResult:
        return PlanResult(
            algorithm=ALGORITHM,
            status=status,
            lower_bound=lower_bound,
            time_s=time.perf_counter() - t0,
            reason=reason,
            turn_cost=problem.turn_cost,
            **kw,
        )

    blocked = _endpoint_problem(problem, centers, radii)
    if blocked:
        return result(PlanStatus.NO_PATH, blocked, complete=True)

    lo, hi = _box(problem)
    s = _Search(
        problem=problem,
        centers=centers,
        radii=radii,
        goal=goal,
        lo=lo,
        hi=hi,
        deadline=t0 + _DFS_SHARE * problem.time_limit,
        cos_max_turn=(
            None if problem.max_turn_deg is None else math.cos(math.radians(problem.max_turn_deg))
        ),
    )
    timed_out = False
    try:
        # Iterative deepening (1, 2, ..., max_depth turning points): the same answer as one
        # depth-first search to max_depth once it completes, but cheap few-turn paths are
        # found first and their cost prunes the deeper search.
        for limit in range(min(1, problem.max_depth), problem.max_depth + 1):
            s.limit = limit
            s.visited.clear()
            _dfs(s, [start], [], 0.0)
    except _Timeout:
        timed_out = True
    stats: dict[str, Any] = {
        "expansions": s.expansions,
        "goal_paths": s.goal_paths,
        "depth_limit_hits": s.depth_cut,
        "rays_cast": s.rays_cast,
        "max_depth": problem.max_depth,
        "ray_step_deg": problem.ray_step_deg,
    }
    if not s.best_path:
        if timed_out:
            return result(
                PlanStatus.TIMEOUT,
                f"time limit {problem.time_limit:g} s reached after {s.expansions} expansions "
                "without reaching the goal",
                stats=stats,
            )
        return result(
            PlanStatus.EXHAUSTED,
            f"depth-limited search finished without reaching the goal within "
            f"{problem.max_depth} turning points ({problem.ray_step_deg:g} deg rays plus tangent "
            f"rays{_turn_note(problem)}); this is not a proof that no path exists",
            complete=True,
            stats=stats,
        )

    stats["search_s"] = time.perf_counter() - t0
    unrefined = [tuple(float(v) for v in p) for p in s.best_path]
    refined = _refine(s, t0 + _REFINE_SHARE * problem.time_limit)
    stats["refine_s"] = time.perf_counter() - t0 - stats["search_s"]
    waypoints = unrefined
    unrefined_cost = path_cost(unrefined, problem.turn_cost)
    stats["unrefined_cost"] = unrefined_cost
    stats["unrefined_turns"] = len(unrefined) - 2
    if refined is not None:
        stats["refined_cost"] = path_cost(refined, problem.turn_cost)
        if stats["refined_cost"] < unrefined_cost:
            waypoints = refined
    stats["refined"] = waypoints is not unrefined
    final = as_valid(problem, waypoints)
    if final is None:  # pragma: no cover - the ray walk keeps a margin; never seen
        return result(PlanStatus.EXHAUSTED, "internal: best path failed the independent check")
    how = "refined" if stats["refined"] else "unrefined"
    if timed_out:
        return result(
            PlanStatus.TIMEOUT,
            f"time limit {problem.time_limit:g} s reached after {s.expansions} expansions; "
            f"best {how} path so far",
            waypoints=final,
            stats=stats,
        )
    return result(
        PlanStatus.SOLVED,
        f"depth-limited search (max {problem.max_depth} turning points) finished; best of "
        f"{s.goal_paths} paths to the goal, {how}; cheapest within the search, not proven optimal",
        waypoints=final,
        complete=True,
        stats=stats,
    )


def _turn_note(problem: Problem) -> str:
    if problem.max_turn_deg is None:
        return ""
    return f", turns of at most {problem.max_turn_deg:g} deg"


def as_valid(problem: Problem, waypoints: list[Point]) -> tuple[Point, ...] | None:
    """The waypoints if the independent checker accepts them, else None."""
    check = check_path(
        waypoints, problem.centers, problem.radii, bounds=problem.bounds, z_limits=problem.z_limits
    )
    return tuple(waypoints) if check.ok else None


# --------------------------------------------------------------------------- search


def _dfs(s: _Search, path: list[np.ndarray], rays: list[_Ray], g: float) -> None:
    """Depth-first search from ``path[-1]``; ``g`` is the cost so far (length + turns).

    ``path[-1]`` is known not to see the goal (the parent checked), except at the start.
    """
    if time.perf_counter() > s.deadline:
        raise _Timeout
    s.expansions += 1
    p = path[-1]
    prev = path[-2] if len(path) >= 2 else None
    if prev is None:
        free = _goal_free(s, p[None, :])
        if free[0] and _turn_ok(s, None, p, s.goal - p):
            _record(s, path, rays, g + float(np.linalg.norm(s.goal - p)))
            return
    if len(path) - 1 >= s.limit:
        s.depth_cut += 1
        return
    points, steps, dirs, free_len, f = _children(s, p, prev, g)
    depth = len(path)  # turning points on the path of each child
    block = 256
    for lo in range(0, len(f), block):
        if f[lo] >= s.best_cost:
            break
        if time.perf_counter() > s.deadline:
            raise _Timeout
        # The goal-heading ray of each child, tested for a block at once: when it reaches
        # the goal, any detour from that child has more length (triangle inequality) and
        # more turns, so the child is a leaf and its path cost is exactly f.
        sees_goal = _goal_free(s, points[lo : lo + block])
        for k in range(lo, min(lo + block, len(f))):
            if f[k] >= s.best_cost:
                return  # children are sorted by this admissible estimate
            q = points[k]
            ray = _Ray(p, dirs[k], float(free_len[k]))
            if sees_goal[k - lo] and _turn_ok(s, p, q, s.goal - q):
                s.goal_paths += 1
                _record(s, [*path, q], [*rays, ray], float(f[k]))
                continue
            if depth >= s.limit:
                s.depth_cut += 1
                continue
            g_child = g + float(steps[k]) + s.problem.turn_cost
            key = tuple(int(v) for v in np.round(q / _SAME_POINT_M))
            seen = s.visited.get(key)
            if seen is not None and seen[0] <= g_child and seen[1] <= depth:
                continue
            s.visited[key] = (g_child, depth)
            _dfs(s, [*path, q], [*rays, ray], g_child)


def _goal_free(s: _Search, points: np.ndarray) -> np.ndarray:
    """For each point: the straight segment to the goal is free (the goal-heading ray).

    Walked backwards, from the goal toward every point at once: one origin, so the
    nearest-first ray walk applies (much faster than testing each segment against all N).
    """
    rel = points - s.goal
    dist = np.sqrt((rel**2).sum(axis=1))
    safe = np.where(dist > 0, dist, 1.0)
    free = walk_rays(s.centers, s.radii, s.goal, rel / safe[:, None], s.lo, s.hi)
    out: np.ndarray = (dist == 0) | (free >= dist - 1e-9)
    return out


def _record(s: _Search, path: list[np.ndarray], rays: list[_Ray], cost: float) -> None:
    """Keep ``path`` + goal if it is the cheapest so far (with its goal ray, for refining)."""
    if cost >= s.best_cost:
        return
    p = path[-1]
    dist = float(np.linalg.norm(s.goal - p))
    if dist == 0.0:  # start == goal
        d, free = np.zeros_like(p), 0.0
    else:
        d = (s.goal - p) / dist
        free = float(walk_rays(s.centers, s.radii, p, d[None, :], s.lo, s.hi)[0])
    s.best_cost = cost
    s.best_path = [*path, s.goal.copy()]
    s.best_rays = [*rays, _Ray(p, d, max(free, dist))]


def _children(
    s: _Search, p: np.ndarray, prev: np.ndarray | None, g: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Turning points from ``p``: one per ray, sorted by ``g + step + turn + straight rest``."""
    base = direction_set(len(p), s.problem.ray_step_deg, s.goal - p)
    tan_dirs = _tangent_rays(s, p)
    dirs = np.vstack([base, tan_dirs]) if len(tan_dirs) else base
    free = walk_rays(s.centers, s.radii, p, dirs, s.lo, s.hi)
    s.rays_cast += len(dirs)
    step = np.clip((s.goal - p) @ dirs.T, 0.0, free)
    keep = step > _MIN_STEP_M
    if prev is not None and s.cos_max_turn is not None:
        inc = p - prev
        inc = inc / np.linalg.norm(inc)
        keep &= dirs @ inc >= s.cos_max_turn - 1e-12
    dirs, free, step = dirs[keep], free[keep], step[keep]
    points = p + step[:, None] * dirs
    rest = np.linalg.norm(points - s.goal, axis=1)
    f = g + step + s.problem.turn_cost + rest
    if len(f) == 0:
        return points, step, dirs, free, f
    # Same turning point from several rays: keep the first in a stable order.
    keys = np.round(points / _SAME_POINT_M).astype(np.int64)
    _, first = np.unique(keys, axis=0, return_index=True)
    first.sort()
    order = first[np.argsort(f[first], kind="stable")]
    return points[order], step[order], dirs[order], free[order], f[order]


def _tangent_rays(s: _Search, p: np.ndarray) -> np.ndarray:
    """Unit directions toward every obstacle's tangent points (tangent-cone rays in 3D)."""
    rel = s.centers - p
    dist = np.sqrt((rel**2).sum(axis=1))
    rt = s.radii + _TANGENT_MARGIN
    ok = dist > rt * (1.0 + 1e-12)
    rel, dist, rt = rel[ok], dist[ok], rt[ok]
    if len(dist) == 0:
        return np.zeros((0, len(p)))
    u = rel / dist[:, None]
    sin_a = rt / dist
    cos_a = np.sqrt(np.maximum(0.0, 1.0 - sin_a**2))
    if len(p) == 2:
        w = np.stack([-u[:, 1], u[:, 0]], axis=1)
        dirs = np.concatenate(
            [cos_a[:, None] * u + sin_a[:, None] * w, cos_a[:, None] * u - sin_a[:, None] * w]
        )
        return dirs
    # 3D: generators of the tangent cone; the first pair lies in the plane of p, the centre
    # and the goal (the ones that lead around the sphere toward the goal).
    to_goal = s.goal - p
    w = to_goal[None, :] - (u @ to_goal)[:, None] * u
    wn = np.linalg.norm(w, axis=1)
    fallback = np.cross(u, np.array([0.0, 0.0, 1.0]))
    fb_n = np.linalg.norm(fallback, axis=1)
    fallback = np.where((fb_n > 1e-9)[:, None], fallback, np.cross(u, np.array([1.0, 0.0, 0.0])))
    w = np.where((wn > 1e-9 * max(1.0, float(np.linalg.norm(to_goal))))[:, None], w, fallback)
    w = w / np.linalg.norm(w, axis=1)[:, None]
    v = np.cross(u, w)
    phis = np.arange(_CONE_RAYS) * (2.0 * math.pi / _CONE_RAYS)
    parts = [
        cos_a[:, None] * u + sin_a[:, None] * (math.cos(phi) * w + math.sin(phi) * v)
        for phi in phis
    ]
    return np.concatenate(parts)


def _turn_ok(s: _Search, prev: np.ndarray | None, p: np.ndarray, d: np.ndarray) -> bool:
    if prev is None or s.cos_max_turn is None:
        return True
    inc = p - prev
    return bool(float(inc @ d) / float(np.linalg.norm(inc)) >= s.cos_max_turn - 1e-12)


# --------------------------------------------------------------------------- refining


def _refine(s: _Search, deadline: float) -> list[Point] | None:
    """The thesis's refining step on the best path: start -> P1 -> P2 -> goal.

    P1 runs over points of ray 1 (from the start), P2 over points of ray 2 (from the first
    turning point); P1 may be the start and P2 the goal (when ray 2 reaches it), which drops
    that vertex. Returns the cheapest such path whose connections are free, or None.
    """
    if len(s.best_path) < 3:
        return None
    ray1, ray2 = s.best_rays[0], s.best_rays[1]
    start, t1, t2, goal = s.best_path[0], s.best_path[1], s.best_path[2], s.goal
    cap = s.best_cost  # a point farther than this from the start cannot make a cheaper path
    a = np.append(0.0, _samples(min(ray1.free, cap), float(np.linalg.norm(t1 - start))))
    b = _samples(min(ray2.free, cap), float(np.linalg.norm(t2 - t1)))
    p1 = ray1.origin + a[:, None] * ray1.direction
    p2 = ray2.origin + b[:, None] * ray2.direction
    if len(s.best_path) == 3:  # ray 2 ends at the goal: snap that sample to it exactly
        p2[np.argmin(np.abs(b - float(np.linalg.norm(t2 - t1))))] = goal
    leg12 = np.linalg.norm(p1[:, None, :] - p2[None, :, :], axis=2)
    leg2g = np.linalg.norm(p2 - goal, axis=1)
    turns = (a > 0)[:, None].astype(float) + (leg2g > 0)[None, :]
    cost = a[:, None] + leg12 + leg2g[None, :] + s.problem.turn_cost * turns
    useful = cost < s.best_cost - 1e-9
    useful &= _goal_free(s, p2)[None, :] & (leg12 > _MIN_STEP_M)
    # P1 -> P2 free: one ray walk per P1 toward all of its useful P2 (nearest-first walk).
    for i in np.nonzero(useful.any(axis=1))[0]:
        if time.perf_counter() > deadline:
            return None
        js = np.nonzero(useful[i])[0]
        rel = p2[js] - p1[i]
        free = walk_rays(s.centers, s.radii, p1[i], rel / leg12[i, js][:, None], s.lo, s.hi)
        useful[i, js] = free >= leg12[i, js] - 1e-9
    cost = np.where(useful, cost, np.inf)
    for idx in np.argsort(cost, axis=None, kind="stable"):
        i, j = np.unravel_index(idx, cost.shape)
        if not math.isfinite(cost[i, j]):
            break
        cand = [start]
        if a[i] > 0:
            cand.append(p1[i])
        cand.append(p2[j])
        if leg2g[j] > 0:
            cand.append(goal)
        if s.cos_max_turn is not None and not _turns_ok(s, cand):
            continue
        pts = [tuple(float(v) for v in q) for q in cand]
        if as_valid(s.problem, pts) is not None:
            return pts
        if time.perf_counter() > deadline:
            break
    return None


def _samples(extent: float, keep: float) -> np.ndarray:
    """``REFINE_SAMPLES`` distances in (0, extent], plus ``keep`` (the original vertex)."""
    if not math.isfinite(extent) or extent <= _MIN_STEP_M:
        extent = max(keep, _MIN_STEP_M)
    grid = np.linspace(0.0, extent, REFINE_SAMPLES + 1)[1:]
    return np.unique(np.append(grid, min(keep, extent)))


def _turns_ok(s: _Search, pts: list[np.ndarray]) -> bool:
    for k in range(1, len(pts) - 1):
        d = pts[k + 1] - pts[k]
        n = float(np.linalg.norm(d))
        if n == 0.0 or not _turn_ok(s, pts[k - 1], pts[k], d / n):
            return False
    return True


# --------------------------------------------------------------------------- rays


def direction_set(dim: int, step_deg: float, heading: np.ndarray | None = None) -> np.ndarray:
    """Unit ray directions about ``step_deg`` apart.

    2D: a full turn at exactly ``step_deg``, the first ray along ``heading`` (the goal).
    3D: a Fibonacci sphere whose mean spacing is about ``step_deg``, plus ``heading``.
    """
    step = math.radians(step_deg)
    if dim == 2:
        n = min(_MAX_RAYS, max(3, round(2.0 * math.pi / step)))
        base = 0.0 if heading is None else math.atan2(float(heading[1]), float(heading[0]))
        ang = base + np.arange(n) * (2.0 * math.pi / n)
        return np.stack([np.cos(ang), np.sin(ang)], axis=1)
    n = min(_MAX_RAYS, max(8, round(4.0 * math.pi / step**2)))
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = math.pi * (3.0 - math.sqrt(5.0)) * k
    r = np.sqrt(1.0 - z**2)
    dirs = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
    if heading is not None and float(np.linalg.norm(heading)) > 0:
        dirs = np.vstack([heading / np.linalg.norm(heading), dirs])
    return dirs


def walk_rays(
    centers: np.ndarray,
    radii: np.ndarray,
    origin: np.ndarray,
    dirs: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
) -> np.ndarray:
    """Free length of each ray before it would come within ``radius + margin`` of a centre.

    Rays also stop at the box ``lo``..``hi`` (bounds, altitude limits); ``inf`` when nothing
    stops them. Obstacles are visited nearest surface first in growing chunks, and rays drop
    out as soon as their stop lies before the next chunk's nearest surface, so a dense field
    costs about (rays x nearby obstacles), not (rays x N).
    """
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        t_hi = np.where(dirs > 0, (hi - origin) / dirs, np.inf)
        t_lo = np.where(dirs < 0, (lo - origin) / dirs, np.inf)
    t: np.ndarray = np.maximum(0.0, np.minimum(t_hi, t_lo).min(axis=1))
    n = len(radii)
    if n == 0 or len(dirs) == 0:
        return t
    rel = centers - origin
    dist2 = (rel**2).sum(axis=1)
    r_hit = radii + _HIT_MARGIN
    c0 = dist2 - r_hit**2
    surface = np.sqrt(dist2) - r_hit
    order = np.argsort(surface, kind="stable")
    active = np.arange(len(dirs))
    pos, size = 0, 16
    while pos < n and len(active):
        idx = order[pos : pos + size]
        active = active[t[active] > surface[idx[0]]]
        if len(active) == 0:
            break
        b = dirs[active] @ rel[idx].T  # distance along the ray to each centre's foot point
        cc = c0[idx][None, :]
        disc = b**2 - cc
        with np.errstate(invalid="ignore"):
            entry = b - np.sqrt(disc)
        outside_hit = (cc > 0) & (disc > 0) & (b > 0)
        inside_hit = (cc <= 0) & (b > 0)  # on or inside the stop circle and heading in
        hit = np.where(inside_hit, 0.0, np.where(outside_hit, entry, np.inf))
        t[active] = np.minimum(t[active], hit.min(axis=1))
        pos += size
        size *= 4
    return t


# --------------------------------------------------------------------------- facts


def _box(problem: Problem) -> tuple[np.ndarray, np.ndarray]:
    dim = problem.dim
    lo = np.full(dim, -np.inf)
    hi = np.full(dim, np.inf)
    if problem.bounds is not None:
        lo[:] = problem.bounds[0]
        hi[:] = problem.bounds[1]
    if problem.z_limits is not None and dim == 3:
        lo[2] = max(lo[2], problem.z_limits[0])
        hi[2] = min(hi[2], problem.z_limits[1])
    return lo, hi


def _endpoint_problem(problem: Problem, centers: np.ndarray, radii: np.ndarray) -> str:
    """Why no path can exist because of the start or goal alone, or ''."""
    lo, hi = _box(problem)
    for name, p in (("start", problem.start), ("goal", problem.goal)):
        pt = np.asarray(p, float)
        if np.any(pt < lo - CHECK_SLACK_M) or np.any(pt > hi + CHECK_SLACK_M):
            return f"{name} {list(p)} is outside the bounds or altitude limits"
        if len(radii):
            gap = np.sqrt(((centers - pt) ** 2).sum(axis=1)) - radii
            i = int(np.argmin(gap))
            if gap[i] < -CHECK_SLACK_M:
                return f"{name} {list(p)} lies inside {problem.label(i)}"
    return ""


def _lower_bound(problem: Problem, centers: np.ndarray, radii: np.ndarray) -> float:
    """Straight-line distance, plus one turn when the straight line is blocked (certified)."""
    d = math.dist(problem.start, problem.goal)
    gap, _ = segments_min_clearance(problem.start, problem.goal, centers, radii)
    return d + problem.turn_cost if gap < -10.0 * CHECK_SLACK_M else d
