"""The ``optimal`` planner: low ``length + turn_cost x turns`` paths with a certified bound.

2D, in five steps (see docs/planner.md):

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
5. On maps with more than ``CHORD_MAX_N`` obstacles, the lane search
   (:mod:`mavmission.planning.lanes`) runs between steps 3 and 4: an exact turn-penalised
   search over the free tangent lines of the contact discs of the exact shortest path and of
   step 3's best raw path, bounded by that path; step 4 then only runs if it finds nothing
   cheaper.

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

from mavmission.planning.lowerbound import (
    enclosure_2d,
    enclosure_3d,
    length_bound_2d,
    length_bound_3d,
    min_turns_2d,
)
from mavmission.planning.problem import PlanResult, PlanStatus, Point, Problem
from mavmission.planning.spatial import FreeSpace, Obstacles

#: Work cap of the lower-bound computation (circle builds x relaxation size).
LB_WORK = 3_000
#: Discs near the guide paths whose tangent lines the chord search uses, and its pop budget.
CHORD_DISCS = 120
CHORD_POPS = 3_000
#: Maps up to this many obstacles run the chord search; up to CHORD_FIRST_N it runs alone.
CHORD_MAX_N = 100
CHORD_FIRST_N = 30
#: Larger maps run the lane search (see :mod:`mavmission.planning.lanes`) on the fan search's
#: result: contact discs it starts from, interior lines it keeps, tangent-fan directions.
LANE_DISCS = 40
LANE_LINES = 1200
LANE_BINS = 1024
#: Above LANE_BAND_N obstacles (dense maps, where the time budget allows more lines), the
#: lane search also starts from up to LANE_BAND_DISCS more discs within LANE_BAND metres of
#: a guide, each fan looking only at the LANE_NEAREST discs closest to its own (runs cut
#: exactly where the rest could reach), and keeps LANE_BAND_LINES interior lines.
LANE_BAND_N = 2000
LANE_BAND = 1.5
LANE_BAND_DISCS = 320
LANE_BAND_LINES = 1500
LANE_NEAREST = 800
Done = Callable[..., PlanResult]
Vec = np.ndarray[Any, Any]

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


def plan_optimal(
    problem: Problem, params: SearchParams | None = None, *, bound_turns: bool = True
) -> PlanResult:
    """Plan with the ``optimal`` algorithm; never raises for "no path".

    ``bound_turns=False`` skips the two-turn proof of the lower bound (the bound then counts
    one turn): for candidate searches whose bound nobody reads."""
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

    if problem.turn_radius:
        return _plan_turn_radius(problem, params, deadline, done)

    if problem.has_polygons and problem.dim == 2:
        from mavmission.planning.polyplan import plan_polygons

        return plan_polygons(problem, deadline, done)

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
        return _plan_2d(problem, obs, start, goal, deadline, params, done, bound_turns)
    return _plan_3d(problem, obs, start, goal, deadline, params, done)


def _plan_turn_radius(
    problem: Problem, params: SearchParams | None, deadline: float, done: Done
) -> PlanResult:
    """Fixed-wing corners (:mod:`mavmission.planning.fixedwing`) on top of this planner."""
    from dataclasses import replace

    from mavmission.planning.fixedwing import plan_flown

    start = np.asarray(problem.start, float)
    goal = np.asarray(problem.goal, float)
    if problem.check([problem.start, problem.goal]).ok:
        straight = float(np.linalg.norm(goal - start))
        return done(PlanStatus.SOLVED, [start, goal], straight, "the straight line is free")

    def polyline(p: Problem) -> PlanResult:
        left = max(0.05, deadline - time.monotonic())
        return plan_optimal(replace(p, time_limit=left), params, bound_turns=False)

    def bound(p: Problem, until: float) -> float:
        if p.has_polygons:
            return float(np.linalg.norm(goal - start))
        if p.dim == 3:
            return float(length_bound_3d(p))
        res = length_bound_2d(p, until, work=LB_WORK)
        return float(res.length) if res.feasible else float(np.linalg.norm(goal - start))

    return plan_flown(problem, polyline, bound, done, deadline)


def _in_workspace(problem: Problem, p: np.ndarray) -> bool:
    if problem.bounds is not None:
        lo, hi = problem.bounds
        if not all(a <= v <= b for v, a, b in zip(p, lo, hi, strict=True)):
            return False
    if problem.z_limits is not None and len(p) == 3:
        return bool(problem.z_limits[0] <= p[2] <= problem.z_limits[1])
    return True


def _default_params(n: int, dim: int) -> SearchParams:
    if n <= 100:
        return SearchParams(rays=360, beam=200, levels=16)
    if n <= 1500:
        return SearchParams(rays=360, beam=100, levels=16)
    if n <= LANE_BAND_N:
        return SearchParams(rays=360, beam=80, levels=18)
    # The band lane search carries the quality here; its guide needs less beam.
    return SearchParams(rays=360, beam=60, levels=18)


# =============================================================================== 2D


def _plan_2d(
    problem: Problem,
    obs: Obstacles,
    start: Vec,
    goal: Vec,
    deadline: float,
    params: SearchParams | None,
    done: Done,
    bound_turns: bool = True,
) -> PlanResult:
    tc = float(problem.turn_cost)
    enc = enclosure_2d(problem)
    if enc is not None:
        return done(
            PlanStatus.NO_PATH, None, math.inf, enc.reason(problem), certificate="enclosure"
        )
    # Effort is bounded by work counts, not by the clock, so that the same input always gives
    # the same output; the map's time_limit is only a safety net.
    lbres = length_bound_2d(problem, deadline, work=LB_WORK)
    if not lbres.feasible:
        return done(
            PlanStatus.NO_PATH,
            None,
            math.inf,
            f"the {lbres.discs} discs near the straight line leave no way from start to goal",
            certificate="relaxation",
        )
    turns_lb = max(1, min_turns_2d(problem)) if bound_turns else 1
    lower = lbres.length + tc * turns_lb
    guides = [[np.asarray(q, float) for q in lbres.points]]
    best: list[Vec] | None = None
    best_cost = math.inf
    chord_cost = math.inf
    use_chords = problem.max_turn_deg is None and obs.n <= CHORD_MAX_N
    if use_chords and params is None and obs.n <= CHORD_FIRST_N and tc >= 1.0:
        # Small map, turns that matter: the tangent-line search alone is fast and good (with
        # cheap turns, many-vertex arc hugging wins and the fan search does that better).
        chord = _chord_stage(obs, start, goal, tc, guides, math.inf, deadline, lbres.length)
        if chord is not None:
            best, best_cost = chord, _cost(chord, tc)
            chord_cost = best_cost
    if best is None:
        p = params or _default_params(obs.n, 2)
        use_lanes = problem.max_turn_deg is None and obs.n > CHORD_MAX_N
        paths = fan_search(obs, start, goal, tc, deadline, p, problem.max_turn_deg)
        lane = None
        if use_lanes and paths:
            # The fan's best raw path is the lane search's guide and bound; polishing it
            # first would cost more than it tells the lane search.
            raw_cost = _cost(paths[0], tc)
            lane = _lane_stage(obs, start, goal, tc, [guides[0], paths[0]], raw_cost, deadline)
        if lane is not None:
            best, best_cost = lane, _cost(lane, tc)
        else:
            best, best_cost = _polish(paths, obs, tc, problem.max_turn_deg, deadline)
        if use_chords and best_cost > lower * 1.001:
            if best is not None:
                guides.append(best)
            chord = _chord_stage(obs, start, goal, tc, guides, best_cost, deadline, lbres.length)
            if chord is not None:
                chord_cost = _cost(chord, tc)
                if chord_cost < best_cost - 1e-9:
                    best, best_cost = chord, chord_cost
    stats = {
        "chord_cost": chord_cost,
        "length_bound": lbres.length,
        "length_bound_exact": lbres.exact,
        "min_turns": turns_lb,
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


def _chord_stage(
    obs: Obstacles,
    start: Vec,
    goal: Vec,
    tc: float,
    guides: list[list[Vec]],
    ub: float,
    deadline: float,
    length_lb: float = 0.0,
) -> list[Vec] | None:
    """Tangent-line A* near the guide paths (:mod:`mavmission.planning.chords`), then polished."""
    from mavmission.planning.chords import chord_search, near_guides

    to_goal = _geodesic_lookup(obs, [goal])
    ids = near_guides(obs, guides, CHORD_DISCS)
    path = chord_search(
        obs,
        start,
        goal,
        tc,
        ids,
        ub,
        deadline,
        max_pops=CHORD_POPS,
        to_goal=to_goal,
        length_lb=length_lb,
    )
    return None if path is None else _refined_or_raw(path, obs, tc, deadline)


def _refined_or_raw(path: list[Vec], obs: Obstacles, tc: float, deadline: float) -> list[Vec]:
    """The polished path if it stays free and is cheaper, else the search's own path."""
    ref = refine_path(path, obs, tc, None, deadline)
    if obs.path_free(ref) and _cost(ref, tc) < _cost(path, tc):
        return ref
    return path


