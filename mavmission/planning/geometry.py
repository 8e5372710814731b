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
    "PathCheck",
    "check_path",
    "path_cost",
    "path_length",
    "segment_point_distance",
    "segments_min_clearance",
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
    a: Sequence[float], b: Sequence[float], centers: np.ndarray, radii: np.ndarray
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
    slack: float = CHECK_SLACK_M,
) -> PathCheck:
    """Independent validity check of a polyline.

    Circles/spheres: every segment keeps its inflated radius from every centre. Polygons
    (2D): every segment keeps ``inflation`` from every *closed* polygon region (a segment
    inside a polygon has distance 0; with ``inflation`` 0 a segment may touch but not enter).
    Corridors: ``corridor_widths[k]`` from every segment of polyline k. ``workspace``: every
    vertex inside the ring and every segment at least ``inflation`` from its edges (and never
    across one). Exact closest-point computations, no sampling.
    """
    if len(path) < 2:
        return PathCheck(False, "a path needs at least a start and a goal")
    poly = _Edges.of_rings(polygons)
    corr = _Edges.of_polylines(corridors, corridor_widths)
    ring = _Edges.of_rings([workspace]) if workspace is not None else None
    best = math.inf
    for i, (a, b) in enumerate(itertools.pairwise(path)):
        for p in (a, b):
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
    return PathCheck(True, clearance=best)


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
        with np.errstate(divide="ignore", invalid="ignore"):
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
        with np.errstate(divide="ignore", invalid="ignore"):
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
    with np.errstate(divide="ignore", invalid="ignore"):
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
