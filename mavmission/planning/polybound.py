"""Certificates on polygon maps: the exact shortest path (a lower bound) and no-path proofs.

**Shortest path.** Among rounded obstacles a shortest path is made of straight legs tangent
to the corner discs (radius r at convex vertices, tangent points inside the vertex's normal
cone), circles and corridor discs, joined by arcs along them. A* runs over the arrivals at
discs: from an arrival, the path follows the disc in its turning direction (within the normal
cone) to a departure tangent, then along a free tangent leg to the next disc or the goal.
Departures of a disc are built when the search first leaves it, checked exactly against the
capsules of the *active* obstacles. Obstacles are added lazily: solve, add every obstacle the
path hits (and those within ``NEIGHBOURS`` of it), repeat. The shortest path among fewer
obstacles is never longer, so every round is a valid lower bound; when nothing is hit it is
the exact shortest path (arcs are not checked against other obstacles, which can only make
the bound smaller). Obstacles are shrunk by ``LB_SHRINK`` so rounding never inflates it.

**No path.** A grid around the goal (then the start) marks cells that lie entirely inside one
inflated obstacle, inside a polygon, or outside the workspace: no valid point is in such a
cell. A path visits a chain of 8-adjacent unmarked cells, so if the goal's component of
unmarked cells closes before reaching the start, there is no path; the obstacles that border
that component are named.
"""

from __future__ import annotations

import heapq
import itertools
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mavmission.planning.neighbours import dilate8, grid_component, ranges
from mavmission.planning.polyworld import (
    LB_FLOOR,
    LB_SHRINK,
    CellIndex,
    PolyWorld,
    _capsule_intervals,
    _point_seg_distance,
    _point_seg_distance_rows,
    box_cells,
)

Vec = np.ndarray[Any, Any]

__all__ = ["PolyBound", "poly_enclosure", "poly_length_bound", "poly_min_turns"]

TWO_PI = 2.0 * math.pi
#: Obstacles within this distance (metres) of a relaxed path join the active set with it.
NEIGHBOURS = 0.5
#: The enclosure certificate looks at most this far (metres, half the window side) around
#: the goal and the start; wider enclosures are left to the relaxation.
ENCLOSURE_HALF = 32.0
#: ... or this fraction of the workspace size, whichever is larger.
ENCLOSURE_FRACTION = 0.1


#: The even-odd test of the no-path certificate takes cells x edges in blocks of this many.
EVEN_ODD_ROWS = 1 << 20
#: Angles within this much (radians) of a normal cone count as inside it.
CONE_TOL = 1e-9
#: Direction bins of the two-turn proof (see :func:`poly_min_turns`).
TURN_BINS = 720
#: When the search leaves a disc whose legs are not checked yet, it checks those of up to
#: this many discs at once: the one it leaves and those near the top of its heap
#: (the first ``PREFETCH_SCAN`` entries).
PREFETCH = 8
PREFETCH_SCAN = 32
_NO_LEGS: tuple[Vec, ...] = (
    np.zeros(0),
    np.zeros(0, int),
    np.zeros(0, int),
    np.zeros(0),
    np.zeros(0),
    np.zeros((0, 2)),
    np.zeros((0, 2)),
)


@dataclass
class PolyBound:
    """Result of :func:`poly_length_bound`."""

    length: float
    feasible: bool
    exact: bool
    #: The relaxed shortest path as a polyline (arcs sampled), for guides.
    points: list[Vec] = field(default_factory=list)
    #: Discs the path wraps around (disc indices of the world), in path order.
    contacts: list[int] = field(default_factory=list)
    groups: int = 0
    rounds: int = 0