def _lane_stage(
    obs: Obstacles,
    start: Vec,
    goal: Vec,
    tc: float,
    guides: list[list[Vec]],
    ub: float,
    deadline: float,
) -> list[Vec] | None:
    """Exact search over the tangent lines of the guides' contact discs, then polished."""
    from mavmission.planning.lanes import plan_lanes

    through = _geodesic_lookup(obs, [start, goal])
    band, lines = None, LANE_LINES
    if obs.n > LANE_BAND_N:
        band, lines = (LANE_BAND, LANE_BAND_DISCS, LANE_NEAREST), LANE_BAND_LINES
    path = plan_lanes(obs, start, goal, tc, guides, ub, LANE_DISCS, lines, LANE_BINS, through, band)
    if path is None or not obs.path_free(path):
        return None
    return _refined_or_raw(path, obs, tc, deadline)


def _geodesic_lookup(obs: Obstacles, roots: list[Vec]) -> Callable[[Vec], Vec]:
    """Points -> summed grid-geodesic distance from ``roots`` (0 where a root is cut off)."""
    lo, hi = obs.search_lo, obs.search_hi
    cs = float(max(hi - lo)) / 90.0
    shape = np.maximum(1, np.ceil((hi - lo) / cs).astype(int))
    total = np.sum(_geodesic_fields(obs, (lo, cs, shape), roots), axis=0)

    def at(x: Vec) -> Vec:
        cell = np.clip(((x - lo) / cs).astype(int), 0, shape - 1)
        v = total[cell[:, 0] * shape[1] + cell[:, 1]]
        return np.asarray(np.where(np.isfinite(v), v, 0.0))

    return at


