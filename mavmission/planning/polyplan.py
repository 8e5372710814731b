"""The ``optimal`` planner on maps with polygons, corridors or a polygon workspace (2D).

1. Proofs: start/goal checks, then the grid enclosure certificate of
   :func:`~mavmission.planning.polybound.poly_enclosure` (names the enclosing obstacles).
2. The exact shortest path among the rounded obstacles (lazy tangent graph): the length
   bound, and the guide whose contact discs seed the line set.
3. Lines: a locally optimal leg is pinned by two contacts, so it lies on a tangent from the
   start or the goal to a disc, or on a common tangent of two discs (discs at convex
   corners, inside their normal cones; circles; corridor points). From every source (start,
   goal, the guides' contact discs) a fan of tangent rays finds the directions that are free
   far enough; each candidate line is then cut to its exact free run (grid walk over the
   capsules, see :mod:`mavmission.planning.polyworld`).
4. :func:`~mavmission.planning.lanes.lane_search` (exact for the line set) finds the
   cheapest few-turn route over the runs; its result becomes a second guide and the line set
   grows once; the winner is polished by the local optimisation of the circle planner
   (drop, merge and slide vertices while every segment stays free).
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from mavmission.planning.lanes import LineSet, best_lines, lane_search, prune_lines
from mavmission.planning.polybound import poly_enclosure, poly_length_bound, poly_min_turns
from mavmission.planning.polyworld import PolyWorld
from mavmission.planning.problem import PlanResult, PlanStatus, Problem

Vec = np.ndarray[Any, Any]
Done = Callable[..., PlanResult]

__all__ = ["plan_polygons"]

#: Lines are kept this far (metres) from the discs they are tangent to, beyond the margin.
TANGENT_PAD = 1e-7
#: Directions per side in a source's tangent fan.
FAN_BINS = 256
#: Contact discs (within ``CONTACT`` m of a guide) that start lines, at most.
SOURCES = 40
CONTACT = 0.3
#: More sources within ``BAND`` m of a guide on large maps.
BAND = 1.5
BAND_SOURCES = 120
#: Discs seen from the start or the goal (smallest detour first) that also start lines.
VISIBLE_SOURCES = 30
#: Interior lines kept for the lane search (the longest runs), start/goal lines always kept.
MAX_LINES = 1200
#: Tangent lines around each contact disc (every ``ARC_STEP_DEG`` within its cone), so that
#: a guide's arcs can always be followed by a few circumscribed corners.
ARC_STEP_DEG = 15.0


def plan_polygons(problem: Problem, deadline: float, done: Done) -> PlanResult:
    t0 = time.monotonic()
    world = PolyWorld(problem)
    start = np.asarray(problem.start, float)
    goal = np.asarray(problem.goal, float)
    tc = float(problem.turn_cost)
    for name, p in (("start", start), ("goal", goal)):
        if not world.in_box_many(p[None, :])[0]:
            return done(PlanStatus.NO_PATH, None, math.inf, f"{name} is outside the bounds")
        if not problem.check([tuple(p), tuple(p)]).ok:
            why = problem.check([tuple(p), tuple(p)]).reason
            return done(PlanStatus.NO_PATH, None, math.inf, f"{name} is not free: {why}")
    straight = float(np.hypot(*(goal - start)))
    if world.segment_free(start, goal):
        return done(PlanStatus.SOLVED, [start, goal], straight, "the straight line is free")
    if not world.point_ok(start) or not world.point_ok(goal):
        return done(
            PlanStatus.EXHAUSTED,
            None,
            0.0,
            "start or goal is closer to an obstacle than the planning margin",
        )
    budget = max(0.05, deadline - t0)
    clock: dict[str, float] = {}
    mark = time.monotonic()

    def lap(name: str) -> None:
        nonlocal mark
        now = time.monotonic()
        clock[name] = clock.get(name, 0.0) + now - mark
        mark = now

    enc = poly_enclosure(world, start, goal, min(deadline, t0 + 0.25 * budget))
    if enc is not None:
        side, groups = enc
        names = ", ".join(world.labels[g] for g in groups[:12])
        more = f" and {len(groups) - 12} more" if len(groups) > 12 else ""
        return done(
            PlanStatus.NO_PATH,
            None,
            math.inf,
            f"{side} is enclosed by obstacles {names}{more}",
            certificate="enclosure",
        )
    lap("enclosure")
    # Work-bounded (same answer on any machine); the deadline is only the safety net.
    lb = poly_length_bound(world, start, goal, deadline)
    lap("bound")
    if not lb.feasible:
        return done(
            PlanStatus.NO_PATH,
            None,
            math.inf,
            f"the {lb.groups} obstacles near the straight line leave no way from start to goal",
            certificate="relaxation",
        )
    # Every path turns at least once (the straight line is blocked), twice where no point
    # sees both ends.
    min_turns = max(1, poly_min_turns(world, start, goal))
    lower = lb.length + tc * min_turns
    guide = [np.asarray(q, float) for q in lb.points]
    stats: dict[str, Any] = {
        "length_bound": lb.length,
        "length_bound_exact": lb.exact,
        "relaxation_groups": lb.groups,
        "bound_rounds": lb.rounds,
        "min_turns": min_turns,
    }
    best: list[Vec] | None = None
    best_cost = math.inf
    fallback = _circumscribed(world, guide, lb.contacts)
    if fallback is not None:
        best, best_cost = fallback, _cost(fallback, tc)
    seen: set[int] = set()
    guides = [guide]
    big = True
    (start_lines, seen_s), (goal_lines, seen_g) = _source_lines(
        world, [_Source(start, 0.0, -1, 0), _Source(goal, 0.0, -1, 1)]
    )
    cache: dict[int, LineSet] = {-1: start_lines, -2: goal_lines}
    # Discs the start or the goal sees directly, best detour first: where few-turn routes
    # that the shortest path does not touch turn.
    vis = np.unique(np.concatenate([seen_s, seen_g]))
    detour = np.hypot(*(world.dc[vis] - start).T) + np.hypot(*(world.dc[vis] - goal).T)
    visible = vis[np.argsort(detour, kind="stable")[:VISIBLE_SOURCES]]
    grid_tried = False
    for _round in range(3):
        if time.monotonic() > deadline or (_round == 2 and not grid_tried):
            break
        sources = _sources(world, guides, seen, big)
        if not _round:
            sources = np.union1d(sources, visible)
        if not len(sources) and _round:
            break
        seen.update(int(s) for s in sources)
        disc_sources = [_Source(world.dc[i], float(world.dr[i]), int(i), 2) for i in sources]
        for i, (lines, _) in zip(sources, _source_lines(world, disc_sources), strict=True):
            cache[int(i)] = lines
        lines = best_lines(LineSet.concat(list(cache.values())), MAX_LINES)
        lines = prune_lines(lines, start, goal, best_cost, tc)
        lap("lines")
        path = lane_search(lines, start, goal, tc, best_cost)
        lap("lanes")
        if path is None or not world.path_free(path):
            if best is not None or grid_tried:
                break
            # No line route and no fallback yet: a path through entirely free grid cells,
            # string-pulled, becomes the path and the next round's guide.
            grid_tried = True
            path = _grid_path(world, start, goal)
            lap("grid")
            if path is None:
                break
        path = _polish(path, world, tc, deadline)
        lap("polish")
        c = _cost(path, tc)
        if c < best_cost - 1e-9:
            best, best_cost = path, c
        if best is not None:
            guides = [best]
    if best is not None and len(best) > 2:
        best = _polish(best, world, tc, deadline, fine=True)
        best_cost = _cost(best, tc)
        lap("polish")
    stats["seconds"] = {k: round(v, 3) for k, v in clock.items()}
    stats["lines_sources"] = len(seen)
    if best is None:
        status = PlanStatus.TIMEOUT if time.monotonic() >= deadline else PlanStatus.EXHAUSTED
        return done(status, None, lower, "no path found", **stats)
    status = PlanStatus.SOLVED if time.monotonic() < deadline else PlanStatus.TIMEOUT
    return done(status, best, lower, f"certified gap {best_cost / lower:.3f}", **stats)


def _cost(path: list[Vec], tc: float) -> float:
    return float(
        sum(np.hypot(*(b - a)) for a, b in itertools.pairwise(path)) + tc * max(0, len(path) - 2)
    )


def _polish(
    path: list[Vec],
    world: PolyWorld,
    tc: float,
    deadline: float,
    fine: bool = False,
    rounds: int = 1,
) -> list[Vec]:
    """Drop vertices whose neighbours see each other and merge runs of vertices into the
    crossing of the outer legs (the circle planner's moves); ``fine``: also slide vertices
    (pattern search), which on these maps gains little for much time."""
    from mavmission.planning.optimal import _drop_vertices, _merge_vertices, refine_path

    ref = _merge_vertices(_drop_vertices(path, world, None), world, tc, None)
    if fine and time.monotonic() < deadline:
        ref = refine_path(ref, world, tc, None, deadline, rounds=rounds, min_step=1e-3)
    if world.path_free(ref) and _cost(ref, tc) < _cost(path, tc):
        return ref
    return path


def _sources(world: PolyWorld, guides: list[list[Vec]], seen: set[int], big: bool) -> Vec:
    """Discs within CONTACT (and on big maps BAND) of the guides, spread along them."""
    out: list[int] = []
    for path in guides:
        dist, pos = _disc_gaps(world, path)
        for tol, count in ((CONTACT, SOURCES), *(((BAND, BAND_SOURCES),) if big else ())):
            hit = np.nonzero(dist < tol)[0]
            hit = hit[~np.isin(hit, list(seen))] if seen else hit
            hit = hit[np.argsort(pos[hit], kind="stable")]
            if len(hit) > count:
                hit = hit[np.linspace(0, len(hit) - 1, count).round().astype(int)]
            out.extend(int(h) for h in hit)
    return np.unique(np.asarray(out, int))


def _disc_gaps(world: PolyWorld, path: list[Vec]) -> tuple[Vec, Vec]:
    """Per disc: clearance (distance - radius) to the polyline, and the arc length of its
    nearest point along it."""
    best = np.full(world.nd, np.inf)
    pos = np.zeros(world.nd)
    run = 0.0
    for a, b in itertools.pairwise(path):
        d = b - a
        dd = float(d @ d)
        rel = world.dc - a
        t = np.clip(rel @ d / dd, 0.0, 1.0) if dd > 0 else np.zeros(world.nd)
        gap = np.hypot(*(rel - t[:, None] * d).T) - world.dr
        closer = gap < best
        best = np.where(closer, gap, best)
        pos = np.where(closer, run + t * math.sqrt(dd), pos)
        run += math.sqrt(dd)
    return best, pos


def _tangent_radius(world: PolyWorld, r: Vec | float) -> Vec:
    return np.asarray(np.asarray(r, float) + world.margin + TANGENT_PAD)


@dataclass(frozen=True)
class _Source:
    """Where a fan of tangent lines starts: a point (``r = 0``: the start, the goal) or disc
    ``i`` of the world; ``kind`` as in :class:`~mavmission.planning.lanes.LineSet`."""

    centre: Vec
    r: float
    i: int
    kind: int


def _source_lines(world: PolyWorld, sources: list[_Source]) -> list[tuple[LineSet, Vec]]:
    """Per source: its free tangent lines to every disc (for a disc source, also the lines
    around its own arc, :func:`_arc_tangents`), and the discs it reaches with a free
    tangent chord.

    Each grid walk is one call for all the sources together: a walk costs mostly per call,
    and one source has only a few hundred rays."""
    if not world.nd or not sources:
        return [(LineSet.empty(), np.zeros(0, int)) for _ in sources]
    step = 2 * math.pi / FAN_BINS
    theta = step * np.arange(FAN_BINS)
    dirs = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    nrm = np.stack([-dirs[:, 1], dirs[:, 0]], axis=1)
    radius = [float(_tangent_radius(world, s.r)) if s.r > 0 else 0.0 for s in sources]
    turns = [(1, -1) if rs > 0 else (1,) for rs in radius]
    # 1. The fans: how far each direction is free.
    origins = [
        s.centre[None, :] - (oi * rs) * nrm
        for s, rs, ts in zip(sources, radius, turns, strict=True)
        for oi in ts
    ]
    fans = iter(
        world.free_length(
            np.concatenate(origins), np.tile(dirs, (len(origins), 1)), np.inf
        ).reshape(-1, FAN_BINS)
    )
    # 2. The tangent chords the fans let through, checked in one walk.
    rj = _tangent_radius(world, world.dr)
    chords = [
        _chords(world, s, rs, rj, {oi: next(fans) for oi in ts}, step)
        for s, rs, ts in zip(sources, radius, turns, strict=True)
    ]
    p = np.concatenate([c[0] for c in chords])
    u = np.concatenate([c[1] for c in chords])
    length = np.concatenate([c[2] for c in chords])
    reached = length <= world.free_length(p, u, length + 1e-9) + 1e-9
    # 3. Every line's free run, in one walk each way: per source its chords, then its arc.
    arcs = [
        _arc_tangents(world, s.i) if s.kind == 2 else (np.zeros((0, 2)), np.zeros((0, 2)))
        for s in sources
    ]
    lines_p = np.concatenate([x for c, a in zip(chords, arcs, strict=True) for x in (c[0], a[0])])
    lines_u = np.concatenate([x for c, a in zip(chords, arcs, strict=True) for x in (c[1], a[1])])
    kind = np.concatenate(
        [
            x
            for s, c, a in zip(sources, chords, arcs, strict=True)
            for x in (np.full(len(c[0]), s.kind), np.full(len(a[0]), 2))
        ]
    )
    good, lo, hi = _runs(world, lines_p, lines_u, kind)
    out = []
    line_end = np.cumsum([len(c[0]) + len(a[0]) for c, a in zip(chords, arcs, strict=True)])
    chord_end = np.cumsum([len(c[0]) for c in chords])
    for k, c in enumerate(chords):
        sl = slice(int(line_end[k]) - len(c[0]) - len(arcs[k][0]), int(line_end[k]))
        keep = good[sl]
        lines = LineSet(
            lines_p[sl][keep], lines_u[sl][keep], kind[sl][keep], lo[sl][keep], hi[sl][keep]
        )
        ch = slice(int(chord_end[k]) - len(c[0]), int(chord_end[k]))
        out.append((lines, np.unique(c[3][reached[ch]])))
    return out


def _chords(
    world: PolyWorld, s: _Source, rs: float, rj: Vec, fan: dict[int, Vec], step: float
) -> tuple[Vec, Vec, Vec, Vec]:
    """Tangent chords from source ``s`` (tangent radius ``rs``) to the discs (tangent radii
    ``rj``), inside both normal cones, that the source's fan lets through: (origin,
    direction, length, disc)."""
    delta_all = world.dc - s.centre
    dist_all = np.hypot(delta_all[:, 0], delta_all[:, 1])
    # No chord can be longer than the longest fan ray (plus slack): the rest is far away.
    far = max(float(f.max()) for f in fan.values())
    near = dist_all - rj - rs <= far * (1 + step) + 1e-6
    if 0 <= s.i < world.nd:
        near[s.i] = False
    cand = np.nonzero(near)[0]
    P, U, L, J = [], [], [], []
    for oi in fan:
        for oj in (1, -1):
            k = oj * rj - oi * rs
            ok = dist_all[cand] > np.abs(k[cand]) + 1e-9
            j = cand[ok]
            gamma = np.arctan2(delta_all[j, 1], delta_all[j, 0]) - np.arcsin(k[j] / dist_all[j])
            n = np.stack([-np.sin(gamma), np.cos(gamma)], axis=1)
            th_j = np.arctan2(-oj * n[:, 1], -oj * n[:, 0])
            good = _in_cone(world, j, th_j)
            if rs > 0:
                th_i = np.arctan2(-oi * n[:, 1], -oi * n[:, 0])
                good &= _in_cone(world, np.full(len(j), s.i), th_i)
            length = np.sqrt(np.maximum(dist_all[j] ** 2 - k[j] ** 2, 0.0))
            g = np.mod(gamma, 2 * math.pi)
            b0 = np.floor(g / step).astype(int) % FAN_BINS
            b1 = (b0 + 1) % FAN_BINS
            reach = np.maximum(fan[oi][b0], fan[oi][b1])
            tol = np.sqrt(2.0 * rj[j] * length * step) + length * step + 1e-6
            good &= reach >= length - tol
            sel = np.nonzero(good)[0]
            P.append(s.centre[None, :] - (oi * rs) * n[sel])
            U.append(np.stack([np.cos(gamma[sel]), np.sin(gamma[sel])], axis=1))
            L.append(length[sel])
            J.append(j[sel])
    return np.concatenate(P), np.concatenate(U), np.concatenate(L), np.concatenate(J)


def _runs(world: PolyWorld, p: Vec, u: Vec, kind: Vec) -> tuple[Vec, Vec, Vec]:
    """Each line's exact free run ``[lo, hi]`` around ``p``, and whether it is kept: a
    disc's line (kind 2) when ``p`` is not blocked, a start or goal line when ``p`` keeps
    the planning radius."""
    if not len(p):
        return np.zeros(0, bool), np.zeros(0), np.zeros(0)
    fwd = world.free_length(p, u, np.inf)
    back = world.free_length(p, -u, np.inf)
    disc = kind == 2
    good = np.where(disc, (fwd > 1e-9) & (back > 1e-9), False)
    if not disc.all():
        good[~disc] = world.points_ok(p[~disc])
    lo = -back + 1e-9
    hi = fwd - 1e-9
    good &= hi > lo
    return good, lo, hi


def _arc_tangents(world: PolyWorld, i: int) -> tuple[Vec, Vec]:
    """Tangent lines of disc ``i`` every ARC_STEP_DEG inside its normal cone."""
    span = float(world.dspan[i])
    k = max(2, math.ceil(math.degrees(span) / ARC_STEP_DEG) + 1)
    ang = world.dphi[i] + np.linspace(0.0, span, k, endpoint=span < 2 * math.pi - 1e-9)
    nrm = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    p = world.dc[i] + float(_tangent_radius(world, world.dr[i])) * nrm
    u = np.stack([-nrm[:, 1], nrm[:, 0]], axis=1)
    return p, u


def _in_cone(world: PolyWorld, j: Vec, th: Vec) -> Vec:
    span = world.dspan[j]
    rel = np.mod(th - world.dphi[j], 2 * math.pi)
    return np.asarray((span >= 2 * math.pi - 1e-12) | (rel <= span + 1e-9))


def _grid_path(world: PolyWorld, start: Vec, goal: Vec, cells: int = 600) -> list[Vec] | None:
    """A path through grid cells that lie entirely in free space, or None.

    A cell is free when its centre keeps the planning radius plus half the cell diagonal from
    every capsule, so the segment between the centres of two 8-adjacent free cells is free.
    Cells inside a polygon are never reached (their border cells are not free). The cell
    path is shortened by dropping vertices whose neighbours see each other."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    lo, hi = world.search_lo, world.search_hi
    cs = float(max(hi - lo)) / cells
    nx, ny = (np.ceil((hi - lo) / cs).astype(int) + 1).tolist()
    blocked = np.zeros((nx, ny), bool)
    hd = cs * math.sqrt(0.5)
    if world.n:
        reach = world.rho + hd
        c0 = np.clip(np.floor((np.minimum(world.a, world.b) - reach[:, None] - lo) / cs), 0, None)
        c1 = np.ceil((np.maximum(world.a, world.b) + reach[:, None] - lo) / cs)
        c0 = c0.astype(int)
        c1 = np.minimum(c1.astype(int), [nx - 1, ny - 1])
        wx = np.maximum(c1[:, 0] - c0[:, 0] + 1, 0)
        wy = np.maximum(c1[:, 1] - c0[:, 1] + 1, 0)
        cnt = wx * wy
        cap = np.repeat(np.arange(world.n), cnt)
        off = np.arange(int(cnt.sum())) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        gx = c0[cap, 0] + off // wy[cap]
        gy = c0[cap, 1] + off % wy[cap]
        pts = np.stack([lo[0] + gx * cs, lo[1] + gy * cs], axis=1)
        a, e, ln = world.a[cap], world.e[cap], world.length[cap]
        t = np.clip(((pts - a) * e).sum(axis=1), 0.0, ln)
        dist = np.hypot(*(pts - (a + t[:, None] * e)).T)
        hit = dist < reach[cap]
        blocked[gx[hit], gy[hit]] = True
    gx, gy = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    centres = np.stack([lo[0] + gx.ravel() * cs, lo[1] + gy.ravel() * cs], axis=1)
    blocked |= ~world.in_box_many(centres).reshape(nx, ny)
    ids = np.arange(nx * ny).reshape(nx, ny)
    rows, cols, wts = [], [], []
    for dx, dy in ((1, 0), (0, 1), (1, 1), (1, -1)):
        sa = ids[max(0, -dx) : nx - max(0, dx), max(0, -dy) : ny - max(0, dy)]
        sb = ids[max(0, -dx) + dx : nx - max(0, dx) + dx, max(0, -dy) + dy : ny - max(0, dy) + dy]
        ok = ~blocked.ravel()[sa.ravel()] & ~blocked.ravel()[sb.ravel()]
        rows.append(sa.ravel()[ok])
        cols.append(sb.ravel()[ok])
        wts.append(np.full(int(ok.sum()), cs * math.hypot(dx, dy)))
    graph = coo_matrix(
        (np.concatenate(wts), (np.concatenate(rows), np.concatenate(cols))), shape=(nx * ny,) * 2
    ).tocsr()
    free_ids = np.nonzero(~blocked.ravel())[0]
    if not len(free_ids):
        return None

    def entry(p: Vec) -> int:
        """The nearest free cell centre that ``p`` sees."""
        d = np.hypot(*(centres[free_ids] - p).T)
        near = free_ids[np.argsort(d)[:64]]
        ok = world.segments_free(np.repeat(p[None, :], len(near), axis=0), centres[near])
        return int(near[np.argmax(ok)]) if ok.any() else -1

    s_id, g_id = entry(start), entry(goal)
    if s_id < 0 or g_id < 0:
        return None
    dist_, pred = dijkstra(graph, directed=False, indices=s_id, return_predecessors=True)
    if not np.isfinite(dist_[g_id]):
        return None
    chain = [g_id]
    while chain[-1] != s_id:
        chain.append(int(pred[chain[-1]]))
    pts = np.vstack([start, centres[chain[::-1]], goal])
    # Greedy string pulling: from each kept point jump to the farthest point it sees.
    path = [pts[0]]
    i = 0
    while i < len(pts) - 1:
        cand = np.arange(i + 1, min(len(pts), i + 1 + 512))
        ok = world.segments_free(np.repeat(pts[i][None, :], len(cand), axis=0), pts[cand])
        j = int(cand[np.nonzero(ok)[0].max()]) if ok.any() else i + 1
        path.append(pts[j])
        i = j
    return path if world.path_free(path) else None


def _circumscribed(world: PolyWorld, pts: list[Vec], contacts: list[int]) -> list[Vec] | None:
    """The shortest path with each arc replaced by corners just outside its disc, if free.

    The relaxed path's points on disc arcs are pushed out to the tangent radius (over the
    chord's sagitta), consecutive legs then meet at circumscribed corners."""
    if len(pts) < 3:
        return None
    out = [pts[0]]
    for q in pts[1:-1]:
        d = world.dc - q
        dist = np.hypot(d[:, 0], d[:, 1])
        j = int(np.argmin(dist - world.dr))
        c, r = world.dc[j], float(_tangent_radius(world, world.dr[j]))
        v = q - c
        nv = float(np.hypot(*v))
        if nv <= 0:
            return None
        # 10-degree arc samples: a corner at r / cos(5 deg) clears the disc.
        out.append(c + v / nv * (r / math.cos(math.radians(5.5)) + 1e-6))
    out.append(pts[-1])
    return out if world.path_free(out) else None