class _Tangents:
    """Lazy tangent graph over the active discs of a world; grows with the active set.

    Legs found in earlier rounds are kept: when obstacles are added, a cached leg is only
    re-checked against the new capsules, and legs to the new discs are added."""

    def __init__(self, world: PolyWorld, start: Vec, goal: Vec, active: Vec) -> None:
        self.w = world
        self.start, self.goal = start, goal
        self.active = np.zeros(world.groups, bool)
        self.discs = np.zeros(0, int)
        self.c = np.zeros((0, 2))
        self.r = np.zeros(0)
        self.phi = np.zeros(0)
        self.span = np.zeros(0)
        #: Per batch of added obstacles: (first disc, end disc, sub-grid of their capsules).
        self.batches: list[tuple[int, int, CellIndex]] = []
        self.deps: dict[tuple[int, int], tuple[tuple[Vec, ...], int]] = {}
        self.work = 0
        self.add(active)

    def add(self, active: Vec) -> None:
        new = active & ~self.active
        if not new.any():
            return
        self.active = self.active | new
        self.index = self.w.subgrid(self.active[self.w.group])
        d = np.nonzero(new[self.w.dgroup])[0]
        lo = len(self.discs)
        self.discs = np.concatenate([self.discs, d])
        self.c = np.concatenate([self.c, self.w.dc[d]])
        # Tangent to discs a little larger than the (shrunk) capsules, so legs never graze.
        lb_r = np.maximum(self.w.dr[d] - 0.5 * LB_SHRINK, LB_FLOOR + 0.5 * LB_SHRINK)
        self.r = np.concatenate([self.r, lb_r])
        self.phi = np.concatenate([self.phi, self.w.dphi[d]])
        self.span = np.concatenate([self.span, self.w.dspan[d]])
        self.batches.append((lo, len(self.discs), self.w.subgrid(new[self.w.group])))

    def in_cone(self, j: Vec, th: Vec) -> Vec:
        """Whether angle ``th`` lies in disc j's normal cone, a hair wider at both ends. A
        leg along a polygon edge leaves and arrives on cone edges, and rounding puts it just
        inside or just outside: an extra leg can only lower the bound, a lost one could
        raise it above the shortest path."""
        rel = np.mod(th - self.phi[j], TWO_PI)
        return np.asarray(
            (self.span[j] >= TWO_PI - 1e-12)
            | (rel <= self.span[j] + CONE_TOL)
            | (rel >= TWO_PI - CONE_TOL)
        )

    def _free(self, p: Vec, q: Vec, index: CellIndex | None = None) -> Vec:
        d = q - p
        ln = np.hypot(d[:, 0], d[:, 1])
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            u = np.where(ln[:, None] > 0, d / ln[:, None], np.array([1.0, 0.0]))
        self.work += len(p)
        grid = self.index if index is None else index
        free = self.w.free_length(p, u, ln, rho=self.w.rho_lb, index=grid)
        return np.asarray(free >= ln - 1e-9)

    def legs(
        self, keys: list[tuple[int, int]], lo: int = 0, hi: int = -1, goal: bool = True
    ) -> list[tuple[Vec, ...]]:
        """Per key (disc, turn; disc -1: the start point): the tangent legs leaving it,
        inside the normal cones, not yet checked against obstacles: to the active discs
        ``lo .. hi - 1`` (both turning directions) and to the goal. One numpy pass for all
        the keys.

        Each is (departure angle, target disc (-1 = goal), target turn, arrival angle,
        length, departure point, arrival point)."""
        hi = len(self.r) if hi < 0 else hi
        rng = np.arange(lo, hi)
        tail = [-1] if goal else []
        tj = np.concatenate([rng, rng, tail]).astype(int)
        oj = np.concatenate([np.ones(len(rng)), -np.ones(len(rng)), [0] * len(tail)]).astype(int)
        cj = np.concatenate([self.c[lo:hi], self.c[lo:hi], self.goal[None, :][: len(tail)]])
        rj = np.concatenate([self.r[lo:hi], self.r[lo:hi], [0.0] * len(tail)])
        # Disc -1 is the start: the last row.
        c_all = np.vstack([self.c, self.start[None, :]])
        r_all = np.concatenate([self.r, [0.0]])
        ki = np.array([j for j, _ in keys], int)
        ko = np.array([o for _, o in keys], int)
        m = len(tj)
        row = np.repeat(np.arange(len(keys)), m)
        col = np.tile(np.arange(m), len(keys))
        keep = tj[col] != ki[row]
        row, col = row[keep], col[keep]
        ci, ri, oi = c_all[ki[row]], r_all[ki[row]], ko[row]
        delta = cj[col] - ci
        dist = np.hypot(delta[:, 0], delta[:, 1])
        k = oj[col] * rj[col] - oi * ri
        ok = dist > np.abs(k) + 1e-12
        row, col, ci, ri, oi, delta, dist, k = (
            x[ok] for x in (row, col, ci, ri, oi, delta, dist, k)
        )
        gamma = np.arctan2(delta[:, 1], delta[:, 0]) - np.arcsin(k / dist)
        # The tangent points' angles on their discs: the normal of a line heading gamma is
        # n = (-sin, cos); a disc turning o touches it at -o n, at angle gamma - o pi/2.
        # The cones are tested before the points are built.
        th_i = np.where(ri > 0, _wrap(gamma - oi * (0.5 * math.pi)), 0.0)
        th_j = _wrap(gamma - oj[col] * (0.5 * math.pi))
        good = np.ones(len(gamma), bool)
        from_disc = ki[row] >= 0
        good[from_disc] &= self.in_cone(ki[row][from_disc], th_i[from_disc])
        disc_t = tj[col] >= 0
        good[disc_t] &= self.in_cone(tj[col][disc_t], th_j[disc_t])
        sel = np.nonzero(good)[0]
        g = gamma[sel]
        n = np.stack([-np.sin(g), np.cos(g)], axis=1)
        pi_ = ci[sel] - (oi[sel] * ri[sel])[:, None] * n
        cs = col[sel]
        pj = cj[cs] - (oj[cs] * rj[cs])[:, None] * n
        length = np.sqrt(np.maximum(dist[sel] ** 2 - k[sel] ** 2, 0.0))
        cols = (th_i[sel], tj[cs], oj[cs], th_j[sel], length, pi_, pj)
        ends = np.searchsorted(row[sel], np.arange(len(keys) + 1))
        return [tuple(x[ends[q] : ends[q + 1]] for x in cols) for q in range(len(keys))]

    def stale(self, key: tuple[int, int]) -> bool:
        got = self.deps.get(key)
        return got is None or got[1] < len(self.batches)

    def prefetch(self, keys: list[tuple[int, int]]) -> None:
        """Bring the free legs of discs ``keys`` (disc, turn; disc -1: the start) up to
        date, all in one check per obstacle batch: a check is mostly per-call cost, and one
        disc has only a few dozen legs to check.

        A new key gets every tangent leg, checked against all active obstacles; a cached
        key's legs are checked again only against the obstacles added since, and it gets
        the legs to the discs added since."""
        nb = len(self.batches)
        todo = [key for key in dict.fromkeys(keys) if self.stale(key)]
        if not todo:
            return
        old = [(key, *self.deps[key]) if key in self.deps else (key, _NO_LEGS, nb) for key in todo]
        # New legs: every leg of a new key; for a cached key, those to each batch's discs.
        parts: list[list[tuple[Vec, ...]]] = [[] for _ in todo]
        new_keys = [q for q, (_, _, v) in enumerate(old) if v == nb]
        if new_keys:
            for q, legs in zip(new_keys, self.legs([todo[q] for q in new_keys]), strict=True):
                parts[q].append(legs)
        for b, (lo, hi, _) in enumerate(self.batches):
            who = [q for q, (_, _, v) in enumerate(old) if v <= b]
            if who:
                more = self.legs([todo[q] for q in who], lo, hi, goal=False)
                for q, legs in zip(who, more, strict=True):
                    parts[q].append(legs)
        fresh = [tuple(np.concatenate(x) for x in zip(*pq, strict=True)) for pq in parts]
        keep = [np.ones(len(legs[0]), bool) for _, legs, _ in old]
        for b in range(min(v for _, _, v in old), nb):
            grid = self.batches[b][2]
            who = [k for k, (_, legs, v) in enumerate(old) if v <= b and len(legs[0])]
            if not who:
                continue
            ok = self._free(
                np.concatenate([old[k][1][5] for k in who]),
                np.concatenate([old[k][1][6] for k in who]),
                grid,
            )
            for k, part in zip(
                who, np.split(ok, np.cumsum([len(old[k][1][0]) for k in who])[:-1]), strict=True
            ):
                keep[k] &= part
        sizes = [len(f[0]) for f in fresh]
        ok = self._free(
            np.concatenate([f[5] for f in fresh]), np.concatenate([f[6] for f in fresh])
        )
        for (key, legs, _), kept, new, free in zip(
            old, keep, fresh, np.split(ok, np.cumsum(sizes)[:-1]), strict=True
        ):
            joined = tuple(
                np.concatenate([x[kept], y[free]]) for x, y in zip(legs, new, strict=True)
            )
            self.deps[key] = (joined, nb)

    def departures(self, j: int, o: int) -> tuple[Vec, ...]:
        """Free legs from disc j turning o (j = -1: from the start), brought up to date."""
        self.prefetch([(j, o)])
        return self.deps[(j, o)][0]

    def arc(self, j: int, o: int, th_a: float, th_d: Vec) -> Vec:
        """Arc angle from arrival ``th_a`` to each departure along disc j turning o; inf
        where the arc would leave the normal cone."""
        if self.span[j] >= TWO_PI - 1e-12:
            return np.asarray(np.mod(o * (th_d - th_a), TWO_PI))
        phi, span = self.phi[j], self.span[j]
        pa = _cone_pos(th_a - phi, span)
        pd = _cone_pos(th_d - phi, span)
        out = o * (pd - pa)
        return np.asarray(np.where(out >= -1e-12, np.maximum(out, 0.0), np.inf))

    def solve(self, deadline: float, work_cap: int) -> tuple[float, list[Vec], list[int]]:
        """A* from start to goal: (length, polyline, contact discs); (inf, [], []) when the
        goal cannot be reached. Stopped by the work cap or the deadline: (the least f still
        open, [], []), which bounds the shortest length from below (the heuristic is a
        straight-line distance, so no path is shorter than the f of its open prefix)."""
        _start, goal = self.start, self.goal
        heap: list[tuple[float, float, int]] = []
        nodes: list[
            tuple[int, int, float, Vec, Vec, int]
        ] = []  # disc, turn, angle, dep, arr, parent
        best: dict[tuple[int, int, int], float] = {}
        seq = 0

        def push(g: float, j: int, o: int, th: float, dep: Vec, arr: Vec, parent: int) -> None:
            nonlocal seq
            key = (j, o, round(th * 1e9)) if j >= 0 else (-1, 0, 0)
            if best.get(key, math.inf) <= g + 1e-12:
                return
            best[key] = g
            nodes.append((j, o, th, dep, arr, parent))
            h = float(np.hypot(*(arr - goal)))
            heapq.heappush(heap, (g + h, g, len(nodes) - 1))
            seq += 1

        def expand(g: float, legs: tuple[Vec, ...], arcs: Vec, rj: float, parent: int) -> None:
            _, tj, oj, th_j, length, p_dep, p_arr = legs
            total = g + rj * arcs + length
            for k in np.nonzero(np.isfinite(total))[0]:
                push(
                    float(total[k]),
                    int(tj[k]),
                    int(oj[k]),
                    float(th_j[k]),
                    p_dep[k],
                    p_arr[k],
                    parent,
                )

        root = self.departures(-1, 1)
        expand(0.0, root, np.zeros(len(root[0])), 0.0, -1)
        while heap:
            if time.monotonic() > deadline or self.work > work_cap:
                return heap[0][0], [], []
            _, g, idx = heapq.heappop(heap)
            j, o, th, _, _, _ = nodes[idx]
            key = (j, o, round(th * 1e9)) if j >= 0 else (-1, 0, 0)
            if best.get(key, math.inf) < g - 1e-12:
                continue
            if j < 0:
                return g, *self._unwind(idx, nodes)
            if self.stale((j, o)):
                # The discs the search will most likely leave next, checked together.
                ahead = [(nodes[e[2]][0], nodes[e[2]][1]) for e in heap[:PREFETCH_SCAN]]
                ahead = [k for k in ahead if k[0] >= 0 and self.stale(k)]
                self.prefetch([(j, o), *ahead[: PREFETCH - 1]])
            legs = self.departures(j, o)
            arcs = self.arc(j, o, th, legs[0])
            expand(g, legs, arcs, float(self.r[j]), idx)
        return math.inf, [], []

    def _unwind(
        self, idx: int, nodes: list[tuple[int, int, float, Vec, Vec, int]]
    ) -> tuple[list[Vec], list[int]]:
        chain = []
        while idx >= 0:
            chain.append(idx)
            idx = nodes[idx][5]
        chain.reverse()
        pts: list[Vec] = [self.start.copy()]
        contacts: list[int] = []
        for a, b in itertools.pairwise(chain):
            j, o, th_a = nodes[a][0], nodes[a][1], nodes[a][2]
            pts.append(nodes[a][4])
            # Sample the arc on disc j from the arrival to the next leg's departure.
            dep = nodes[b][3]
            cj, rj = self.c[j], float(self.r[j])
            th_d = math.atan2(dep[1] - cj[1], dep[0] - cj[0])
            sweep = float(self.arc(j, o, th_a, np.array([th_d]))[0])
            if math.isfinite(sweep) and sweep > 1e-9:
                steps = max(1, math.ceil(sweep / math.radians(10)))
                for s in range(1, steps):
                    t = th_a + o * sweep * s / steps
                    pts.append(cj + rj * np.array([math.cos(t), math.sin(t)]))
            pts.append(dep)
            contacts.append(int(self.discs[j]))
        pts.append(self.goal.copy())
        return pts, contacts