def _polish(
    paths: list[list[Vec]],
    obs: Obstacles,
    tc: float,
    max_turn: float | None,
    deadline: float,
    count: int = 2,
) -> tuple[list[Vec] | None, float]:
    """Refine the ``count`` cheapest raw paths; keep the best."""
    best: list[Vec] | None = None
    best_cost = math.inf
    for k, path in enumerate(paths[:count]):
        if k > 0 and time.monotonic() > deadline:
            break
        ref = refine_path(path, obs, tc, max_turn, deadline)
        if not obs.path_free(ref) or not _turn_ok(ref, max_turn):
            continue
        c = _cost(ref, tc)
        if c < best_cost - 1e-9:
            best, best_cost = ref, c
    if best is not None and len(best) > 2:
        # Final high-precision pass on the winner (cheap: few vertices).
        fine = refine_path(best, obs, tc, max_turn, deadline, rounds=2, min_step=1e-7)
        if obs.path_free(fine) and _turn_ok(fine, max_turn) and _cost(fine, tc) < best_cost:
            best, best_cost = fine, _cost(fine, tc)
    return best, best_cost


#: Steps of the 8-connected grid: (dx, dy) and its length in cells.
_GRID_STEPS = tuple(
    (dx, dy, math.hypot(dx, dy)) for dx in (-1, 0, 1) for dy in (-1, 0, 1) if dx or dy
)


