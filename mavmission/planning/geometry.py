"""Exact geometry shared by the planners and by the independent path checker.

Everything here works in local metres, in 2D or 3D alike (points are sequences of floats).
The checker is deliberately simple and independent of any planner: a path is valid only if
every segment keeps at least the inflated radius from every obstacle centre.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = [
    "CHECK_SLACK_M",
    "Arc",
    "PathCheck",
    "check_path",
    "flown_length",
    "flown_pieces",
    "flyability",
    "path_cost",
    "path_length",
    "segment_point_distance",
    "segments_min_clearance",
    "tangent_lengths",
    "turn_angle",
]

#: Numerical slack the checker allows (metres). Planners keep a larger deliberate margin.
CHECK_SLACK_M = 1e-9


def segment_point_distance(a: Sequence[float], b: Sequence[float], p: Sequence[float]) -> float:
    """Distance from point ``p`` to the closed segment ``a``-``b``."""
    av, bv, pv = np.asarray(a, float), np.asarray(b, float), np.asarray(p, float)
    d = bv - av
    dd = float(d @ d)
    t = 0.0 if dd == 0.0 else min(1.0, max(0.0, float((pv - av) @ d) / dd))
    return float(np.linalg.norm(pv - (av + t * d)))


def segments_min_clearance(
    a: Sequence[float] | np.ndarray,
    b: Sequence[float] | np.ndarray,
    centers: np.ndarray,
    radii: np.ndarray,
) -> tuple[float, int]:
    """Smallest ``distance - radius`` from segment a-b over all obstacles, and its index.

    Returns ``(inf, -1)`` when there are no obstacles.
    """
    if len(radii) == 0:
        return math.inf, -1
    av, bv = np.asarray(a, float), np.asarray(b, float)
    d = bv - av
    dd = float(d @ d)
    rel = centers - av
    t = np.zeros(len(radii)) if dd == 0.0 else np.clip(rel @ d / dd, 0.0, 1.0)
    closest = av + t[:, None] * d
    gap = np.sqrt(((centers - closest) ** 2).sum(axis=1)) - radii
    i = int(np.argmin(gap))
    return float(gap[i]), i


def path_length(path: Sequence[Sequence[float]]) -> float:
    return float(sum(math.dist(p, q) for p, q in itertools.pairwise(path)))


def path_cost(path: Sequence[Sequence[float]], turn_cost: float) -> float:
    """``length + turn_cost × turns``, a turn being every interior vertex."""
    return path_length(path) + turn_cost * max(0, len(path) - 2)


@dataclass(frozen=True)
class PathCheck:
    """Outcome of :func:`check_path`: ``ok`` and, when not, which segment failed and why."""

    ok: bool
    reason: str = ""
    segment: int = -1
    obstacle: int = -1
    clearance: float = math.inf


def check_path(
    path: Sequence[Sequence[float]],
    centers: np.ndarray,
    radii: np.ndarray,
    *,
    bounds: tuple[Sequence[float], Sequence[float]] | None = None,
    z_limits: tuple[float, float] | None = None,
    polygons: Sequence[np.ndarray] = (),
    inflation: float = 0.0,
    corridors: Sequence[np.ndarray] = (),
    corridor_widths: Sequence[float] | np.ndarray = (),
    workspace: np.ndarray | None = None,
    turn_radius: float | None = None,
    slack: float = CHECK_SLACK_M,
) -> PathCheck:
    """Independent validity check of a polyline.

    Circles/spheres: every segment keeps its inflated radius from every centre. Polygons
    (2D): every segment keeps ``inflation`` from every *closed* polygon region (a segment
    inside a polygon has distance 0; with ``inflation`` 0 a segment may touch but not enter).
    Corridors: ``corridor_widths[k]`` from every segment of polyline k. ``workspace``: every
    vertex inside the ring and every segment at least ``inflation`` from its edges (and never
    across one). Exact closest-point computations, no sampling.

    ``turn_radius`` R (fixed-wing): the vehicle flies every corner as an arc of radius R
    tangent to both legs. The path must be flyable (on every leg the tangent lengths at its
    two ends fit) and the *flown* path (shortened legs and arcs) is checked as above, arcs by
    exact closest points; the vertices themselves must still lie inside the bounds. An arc
    that touches a polygon or the workspace edge when ``inflation`` is 0 is rejected (it might
    cross it).
    """
    if len(path) < 2:
        return PathCheck(False, "a path needs at least a start and a goal")
    poly = _Edges.of_rings(polygons)
    corr = _Edges.of_polylines(corridors, corridor_widths)
    ring = _Edges.of_rings([workspace]) if workspace is not None else None
    best = math.inf
    legs = [(a, b) for a, b in itertools.pairwise(path)]
    arcs: list[Arc] = []
    if turn_radius:
        for p in path:
            if not all(math.isfinite(v) for v in p):
                return PathCheck(False, f"vertex {list(p)} is not finite")
        why = flyability(path, turn_radius)
        if why:
            return PathCheck(False, f"not flyable: {why}")
        legs, arcs = flown_pieces(path, turn_radius)  # type: ignore[assignment]
    for i, (a, b) in enumerate(legs):
        for p in (path[i], path[i + 1]):
            if not all(math.isfinite(v) for v in p):
                return PathCheck(False, f"vertex {list(p)} is not finite", i)
            if bounds is not None and not all(
                lo - slack <= v <= hi + slack
                for v, lo, hi in zip(p, bounds[0], bounds[1], strict=True)
            ):
                return PathCheck(False, f"vertex {list(p)} is outside the bounds", i)
            if z_limits is not None and not z_limits[0] - slack <= p[2] <= z_limits[1] + slack:
                return PathCheck(False, f"vertex {list(p)} is outside the altitude limits", i)
        gap, j = segments_min_clearance(a, b, centers, radii)
        best = min(best, gap)
        if gap < -slack:
            return PathCheck(
                False, f"segment {i} passes {-gap:.3g} m inside obstacle {j}", i, j, gap
            )
        if poly.n:
            av, bv = np.asarray(a, float), np.asarray(b, float)
            dist = poly.region_distance(av, bv)
            gaps = dist - inflation
            k = int(np.argmin(gaps))
            best = min(best, float(gaps[k]))
            if gaps[k] < -slack:
                return PathCheck(
                    False,
                    f"segment {i} passes {-gaps[k]:.3g} m inside inflated polygon {k}",
                    i,
                    k,
                    float(gaps[k]),
                )
            for kk in np.nonzero(dist <= slack)[0].tolist():
                if poly.enters(av, bv, kk):
                    return PathCheck(False, f"segment {i} enters polygon {kk}", i, kk, 0.0)
        if corr.n:
            av, bv = np.asarray(a, float), np.asarray(b, float)
            per_edge = corr.edge_distances(av, bv) - corr.width
            gaps = np.full(corr.count, np.inf)
            np.minimum.at(gaps, corr.owner, per_edge)
            kc = int(np.argmin(gaps))
            best = min(best, float(gaps[kc]))
            if gaps[kc] < -slack:
                return PathCheck(
                    False,
                    f"segment {i} passes {-gaps[kc]:.3g} m inside inflated corridor {kc}",
                    i,
                    kc,
                    float(gaps[kc]),
                )
        if ring is not None:
            av, bv = np.asarray(a, float), np.asarray(b, float)
            for pv in (av, bv):
                if not ring.inside(pv)[0] and float(ring.edge_point_distances(pv).min()) > slack:
                    return PathCheck(False, f"vertex {pv.tolist()} is outside the workspace", i)
            d = float(ring.edge_distances(av, bv).min())
            if d - inflation < -slack:
                return PathCheck(
                    False,
                    f"segment {i} comes {inflation - d:.3g} m too close to the workspace edge",
                    i,
                    -1,
                    d - inflation,
                )
            if ring.crosses(av, bv) or (d <= slack and ring.enters(av, bv, 0, outside=True)):
                return PathCheck(False, f"segment {i} leaves the workspace", i)
            best = min(best, d - inflation)
    for arc in arcs:
        bad, best = _check_arc(
            arc, centers, radii, bounds, z_limits, poly, inflation, corr, ring, slack, best
        )
        if bad is not None:
            return bad
    return PathCheck(True, clearance=best)


def _check_arc(
    arc: Arc,
    centers: np.ndarray,
    radii: np.ndarray,
    bounds: tuple[Sequence[float], Sequence[float]] | None,
    z_limits: tuple[float, float] | None,
    poly: _Edges,
    inflation: float,
    corr: _Edges,
    ring: _Edges | None,
    slack: float,
    best: float,
) -> tuple[PathCheck | None, float]:
    """The checks of :func:`check_path` for one corner arc: (failure or None, clearance)."""
    i = arc.vertex
    where = f"the arc at vertex {i}"
    for k in range(len(arc.center)):
        lo, hi = arc.axis_range(k)
        if bounds is not None and (lo < bounds[0][k] - slack or hi > bounds[1][k] + slack):
            return PathCheck(False, f"{where} leaves the bounds", i), best
        if (
            z_limits is not None
            and k == 2
            and (lo < z_limits[0] - slack or hi > z_limits[1] + slack)
        ):
            return PathCheck(False, f"{where} leaves the altitude limits", i), best
    if len(radii):
        gaps = arc.point_distances(np.asarray(centers, float)) - np.asarray(radii, float)
        j = int(np.argmin(gaps))
        best = min(best, float(gaps[j]))
        if gaps[j] < -slack:
            msg = f"{where} passes {-gaps[j]:.3g} m inside obstacle {j}"
            return PathCheck(False, msg, i, j, float(gaps[j])), best
    if poly.n:
        per_edge = arc.segment_distances(poly.p, poly.q)
        dist = np.full(poly.count, np.inf)
        np.minimum.at(dist, poly.owner, per_edge)
        dist = np.where(poly.inside(arc.start), 0.0, dist)
        gaps = dist - inflation
        k = int(np.argmin(gaps))
        best = min(best, float(gaps[k]))
        if gaps[k] < -slack or (inflation <= slack and dist[k] <= slack):
            msg = f"{where} passes {max(0.0, -float(gaps[k])):.3g} m inside inflated polygon {k}"
            return PathCheck(False, msg, i, k, float(gaps[k])), best
    if corr.n:
        per_edge = arc.segment_distances(corr.p, corr.q) - corr.width
        gaps = np.full(corr.count, np.inf)
        np.minimum.at(gaps, corr.owner, per_edge)
        k = int(np.argmin(gaps))
        best = min(best, float(gaps[k]))
        if gaps[k] < -slack:
            msg = f"{where} passes {-gaps[k]:.3g} m inside inflated corridor {k}"
            return PathCheck(False, msg, i, k, float(gaps[k])), best
    if ring is not None:
        d = float(arc.segment_distances(ring.p, ring.q).min())
        if d - inflation < -slack or d <= slack:
            msg = f"{where} comes {max(0.0, inflation - d):.3g} m too close to the workspace edge"
            return PathCheck(False, msg, i, -1, d - inflation), best
        best = min(best, d - inflation)
    return None, best


class _Edges:
    """The edges of several rings (closed) or polylines (open), with their owner index."""

    def __init__(self, p: np.ndarray, q: np.ndarray, owner: np.ndarray, count: int) -> None:
        self.p, self.q, self.owner, self.count = p, q, owner, count
        self.n = len(p)
        self.width = np.zeros(self.n)
        self.rings: list[np.ndarray] = []

    @staticmethod
    def of_rings(rings: Sequence[np.ndarray]) -> _Edges:
        ps, qs, own = [], [], []
        for k, ring in enumerate(rings):
            v = np.asarray(ring, float).reshape(-1, 2)
            ps.append(v)
            qs.append(np.roll(v, -1, axis=0))
            own.append(np.full(len(v), k))
        if not ps:
            z = np.zeros((0, 2))
            return _Edges(z, z, np.zeros(0, int), 0)
        e = _Edges(np.concatenate(ps), np.concatenate(qs), np.concatenate(own), len(rings))
        e.rings = [np.asarray(r, float).reshape(-1, 2) for r in rings]
        return e

    @staticmethod
    def of_polylines(lines: Sequence[np.ndarray], widths: Sequence[float] | np.ndarray) -> _Edges:
        ps, qs, own, wid = [], [], [], []
        for k, line in enumerate(lines):
            v = np.asarray(line, float).reshape(-1, 2)
            if len(v) == 1:
                v = np.vstack([v, v])
            ps.append(v[:-1])
            qs.append(v[1:])
            own.append(np.full(len(v) - 1, k))
            wid.append(np.full(len(v) - 1, float(widths[k])))
        if not ps:
            z = np.zeros((0, 2))
            return _Edges(z, z, np.zeros(0, int), 0)
        e = _Edges(np.concatenate(ps), np.concatenate(qs), np.concatenate(own), len(lines))
        e.width = np.concatenate(wid)
        return e

    def edge_point_distances(self, x: np.ndarray) -> np.ndarray:
        return _point_segment_distances(x, self.p, self.q)

    def edge_distances(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Distance from segment a-b to every edge (0 where they cross or touch)."""
        d = np.minimum(
            np.minimum(
                _point_segment_distances(a, self.p, self.q),
                _point_segment_distances(b, self.p, self.q),
            ),
            np.minimum(
                _point_segment_distances_rev(self.p, a, b),
                _point_segment_distances_rev(self.q, a, b),
            ),
        )
        o1 = _orient(self.p, self.q, a)
        o2 = _orient(self.p, self.q, b)
        o3 = _orient_pt(a, b, self.p)
        o4 = _orient_pt(a, b, self.q)
        proper = (o1 * o2 < 0) & (o3 * o4 < 0)
        return np.where(proper, 0.0, d)

    def inside(self, x: np.ndarray) -> np.ndarray:
        """Per ring: whether ``x`` is inside (even-odd; a point on an edge may go either way)."""
        y1, y2 = self.p[:, 1], self.q[:, 1]
        straddle = (y1 > x[1]) != (y2 > x[1])
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            xc = self.p[:, 0] + (x[1] - y1) / (y2 - y1) * (self.q[:, 0] - self.p[:, 0])
        hit = straddle & (x[0] < xc)
        return np.asarray(np.bincount(self.owner[hit], minlength=self.count) % 2 == 1)

    def region_distance(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Per ring: distance from segment a-b to the closed region (0 if they meet)."""
        per_edge = self.edge_distances(a, b)
        out = np.full(self.count, np.inf)
        np.minimum.at(out, self.owner, per_edge)
        return np.asarray(np.where(self.inside(a), 0.0, out))

    def crosses(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Whether a-b properly crosses some edge."""
        o1 = _orient(self.p, self.q, a)
        o2 = _orient(self.p, self.q, b)
        o3 = _orient_pt(a, b, self.p)
        o4 = _orient_pt(a, b, self.q)
        return bool(np.any((o1 * o2 < 0) & (o3 * o4 < 0)))

    def enters(self, a: np.ndarray, b: np.ndarray, k: int, outside: bool = False) -> bool:
        """Whether a-b has a point strictly inside ring ``k`` (``outside``: strictly outside).

        The segment is cut wherever it meets the ring's boundary; the midpoint of every piece
        is tested. Only needed when the segment touches the boundary (distance 0).
        """
        ring = self.rings[k]
        p, q = ring, np.roll(ring, -1, axis=0)
        d = b - a
        ts = [0.0, 1.0]
        e = q - p
        den = d[0] * e[:, 1] - d[1] * e[:, 0]
        w = p - a
        # A segment of subnormal length makes den subnormal and t, u overflow to inf: no
        # crossing there, which the range test below says.
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            t = (w[:, 0] * e[:, 1] - w[:, 1] * e[:, 0]) / den
            u = (w[:, 0] * d[1] - w[:, 1] * d[0]) / den
        ok = (np.abs(den) > 0) & (t >= 0) & (t <= 1) & (u >= -1e-12) & (u <= 1 + 1e-12)
        ts.extend(t[ok].tolist())
        dd = float(d @ d)
        if dd > 0:
            for v in ring:
                s = float((v - a) @ d) / dd
                if 0 < s < 1:
                    ts.append(s)
        ts = sorted(set(ts))
        single = _Edges.of_rings([ring])
        for t0, t1 in itertools.pairwise(ts):
            if t1 - t0 < 1e-12:
                continue
            m = a + 0.5 * (t0 + t1) * d
            if float(single.edge_point_distances(m).min()) <= 1e-12:
                continue
            if bool(single.inside(m)[0]) != outside:
                return True
        return False


def _orient(p: np.ndarray, q: np.ndarray, x: np.ndarray) -> np.ndarray:
    return np.asarray(
        (q[:, 0] - p[:, 0]) * (x[1] - p[:, 1]) - (q[:, 1] - p[:, 1]) * (x[0] - p[:, 0])
    )


def _orient_pt(a: np.ndarray, b: np.ndarray, x: np.ndarray) -> np.ndarray:
    return np.asarray((b[0] - a[0]) * (x[:, 1] - a[1]) - (b[1] - a[1]) * (x[:, 0] - a[0]))


def _point_segment_distances(x: np.ndarray, p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Distance from one point to each segment p[i]-q[i]."""
    d = q - p
    dd = (d**2).sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        t = np.where(dd > 0, ((x - p) * d).sum(axis=1) / dd, 0.0)
    t = np.clip(t, 0.0, 1.0)
    c = p + t[:, None] * d
    return np.asarray(np.hypot(x[0] - c[:, 0], x[1] - c[:, 1]))


def _point_segment_distances_rev(xs: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from each point to the one segment a-b."""
    d = b - a
    dd = float(d @ d)
    t = np.zeros(len(xs)) if dd == 0 else np.clip((xs - a) @ d / dd, 0.0, 1.0)
    c = a + t[:, None] * d
    return np.asarray(np.hypot(xs[:, 0] - c[:, 0], xs[:, 1] - c[:, 1]))


# ===================================================================== fixed-wing corners


@dataclass(frozen=True)
class Arc:
    """A corner flown as a circular arc: ``center + radius (cos f e1 + sin f e2)``, f in
    ``[0, angle]``; it starts on the incoming leg (f = 0, heading ``e2``) and ends on the
    outgoing one. ``vertex`` is the index of the path vertex it replaces."""

    vertex: int
    center: np.ndarray
    radius: float
    e1: np.ndarray
    e2: np.ndarray
    angle: float
    start: np.ndarray
    end: np.ndarray

    @property
    def length(self) -> float:
        return self.radius * self.angle

    def points(self, count: int) -> np.ndarray:
        """``count`` points along the arc, ends included (for drawing and sampling)."""
        f = np.linspace(0.0, self.angle, max(2, count))
        return np.asarray(
            self.center
            + self.radius * (np.cos(f)[:, None] * self.e1 + np.sin(f)[:, None] * self.e2)
        )

    def _angles(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For offsets ``w`` from the centre: in-plane coordinates (a, b) and whether their
        polar angle lies on the arc."""
        a = w @ self.e1
        b = w @ self.e2
        phi = np.arctan2(b, a)
        return a, b, (phi >= 0.0) & (phi <= self.angle)

    def point_distances(self, pts: np.ndarray) -> np.ndarray:
        """Exact distance from each point to the arc (2D or 3D).

        |q - R(cos f e1 + sin f e2)|^2 = |q|^2 - 2R rho cos(f - f*) + R^2 is smallest at the
        polar angle f* of q's projection when it lies on the arc, else at an end.
        """
        q = np.asarray(pts, float).reshape(-1, len(self.center)) - self.center
        a, b, on = self._angles(q)
        rho = np.hypot(a, b)
        h2 = np.maximum(0.0, (q * q).sum(axis=1) - rho * rho)
        inner = np.sqrt(h2 + (rho - self.radius) ** 2)
        ends = np.minimum(
            np.linalg.norm(q + self.center - self.start, axis=1),
            np.linalg.norm(q + self.center - self.end, axis=1),
        )
        return np.asarray(np.where(on, np.minimum(inner, ends), ends))

    def segment_distances(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Exact distance from the arc to each 2D segment p[i]-q[i] (0 where they meet).

        The minimum is at an end of one of them, at a crossing, or where the segment's closest
        point to the centre faces the arc (the only interior critical point)."""
        p = np.asarray(p, float).reshape(-1, 2)
        q = np.asarray(q, float).reshape(-1, 2)
        best = np.minimum(self.point_distances(p), self.point_distances(q))
        for x in (self.start, self.end):
            best = np.minimum(best, _point_segment_distances(x, p, q))
        d = q - p
        dd = (d * d).sum(axis=1)
        w = p - self.center
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            tf = np.where(dd > 0, -(w * d).sum(axis=1) / dd, -1.0)
        foot = w + np.clip(tf, 0.0, 1.0)[:, None] * d
        _, _, on = self._angles(foot)
        inner = (tf >= 0) & (tf <= 1) & on
        rf = np.linalg.norm(foot, axis=1)
        best = np.where(inner, np.minimum(best, np.abs(rf - self.radius)), best)
        # Crossings with the full circle: |w + t d|^2 = R^2.
        bq = (w * d).sum(axis=1)
        cq = (w * w).sum(axis=1) - self.radius**2
        disc = bq * bq - dd * cq
        ok = (disc >= 0) & (dd > 0)
        root = np.sqrt(np.where(ok, disc, 0.0))
        for sign in (-1.0, 1.0):
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                t = np.where(ok, (-bq + sign * root) / np.where(dd > 0, dd, 1.0), -1.0)
            hit = ok & (t >= 0) & (t <= 1)
            _, _, on_t = self._angles(w + np.clip(t, 0.0, 1.0)[:, None] * d)
            best = np.where(hit & on_t, 0.0, best)
        return np.asarray(best)

    def axis_range(self, k: int) -> tuple[float, float]:
        """Exact smallest and largest coordinate ``k`` along the arc."""
        amp = math.hypot(float(self.e1[k]), float(self.e2[k]))
        phase = math.atan2(float(self.e2[k]), float(self.e1[k]))
        vals = [float(self.start[k]), float(self.end[k])]
        for f, sign in ((phase, 1.0), (phase + math.pi, -1.0)):
            f = math.remainder(f, 2 * math.pi)
            if 0.0 <= f <= self.angle or 0.0 <= f + 2 * math.pi <= self.angle:
                vals.append(float(self.center[k]) + sign * self.radius * amp)
        return min(vals), max(vals)


def turn_angle(
    a: Sequence[float] | np.ndarray,
    v: Sequence[float] | np.ndarray,
    b: Sequence[float] | np.ndarray,
) -> float:
    """Heading change at ``v`` between legs a-v and v-b, radians (0 if a leg has no length)."""
    u = np.asarray(v, float) - np.asarray(a, float)
    w = np.asarray(b, float) - np.asarray(v, float)
    nu, nw = float(np.linalg.norm(u)), float(np.linalg.norm(w))
    if nu == 0.0 or nw == 0.0:
        return 0.0
    return math.acos(max(-1.0, min(1.0, float(u @ w) / (nu * nw))))


def tangent_lengths(path: Sequence[Sequence[float]], radius: float) -> list[float]:
    """Per vertex, the tangent length ``R tan(theta / 2)`` of its corner (0 at start and goal,
    inf for a full reversal): how far before the vertex the arc starts."""
    out = [0.0] * len(path)
    for i in range(1, len(path) - 1):
        theta = turn_angle(path[i - 1], path[i], path[i + 1])
        out[i] = math.inf if theta >= math.pi - 1e-12 else radius * math.tan(theta / 2.0)
    return out


def flyability(path: Sequence[Sequence[float]], radius: float, slack: float = CHECK_SLACK_M) -> str:
    """ "" if every leg is long enough for the arcs at both its ends (t_in + t_out <= length),
    else why not."""
    t = tangent_lengths(path, radius)
    for i in range(len(path) - 1):
        leg = math.dist(path[i], path[i + 1])
        if t[i] + t[i + 1] > leg + slack:
            return (
                f"leg {i} ({leg:.3g} m) is shorter than the turns at its ends need "
                f"({t[i]:.3g} + {t[i + 1]:.3g} m at turn radius {radius:g} m)"
            )
    return ""


def flown_pieces(
    path: Sequence[Sequence[float]], radius: float
) -> tuple[list[tuple[np.ndarray, np.ndarray]], list[Arc]]:
    """The flown path of a flyable polyline: every leg shortened by the tangent lengths at its
    ends (one entry per leg, in order) and one arc per corner that turns."""
    pts = [np.asarray(p, float) for p in path]
    t = tangent_lengths(path, radius)
    arcs: list[Arc] = []
    legs = []
    for i in range(len(pts) - 1):
        d = pts[i + 1] - pts[i]
        n = float(np.linalg.norm(d))
        u = d / n if n > 0 else d * 0.0
        legs.append((pts[i] + min(t[i], n) * u, pts[i + 1] - min(t[i + 1], n) * u))
    for i in range(1, len(pts) - 1):
        if t[i] == 0.0 or not math.isfinite(t[i]):
            continue
        u = pts[i] - pts[i - 1]
        u = u / float(np.linalg.norm(u))
        v = pts[i + 1] - pts[i]
        v = v / float(np.linalg.norm(v))
        perp = v - float(u @ v) * u
        pn = float(np.linalg.norm(perp))
        if pn == 0.0:
            continue
        n = perp / pn
        start = pts[i] - t[i] * u
        center = start + radius * n
        arcs.append(
            Arc(
                i,
                center,
                radius,
                -n,
                u,
                turn_angle(pts[i - 1], pts[i], pts[i + 1]),
                start,
                pts[i] + t[i] * v,
            )
        )
    return legs, arcs


def flown_length(path: Sequence[Sequence[float]], radius: float | None) -> float:
    """Length of the flown path: legs less their tangent lengths, plus the arcs."""
    if not radius:
        return path_length(path)
    t = tangent_lengths(path, radius)
    total = path_length(path) - 2.0 * sum(t)
    for i in range(1, len(path) - 1):
        total += radius * turn_angle(path[i - 1], path[i], path[i + 1])
    return total