def _wrap(angle: Vec) -> Vec:
    """Angles in [-pi, pi)."""
    return np.asarray(np.mod(angle + math.pi, TWO_PI) - math.pi)


def _cone_pos(rel: Vec | float, span: float) -> Vec:
    """Position in a normal cone of ``span``; angles just below its start map slightly < 0."""
    x = np.mod(rel, TWO_PI)
    return np.asarray(np.where(x > span + 0.5 * (TWO_PI - span), x - TWO_PI, x))


def poly_length_bound(
    world: PolyWorld, start: Vec, goal: Vec, deadline: float, work: int = 150_000
) -> PolyBound:
    """Shortest-path length among the rounded obstacles (lazy; a lower bound at any stop).

    ``work`` (legs checked) decides whether another round starts; a round that has started
    may use up to twice that before it is cut, so that the answer (and the guide the
    planner takes from it) does not hinge on a round that just misses the cap."""
    active = np.zeros(world.groups, bool)
    hit = world.hits(start[None, :], goal[None, :], world.rho_lb + NEIGHBOURS)
    active[world.group[hit]] = True
    if world.ring_group >= 0:
        active[world.ring_group] = True
    best = PolyBound(float(np.hypot(*(goal - start))), True, False, [start, goal])
    rounds = 0
    graph = _Tangents(world, start, goal, active)
    while True:
        if rounds and graph.work > work:
            best.rounds = rounds
            return best
        rounds += 1
        graph.add(active)
        length, pts, contacts = graph.solve(deadline, 2 * work)
        if math.isfinite(length) and not pts:
            # Stopped inside a round: its open frontier bounds it, and it is at least as long
            # as the last round's shortest path.
            best.length = max(best.length, length)
            best.rounds = rounds
            return best
        if not math.isfinite(length):
            return PolyBound(math.inf, False, True, [], [], int(active.sum()), rounds)
        best = PolyBound(
            max(length, best.length), True, False, pts, contacts, int(active.sum()), rounds
        )
        arr = np.asarray(pts)
        blocked = world.hits(arr[:-1], arr[1:], world.rho_lb)
        new = ~active[world.group[blocked]]
        if not new.any():
            best.exact = True
            return best
        near = world.hits(arr[:-1], arr[1:], world.rho_lb + NEIGHBOURS)
        active = active.copy()
        active[world.group[blocked]] = True
        active[world.group[near]] = True