def _grid_geodesic(free: np.ndarray, src: int, cs: float) -> np.ndarray:
    """Shortest 8-connected distances over the ``free`` cells from cell ``src``.

    Relaxes every cell at once in numpy until nothing changes: the fixed point of
    dist[v] = min(dist[u] + w(u, v)), which is also what Dijkstra computes, to the bit
    (with positive weights the fixed point is unique). Open grids settle in about as many
    sweeps as the grid is wide; a maze that needs far more goes to scipy's Dijkstra.
    """
    nx, ny = free.shape
    dist = np.full((nx + 2, ny + 2), np.inf)
    inner = dist[1:-1, 1:-1]
    inner.flat[src] = 0.0
    blocked = ~free
    shifted = [
        (dist[1 + dx : nx + 1 + dx, 1 + dy : ny + 1 + dy], cs * w) for dx, dy, w in _GRID_STEPS
    ]
    for _ in range(4 * (nx + ny)):
        best = inner.copy()
        for view, w in shifted:
            np.minimum(best, view + w, out=best)
        best[blocked] = np.inf
        best.flat[src] = 0.0
        if np.array_equal(best, inner):
            return best
        inner[...] = best
    return _grid_dijkstra(free, src, cs)


def _grid_dijkstra(free: np.ndarray, src: int, cs: float) -> np.ndarray:
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    nx, ny = free.shape
    flat = free.ravel()
    ids = np.arange(nx * ny).reshape(nx, ny)
    rows, cols, wts = [], [], []
    for dx, dy in ((1, 0), (0, 1), (1, 1), (1, -1)):
        a = ids[max(0, -dx) : nx - max(0, dx), max(0, -dy) : ny - max(0, dy)]
        b = ids[max(0, -dx) + dx : nx - max(0, dx) + dx, max(0, -dy) + dy : ny - max(0, dy) + dy]
        ok = flat[a.ravel()] & flat[b.ravel()]
        rows.append(a.ravel()[ok])
        cols.append(b.ravel()[ok])
        wts.append(np.full(int(ok.sum()), cs * math.hypot(dx, dy)))
    graph = coo_matrix(
        (np.concatenate(wts), (np.concatenate(rows), np.concatenate(cols))),
        shape=(nx * ny, nx * ny),
    ).tocsr()
    return np.asarray(dijkstra(graph, directed=False, indices=src)).reshape(nx, ny)


def _geodesic_fields(obs: Obstacles, grid: tuple[Vec, float, Vec], roots: list[Vec]) -> list[Vec]:
    """Grid-geodesic distance (8-connected free cells) from each root to every cell.

    A heuristic only (it ignores gaps narrower than a cell and is scaled down to undercut
    Euclidean-like distances): it tells the beam that a pocket is a dead end.
    """
    lo, cs, shape = grid
    nx, ny = int(shape[0]), int(shape[1])
    ix, iy = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    centers = np.stack([lo[0] + (ix.ravel() + 0.5) * cs, lo[1] + (iy.ravel() + 0.5) * cs], axis=1)
    open_cells = obs.in_box_many(centers).reshape(nx, ny)
    # Each disc blots out the cell centres inside it, looked up in its own bounding box of
    # cells: work in proportion to the area covered, with no tree to build or import.
    xs, ys = lo[0] + (np.arange(nx) + 0.5) * cs, lo[1] + (np.arange(ny) + 0.5) * cs
    i0 = np.clip(np.floor((obs.c[:, 0] - obs.r - lo[0]) / cs).astype(int), 0, nx)
    i1 = np.clip(np.ceil((obs.c[:, 0] + obs.r - lo[0]) / cs).astype(int) + 1, 0, nx)
    j0 = np.clip(np.floor((obs.c[:, 1] - obs.r - lo[1]) / cs).astype(int), 0, ny)
    j1 = np.clip(np.ceil((obs.c[:, 1] + obs.r - lo[1]) / cs).astype(int) + 1, 0, ny)
    for k in np.nonzero((i1 > i0) & (j1 > j0))[0].tolist():
        dx = xs[i0[k] : i1[k], None] - obs.c[k, 0]
        dy = ys[None, j0[k] : j1[k]] - obs.c[k, 1]
        open_cells[i0[k] : i1[k], j0[k] : j1[k]] &= np.sqrt(dx * dx + dy * dy) >= obs.r[k]
    free = open_cells.ravel()
    out = []
    for root in roots:
        cell = np.clip(((root - lo) / cs).astype(int), 0, shape - 1)
        src = int(cell[0] * ny + cell[1])
        dist = _grid_geodesic(free.reshape(nx, ny), src, cs).ravel()
        if not free[src]:
            dist = np.full(nx * ny, np.inf)
        out.append(
            np.asarray(np.where(np.isfinite(dist), 0.9 * np.maximum(0.0, dist - 2 * cs), np.inf))
        )
    return out


