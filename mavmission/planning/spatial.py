"""Fast exact collision queries for discs (2D) and balls (3D) with numpy.

The planners ask millions of "is this segment free?" questions. :class:`Obstacles` answers
them without a Python loop over obstacles: single segments use an x-sorted index (only
obstacles whose x-extent overlaps the segment are looked at), batches from one point use an
angular sweep (2D) so that only obstacles whose shadow contains a target are tested.
Everything is exact (closest-point distance against the planning radius); the independent
checker in :mod:`mavmission.planning.geometry` has the last word anyway.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np

from mavmission.planning.problem import PLANNING_MARGIN_M, Problem

PointLike = Sequence[float] | np.ndarray[Any, Any]

__all__ = ["FreeSpace", "Obstacles", "PointLike", "box_exit_distance", "halfplane_exit_distance"]

TWO_PI = 2.0 * math.pi


class FreeSpace(Protocol):
    """What the local optimisation needs of a world: exact segment queries and a box."""

    search_lo: np.ndarray
    search_hi: np.ndarray

    def segment_free(self, a: PointLike, b: PointLike) -> bool: ...

    def segments_free(self, a: np.ndarray, b: np.ndarray) -> np.ndarray: ...

    def path_free(self, pts: Sequence[np.ndarray]) -> bool: ...


class Obstacles:
    """Inflated obstacles plus workspace limits, with the planning margin applied."""

    def __init__(
        self,
        centers: np.ndarray,
        radii: np.ndarray,
        *,
        halfplanes: tuple[np.ndarray, np.ndarray] | None,
        search_box: tuple[np.ndarray, np.ndarray],
        margin: float = PLANNING_MARGIN_M,
    ) -> None:
        """``halfplanes`` (A, b): the workspace is {x: A x <= b} (None = unbounded)."""
        self.dim = int(np.asarray(search_box[0]).shape[0])
        centers = np.asarray(centers, dtype=float).reshape(-1, self.dim)
        radii = np.asarray(radii, dtype=float).reshape(-1)
        self.n = len(radii)
        self.margin = margin
        order = np.argsort(centers[:, 0], kind="stable") if self.n else np.zeros(0, int)
        #: Obstacles sorted by x (``ids`` maps back to the caller's indices).
        self.ids = order
        self.c = centers[order]
        self.r = radii[order] + margin
        self.r2 = self.r**2
        self.xs = self.c[:, 0].copy()
        self.rmax = float(self.r.max()) if self.n else 0.0
        self.A: np.ndarray | None = None
        self.b: np.ndarray | None = None
        if halfplanes is not None and len(halfplanes[1]):
            a_mat = np.asarray(halfplanes[0], float)
            norms = np.linalg.norm(a_mat, axis=1)
            self.A = a_mat / norms[:, None]
            # No margin on the bounds: a vertex on the boundary is valid (closed box).
            self.b = np.asarray(halfplanes[1], float) / norms
        self._dirs: dict[tuple[int, float], tuple[np.ndarray, np.ndarray]] = {}
        #: Box that bounds rays and the search grid even when the map has no bounds.
        self.search_lo = np.asarray(search_box[0], float)
        self.search_hi = np.asarray(search_box[1], float)

    @classmethod
    def from_problem(cls, problem: Problem, margin: float = PLANNING_MARGIN_M) -> Obstacles:
        centers = np.asarray(problem.centers, dtype=float).reshape(-1, problem.dim)
        radii = np.asarray(problem.radii, dtype=float).reshape(-1)
        lo, hi = _workspace(problem)
        half = None
        if lo is not None and hi is not None:
            rows, rhs = [], []
            for k in range(problem.dim):
                e = np.zeros(problem.dim)
                e[k] = 1.0
                if np.isfinite(hi[k]):
                    rows.append(e)
                    rhs.append(hi[k])
                if np.isfinite(lo[k]):
                    rows.append(-e)
                    rhs.append(-lo[k])
            half = (np.array(rows), np.array(rhs))
        slo, shi = _search_box(problem, centers, radii)
        return cls(
            centers, radii, halfplanes=half, search_box=(slo + margin, shi - margin), margin=margin
        )

    # ------------------------------------------------------------------ points

    def point_ok(self, p: PointLike) -> bool:
        """Whether ``p`` is inside the workspace and outside every obstacle (with margin)."""
        pv = np.asarray(p, float)
        if not self.in_box(pv):
            return False
        if not self.n:
            return True
        lo, hi = np.searchsorted(self.xs, [pv[0] - self.rmax, pv[0] + self.rmax])
        if lo == hi:
            return True
        d2 = ((self.c[lo:hi] - pv) ** 2).sum(axis=1)
        return bool(np.all(d2 >= self.r2[lo:hi]))

    def points_ok(self, pts: np.ndarray) -> np.ndarray:
        """Vectorised :meth:`point_ok` for an (M, dim) array."""
        pts = np.asarray(pts, float).reshape(-1, self.dim)
        ok = self.in_box_many(pts)
        if not self.n or not len(pts):
            return ok
        from scipy.spatial import cKDTree

        tree = cKDTree(self.c)
        hits = tree.query_ball_point(pts, self.rmax)
        for k, cand in enumerate(hits):
            if ok[k] and cand:
                idx = np.asarray(cand)
                d2 = ((self.c[idx] - pts[k]) ** 2).sum(axis=1)
                if np.any(d2 < self.r2[idx]):
                    ok[k] = False
        return ok

    def in_box(self, p: np.ndarray) -> bool:
        if self.A is None or self.b is None:
            return True
        return bool(np.all(self.A @ p <= self.b))

    def in_box_many(self, pts: np.ndarray) -> np.ndarray:
        if self.A is None or self.b is None:
            return np.ones(len(pts), bool)
        return np.asarray(np.all(pts @ self.A.T <= self.b, axis=1))

    def containing(self, p: PointLike) -> list[int]:
        """Problem indices of obstacles whose (unmargined) interior contains ``p``."""
        if not self.n:
            return []
        pv = np.asarray(p, float)
        d = np.sqrt(((self.c - pv) ** 2).sum(axis=1))
        inside = np.nonzero(d < self.r - self.margin)[0]
        return sorted(int(self.ids[i]) for i in inside)

    # ------------------------------------------------------------------ segments

    def segment_free(self, a: PointLike, b: PointLike) -> bool:
        """Exact: the closed segment a-b keeps the planning radius from every obstacle."""
        av = np.asarray(a, float)
        bv = np.asarray(b, float)
        if not (self.in_box(av) and self.in_box(bv)):
            return False
        if not self.n:
            return True
        x0, x1 = (av[0], bv[0]) if av[0] <= bv[0] else (bv[0], av[0])
        lo, hi = np.searchsorted(self.xs, [x0 - self.rmax, x1 + self.rmax])
        if lo == hi:
            return True
        c = self.c[lo:hi]
        r2 = self.r2[lo:hi]
        d = bv - av
        # Cheap bounding-box filter on the remaining axes first.
        for ax in range(1, self.dim):
            y0, y1 = (av[ax], bv[ax]) if av[ax] <= bv[ax] else (bv[ax], av[ax])
            keep = (c[:, ax] >= y0 - self.rmax) & (c[:, ax] <= y1 + self.rmax)
            if not keep.all():
                c = c[keep]
                r2 = r2[keep]
        if not len(r2):
            return True
        dd = float(d @ d)
        rel = c - av
        if dd == 0.0:
            dist2 = (rel**2).sum(axis=1)
        else:
            t = np.clip(rel @ d / dd, 0.0, 1.0)
            dist2 = ((rel - t[:, None] * d) ** 2).sum(axis=1)
        return bool(np.all(dist2 >= r2))

    def first_blocker(self, a: PointLike, b: PointLike) -> int:
        """Sorted-array index of the obstacle nearest ``a`` that blocks a-b, or -1."""
        av = np.asarray(a, float)
        bv = np.asarray(b, float)
        if not self.n:
            return -1
        d = bv - av
        dd = float(d @ d)
        rel = self.c - av
        t = np.zeros(self.n) if dd == 0.0 else np.clip(rel @ d / dd, 0.0, 1.0)
        dist2 = ((rel - t[:, None] * d) ** 2).sum(axis=1)
        bad = np.nonzero(dist2 < self.r2)[0]
        if not len(bad):
            return -1
        return int(bad[np.argmin(t[bad])])

    def blockers(self, a: PointLike, b: PointLike) -> np.ndarray:
        """Sorted-array indices of every obstacle that blocks a-b."""
        av = np.asarray(a, float)
        bv = np.asarray(b, float)
        if not self.n:
            return np.zeros(0, int)
        d = bv - av
        dd = float(d @ d)
        rel = self.c - av
        t = np.zeros(self.n) if dd == 0.0 else np.clip(rel @ d / dd, 0.0, 1.0)
        dist2 = ((rel - t[:, None] * d) ** 2).sum(axis=1)
        return np.nonzero(dist2 < self.r2)[0]

    def segments_free(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Vectorised :meth:`segment_free` for (M, dim) arrays of nearby segments."""
        a = np.asarray(a, float).reshape(-1, self.dim)
        b = np.asarray(b, float).reshape(-1, self.dim)
        ok: np.ndarray = self.in_box_many(a) & self.in_box_many(b)
        if not self.n or not len(a):
            return ok
        lo = np.minimum(a.min(axis=0), b.min(axis=0)) - self.rmax
        hi = np.maximum(a.max(axis=0), b.max(axis=0)) + self.rmax
        i0, i1 = np.searchsorted(self.xs, [lo[0], hi[0]])
        if i0 == i1:
            return ok
        c = self.c[i0:i1]
        r2 = self.r2[i0:i1]
        keep = np.all((c[:, 1:] >= lo[1:]) & (c[:, 1:] <= hi[1:]), axis=1)
        c, r2 = c[keep], r2[keep]
        if not len(r2):
            return ok
        d = b - a  # (M, dim)
        dd = (d**2).sum(axis=1)
        rel = c[None, :, :] - a[:, None, :]  # (M, m, dim)
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            t = np.clip((rel * d[:, None, :]).sum(axis=2) / dd[:, None], 0.0, 1.0)
        t = np.where(dd[:, None] > 0, t, 0.0)
        dist2 = ((rel - t[:, :, None] * d[:, None, :]) ** 2).sum(axis=2)
        return np.asarray(ok & np.all(dist2 >= r2[None, :], axis=1))

    def path_free(self, pts: Sequence[PointLike]) -> bool:
        return all(self.segment_free(pts[i], pts[i + 1]) for i in range(len(pts) - 1))

    def visible_from(self, q: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """Exact: which targets the point ``q`` sees (segment q-target free). 2D sweep.

        For each disc only the targets inside its angular shadow (a contiguous run of the
        angle-sorted targets) are tested, so the work is about targets x depth, not x N.
        """
        targets = np.asarray(targets, float).reshape(-1, self.dim)
        m = len(targets)
        ok = self.in_box_many(targets)
        if not self.in_box(q):
            return np.zeros(m, bool)
        if not self.n or not m:
            return ok
        if self.dim != 2:
            for k in range(m):
                if ok[k]:
                    ok[k] = self.segment_free(q, targets[k])
            return ok
        rel_t = targets - q
        rho = np.hypot(rel_t[:, 0], rel_t[:, 1])
        phi = np.mod(np.arctan2(rel_t[:, 1], rel_t[:, 0]), TWO_PI)
        order = np.argsort(phi, kind="stable")
        phis = phi[order]
        rel = self.c - q
        d = np.hypot(rel[:, 0], rel[:, 1])
        if np.any(d < self.r):
            return np.zeros(m, bool)
        near = d - self.r < rho.max()
        idx = np.nonzero(near)[0]
        if not len(idx):
            return ok
        dd = d[idx]
        theta = np.mod(np.arctan2(rel[idx, 1], rel[idx, 0]), TWO_PI)
        alpha = np.arcsin(np.minimum(1.0, self.r[idx] / dd))
        lo_a = theta - alpha
        hi_a = theta + alpha
        # Split wrapping intervals into two.
        segs_lo = [lo_a, np.where(lo_a < 0, lo_a + TWO_PI, 1e9)]
        segs_hi = [hi_a, np.where(lo_a < 0, TWO_PI + 1.0, -1.0)]
        wrap_hi = hi_a > TWO_PI
        segs_lo.append(np.where(wrap_hi, -1.0, 1e9))
        segs_hi.append(np.where(wrap_hi, hi_a - TWO_PI, -1.0))
        blocked = np.zeros(m, bool)
        for slo, shi in zip(segs_lo, segs_hi, strict=True):
            i0 = np.searchsorted(phis, slo, side="left")
            i1 = np.searchsorted(phis, shi, side="right")
            cnt = np.maximum(0, i1 - i0)
            total = int(cnt.sum())
            if total == 0:
                continue
            disc = np.repeat(idx, cnt)
            starts = np.repeat(i0, cnt)
            offs = np.arange(total) - np.repeat(np.cumsum(cnt) - cnt, cnt)
            tgt = order[starts + offs]
            # exact segment q->target vs disc
            rt = rel_t[tgt]
            cc = rel[disc]
            r2t = (rt**2).sum(axis=1)
            with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
                t = np.clip((cc * rt).sum(axis=1) / r2t, 0.0, 1.0)
            t = np.where(r2t > 0, t, 0.0)
            dist2 = ((cc - t[:, None] * rt) ** 2).sum(axis=1)
            hit = dist2 < self.r2[disc]
            blocked[tgt[hit]] = True
        return ok & ~blocked

    def path_gaps(self, path: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """Per obstacle: clearance to the polyline (negative inside), and the arc length
        along the polyline of its nearest point. 2D or 3D, O(N x segments)."""
        best = np.full(self.n, np.inf)
        pos = np.zeros(self.n)
        run = 0.0
        for a, b in itertools.pairwise(path):
            d = b - a
            dd = float(d @ d)
            rel = self.c - a
            t = np.clip(rel @ d / dd, 0.0, 1.0) if dd > 0 else np.zeros(self.n)
            off = rel - t[:, None] * d
            dist = (np.hypot(*off.T) if self.dim == 2 else np.linalg.norm(off, axis=1)) - self.r
            closer = dist < best
            best = np.where(closer, dist, best)
            pos = np.where(closer, run + t * math.sqrt(dd), pos)
            run += math.sqrt(dd)
        return best, pos

    # ------------------------------------------------------------------ rays

    def fan(self, q: np.ndarray, k: int, phase: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Free distance along ``k`` equally spaced rays from ``q`` (2D), exact per ray.

        Returns (angles, free distances); rays end at the first obstacle or at the search box.
        """
        step = TWO_PI / k
        key = (k, phase)
        cached = self._dirs.get(key)
        if cached is None:
            ang = phase + step * np.arange(k)
            cached = (ang, np.stack([np.cos(ang), np.sin(ang)], axis=1))
            if len(self._dirs) > 64:
                self._dirs.clear()
            self._dirs[key] = cached
        ang, dirs = cached
        if self.A is not None and self.b is not None:
            free = halfplane_exit_distance(q, dirs, self.A, self.b)
            free = np.minimum(free, 4.0 * float(np.max(self.search_hi - self.search_lo)))
        else:
            free = box_exit_distance(q, dirs, self.search_lo, self.search_hi)
        if not self.n:
            return ang, free
        rel = self.c - q
        d = np.hypot(rel[:, 0], rel[:, 1])
        if np.any(d < self.r):
            return ang, np.zeros(k)
        near = d - self.r < free.max()
        idx = np.nonzero(near)[0]
        if not len(idx):
            return ang, free
        dd = d[idx]
        theta = np.arctan2(rel[idx, 1], rel[idx, 0])
        alpha = np.arcsin(np.minimum(1.0, self.r[idx] / dd))
        i0 = np.ceil((theta - alpha - phase) / step).astype(np.int64)
        i1 = np.floor((theta + alpha - phase) / step).astype(np.int64)
        cnt = np.maximum(0, i1 - i0 + 1)
        total = int(cnt.sum())
        if total == 0:
            return ang, free
        disc = np.repeat(np.arange(len(idx)), cnt)
        offs = np.arange(total) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        ray = np.repeat(i0, cnt) + offs
        psi = phase + ray * step - theta[disc]
        dj = dd[disc]
        s = dj * np.sin(psi)
        rr = self.r[idx][disc]
        hitd = dj * np.cos(psi) - np.sqrt(np.maximum(0.0, rr * rr - s * s))
        np.minimum.at(free, np.mod(ray, k), np.maximum(hitd, 0.0))
        return ang, free

    def fans(self, qs: np.ndarray, k: int, phase: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`fan` for many points at once: (directions (k, 2), free (m, k))."""
        qs = np.asarray(qs, float).reshape(-1, 2)
        m = len(qs)
        step = TWO_PI / k
        ang = phase + step * np.arange(k)
        dirs = np.stack([np.cos(ang), np.sin(ang)], axis=1)
        if self.A is not None and self.b is not None:
            speed = dirs @ self.A.T  # (k, h)
            slack = self.b[None, :] - qs @ self.A.T  # (m, h)
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                tt = np.where(speed[None, :, :] > 0, slack[:, None, :] / speed[None, :, :], np.inf)
            free = np.maximum(0.0, tt.min(axis=2))
            free = np.minimum(free, 4.0 * float(np.max(self.search_hi - self.search_lo)))
        else:
            free = np.stack(
                [box_exit_distance(q, dirs, self.search_lo, self.search_hi) for q in qs]
            )
        if not self.n or not m:
            return dirs, free
        rel = self.c[None, :, :] - qs[:, None, :]  # (m, n, 2)
        d = np.hypot(rel[..., 0], rel[..., 1])
        inside = np.any(d < self.r[None, :], axis=1)
        free[inside] = 0.0
        near = (d - self.r[None, :] < free.max(axis=1)[:, None]) & ~inside[:, None]
        qi, di = np.nonzero(near)
        if not len(qi):
            return dirs, free
        dd = d[qi, di]
        gap = dd - self.r[di]
        flat = free.reshape(-1)
        # Near discs first; a farther disc is then skipped when no ray of its anchor reaches
        # it any more, or when every ray of its shadow already stops before the disc's
        # nearest point (both exact: no ray can get shorter).
        reach = float(free.max()) if free.size else 0.0
        edges = [0.0, 0.08 * reach, 0.25 * reach, math.inf]
        for band in range(3):
            sel = np.nonzero((gap >= edges[band]) & (gap < edges[band + 1]))[0]
            if band and len(sel):
                sel = sel[gap[sel] < free.max(axis=1)[qi[sel]]]
            if not len(sel):
                continue
            q_, j_, dj_ = qi[sel], di[sel], dd[sel]
            theta = np.arctan2(rel[q_, j_, 1], rel[q_, j_, 0])
            rr_ = self.r[j_]
            alpha = np.arcsin(np.minimum(1.0, rr_ / dj_))
            i0 = np.ceil((theta - alpha - phase) / step).astype(np.int64)
            i1 = np.floor((theta + alpha - phase) / step).astype(np.int64)
            cnt = np.maximum(0, i1 - i0 + 1)
            ok = cnt > 0
            if band:
                ok[ok] = _may_cut(free, q_[ok], i0[ok], cnt[ok], gap[sel][ok])
            if not ok.all():
                q_, dj_, rr_, theta, i0, cnt = (
                    q_[ok],
                    dj_[ok],
                    rr_[ok],
                    theta[ok],
                    i0[ok],
                    cnt[ok],
                )
            if not len(q_):
                continue
            total = int(cnt.sum())
            pair = np.repeat(np.arange(len(q_)), cnt)
            offs = np.arange(total) - np.repeat(np.cumsum(cnt) - cnt, cnt)
            ray = i0[pair] + offs
            psi = phase + ray * step - theta[pair]
            dj = dj_[pair]
            sn = dj * np.sin(psi)
            rr = rr_[pair]
            hitd = dj * np.cos(psi) - np.sqrt(np.maximum(0.0, rr * rr - sn * sn))
            np.minimum.at(flat, q_[pair] * k + np.mod(ray, k), np.maximum(hitd, 0.0))
        return dirs, flat.reshape(m, k)


def _may_cut(
    free: np.ndarray, row: np.ndarray, i0: np.ndarray, cnt: np.ndarray, gap: np.ndarray
) -> np.ndarray:
    """Whether some ray in ``row``'s rays ``i0 .. i0 + cnt - 1`` (wrapping) reaches ``gap``.

    Conservative (never False when a ray does reach): maxima over blocks of 8 rays; a shadow
    that spans more than two blocks is always kept.
    """
    m, k = free.shape
    blk = 8
    if k % blk == 0:
        once = free.reshape(m, -1, blk).max(axis=2)
        bmax = np.concatenate([once, once], axis=1)
    else:
        doubled = np.concatenate([free, free], axis=1)
        pad = (-doubled.shape[1]) % blk
        doubled = np.concatenate([doubled, np.full((m, pad), np.inf)], axis=1)
        bmax = doubled.reshape(m, -1, blk).max(axis=2)
    s0 = np.mod(i0, k)
    b0 = s0 // blk
    b1 = (s0 + np.minimum(cnt, k) - 1) // blk
    reach = np.maximum(bmax[row, b0], bmax[row, b1])
    return np.asarray((b1 - b0 > 1) | (reach > gap))


def box_exit_distance(
    q: np.ndarray, dirs: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> np.ndarray:
    """Distance from ``q`` (one point, or one per direction) along each unit direction to
    the boundary of the box."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        tpos = np.where(dirs > 0, (hi - q) / dirs, np.inf)
        tneg = np.where(dirs < 0, (lo - q) / dirs, np.inf)
    return np.asarray(np.maximum(0.0, np.minimum(tpos, tneg).min(axis=1)))


def halfplane_exit_distance(
    q: np.ndarray, dirs: np.ndarray, a_mat: np.ndarray, b: np.ndarray
) -> np.ndarray:
    """Distance from ``q`` along each direction until it leaves {x: A x <= b}."""
    speed = dirs @ a_mat.T  # (k, m)
    slack = b - a_mat @ q  # (m,)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        t = np.where(speed > 0, slack[None, :] / speed, np.inf)
    return np.asarray(np.maximum(0.0, t.min(axis=1)))


def _workspace(problem: Problem) -> tuple[np.ndarray | None, np.ndarray | None]:
    dim = problem.dim
    lo = np.full(dim, -np.inf)
    hi = np.full(dim, np.inf)
    bounded = False
    if problem.bounds is not None:
        lo = np.maximum(lo, np.asarray(problem.bounds[0], float))
        hi = np.minimum(hi, np.asarray(problem.bounds[1], float))
        bounded = True
    if problem.z_limits is not None and dim == 3:
        lo[2] = max(lo[2], problem.z_limits[0])
        hi[2] = min(hi[2], problem.z_limits[1])
        bounded = True
    if not bounded:
        return None, None
    return lo, hi


def _search_box(
    problem: Problem, centers: np.ndarray, radii: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """A finite box containing everything that matters, for rays when the map is unbounded."""
    pts = [np.asarray(problem.start, float), np.asarray(problem.goal, float)]
    lo = np.minimum(pts[0], pts[1])
    hi = np.maximum(pts[0], pts[1])
    if len(radii):
        lo = np.minimum(lo, (centers - radii[:, None]).min(axis=0))
        hi = np.maximum(hi, (centers + radii[:, None]).max(axis=0))
    pad = 0.1 * float(np.max(hi - lo)) + 1.0
    lo = lo - pad
    hi = hi + pad
    wlo, whi = _workspace(problem)
    if wlo is not None and whi is not None:
        lo = np.where(np.isfinite(wlo), np.maximum(lo, wlo), lo)
        hi = np.where(np.isfinite(whi), np.minimum(hi, whi), hi)
    return lo, hi