def poly_min_turns(world: PolyWorld, start: Vec, goal: Vec, bins: int = TURN_BINS) -> int:
    """Proven fewest turns of any valid path: 0 (the straight line is free), 1, or 2 (no
    point sees both the start and the goal).

    What a point sees is bounded per direction bin by the nearest capsule that blocks the
    whole bin: a capsule is convex, so the directions in which it is met within a distance
    form one interval, and its hit distance over a bin is largest at a bin edge. (A path
    from the start enters a polygon only across an edge capsule, see
    :mod:`mavmission.planning.polyworld`.) The seen sets are covered by triangles; if no
    triangle of the start's meets one of the goal's, a path needs two turns."""
    from mavmission.planning.lowerbound import reach_triangles, triangles_meet

    if world.segment_free(start, goal):
        return 0
    lo, hi = world.box if world.box is not None else (world.search_lo, world.search_hi)
    corners = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
    tris = []
    for q in (start, goal):
        reach = np.full(bins, float(np.max(np.hypot(*(corners - q).T))))
        _block_bins(world, q, reach)
        tris.append(reach_triangles(q, reach))
    return 1 if triangles_meet(tris[0], tris[1], (lo, hi)) else 2


def _block_bins(world: PolyWorld, q: Vec, reach: Vec) -> None:
    """Lower ``reach`` (per direction bin around ``q``) to the farthest hit of each capsule
    over every bin it blocks whole."""
    k = len(reach)
    step = TWO_PI / k
    rho = world.rho_lb
    if not world.n:
        return
    # Each capsule's angular interval from q: the hull of its end discs' intervals.
    los, his = [], []
    theta0 = np.arctan2(world.a[:, 1] - q[1], world.a[:, 0] - q[0])
    outside = np.ones(world.n, bool)
    for end in (world.a, world.b):
        rel = end - q
        d = np.hypot(rel[:, 0], rel[:, 1])
        outside &= d > rho
        th = np.arctan2(rel[:, 1], rel[:, 0])
        half = np.arcsin(np.clip(rho / np.maximum(d, 1e-300), 0.0, 1.0))
        mid = np.mod(th - theta0 + math.pi, TWO_PI) - math.pi
        los.append(mid - half)
        his.append(mid + half)
    lo_rel = np.minimum(los[0], los[1])
    hi_rel = np.maximum(his[0], his[1])
    # q must be outside the capsule (not only its end discs) and see less than a half turn.
    dist = _point_seg_distance(q, world.a, world.b)
    keep = outside & (dist > rho) & (hi_rel - lo_rel < math.pi)
    theta0, lo_rel, hi_rel = theta0[keep], lo_rel[keep], hi_rel[keep]
    ids = np.nonzero(keep)[0]
    i0 = np.ceil((theta0 + lo_rel) / step).astype(np.int64)
    i1 = np.floor((theta0 + hi_rel) / step).astype(np.int64) - 1  # last bin covered whole
    cnt = np.maximum(0, i1 - i0 + 1)
    total = int(cnt.sum())
    if not total:
        return
    cap = np.repeat(ids, cnt)
    b = ranges(i0, i0 + cnt)
    worst = np.zeros(total)
    for edge in (b, b + 1):
        ang = edge * step
        u = np.stack([np.cos(ang), np.sin(ang)], axis=1)
        t_lo, t_hi = _capsule_intervals(
            np.broadcast_to(q, (total, 2)),
            u,
            world.a[cap],
            world.e[cap],
            world.length[cap],
            rho[cap],
        )
        # Every edge ray of a covered bin meets the capsule; where rounding says it does
        # not, the bin is not bounded by it.
        worst = np.maximum(worst, np.where(t_lo <= t_hi, t_lo, np.inf))
    np.minimum.at(reach, np.mod(b, k), worst)