class _Tree:
    """One side of the bidirectional fan search (rooted at start or at goal)."""

    def __init__(
        self,
        obs: Obstacles,
        root: Vec,
        other: Vec,
        tc: float,
        params: SearchParams,
        grid: tuple[Vec, float, Vec],
        max_turn: float | None,
    ) -> None:
        self.obs, self.root, self.other, self.tc, self.params = obs, root, other, tc, params
        self.lo, self.cs, self.shape = grid
        self.max_turn = max_turn
        ncell = int(self.shape[0] * self.shape[1])
        self.best_g = np.full(ncell, np.inf)
        self.best_node = np.full(ncell, -1, dtype=np.int64)
        self.pts: list[Vec] = [root]
        self.parent: list[int] = [-1]
        self.g: list[float] = [0.0]
        self.anchors = np.array([0])
        c0 = self.cell_id(root[None, :])[0]
        self.best_g[c0] = 0.0
        self.best_node[c0] = 0
        self.level = 0
        self.pending: tuple[Vec, Vec, Vec, Vec] | None = None
        #: Grid-geodesic distance to the other root per cell (heuristic), if computed.
        self.geo: Vec | None = None
        kg = 4096
        self.kg = kg
        _, self.ofree = obs.fan(other, kg)
        self.dtheta = 2 * math.pi / params.rays

    def cell_id(self, pts: Vec) -> Vec:
        cell = np.clip(((pts - self.lo) / self.cs).astype(int), 0, self.shape - 1)
        return np.asarray(cell[:, 0] * self.shape[1] + cell[:, 1])

    def sees_other_approx(self, pts: Vec) -> Vec:
        rel = pts - self.other
        ang = np.mod(np.arctan2(rel[:, 1], rel[:, 0]), 2 * math.pi)
        k = np.mod(np.rint(ang / (2 * math.pi / self.kg)).astype(int), self.kg)
        return np.asarray(np.hypot(rel[:, 0], rel[:, 1]) <= self.ofree[k])

    def chain(self, node: int) -> list[Vec]:
        out = []
        while node >= 0:
            out.append(self.pts[node])
            node = self.parent[node]
        return out[::-1]

    def select(self, other: _Tree | None, ub: float = math.inf) -> None:
        """Choose the beam among the last level's new cells, using the other tree's costs."""
        if self.pending is None:
            return
        new_nodes, P, G, cid = self.pending
        self.pending = None
        tc, beam = self.tc, self.params.beam
        # Estimated cost to go: the other tree's cost where it has been; elsewhere the
        # distance plus one turn per level the other tree has expanded without reaching it.
        base = np.hypot(*(self.other - P).T)
        if self.geo is not None:
            geo = self.geo[cid]
            base = np.where(np.isfinite(geo), np.maximum(base, geo), base)
        h = base + tc + tc * ~self.sees_other_approx(P)
        if other is not None:
            og = other.best_g[cid]
            met = np.isfinite(og)
            unmet = base + tc * (1 + max(1, other.level))
            h = np.where(met, np.maximum(og + tc, h - tc), np.maximum(h, unmet))
        f = G + h
        # Cells that cannot beat the best path (distance or geodesic + one turn) are dropped.
        order_f = np.argsort(f, kind="stable")
        order_f = order_f[(G + base + tc)[order_f] < ub - 1e-9]
        if not len(order_f):
            self.anchors = np.zeros(0, int)
            return
        pick = list(order_f[: beam // 2])
        cells = np.stack(np.divmod(cid[order_f], self.shape[1]), axis=1)
        coarse = (cells[:, 0] // 4) * (self.shape[1] // 4 + 1) + cells[:, 1] // 4
        _, first_idx = np.unique(coarse, return_index=True)
        chosen = {int(x) for x in pick}
        for x in order_f[np.sort(first_idx)]:
            if len(chosen) >= beam:
                break
            chosen.add(int(x))
        for x in order_f:
            if len(chosen) >= beam:
                break
            chosen.add(int(x))
        chosen_l = sorted(chosen, key=lambda x: float(f[x]))
        self.anchors = new_nodes[chosen_l]

    def closing(self) -> list[tuple[float, int]]:
        """Anchors that see the other root exactly: (total cost, node)."""
        if not len(self.anchors):
            return []
        apts = np.array([self.pts[a] for a in self.anchors])
        vis = self.obs.visible_from(self.other, apts)
        out = []
        for a, ok, pt in zip(self.anchors, vis, apts, strict=True):
            if not ok:
                continue
            a = int(a)
            if self.max_turn is not None and a != 0:
                trial = [self.pts[self.parent[a]], pt, self.other]
                if not _turn_ok(trial, self.max_turn):
                    continue
            turn = self.tc if a != 0 else 0.0
            out.append((self.g[a] + float(np.linalg.norm(self.other - pt)) + turn, a))
        return out

    def expand(
        self, ub: float, other: _Tree | None, deadline: float
    ) -> list[tuple[float, int, int]]:
        """One turn level; returns joins (approximate total, my node, other's node)."""
        tc, cs, params = self.tc, self.cs, self.params
        phase = (self.level * 0.37 % 1.0) * self.dtheta
        self.level += 1
        if not len(self.anchors) or time.monotonic() > deadline:
            self.anchors = np.zeros(0, int)
            return []
        anchors = self.anchors
        apts = np.array([self.pts[int(a)] for a in anchors])
        ag = np.array([self.g[int(a)] for a in anchors])
        dirs, free = self.obs.fans(apts, params.rays, phase=phase)
        usable = free - 1e-5
        if self.max_turn is not None:
            par = np.array([self.parent[int(a)] for a in anchors])
            has = par >= 0
            if np.any(has):
                inc = apts[has] - np.array([self.pts[int(x)] for x in par[has]])
                inc = inc / np.maximum(1e-12, np.linalg.norm(inc, axis=1))[:, None]
                allowed = inc @ dirs.T >= math.cos(math.radians(self.max_turn)) - 1e-9
                sub = usable[has]
                sub[~allowed] = 0.0
                usable[has] = sub
        n_s = np.floor(usable / cs).astype(int)
        n_s = np.where(usable > 0.3 * cs, n_s + 1, 0).reshape(-1)
        total_s = int(n_s.sum())
        if total_s == 0:
            self.anchors = np.zeros(0, int)
            return []
        flat = np.repeat(np.arange(len(n_s)), n_s)
        offs = np.arange(total_s) - np.repeat(np.cumsum(n_s) - n_s, n_s)
        last = offs == np.repeat(n_s - 1, n_s)
        # Thin samples where neighbouring rays are much closer than a cell (same cells).
        # Per sample index along a ray (a small table): keep every mj-th ray, and far along
        # a ray, every second / fourth sample only.
        k_off = np.arange(int(offs.max()) + 1)
        tj = cs * (k_off + 1.0)
        mj = np.maximum(1, 2 ** np.floor(np.log2(np.maximum(1.0, cs / (2 * tj * self.dtheta)))))
        mj = mj.astype(np.int64)
        coarse = (k_off < 24) | ((k_off % 2 == 0) & (k_off < 48)) | (k_off % 4 == 0)
        ray = flat % params.rays
        keep_s = last | (((ray & (mj - 1)[offs]) == 0) & coarse[offs])  # mj: powers of 2
        flat, offs, last, ri = flat[keep_s], offs[keep_s], last[keep_s], ray[keep_s]
        uflat = usable.reshape(-1)[flat]
        t = np.minimum(np.where(last, uflat, (offs + 1) * cs), uflat)
        ai = flat // params.rays
        P = apts[ai] + t[:, None] * dirs[ri]
        turn = np.where(anchors == 0, 0.0, tc)
        G = ag[ai] + turn[ai] + t
        PAR = anchors[ai]
        h = np.hypot(*(self.other - P).T)
        keep = G + h + tc < ub - 1e-9
        P, G, PAR = P[keep], G[keep], PAR[keep]
        if not len(P):
            self.anchors = np.zeros(0, int)
            return []
        cid = self.cell_id(P)
        order = np.argsort(cid * 1e7 + G, kind="stable")
        cid_o = cid[order]
        first = np.ones(len(order), bool)
        first[1:] = cid_o[1:] != cid_o[:-1]
        sel = order[first]
        sel = sel[G[sel] < self.best_g[cid[sel]] - 1e-9]
        if not len(sel):
            self.anchors = np.zeros(0, int)
            return []
        P, G, PAR, cid = P[sel], G[sel], PAR[sel], cid[sel]
        base = len(self.pts)
        self.pts.extend(P)
        self.parent.extend(int(x) for x in PAR)
        self.g.extend(float(x) for x in G)
        new_nodes = base + np.arange(len(P))
        self.best_g[cid] = G
        self.best_node[cid] = new_nodes
        joins: list[tuple[float, int, int]] = []
        if other is not None:
            og = other.best_g[cid]
            for k in np.nonzero(np.isfinite(og))[0]:
                joins.append(
                    (float(G[k] + og[k] + tc), int(new_nodes[k]), int(other.best_node[cid[k]]))
                )
        # The next anchors are chosen at the start of the next level, when the other tree
        # knows more about the cost to go.
        self.pending = (new_nodes, P, G, cid)
        self.anchors = new_nodes
        return joins


def fan_search(
    obs: Obstacles,
    start: Vec,
    goal: Vec,
    tc: float,
    deadline: float,
    params: SearchParams,
    max_turn: float | None = None,
    n_paths: int = 4,
) -> list[list[Vec]]:
    """Bidirectional turn-level beam search over exact ray fans; a few cheapest raw paths."""
    lo, hi = obs.search_lo, obs.search_hi
    ext = hi - lo
    cs = float(max(ext) * params.cell_frac)
    shape = np.maximum(1, np.ceil(ext / cs).astype(int))
    grid = (lo, cs, shape)
    fwd = _Tree(obs, start, goal, tc, params, grid, max_turn)
    rev = _Tree(obs, goal, start, tc, params, grid, max_turn)
    fwd.geo, rev.geo = _geodesic_fields(obs, grid, [goal, start])
    found: list[tuple[float, str, int, int]] = []
    ub = math.inf
    for _level in range(params.levels):
        progressed = False
        for me, other, tag in ((fwd, rev, "f"), (rev, fwd, "r")):
            if time.monotonic() > deadline or not len(me.anchors):
                continue
            me.select(other, ub)
            if not len(me.anchors):
                continue
            for total, a in me.closing():
                found.append((total, tag, a, -1))
                ub = min(ub, total)
            joins = me.expand(ub, other, deadline)
            joins.sort()
            for total, a, b in joins[:20]:
                found.append((total, tag + "j", a, b))
                ub = min(ub, total + 2 * cs + tc)
            progressed = progressed or bool(len(me.anchors))
        if not progressed or time.monotonic() > deadline:
            break
    found.sort(key=lambda x: x[0])
    out: list[list[Vec]] = []
    seen: set[tuple[str, int, int]] = set()
    for _total, tag, a, b in found:
        if (tag, a, b) in seen:
            continue
        seen.add((tag, a, b))
        if tag == "f":
            path = [*fwd.chain(a), goal]
        elif tag == "r":
            path = [start, *rev.chain(a)[::-1]]
        elif tag == "fj":
            path = fwd.chain(a) + rev.chain(b)[::-1]
        else:
            path = fwd.chain(b) + rev.chain(a)[::-1]
        path = [np.asarray(q, float) for q in path]
        if obs.path_free(path) and _turn_ok(path, max_turn):
            out.append(path)
        if len(out) >= n_paths:
            break
    return out


# =============================================================================== refine


def refine_path(
    path: list[np.ndarray],
    obs: FreeSpace,
    tc: float,
    max_turn: float | None,
    deadline: float,
    rounds: int = 6,
    min_step: float = 3e-4,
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
    near = getattr(obs, "near", None)
    for _ in range(rounds):
        if time.monotonic() > deadline:
            break
        before = _cost(pts, tc)
        pts = _drop_vertices(pts, obs, max_turn)
        pts = _merge_vertices(pts, obs, tc, max_turn)
        step = scale
        dirs_arr = np.array(base_dirs)
        local: dict[
            int, tuple[np.ndarray, float, Callable[[np.ndarray, np.ndarray], np.ndarray]]
        ] = {}
        while step > min_step * scale and time.monotonic() <= deadline:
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
                check: Callable[[np.ndarray, np.ndarray], np.ndarray] = obs.segments_free
                if near is not None:
                    # Every move stays within ``step`` of the legs a-v-b: a world that can
                    # gather the capsules near them checks the moves against those only,
                    # gathered 3 steps wide and again once a vertex has moved 2 steps.
                    legs = np.array([a, v, b])
                    got = local.get(i)
                    if (
                        got is None
                        or got[1] != step
                        or float(np.max(np.hypot(*(legs - got[0]).T))) > 2 * step
                    ):
                        got = (legs, step, near(legs, 3 * step))
                        local[i] = got
                    check = got[2]
                free = check(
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
    pts: list[np.ndarray], obs: FreeSpace, max_turn: float | None
) -> list[np.ndarray]:
    """Remove vertices whose neighbours see each other, the biggest saving first."""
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
    pts: list[np.ndarray], obs: FreeSpace, tc: float, max_turn: float | None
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
    n_planes = 24 if obs.n <= 400 else 12
    c3 = obs.c
    r3 = obs.r - obs.margin
    ids = obs.ids
    candidates: list[list[np.ndarray]] = []
    p2 = params or SearchParams(rays=360, beam=30, levels=10)
    for k in range(n_planes):
        if time.monotonic() > deadline:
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
            b2 = obs.b - obs.A @ start
            keep = np.linalg.norm(a2, axis=1) > 1e-12
            half = (a2[keep], b2[keep])
        corners = _box_corners(obs.search_lo, obs.search_hi) - start
        proj = corners @ basis
        slo, shi = proj.min(axis=0), proj.max(axis=0)
        obs2 = Obstacles(cc, rr, halfplanes=half, search_box=(slo, shi), margin=obs.margin)
        _ = ids
        s2 = np.zeros(2)
        g2 = np.array([float(np.linalg.norm(goal - start)), 0.0])
        paths2 = fan_search(obs2, s2, g2, tc, deadline, p2, problem.max_turn_deg, n_paths=2)
        for path2 in paths2:
            path3 = [start + basis @ q for q in path2]
            path3[0], path3[-1] = start.copy(), goal.copy()
            if obs.path_free(path3):
                candidates.append(path3)
    candidates.sort(key=lambda pth: _cost(pth, tc))
    best, best_cost = _polish(candidates, obs, tc, problem.max_turn_deg, deadline, count=3)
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
