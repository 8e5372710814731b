"""Certified lower bounds on the cost, and certificates that no path exists.

* 2D length: the exact shortest path among the discs (tangent visibility graph: tangents
  from start/goal, bitangents, free boundary arcs; A* with circles built lazily), computed
  on a growing subset of discs ("lazy constraint generation"): the shortest path among a
  subset is never longer than among all discs, so every iterate is a valid bound, and once
  the path misses every other disc it is exact. If the subset already separates start from
  goal, no path exists at all.
* 2D no-path certificate: discs that overlap form chains; a chain of overlapping discs
  (possibly ending on the bounds) separates start from goal iff it contains a cycle that
  crosses the start-goal segment an odd number of times (Jordan). Union-find with parity
  finds it in O(N log N) and names the obstacles of the cycle.
* 3D: a ball-covered voxel shell (cubes lying wholly inside one ball, 26-connectivity flood
  fill) certifies enclosure; the length bound is the exact detour around the worst single ball.
* Turns: 0 when the straight segment is free, else at least 1.

All radius tests here are slightly *lenient* (obstacles shrunk by ``LB_SLACK_M``) so that
rounding can only lower a bound or withhold a certificate, never fake one.
"""

from __future__ import annotations

import heapq
import itertools
import math
import time
from dataclasses import dataclass, field

import numpy as np

from mavmission.planning.neighbours import Graph, PointIndex, components
from mavmission.planning.problem import Problem

__all__ = [
    "LB_SLACK_M",
    "Enclosure",
    "LengthBound",
    "enclosure_2d",
    "enclosure_3d",
    "length_bound_2d",
    "length_bound_3d",
    "min_turns_2d",
    "reach_triangles",
    "triangles_meet",
]

#: Obstacles are shrunk by this much for bounds and certificates (rounding safety).
LB_SLACK_M = 1e-7
TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class Enclosure:
    """A proof that start and goal lie in different free components."""

    #: Problem indices of the obstacles forming the separating chain or shell.
    obstacles: tuple[int, ...]
    #: "start", "goal" or "both" (separated by a chain that also uses the bounds).
    enclosed: str
    uses_bounds: bool

    def reason(self, problem: Problem, limit: int = 12) -> str:
        names = [problem.label(i) for i in self.obstacles]
        shown = ", ".join(names[:limit])
        more = f", ... ({len(names)} in total)" if len(names) > limit else ""
        if self.enclosed in ("start", "goal"):
            what = f"{self.enclosed} is enclosed by obstacles"
        else:
            what = "start and goal are separated by obstacles"
        tail = " together with the workspace bounds" if self.uses_bounds else ""
        return f"{what} {shown}{more}{tail}"


@dataclass
class LengthBound:
    """Lower bound on the length of any valid path; ``inf`` with ``feasible=False`` = none."""

    length: float
    exact: bool
    feasible: bool = True
    discs: int = 0
    iterations: int = 0
    #: Shortest-path polyline through the tangent points (for warm starts), may be empty.
    points: list[tuple[float, float]] = field(default_factory=list)


# ============================================================================ 2D enclosure