def poly_enclosure(
    world: PolyWorld, start: Vec, goal: Vec, deadline: float
) -> tuple[str, list[int]] | None:
    """("goal" | "start", enclosing groups) when a grid certificate shows no path, else None."""
    rho = float(world.rho_lb.min()) if world.n else 0.0
    size = float(np.max(world.search_hi - world.search_lo))
    for name, p, other in (("goal", goal, start), ("start", start, goal)):
        half = 8.0
        reach = max(ENCLOSURE_HALF, ENCLOSURE_FRACTION * size)
        while time.monotonic() < deadline and half < reach:
            half *= 2.0
            cs = max(0.5 * rho, 2.0 * half / 400.0) if rho > 0 else 2.0 * half / 400.0
            lo = np.maximum(p - half, world.search_lo)
            hi = np.minimum(p + half, world.search_hi)
            if world.box is not None:
                lo, hi = np.maximum(lo, world.box[0]), np.minimum(hi, world.box[1])
            shape = np.maximum(1, np.ceil((hi - lo) / cs).astype(int))
            owner = _blocked_cells(world, lo, cs, shape)
            free = owner < 0
            cell = np.minimum(((p - lo) / cs).astype(int), shape - 1)
            if not free[cell[0], cell[1]]:
                break
            comp = grid_component(free, (int(cell[0]), int(cell[1])))
            oc = np.minimum(((other - lo) / cs).astype(int), shape - 1)
            in_win = bool(np.all(other >= lo) and np.all(other <= hi))
            if in_win and comp[oc[0], oc[1]]:
                break  # same component: nothing to prove here
            # Touching a window edge that is not the workspace edge: look wider.
            open_edge = False
            wlo = world.box[0] if world.box is not None else world.search_lo
            whi = world.box[1] if world.box is not None else world.search_hi
            if lo[0] > wlo[0] + 1e-9 and comp[0, :].any():
                open_edge = True
            if hi[0] < whi[0] - 1e-9 and comp[-1, :].any():
                open_edge = True
            if lo[1] > wlo[1] + 1e-9 and comp[:, 0].any():
                open_edge = True
            if hi[1] < whi[1] - 1e-9 and comp[:, -1].any():
                open_edge = True
            if not open_edge:
                ring = dilate8(comp) & ~free
                groups = sorted({int(g) for g in np.unique(owner[ring]) if g >= 0})
                return name, groups
            if half > size:
                break
    return None