def _orient(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Signed area of (a, b, c), vectorised over leading axes."""
    out = (b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1]) - (b[..., 1] - a[..., 1]) * (
        c[..., 0] - a[..., 0]
    )
    return np.asarray(out)


def _crossings(
    p: np.ndarray, q: np.ndarray, a: np.ndarray, b: np.ndarray
) -> tuple[np.ndarray, bool]:
    """Whether segments p[k]-q[k] properly cross a-b; second value: any degenerate case."""
    o1 = _orient(a, b, p)
    o2 = _orient(a, b, q)
    o3 = _orient(p, q, a[None, :])
    o4 = _orient(p, q, b[None, :])
    scale = 1e-12 * max(1.0, float(np.abs(np.concatenate([p, q])).max()) ** 2)
    flat12 = (np.abs(o1) <= scale) | (np.abs(o2) <= scale)
    flat34 = (np.abs(o3) <= scale) | (np.abs(o4) <= scale)
    degenerate = bool(np.any(flat12 & (o3 * o4 <= 0)) or np.any(flat34 & (o1 * o2 <= 0)))
    cross = (o1 * o2 < 0) & (o3 * o4 < 0)
    return cross, degenerate


def enclosure_2d(problem: Problem) -> Enclosure | None:
    """Prove that start and goal are separated by overlapping discs (and bounds), or None."""

    c = np.asarray(problem.centers, float).reshape(-1, 2)
    r = np.asarray(problem.radii, float).reshape(-1)
    n = len(r)
    if n == 0:
        return None
    s = np.asarray(problem.start, float)
    g = np.asarray(problem.goal, float)
    # Edges between strictly overlapping discs.
    tree = PointIndex(c)
    pairs = tree.query_pairs(2.0 * float(r.max()))
    if len(pairs):
        dist = np.hypot(*(c[pairs[:, 0]] - c[pairs[:, 1]]).T)
        pairs = pairs[dist < r[pairs[:, 0]] + r[pairs[:, 1]] - 2 * LB_SLACK_M]
    # The region outside the bounds is one more obstacle (node n).
    wall = n
    wall_pairs = np.zeros((0, 2), int)
    feet = np.zeros((0, 2))
    if problem.bounds is not None:
        lo = np.asarray(problem.bounds[0], float)
        hi = np.asarray(problem.bounds[1], float)
        inside_c = np.clip(c, lo, hi)
        depth = np.minimum(inside_c - lo, hi - inside_c)  # (n, 2) distance to each wall
        axis = np.argmin(depth, axis=1)
        dmin = depth[np.arange(n), axis]
        outside = np.any((c < lo) | (c > hi), axis=1)
        touch = outside | (dmin < r - 2 * LB_SLACK_M)
        idx = np.nonzero(touch)[0]
        foot = inside_c[idx].copy()
        for k, i in enumerate(idx):
            if not outside[i]:
                ax = axis[i]
                foot[k, ax] = (
                    lo[ax] if inside_c[i, ax] - lo[ax] <= hi[ax] - inside_c[i, ax] else hi[ax]
                )
        wall_pairs = np.stack([idx, np.full(len(idx), wall)], axis=1) if len(idx) else wall_pairs
        feet = foot
    if not len(pairs) and not len(wall_pairs):
        return None
    # Reference curve from start to goal: the segment, or a bent one if it is degenerate.
    span = g - s
    perp = np.array([-span[1], span[0]])
    for attempt in range(8):
        ref = [s, g]
        if attempt:
            w = s + (0.5 + 0.037 * attempt) * span + perp * (0.013 * attempt * (-1) ** attempt)
            ref = [s, w, g]
        parity, degenerate = _edge_parity(c, pairs, feet, wall_pairs, ref)
        if not degenerate:
            break
    else:
        return None
    found = _odd_cycle(n + 1, np.concatenate([pairs, wall_pairs]), parity)
    if found is None:
        return None
    cycle = found
    discs = tuple(sorted({int(v) for v in cycle if v != wall}))
    uses_bounds = wall in cycle
    if uses_bounds:
        return Enclosure(discs, "both", True)
    poly = c[[v for v in cycle]]
    enclosed = "start" if _point_in_polygon(s, poly) else "goal"
    return Enclosure(discs, enclosed, False)


def _edge_parity(
    c: np.ndarray,
    pairs: np.ndarray,
    feet: np.ndarray,
    wall_pairs: np.ndarray,
    ref: list[np.ndarray],
) -> tuple[np.ndarray, bool]:
    p = np.concatenate(
        [
            c[pairs[:, 0]] if len(pairs) else np.zeros((0, 2)),
            c[wall_pairs[:, 0]] if len(wall_pairs) else np.zeros((0, 2)),
        ]
    )
    q = np.concatenate([c[pairs[:, 1]] if len(pairs) else np.zeros((0, 2)), feet])
    parity = np.zeros(len(p), bool)
    degenerate = False
    for a, b in itertools.pairwise(ref):
        cross, deg = _crossings(p, q, a, b)
        parity ^= cross
        degenerate = degenerate or deg
    return parity, degenerate


def _odd_cycle(n: int, edges: np.ndarray, parity: np.ndarray) -> list[int] | None:
    """A cycle with odd total parity in the graph, as a vertex list, or None.

    Breadth-first spanning forest with parity potentials; an edge whose endpoints'
    potentials disagree with its own parity closes an odd cycle with the tree paths.
    """

    if not len(edges):
        return None
    u_all = edges[:, 0].astype(np.int64)
    v_all = edges[:, 1].astype(np.int64)
    w_all = parity.astype(np.int8)
    graph = Graph(n, u_all, v_all)
    labels = graph.components()
    # Only components with at least one crossing edge can separate start from goal.
    odd_labels = np.unique(labels[u_all[w_all == 1]])
    key = np.r_[u_all * n + v_all, v_all * n + u_all]
    kw = np.r_[w_all, w_all]
    korder = np.argsort(key)
    key_s, kw_s = key[korder], kw[korder]
    pot = np.zeros(n, np.int8)
    pred_all = np.full(n, -9999, np.int64)
    for lab in odd_labels:
        root = int(np.nonzero(labels == lab)[0][0])
        order, pred = graph.bfs(root)
        pred_all[order] = pred[order]
        parents = pred[order[1:]]
        w_tree = kw_s[np.searchsorted(key_s, parents * n + order[1:])]
        for node, par_node, w in zip(order[1:], parents, w_tree, strict=True):
            pot[node] = pot[par_node] ^ w
    in_odd = np.isin(labels[u_all], odd_labels)
    bad = np.nonzero(in_odd & ((pot[u_all] ^ pot[v_all] ^ w_all) == 1))[0]
    if not len(bad):
        return None
    u0, v0 = int(u_all[bad[0]]), int(v_all[bad[0]])

    def chain(x: int) -> list[int]:
        out = [x]
        while pred_all[out[-1]] >= 0:
            out.append(int(pred_all[out[-1]]))
        return out

    cu, cv = chain(u0), chain(v0)
    common = set(cu) & set(cv)
    lca = next(x for x in cu if x in common)
    path_u = cu[: cu.index(lca) + 1]
    path_v = cv[: cv.index(lca)]
    return path_u + path_v[::-1]


def _point_in_polygon(p: np.ndarray, poly: np.ndarray) -> bool:
    x, y = p
    inside = False
    m = len(poly)
    for i in range(m):
        x1, y1 = poly[i]
        x2, y2 = poly[(i + 1) % m]
        if (y1 > y) != (y2 > y):
            xi = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
            if xi > x:
                inside = not inside
    return inside


# ============================================================================ 2D length


class _TangentGraph:
    """Lazy tangent visibility graph among a subset of discs (exact shortest path)."""

    def __init__(self, s: np.ndarray, g: np.ndarray, c: np.ndarray, r: np.ndarray) -> None:
        self.s, self.g, self.c, self.r = s, g, c, r
        self.k = len(r)
        self.pts: list[np.ndarray] = [s, g]  # node 0 = start, node 1 = goal
        self.circle: list[int] = [-1, -1]
        self.angle: list[float] = [0.0, 0.0]
        self.edges: list[list[tuple[int, float]]] = [[], []]
        self.seen: dict[tuple[int, int, int], tuple[int, int]] = {}
        self.built = np.zeros(self.k, bool)
        self.on_circle: list[list[int]] = [[] for _ in range(self.k)]
        self.r_lb = r - LB_SLACK_M

    def _node(self, p: np.ndarray, ci: int) -> int:
        idx = len(self.pts)
        self.pts.append(p)
        self.circle.append(ci)
        d = p - self.c[ci]
        self.angle.append(math.atan2(d[1], d[0]) % TWO_PI)
        self.edges.append([])
        self.on_circle[ci].append(idx)
        return idx

    def _free(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Vectorised: segments a[m]-b[m] free of all subset discs (lenient)."""
        out = np.ones(len(a), bool)
        chunk = max(1, 2_000_000 // max(1, self.k))
        for i0 in range(0, len(a), chunk):
            aa = a[i0 : i0 + chunk]
            bb = b[i0 : i0 + chunk]
            d = bb - aa
            dd = (d**2).sum(axis=1)
            rel = self.c[None, :, :] - aa[:, None, :]
            with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
                t = np.clip((rel * d[:, None, :]).sum(axis=2) / dd[:, None], 0.0, 1.0)
            t = np.nan_to_num(t)
            diff = rel - t[:, :, None] * d[:, None, :]
            dist2 = (diff**2).sum(axis=2)
            out[i0 : i0 + chunk] = np.all(dist2 >= self.r_lb[None, :] ** 2, axis=1)
        return out

    def _add_segment(
        self, pa: np.ndarray, ca: int, pb: np.ndarray, cb: int, key: tuple[int, int, int]
    ) -> None:
        if key in self.seen:
            return
        na = 0 if ca == -1 else (1 if ca == -2 else self._node(pa, ca))
        nb = 1 if cb == -2 else (0 if cb == -1 else self._node(pb, cb))
        w = float(np.hypot(*(pb - pa)))
        self.edges[na].append((nb, w))
        self.edges[nb].append((na, w))
        self.seen[key] = (na, nb)

    def start_edges(self) -> None:
        if bool(self._free(self.s[None], self.g[None])[0]):
            w = float(np.hypot(*(self.g - self.s)))
            self.edges[0].append((1, w))
        for which, p in ((-1, self.s), (-2, self.g)):
            pa, pb, ids = _point_tangents(p, self.c, self.r)
            if not len(ids):
                continue
            a = np.repeat(p[None], len(ids), axis=0)
            ok = self._free(a, pb)
            for m in np.nonzero(ok)[0]:
                i = int(ids[m])
                self._add_segment(p, which, pb[m], i, (which, i, int(pa[m])))

    def build(self, i: int) -> None:
        """Add every free bitangent of circle i and the free arcs along it."""
        self.built[i] = True
        # Bitangents with circles built earlier were all added when those were built.
        others = np.nonzero(~self.built)[0]
        if len(others):
            p1, p2, js, kinds = _bitangents(self.c[i], self.r[i], self.c[others], self.r[others])
            if len(js):
                ok = self._free(p1, p2)
                for m in np.nonzero(ok)[0]:
                    j = int(others[js[m]])
                    self._add_segment(p1[m], i, p2[m], j, (i, j, int(kinds[m])))
        self._arcs(i)

    def _arcs(self, i: int) -> None:
        nodes = self.on_circle[i]
        if len(nodes) < 2:
            return
        ang = np.array([self.angle[v] for v in nodes])
        order = np.argsort(ang)
        nodes_s = [nodes[o] for o in order]
        ang_s = ang[order]
        # Blocked arc centres from other discs crossing circle i.
        d = np.hypot(*(self.c - self.c[i]).T)
        ri = self.r[i]
        cross = (d < ri + self.r_lb) & (d > np.abs(ri - self.r_lb)) & (np.arange(self.k) != i)
        blocked_gap = np.zeros(len(nodes_s), bool)  # gap m = between node m and m+1 (wrap)
        if np.any(cross):
            rel = self.c[cross] - self.c[i]
            phi = np.arctan2(rel[:, 1], rel[:, 0]) % TWO_PI
            pos = np.searchsorted(ang_s, phi) - 1  # gap index; -1 means the wrap gap
            blocked_gap[np.mod(pos, len(nodes_s))] = True
        for m in range(len(nodes_s)):
            if blocked_gap[m]:
                continue
            a, b = nodes_s[m], nodes_s[(m + 1) % len(nodes_s)]
            da = (ang_s[(m + 1) % len(nodes_s)] - ang_s[m]) % TWO_PI
            w = ri * da
            self.edges[a].append((b, w))
            self.edges[b].append((a, w))

    def solve(self, deadline: float, budget: list[int]) -> list[int] | None:
        """A* from start to goal; returns the node sequence or None if unreachable."""
        self.start_edges()
        dist: dict[int, float] = {0: 0.0}
        prev: dict[int, int] = {}
        done: set[int] = set()
        g = self.g
        heap = [(float(np.hypot(*(g - self.s))), 0.0, 0)]
        while heap:
            _, du, u = heapq.heappop(heap)
            if u in done:
                continue
            done.add(u)
            if u == 1:
                path = [1]
                while path[-1] != 0:
                    path.append(prev[path[-1]])
                return path[::-1]
            ci = self.circle[u]
            if ci >= 0 and not self.built[ci]:
                budget[0] -= self.k
                if time.monotonic() > deadline or budget[0] < 0:
                    raise TimeoutError
                self.build(ci)
            for v, w in self.edges[u]:
                nd = du + w
                if nd < dist.get(v, math.inf) - 1e-12:
                    dist[v] = nd
                    prev[v] = u
                    pv = self.pts[v]
                    h = math.hypot(g[0] - pv[0], g[1] - pv[1])
                    heapq.heappush(heap, (nd + h, nd, v))
        return None


def _point_tangents(
    p: np.ndarray, c: np.ndarray, r: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tangent points from p to every circle that does not contain p: (side, point, circle)."""
    rel = p - c
    d = np.hypot(rel[:, 0], rel[:, 1])
    ok = d > r
    ids = np.nonzero(ok)[0]
    if not len(ids):
        return np.zeros(0, int), np.zeros((0, 2)), ids
    base = np.arctan2(rel[ids, 1], rel[ids, 0])
    beta = np.arccos(r[ids] / d[ids])
    pts = []
    sides = []
    out_ids = []
    for side, sign in ((0, 1.0), (1, -1.0)):
        a = base + sign * beta
        pts.append(c[ids] + r[ids, None] * np.stack([np.cos(a), np.sin(a)], axis=1))
        sides.append(np.full(len(ids), side))
        out_ids.append(ids)
    return np.concatenate(sides), np.concatenate(pts), np.concatenate(out_ids)


def _bitangents(
    c1: np.ndarray, r1: float, c2: np.ndarray, r2: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The (up to) 4 common tangents of circle 1 with each circle 2[j].

    Returns tangent points on 1, on 2, the index j and a kind 0..3. The kind is defined
    relative to the *lower-indexed* circle by the caller (see :meth:`_TangentGraph.build`),
    here simply relative to circle 1, which the caller accounts for by recomputing.
    """
    rel = c2 - c1
    d = np.hypot(rel[:, 0], rel[:, 1])
    u = rel / np.where(d > 0, d, 1.0)[:, None]
    perp = np.stack([-u[:, 1], u[:, 0]], axis=1)
    p1s, p2s, js, kinds = [], [], [], []
    for kind, (sg, pm) in enumerate(((1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0))):
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            rr = (r1 - sg * r2) / d
        ok = (d > 0) & (np.abs(rr) <= 1.0)
        if sg < 0:
            ok &= d > r1 + r2
        else:
            ok &= d > np.abs(r1 - r2)
        idx = np.nonzero(ok)[0]
        if not len(idx):
            continue
        rri = rr[idx]
        h = np.sqrt(np.maximum(0.0, 1.0 - rri**2))
        n = rri[:, None] * u[idx] + pm * h[:, None] * perp[idx]
        p1s.append(c1 + r1 * n)
        p2s.append(c2[idx] + sg * r2[idx, None] * n)
        js.append(idx)
        kinds.append(np.full(len(idx), kind))
    if not js:
        return np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0, int), np.zeros(0, int)
    return np.concatenate(p1s), np.concatenate(p2s), np.concatenate(js), np.concatenate(kinds)


def length_bound_2d(problem: Problem, deadline: float, work: int = 10**9) -> LengthBound:
    """Exact shortest path length among the discs, by lazy constraint generation.

    ``work`` caps the effort (circle builds x subset size) so that the answer does not depend
    on the machine's speed; ``deadline`` is only a safety net. On either limit the best bound
    so far (a shortest path among fewer discs) is returned, marked inexact.
    """
    budget = [work]
    c_all = np.asarray(problem.centers, float).reshape(-1, 2)
    r_all = np.asarray(problem.radii, float).reshape(-1)
    s = np.asarray(problem.start, float)
    g = np.asarray(problem.goal, float)
    straight = float(np.hypot(*(g - s)))
    if not len(r_all):
        return LengthBound(
            straight, True, points=[(float(s[0]), float(s[1])), (float(g[0]), float(g[1]))]
        )
    subset = set(int(i) for i in _segment_hits(s, g, c_all, r_all))
    if not subset:
        return LengthBound(
            straight, True, points=[(float(s[0]), float(s[1])), (float(g[0]), float(g[1]))]
        )
    best = LengthBound(straight, False, discs=len(subset))

    tree = PointIndex(c_all)
    rmax = float(r_all.max())
    comp, comp_members = _overlap_components(c_all, r_all, tree, rmax)
    iterations = 0
    while True:
        iterations += 1
        ids = np.array(sorted(subset), dtype=int)
        graph = _TangentGraph(s, g, c_all[ids], r_all[ids])
        try:
            nodes = graph.solve(deadline, budget)
        except TimeoutError:
            best.iterations = iterations
            return best
        if nodes is None:
            return LengthBound(
                math.inf, True, feasible=False, discs=len(ids), iterations=iterations
            )
        # Length and hits of the relaxation's path against all discs.
        length = 0.0
        hits: set[int] = set()
        pts = [graph.pts[v] for v in nodes]
        for a, b in itertools.pairwise(nodes):
            pa, pb = graph.pts[a], graph.pts[b]
            ca, cb = graph.circle[a], graph.circle[b]
            if ca >= 0 and ca == cb:  # two points of one circle: an arc edge
                da = _arc_delta(graph, a, b)
                length += float(graph.r[ca]) * da
                hits.update(
                    _arc_hits(c_all, r_all, tree, rmax, int(ids[ca]), graph.angle[a], da, graph)
                )
            else:
                length += float(np.hypot(*(pb - pa)))
                hits.update(int(i) for i in _segment_hits(pa, pb, c_all, r_all, tree, rmax))
        hits -= subset
        best = LengthBound(
            max(best.length, length) if iterations > 1 else length,
            not hits,
            discs=len(ids),
            iterations=iterations,
            points=[(float(p[0]), float(p[1])) for p in pts],
        )
        if not hits:
            best.length = length
            return best
        # Add the hit discs with their whole chain of overlapping discs (walls, rings and
        # blocks then enter at once instead of one disc per iteration).
        new = set(hits)
        for i in hits:
            members = comp_members[comp[i]]
            if len(members) <= 400:
                new.update(int(j) for j in members)
        subset |= new
        if time.monotonic() > deadline:
            return best


def _overlap_components(
    c: np.ndarray, r: np.ndarray, tree: PointIndex, rmax: float
) -> tuple[np.ndarray, list[np.ndarray]]:
    """Connected components of the overlap graph of the discs."""

    n = len(r)
    pairs = tree.query_pairs(2.0 * rmax)
    if len(pairs):
        dist = np.hypot(*(c[pairs[:, 0]] - c[pairs[:, 1]]).T)
        pairs = pairs[dist < r[pairs[:, 0]] + r[pairs[:, 1]]]
    labels = components(n, pairs)
    order = np.argsort(labels, kind="stable")
    bounds = np.searchsorted(labels[order], np.arange(labels.max() + 2))
    members = [order[bounds[k] : bounds[k + 1]] for k in range(labels.max() + 1)]
    return labels, members


def _arc_delta(graph: _TangentGraph, a: int, b: int) -> float:
    """Angle swept by the arc edge a-b (the shorter of the two stored weights)."""
    r = float(graph.r[graph.circle[a]])
    w = min(w for v, w in graph.edges[a] if v == b)
    return w / r if r > 0 else 0.0


def _arc_hits(
    c_all: np.ndarray,
    r_all: np.ndarray,
    tree: PointIndex,
    rmax: float,
    i: int,
    a0: float,
    da: float,
    graph: _TangentGraph,
) -> set[int]:
    """Discs of the full set that intersect an arc of circle i (angle a0, sweep da either way)."""
    near = tree.query_ball_point(c_all[i], r_all[i] + rmax)
    out: set[int] = set()
    ri = r_all[i]
    for j in near:
        if j == i:
            continue
        rel = c_all[j] - c_all[i]
        d = math.hypot(rel[0], rel[1])
        rj = r_all[j] - LB_SLACK_M
        if not (abs(ri - rj) < d < ri + rj):
            continue
        phi = math.atan2(rel[1], rel[0]) % TWO_PI
        gam = math.acos(max(-1.0, min(1.0, (ri * ri + d * d - rj * rj) / (2 * ri * d))))
        # the arc may go either way from a0; test both orientations conservatively
        for sgn in (1.0, -1.0):
            off = (sgn * (phi - a0)) % TWO_PI
            if off - gam < da or off + gam > TWO_PI:
                out.add(int(j))
    return out


def _segment_hits(
    a: np.ndarray,
    b: np.ndarray,
    c: np.ndarray,
    r: np.ndarray,
    tree: PointIndex | None = None,
    rmax: float = 0.0,
) -> np.ndarray:
    """Indices of discs the segment a-b penetrates by more than the slack."""
    if tree is not None:
        mid = 0.5 * (a + b)
        half = 0.5 * float(np.hypot(*(b - a)))
        found = tree.query_ball_point(mid, half + rmax)
        cand = np.asarray(found, dtype=np.int64)
        if not len(cand):
            return cand
    else:
        cand = np.arange(len(r), dtype=np.int64)
    d = b - a
    dd = float(d @ d)
    rel = c[cand] - a
    t = np.zeros(len(cand)) if dd == 0 else np.clip(rel @ d / dd, 0.0, 1.0)
    dist = np.hypot(*(rel - t[:, None] * d).T)
    return np.asarray(cand[dist < r[cand] - LB_SLACK_M])


# ============================================================================ 2D turns


def _sector_triangles(
    q: np.ndarray, c: np.ndarray, r: np.ndarray, box: tuple[np.ndarray, np.ndarray] | None, k: int
) -> np.ndarray:
    """(k, 3, 2) triangles that together contain everything visible from ``q``.

    Bin m covers directions [m, m+1] x 2pi/k. Its reach is bounded by the nearest disc that
    blocks the *whole* bin (its hit distance is largest at a bin edge) and by the box; the
    sector of that radius lies inside the triangle (q, q + R' u_m, q + R' u_m+1) with
    R' = R / cos(pi/k).
    """
    step = TWO_PI / k
    reach = np.full(k, np.inf)
    if box is not None:
        lo, hi = box
        corners = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
        reach[:] = float(np.max(np.hypot(*(corners - q).T)))
    if len(r):
        rel = c - q
        d = np.hypot(rel[:, 0], rel[:, 1])
        ok = d > r
        rel, d, rr = rel[ok], d[ok], r[ok]
        theta = np.mod(np.arctan2(rel[:, 1], rel[:, 0]), TWO_PI)
        alpha = np.arcsin(rr / d)
        i0 = np.ceil((theta - alpha) / step).astype(np.int64)
        i1 = np.floor((theta + alpha) / step).astype(np.int64) - 1  # last fully covered bin
        cnt = np.maximum(0, i1 - i0 + 1)
        total = int(cnt.sum())
        if total:
            disc = np.repeat(np.arange(len(rr)), cnt)
            offs = np.arange(total) - np.repeat(np.cumsum(cnt) - cnt, cnt)
            b = i0[disc] + offs
            worst = np.zeros(total)
            for edge in (b, b + 1):
                psi = edge * step - theta[disc]
                sn = d[disc] * np.sin(psi)
                t = d[disc] * np.cos(psi) - np.sqrt(np.maximum(0.0, rr[disc] ** 2 - sn**2))
                worst = np.maximum(worst, t)
            np.minimum.at(reach, np.mod(b, k), worst)
    return reach_triangles(q, reach)


def reach_triangles(q: np.ndarray, reach: np.ndarray) -> np.ndarray:
    """(k, 3, 2) triangles containing the sectors of ``q`` out to ``reach`` per bin (bin m:
    directions [m, m+1] x 2pi/k): the sector of radius R lies inside the triangle
    (q, q + R' u_m, q + R' u_m+1) with R' = R / cos(pi/k)."""
    k = len(reach)
    step = TWO_PI / k
    edges = step * np.arange(k + 1)
    big = 1e9
    reach = np.minimum(reach, big) / math.cos(step / 2)
    u = np.stack([np.cos(edges), np.sin(edges)], axis=1)
    tri = np.empty((k, 3, 2))
    tri[:, 0] = q
    tri[:, 1] = q + reach[:, None] * u[:-1]
    tri[:, 2] = q + reach[:, None] * u[1:]
    return tri


def _triangles_intersect(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Separating-axis test for pairs of triangles a[m], b[m] (closed; touching counts)."""
    out = np.ones(len(a), bool)
    for tri in (a, b):
        for e in range(3):
            edge = tri[:, (e + 1) % 3] - tri[:, e]
            axis = np.stack([-edge[:, 1], edge[:, 0]], axis=1)
            pa = np.einsum("mij,mj->mi", a, axis)
            pb = np.einsum("mij,mj->mi", b, axis)
            sep = (pa.max(axis=1) < pb.min(axis=1) - 1e-9) | (
                pb.max(axis=1) < pa.min(axis=1) - 1e-9
            )
            out &= ~sep
    return out


def min_turns_2d(problem: Problem, bins: int = 720) -> int:
    """Proven minimum number of turns: 0, 1 (straight blocked) or 2 (no point sees both)."""
    s = np.asarray(problem.start, float)
    g = np.asarray(problem.goal, float)
    c = np.asarray(problem.centers, float).reshape(-1, 2)
    r = np.asarray(problem.radii, float).reshape(-1) - LB_SLACK_M
    if not len(_segment_hits(s, g, c, r + LB_SLACK_M)):
        return 0
    box = None
    if problem.bounds is not None:
        box = (np.asarray(problem.bounds[0], float), np.asarray(problem.bounds[1], float))
    ts = _sector_triangles(s, c, r, box, bins)
    tg = _sector_triangles(g, c, r, box, bins)
    return 1 if triangles_meet(ts, tg, box) else 2


def triangles_meet(
    ts: np.ndarray, tg: np.ndarray, box: tuple[np.ndarray, np.ndarray] | None
) -> bool:
    """Whether some triangle of ``ts`` meets some triangle of ``tg`` (inside ``box``)."""
    lo_s, hi_s = ts.min(axis=1), ts.max(axis=1)
    lo_g, hi_g = tg.min(axis=1), tg.max(axis=1)
    if box is not None:  # visible points also lie in the box
        lo_s, hi_s = np.maximum(lo_s, box[0]), np.minimum(hi_s, box[1])
        lo_g, hi_g = np.maximum(lo_g, box[0]), np.minimum(hi_g, box[1])
    overlap = (
        (lo_s[:, None, 0] <= hi_g[None, :, 0])
        & (lo_g[None, :, 0] <= hi_s[:, None, 0])
        & (lo_s[:, None, 1] <= hi_g[None, :, 1])
        & (lo_g[None, :, 1] <= hi_s[:, None, 1])
    )
    ii, jj = np.nonzero(overlap)
    for k0 in range(0, len(ii), 200_000):
        sl = slice(k0, k0 + 200_000)
        if np.any(_triangles_intersect(ts[ii[sl]], tg[jj[sl]])):
            return True
    return False


# ============================================================================ 3D


def length_bound_3d(problem: Problem) -> float:
    """Straight distance, raised to the exact shortest detour around the worst single ball."""
    s = np.asarray(problem.start, float)
    g = np.asarray(problem.goal, float)
    c = np.asarray(problem.centers, float).reshape(-1, 3)
    r = np.asarray(problem.radii, float).reshape(-1) - LB_SLACK_M
    straight = float(np.linalg.norm(g - s))
    if not len(r):
        return straight
    hits = _segment_hits_nd(s, g, c, r)
    best = straight
    for i in hits:
        best = max(best, _one_ball_detour(s, g, c[i], r[i]))
    return best


def _segment_hits_nd(a: np.ndarray, b: np.ndarray, c: np.ndarray, r: np.ndarray) -> np.ndarray:
    d = b - a
    dd = float(d @ d)
    rel = c - a
    t = np.zeros(len(r)) if dd == 0 else np.clip(rel @ d / dd, 0.0, 1.0)
    dist = np.linalg.norm(rel - t[:, None] * d, axis=1)
    return np.nonzero(dist < r)[0]


def _one_ball_detour(s: np.ndarray, g: np.ndarray, c: np.ndarray, r: float) -> float:
    """Shortest path from s to g around one ball (lies in the plane through s, g, c)."""
    ds = float(np.linalg.norm(s - c))
    dg = float(np.linalg.norm(g - c))
    if ds <= r or dg <= r:
        return float(np.linalg.norm(g - s))
    cosang = float(np.dot(s - c, g - c) / (ds * dg))
    ang = math.acos(max(-1.0, min(1.0, cosang)))
    a = math.acos(r / ds)
    b = math.acos(r / dg)
    if ang <= a + b:
        return float(np.linalg.norm(g - s))
    return math.sqrt(ds * ds - r * r) + math.sqrt(dg * dg - r * r) + r * (ang - a - b)


def enclosure_3d(problem: Problem) -> Enclosure | None:
    """Prove that a shell of overlapping balls (or balls and bounds) encloses start or goal.

    First locally: for the chain of overlapping balls around start or goal, a fine voxel
    grid over just that chain's extent; then globally over the workspace (coarser).
    """

    c = np.asarray(problem.centers, float).reshape(-1, 3)
    r = np.asarray(problem.radii, float).reshape(-1)
    if not len(r):
        return None
    tree = PointIndex(c)
    pairs = tree.query_pairs(2.0 * float(r.max()))
    if len(pairs):
        dist = np.linalg.norm(c[pairs[:, 0]] - c[pairs[:, 1]], axis=1)
        pairs = pairs[dist < r[pairs[:, 0]] + r[pairs[:, 1]]]
    n = len(r)
    labels = components(n, pairs)
    for name, p in (("goal", problem.goal), ("start", problem.start)):
        pv = np.asarray(p, float)
        for lab in np.unique(labels):
            ids = np.nonzero(labels == lab)[0]
            if len(ids) < 4:
                continue
            lo = (c[ids] - r[ids, None]).min(axis=0)
            hi = (c[ids] + r[ids, None]).max(axis=0)
            if not (np.all(pv > lo) and np.all(pv < hi)):
                continue
            h = float(np.median(r[ids])) / 4.0
            h = max(h, float(((hi - lo + 2 * h).prod() / 3_000_000) ** (1 / 3)))
            sub = Problem(
                start=problem.start,
                goal=problem.goal,
                centers=c[ids],
                radii=r[ids],
                bounds=(tuple(lo - 2 * h), tuple(hi + 2 * h)),
            )
            found = _voxel_enclosure(sub, h, local=name)
            if found is not None:
                return Enclosure(tuple(int(ids[i]) for i in found.obstacles), name, False)
    return _voxel_enclosure(problem, None)


def _voxel_enclosure(
    problem: Problem, cell: float | None, max_cells: int = 2_000_000, local: str | None = None
) -> Enclosure | None:
    """Voxel certificate: start and goal in different 26-connected non-covered cell sets.

    A cell counts as blocked only if its whole closed cube lies inside one ball (all eight
    corners strictly inside, balls being convex), so every free path visits a chain of
    unblocked, corner-adjacent cells: different components prove that no path exists.
    """
    from scipy import ndimage  # 3D only; its import costs about 0.2-0.5 s of every start

    c = np.asarray(problem.centers, float).reshape(-1, 3)
    r = np.asarray(problem.radii, float).reshape(-1) - LB_SLACK_M
    if not len(r):
        return None
    s = np.asarray(problem.start, float)
    g = np.asarray(problem.goal, float)
    lo = np.minimum(s, g)
    hi = np.maximum(s, g)
    lo = np.minimum(lo, (c - r[:, None]).min(axis=0)) - 1.0
    hi = np.maximum(hi, (c + r[:, None]).max(axis=0)) + 1.0
    bounded = False
    if problem.bounds is not None:
        lo = np.maximum(lo, np.asarray(problem.bounds[0], float))
        hi = np.minimum(hi, np.asarray(problem.bounds[1], float))
        bounded = True
    if problem.z_limits is not None:
        lo[2] = max(lo[2], problem.z_limits[0])
        hi[2] = min(hi[2], problem.z_limits[1])
        bounded = True
    ext = hi - lo
    if np.any(ext <= 0):
        return None
    h = cell or max(float(np.median(r)) / 2.5, float((ext.prod() / max_cells) ** (1 / 3)))
    shape = np.maximum(1, np.ceil(ext / h).astype(int))
    owner = np.full(tuple(shape), -1, dtype=np.int32)
    for i in np.nonzero(r > h * math.sqrt(3) / 2)[0]:
        clo = np.maximum(0, np.floor((c[i] - r[i] - lo) / h).astype(int))
        chi = np.minimum(shape, np.ceil((c[i] + r[i] - lo) / h).astype(int))
        if np.any(chi <= clo):
            continue
        axes = [lo[k] + h * np.arange(clo[k], chi[k] + 1) - c[i, k] for k in range(3)]
        d2 = axes[0][:, None, None] ** 2 + axes[1][None, :, None] ** 2 + axes[2][None, None, :] ** 2
        inside: np.ndarray = np.asarray(d2 < r[i] ** 2)
        cube: np.ndarray = np.asarray(
            inside[:-1, :-1, :-1]
            & inside[1:, :-1, :-1]
            & inside[:-1, 1:, :-1]
            & inside[:-1, :-1, 1:]
            & inside[1:, 1:, :-1]
            & inside[1:, :-1, 1:]
            & inside[:-1, 1:, 1:]
            & inside[1:, 1:, 1:]
        )
        view = owner[clo[0] : chi[0], clo[1] : chi[1], clo[2] : chi[2]]
        view[cube & (view < 0)] = i
    free = owner < 0
    labels, _ = ndimage.label(free, structure=np.ones((3, 3, 3), dtype=bool))

    def cell_of(p: np.ndarray) -> tuple[int, ...]:
        return tuple(int(v) for v in np.clip(np.floor((p - lo) / h).astype(int), 0, shape - 1))

    if local is not None:
        # Local box around one chain: the point is enclosed iff its component never
        # reaches the box's outer layer (the other point may lie outside the box).
        p = s if local == "start" else g
        lab = labels[cell_of(p)]
        if lab == 0:
            return None
        comp = labels == lab
        if (
            comp[0].any()
            or comp[-1].any()
            or comp[:, 0].any()
            or comp[:, -1].any()
            or comp[:, :, 0].any()
            or comp[:, :, -1].any()
        ):
            return None
        other = g if local == "start" else s
        inside_box = bool(np.all(other >= lo) and np.all(other <= hi))
        if inside_box and labels[cell_of(other)] == lab:
            return None
        ring = ndimage.binary_dilation(comp, structure=np.ones((3, 3, 3), dtype=bool)) & ~free
        ids = sorted({int(v) for v in np.unique(owner[ring]) if v >= 0})
        return Enclosure(tuple(ids), local, False)
    ls = labels[cell_of(s)]
    lg = labels[cell_of(g)]
    if ls == 0 or lg == 0 or ls == lg:
        return None

    # Unbounded maps: a component touching the outer layer of cells is not enclosed.
    def touches_border(lab: int) -> bool:
        m = labels == lab
        return bool(
            m[0].any()
            or m[-1].any()
            or m[:, 0].any()
            or m[:, -1].any()
            or m[:, :, 0].any()
            or m[:, :, -1].any()
        )

    if not bounded and touches_border(ls) and touches_border(lg):
        return None
    target = lg if (bounded or not touches_border(lg)) else ls
    comp = labels == target
    ring = ndimage.binary_dilation(comp, structure=np.ones((3, 3, 3), dtype=bool)) & ~free
    ids = sorted({int(v) for v in np.unique(owner[ring]) if v >= 0})
    which = "goal" if target == lg else "start"
    uses = bounded and bool(
        comp[0].any()
        or comp[-1].any()
        or comp[:, 0].any()
        or comp[:, -1].any()
        or comp[:, :, 0].any()
        or comp[:, :, -1].any()
    )
    return Enclosure(tuple(ids), which if not uses else "both", uses)