def _blocked_cells(world: PolyWorld, lo: Vec, cs: float, shape: Vec) -> Vec:
    """Per cell: a group whose inflated obstacle contains the whole cell, else -1."""
    nx, ny = int(shape[0]), int(shape[1])
    owner = np.full((nx, ny), -1, int)
    hd = cs * math.sqrt(0.5)
    hi = lo + shape * cs
    if not world.n:
        return owner
    # Capsules near the window.
    cmin = np.minimum(world.a, world.b) - world.rho_lb[:, None]
    cmax = np.maximum(world.a, world.b) + world.rho_lb[:, None]
    near = np.nonzero(np.all(cmax >= lo, axis=1) & np.all(cmin <= hi, axis=1))[0]
    near_cap = near[world.rho_lb[near] - hd > 0]
    if len(near_cap):
        i0 = np.clip(np.floor((cmin[near_cap] - lo) / cs).astype(int), 0, [nx - 1, ny - 1])
        i1 = np.clip(np.floor((cmax[near_cap] - lo) / cs).astype(int), 0, [nx - 1, ny - 1])
        row, gx, gy = box_cells(i0, i1)
        pts = np.stack([lo[0] + (gx + 0.5) * cs, lo[1] + (gy + 0.5) * cs], axis=1)
        k = near_cap[row]
        inside = _point_seg_distance_rows(pts, world.a[k], world.b[k]) < world.rho_lb[k] - hd
        # Where capsules overlap, the last one names the cell.
        last = np.full(nx * ny, -1)
        np.maximum.at(last, (gx * ny + gy)[inside], k[inside])
        hit = last >= 0
        owner.ravel()[hit] = world.group[last[hit]]
    # Polygon interiors (and the outside of the workspace ring): even-odd on cell centres
    # farther than half a cell diagonal from the boundary.
    for g in np.unique(world.group[near]):
        caps = np.nonzero(world.group == g)[0]
        if len(caps) < 3 or np.any(np.all(world.a[caps] == world.b[caps], axis=1)):
            continue  # circles and corridors have no interior
        if int(g) != world.ring_group and not _is_ring(world, caps):
            continue
        gmin = world.a[caps].min(axis=0)
        gmax = world.a[caps].max(axis=0)
        outside_ring = int(g) == world.ring_group
        if outside_ring:
            i0, i1 = np.zeros(2, int), np.array([nx - 1, ny - 1])
        else:
            i0 = np.clip(np.floor((gmin - lo) / cs).astype(int), 0, [nx - 1, ny - 1])
            i1 = np.clip(np.floor((gmax - lo) / cs).astype(int), 0, [nx - 1, ny - 1])
            if np.any(gmax < lo) or np.any(gmin > hi):
                continue
        gx, gy = np.meshgrid(
            np.arange(i0[0], i1[0] + 1), np.arange(i0[1], i1[1] + 1), indexing="ij"
        )
        pts = np.stack([lo[0] + (gx.ravel() + 0.5) * cs, lo[1] + (gy.ravel() + 0.5) * cs], axis=1)
        a, b = world.a[caps], world.b[caps]
        par = np.zeros(len(pts), bool)
        dmin = np.full(len(pts), np.inf)
        # Edges in blocks, every cell centre against every edge of a block at once.
        block = max(1, EVEN_ODD_ROWS // max(1, len(pts)))
        px, py = pts[:, 0:1], pts[:, 1:2]
        for e0 in range(0, len(caps), block):
            ea, eb = a[e0 : e0 + block], b[e0 : e0 + block]
            y1, y2 = ea[None, :, 1], eb[None, :, 1]
            straddle = (y1 > py) != (y2 > py)
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                xc = ea[None, :, 0] + (py - y1) / (y2 - y1) * (eb[None, :, 0] - ea[None, :, 0])
            par ^= np.logical_xor.reduce(straddle & (px < xc), axis=1)
            d = eb - ea
            dd = (d * d).sum(axis=1)
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                t = (
                    (px - ea[None, :, 0]) * d[None, :, 0] + (py - ea[None, :, 1]) * d[None, :, 1]
                ) / dd
            t = np.clip(np.where(dd > 0, t, 0.0), 0.0, 1.0)
            cx = ea[None, :, 0] + t * d[None, :, 0]
            cy = ea[None, :, 1] + t * d[None, :, 1]
            dmin = np.minimum(dmin, np.hypot(px - cx, py - cy).min(axis=1))
        inside = (~par if outside_ring else par) & (dmin > hd + 1e-9)
        owner[gx.ravel()[inside], gy.ravel()[inside]] = int(g)
    return owner


def _is_ring(world: PolyWorld, caps: Vec) -> bool:
    """Whether a group's capsules form a closed ring (a polygon, not a corridor)."""
    return bool(np.allclose(world.b[caps], np.roll(world.a[caps], -1, axis=0)))
