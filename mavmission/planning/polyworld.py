"""The polygon world for the planners: capsules that block, discs that paths bend around.

An inflated polygon (exact Minkowski sum with a disc of radius r) is its interior plus a
*capsule* (a segment grown by r) per edge. A path that starts outside a polygon can only get
inside by crossing an edge, i.e. by passing through a capsule, so for paths grown from the
start or the goal the capsules are all the collision geometry needed: circles are capsules
of zero length, corridor segments capsules of their half-width, the workspace ring's edges
capsules of r (its outside is reached only across them). The interior never needs a test.

Locally shortest and locally cheapest legs are tangent to the rounded corners, i.e. to the
discs of radius r at *convex* polygon vertices (tangent points inside the vertex's normal
cone), to the circles, to the discs at corridor points and at the ring's reflex vertices.
Those are the ``discs``.

Every query is one vectorised grid walk (Amanatides-Woo) over many rays at once: a ray
visits the cells it crosses in order, and only the capsules registered in those cells are
tested, exactly (closest-point distance against the capsule radius). It stops at the first
hit, so a blocked ray costs a few cells whatever the map size.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from mavmission.planning.neighbours import ranges
from mavmission.planning.problem import PLANNING_MARGIN_M, Problem

Vec = np.ndarray[Any, Any]

__all__ = ["LB_SHRINK", "CellIndex", "PolyWorld"]

#: The lower bound and the no-path proofs use obstacles shrunk by this much (metres), so that
#: rounding can only weaken a bound or withhold a proof, never fake one.
LB_SHRINK = 1e-7
#: The smallest capsule radius in the bound (metres): see ``PolyWorld.rho_lb``.
LB_FLOOR = 1e-9
#: Capsules are registered in the grid this much wider, so that queries may ask about a
#: neighbourhood of up to this size (metres) around a path.
REGISTER_PAD = 1.0
#: Extra radius (metres) of a capsule's bounding disc in the quick rejection test.
BOUND_SLACK = 1e-6
#: Segments whose bounding box covers at most this many grid cells are checked densely.
DENSE_CELLS = 48
#: The grid walk of :meth:`PolyWorld.free_length` takes at most this many cells per round.
WALK_CELLS = 8
#: :meth:`PolyWorld.free_length` walks at most this many rays at once (memory: a round holds
#: a row per ray, cell and capsule).
RAY_CHUNK = 8192
#: Up to this many rays, :meth:`PolyWorld.free_length` steps through the grid in plain Python.
SCALAR_RAYS = 16


class CellIndex:
    """Capsules per grid cell: cell c holds ``items[starts[c] : starts[c + 1]]``."""

    def __init__(self, starts: Vec, items: Vec) -> None:
        self.starts = starts
        self.items = items
        #: Per cell, whether it holds any capsule (a list: read one cell at a time).
        self.occupied: list[bool] = (np.diff(starts) > 0).tolist()


class PolyWorld:
    """Capsules (blockers), discs (tangent targets), groups (obstacles as the user wrote them)."""

    def __init__(self, problem: Problem, margin: float = PLANNING_MARGIN_M) -> None:
        r = float(problem.inflation)
        self.margin = margin
        pa: list[Vec] = []
        pb: list[Vec] = []
        prad: list[Vec] = []
        pgrp: list[Vec] = []
        dc: list[Vec] = []
        drad: list[Vec] = []
        dphi: list[Vec] = []
        dspan: list[Vec] = []
        dgrp: list[Vec] = []
        labels: list[str] = []
        g = 0
        centers = np.asarray(problem.centers, float).reshape(-1, 2)
        radii = np.asarray(problem.radii, float).reshape(-1)
        for k in range(len(radii)):
            c = centers[k : k + 1]
            pa.append(c)
            pb.append(c)
            prad.append(radii[k : k + 1])
            pgrp.append(np.array([g]))
            dc.append(c)
            drad.append(radii[k : k + 1])
            dphi.append(np.zeros(1))
            dspan.append(np.full(1, 2 * math.pi))
            dgrp.append(np.array([g]))
            labels.append(problem.label(k))
            g += 1
        if len(problem.polygons):
            # All polygons in one pass, group g + k each.
            rings = [np.asarray(poly, float).reshape(-1, 2) for poly in problem.polygons]
            self._rings(rings, r, g, pa, pb, prad, pgrp, dc, drad, dphi, dspan, dgrp, True)
            for k in range(len(rings)):
                labels.append(
                    problem.polygon_labels[k] if k < len(problem.polygon_labels) else f"polygon {k}"
                )
            g += len(rings)
        for k, line in enumerate(problem.corridors):
            v = np.asarray(line, float).reshape(-1, 2)
            w = float(problem.corridor_widths[k])
            if len(v) == 1:
                v = np.vstack([v, v])
            pa.append(v[:-1])
            pb.append(v[1:])
            prad.append(np.full(len(v) - 1, w))
            pgrp.append(np.full(len(v) - 1, g))
            dc.append(v)
            drad.append(np.full(len(v), w))
            dphi.append(np.zeros(len(v)))
            dspan.append(np.full(len(v), 2 * math.pi))
            dgrp.append(np.full(len(v), g))
            labels.append(
                problem.corridor_labels[k] if k < len(problem.corridor_labels) else f"corridor {k}"
            )
            g += 1
        self.ring_group = -1
        if problem.workspace is not None:
            v = np.asarray(problem.workspace, float).reshape(-1, 2)
            self._rings([v], r, g, pa, pb, prad, pgrp, dc, drad, dphi, dspan, dgrp, False)
            labels.append("the workspace boundary (bounds.polygon)")
            self.ring_group = g
            g += 1
        self.groups = g
        self.labels = labels

        def cat(parts: list[Vec], shape: tuple[int, ...], dtype: Any = float) -> Vec:
            return np.concatenate(parts) if parts else np.zeros(shape, dtype)

        #: Capsules: segment a-b, base radius (inflated, no margin), owning group.
        self.a = cat(pa, (0, 2))
        self.b = cat(pb, (0, 2))
        self.base = cat(prad, (0,))
        self.group = cat(pgrp, (0,), int)
        seg = self.b - self.a
        self.length = np.hypot(seg[:, 0], seg[:, 1])
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            self.e = np.where(
                self.length[:, None] > 0, seg / self.length[:, None], np.array([1.0, 0.0])
            )
        self.rho = self.base + margin
        #: Bounding disc of each capsule (with the planning radius), for quick rejections;
        #: a hair wider, so that rounding can never reject a capsule that cuts.
        self.mid = 0.5 * (self.a + self.b)
        self.half = 0.5 * self.length + BOUND_SLACK
        self.reach = self.half + self.rho
        # At least a hair: with zero inflation a path may touch an edge but never cross it,
        # and a crossing must still block (distance 0 < rho).
        self.rho_lb = np.maximum(self.base - LB_SHRINK, LB_FLOOR)
        #: Discs: centre, base radius, normal cone (start angle, ccw span), owning group.
        self.dc = cat(dc, (0, 2))
        self.dr = cat(drad, (0,))
        self.dphi = cat(dphi, (0,))
        self.dspan = cat(dspan, (0,))
        self.dgroup = cat(dgrp, (0,), int)
        self.n = len(self.base)
        self.nd = len(self.dr)
        # Workspace: box (no margin, a vertex on it is valid) and the search box.
        lo = np.minimum(problem.start, problem.goal).astype(float)
        hi = np.maximum(problem.start, problem.goal).astype(float)
        if self.n:
            lo = np.minimum(lo, np.minimum(self.a, self.b).min(axis=0) - self.base.max())
            hi = np.maximum(hi, np.maximum(self.a, self.b).max(axis=0) + self.base.max())
        pad = 0.05 * float(np.max(hi - lo)) + 1.0
        lo, hi = lo - pad, hi + pad
        self.box: tuple[Vec, Vec] | None = None
        if problem.bounds is not None:
            blo = np.asarray(problem.bounds[0], float)
            bhi = np.asarray(problem.bounds[1], float)
            self.box = (blo, bhi)
            lo, hi = np.maximum(lo, blo), np.minimum(hi, bhi)
        self.search_lo = lo
        self.search_hi = hi
        self._build_grid()

    @staticmethod
    def _rings(
        rings: list[Vec],
        r: float,
        g0: int,
        pa: list[Vec],
        pb: list[Vec],
        prad: list[Vec],
        pgrp: list[Vec],
        dc: list[Vec],
        drad: list[Vec],
        dphi: list[Vec],
        dspan: list[Vec],
        dgrp: list[Vec],
        outside: bool,
    ) -> None:
        """Capsules for closed CCW rings' edges (ring k is group ``g0 + k``); discs at the
        corners the free space wraps (convex vertices of a polygon obstacle, reflex vertices
        of the workspace ring). All rings in one pass, their vertices back to back."""
        sizes = np.array([len(v) for v in rings])
        v = np.concatenate(rings)
        first = np.repeat(np.cumsum(sizes) - sizes, sizes)
        pos = np.arange(len(v)) - first
        nxt = v[first + (pos + 1) % np.repeat(sizes, sizes)]
        prv = v[first + (pos - 1) % np.repeat(sizes, sizes)]
        g = g0 + np.repeat(np.arange(len(rings)), sizes)
        pa.append(v)
        pb.append(nxt)
        prad.append(np.full(len(v), r))
        pgrp.append(g)
        e_in = v - prv
        e_out = nxt - v
        cross = e_in[:, 0] * e_out[:, 1] - e_in[:, 1] * e_out[:, 0]
        # Outward normals of a CCW ring: (dy, -dx). For the free space inside a ring, the
        # obstacle is outside: its outward normals point inwards.
        sgn = 1.0 if outside else -1.0
        n_in = sgn * np.stack([e_in[:, 1], -e_in[:, 0]], axis=1)
        n_out = sgn * np.stack([e_out[:, 1], -e_out[:, 0]], axis=1)
        corner = cross > 1e-12 if outside else cross < -1e-12
        if not corner.any():
            return
        a1 = np.arctan2(n_in[:, 1], n_in[:, 0])
        a2 = np.arctan2(n_out[:, 1], n_out[:, 0])
        span = np.mod(a2 - a1, 2 * math.pi) if outside else np.mod(a1 - a2, 2 * math.pi)
        start = a1 if outside else a2
        k = np.nonzero(corner)[0]
        dc.append(v[k])
        drad.append(np.full(len(k), r))
        dphi.append(start[k])
        dspan.append(span[k])
        dgrp.append(g[k])

    # ------------------------------------------------------------------ grid

    def _build_grid(self) -> None:
        lo, hi = self.search_lo, self.search_hi
        size = float(np.max(hi - lo))
        if self.n:
            ext = np.hypot(*(self.b - self.a).T) + 2 * self.base
            cs = 2.0 * float(np.median(ext)) + 2 * REGISTER_PAD
        else:
            cs = size
        cs = float(np.clip(cs, size / 1024.0, max(size / 8.0, 1e-6)))
        self.cs = cs
        self.glo = lo - 1e-9
        self.nx = max(1, math.ceil((hi[0] - lo[0]) / cs) + 1)
        self.ny = max(1, math.ceil((hi[1] - lo[1]) / cs) + 1)
        if not self.n:
            self.cell_start = np.zeros(self.nx * self.ny + 1, int)
            self.cell_items = np.zeros(0, int)
            self.grid = CellIndex(self.cell_start, self.cell_items)
            return
        grow = self.rho[:, None] + REGISTER_PAD
        blo = np.minimum(self.a, self.b) - grow
        bhi = np.maximum(self.a, self.b) + grow
        i0 = np.clip(np.floor((blo - self.glo) / cs).astype(int), 0, [self.nx - 1, self.ny - 1])
        i1 = np.clip(np.floor((bhi - self.glo) / cs).astype(int), 0, [self.nx - 1, self.ny - 1])
        item, cx, cy = box_cells(i0, i1)
        cell = cx * self.ny + cy
        order = np.argsort(cell, kind="stable")
        self.cell_items = item[order]
        self.cell_start = np.searchsorted(cell[order], np.arange(self.nx * self.ny + 1))
        self.grid = CellIndex(self.cell_start, self.cell_items)

    # ------------------------------------------------------------------ rays

    def free_length(
        self,
        p: Vec,
        u: Vec,
        tmax: Vec | float,
        *,
        rho: Vec | None = None,
        index: CellIndex | None = None,
    ) -> Vec:
        """Exact free distance along each ray ``p + t u`` (unit ``u``), capped at ``tmax`` and
        at the workspace box: the first t within ``rho`` (default: planning radius) of a
        capsule; 0 when ``p`` itself is too close. ``index``: a sub-grid from :meth:`subgrid`
        (only its capsules count)."""
        p = np.asarray(p, float).reshape(-1, 2)
        u = np.asarray(u, float).reshape(-1, 2)
        m = len(p)
        if m > RAY_CHUNK:
            cap = np.broadcast_to(np.asarray(tmax, float), (m,))
            return np.concatenate(
                [
                    self.free_length(
                        p[k : k + RAY_CHUNK],
                        u[k : k + RAY_CHUNK],
                        cap[k : k + RAY_CHUNK],
                        rho=rho,
                        index=index,
                    )
                    for k in range(0, m, RAY_CHUNK)
                ]
            )
        best = np.broadcast_to(np.asarray(tmax, float), (m,)).copy()
        best = np.asarray(np.minimum(best, self._box_exit(p, u)))
        if not self.n or not m:
            return best
        rho_all = self.rho if rho is None else rho
        glo, cs = self.glo, self.cs
        cell = np.floor((p - glo) / cs).astype(int)
        inside = (cell[:, 0] >= 0) & (cell[:, 0] < self.nx) & (cell[:, 1] >= 0)
        inside &= cell[:, 1] < self.ny
        if not inside.all():
            # Outside the indexed area only the box can matter (no capsule reaches there);
            # rays starting out there are not used by the planners.
            best[~inside] = 0.0
        step = np.where(u > 0, 1, np.where(u < 0, -1, 0))
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            tdelta = np.where(step != 0, cs / np.abs(u), np.inf)
            bound = glo + (cell + (step > 0)) * cs
            tnext = np.where(step != 0, (bound - p) / u, np.inf)
        act = np.nonzero(inside & (best > 0))[0]
        ix, iy = cell[:, 0].copy(), cell[:, 1].copy()
        tnx, tny = tnext[:, 0].copy(), tnext[:, 1].copy()
        grid = self.grid if index is None else index
        starts, items = grid.starts, grid.items
        # The walk takes 1, 2, 4, ... cells per ray per round (at most WALK_CELLS): a round's
        # numpy calls cost more than its arithmetic, and most rays stop within a few cells.
        # Looking at cells past the first hit is exact: every capsule met is a true hit, and
        # the answer is the least.
        if m <= SCALAR_RAYS:
            return self._walk_few(p, u, best, act, cell, step, tdelta, tnext, rho_all, grid)
        per_round = 1
        t_in = np.zeros(m)  # where each ray enters the cell it is in
        while len(act):
            ray_parts, cid_parts = [], []
            walking = act
            for _ in range(per_round):
                ray_parts.append(walking)
                cid_parts.append(ix[walking] * self.ny + iy[walking])
                ex = tnx[walking] <= tny[walking]
                t_leave = np.minimum(tnx[walking], tny[walking])
                t_in[walking] = t_leave
                ax = walking[ex]
                ay = walking[~ex]
                ix[ax] += step[ax, 0]
                tnx[ax] += tdelta[ax, 0]
                iy[ay] += step[ay, 1]
                tny[ay] += tdelta[ay, 1]
                go = (t_leave < best[walking]) & (ix[walking] >= 0) & (ix[walking] < self.nx)
                go &= (iy[walking] >= 0) & (iy[walking] < self.ny)
                walking = walking[go]
                if not len(walking):
                    break
            cells_ray = np.concatenate(ray_parts)
            cid = np.concatenate(cid_parts)
            self._cut_rays(p, u, best, cells_ray, cid, rho_all, starts, items)
            # A ray still walking goes on only while its next cell starts before its best hit.
            act = walking[t_in[walking] < best[walking]]
            per_round = min(2 * per_round, WALK_CELLS)
        return best

    def _walk_few(
        self,
        p: Vec,
        u: Vec,
        best: Vec,
        act: Vec,
        cell: Vec,
        step: Vec,
        tdelta: Vec,
        tnext: Vec,
        rho_all: Vec,
        index: CellIndex,
    ) -> Vec:
        """:meth:`free_length`'s walk for a few rays: the same cells, stepped in plain Python
        (a numpy call per step costs more than the step), the capsules still in numpy."""
        ny, nx = self.ny, self.nx
        occupied = index.occupied
        ix, iy = cell[:, 0].tolist(), cell[:, 1].tolist()
        tnx, tny = tnext[:, 0].tolist(), tnext[:, 1].tolist()
        sx, sy = step[:, 0].tolist(), step[:, 1].tolist()
        dx, dy = tdelta[:, 0].tolist(), tdelta[:, 1].tolist()
        bound = best.tolist()
        walking = act.tolist()
        per_round = 1
        while walking:
            rays: list[int] = []
            cids: list[int] = []
            going: list[tuple[int, float]] = []
            for r in walking:
                x, y, tx, ty, b = ix[r], iy[r], tnx[r], tny[r], bound[r]
                alive = True
                t_leave = 0.0
                taken = 0
                # Empty cells are stepped over here and do not count towards the round: on
                # a sparse index (the bound's few active obstacles) a ray may cross many.
                while taken < per_round:
                    c = x * ny + y
                    if occupied[c]:
                        rays.append(r)
                        cids.append(c)
                        taken += 1
                    if tx <= ty:
                        t_leave = tx
                        x += sx[r]
                        tx += dx[r]
                    else:
                        t_leave = ty
                        y += sy[r]
                        ty += dy[r]
                    if not (t_leave < b and 0 <= x < nx and 0 <= y < ny):
                        alive = False
                        break
                ix[r], iy[r], tnx[r], tny[r] = x, y, tx, ty
                if alive:
                    going.append((r, t_leave))
            if rays and self._cut_rays(
                p, u, best, np.asarray(rays), np.asarray(cids), rho_all, index.starts, index.items
            ):
                bound = best.tolist()
            walking = [r for r, t in going if t < bound[r]]
            per_round = min(2 * per_round, WALK_CELLS)
        return best

    def _cut_rays(
        self,
        p: Vec,
        u: Vec,
        best: Vec,
        ray_of_cell: Vec,
        cid: Vec,
        rho_all: Vec,
        starts: Vec,
        items: Vec,
    ) -> bool:
        """Shorten ``best`` (in place) where a capsule of cell ``cid[k]`` cuts ray
        ``ray_of_cell[k]`` sooner; whether any ray was cut."""
        s0 = starts[cid]
        cnt = starts[cid + 1] - s0
        total = int(cnt.sum())
        if not total:
            return False
        ray = np.repeat(ray_of_cell, cnt)
        it = items[ranges(s0, s0 + cnt)]
        # Most pairs miss by far: test the capsule's bounding disc first (centre: the
        # segment's midpoint). A pair that fails cannot cut the ray before its best hit.
        reach = self.reach[it] if rho_all is self.rho else self.half[it] + rho_all[it]
        d = self.mid[it] - p[ray]
        ur = u[ray]
        along = d[:, 0] * ur[:, 0] + d[:, 1] * ur[:, 1]
        across = d[:, 1] * ur[:, 0] - d[:, 0] * ur[:, 1]
        near = (np.abs(across) < reach) & (along > -reach) & (along - reach < best[ray])
        if not near.any():
            return False
        ray, it = ray[near], it[near]
        lo, hi = _capsule_intervals(
            p[ray], u[ray], self.a[it], self.e[it], self.length[it], rho_all[it]
        )
        hit = (hi > 0) & (lo < best[ray])
        if not hit.any():
            return False
        np.minimum.at(best, ray[hit], np.maximum(lo[hit], 0.0))
        return True

    def subgrid(self, active: Vec) -> CellIndex:
        """The grid index restricted to the capsules where ``active`` is True."""
        keep = active[self.cell_items]
        counts = np.diff(self.cell_start)
        cell_of = np.repeat(np.arange(len(counts)), counts)
        kept = np.bincount(cell_of[keep], minlength=len(counts))
        starts = np.concatenate([[0], np.cumsum(kept)])
        return CellIndex(starts, self.cell_items[keep])

    def _in_cells(self, p: Vec, q: Vec, pad: float) -> Vec:
        """The capsules registered in the cells of the box around p-q grown by ``pad``
        (sorted, once each)."""
        lo = np.minimum(p, q) - pad
        hi = np.maximum(p, q) + pad
        c0 = np.clip(np.floor((lo - self.glo) / self.cs).astype(int), 0, None)
        c1 = np.minimum(np.floor((hi - self.glo) / self.cs).astype(int), [self.nx - 1, self.ny - 1])
        if np.any(c1 < c0):
            return np.zeros(0, int)
        _, gx, gy = box_cells(c0[None, :], c1[None, :])
        cid = gx * self.ny + gy
        return np.unique(self.cell_items[ranges(self.cell_start[cid], self.cell_start[cid + 1])])

    def hits(self, p: Vec, q: Vec, rho: Vec | None = None) -> Vec:
        """Capsule indices within ``rho`` (default: the planning radius) of any segment p-q."""
        p = np.asarray(p, float).reshape(-1, 2)
        q = np.asarray(q, float).reshape(-1, 2)
        if not self.n or not len(p):
            return np.zeros(0, int)
        rho_all = self.rho if rho is None else rho
        d = q - p
        ln = np.hypot(d[:, 0], d[:, 1])
        out: list[Vec] = []
        for k in range(len(p)):
            it = self._in_cells(p[k], q[k], REGISTER_PAD)
            if not len(it):
                continue
            if ln[k] > 0:
                dist = _seg_seg_distance(p[k], q[k], self.a[it], self.b[it])
            else:
                dist = _point_seg_distance(p[k], self.a[it], self.b[it])
            out.append(it[dist < rho_all[it]])
        return np.unique(np.concatenate(out)) if out else np.zeros(0, int)

    def near(self, pts: Vec, extra: float) -> Callable[[Vec, Vec], Vec]:
        """An exact :meth:`segments_free` for segments that stay within ``extra`` of the
        polyline ``pts`` (the local optimisation's moves of one vertex by at most
        ``extra``): only the capsules within reach of the polyline can block them, and
        those are found once."""
        pts = np.asarray(pts, float).reshape(-1, 2)
        found = [self._in_cells(p, q, extra) for p, q in itertools.pairwise(pts)]
        ids = np.unique(np.concatenate(found)) if found else np.zeros(0, int)
        if len(ids) and len(pts) > 1:
            # Keep those within reach of some leg of the polyline (a hair wider: rounding).
            reach = self.rho[ids] + extra + BOUND_SLACK
            close = np.zeros(len(ids), bool)
            for p, q in itertools.pairwise(pts):
                if np.any(p != q):
                    close |= _seg_seg_distance(p, q, self.a[ids], self.b[ids]) < reach
                else:
                    close |= _point_seg_distance(p, self.a[ids], self.b[ids]) < reach
            ids = ids[close]
        ca, cb, crho = self.a[ids], self.b[ids], self.rho[ids]

        def segments_free(a: Vec, b: Vec) -> Vec:
            a = np.asarray(a, float).reshape(-1, 2)
            b = np.asarray(b, float).reshape(-1, 2)
            ok = self.in_box_many(a) & self.in_box_many(b)
            if not len(ids) or not len(a):
                return ok
            row = np.repeat(np.arange(len(a)), len(ids))
            col = np.tile(np.arange(len(ids)), len(a))
            dist = _seg_seg_distance_rows(a[row], b[row], ca[col], cb[col])
            ok[row[dist < crho[col]]] = False
            return ok

        return segments_free

    # ------------------------------------------------------------------ segments

    def _box_exit(self, p: Vec, u: Vec) -> Vec:
        lo, hi = self.box if self.box is not None else (self.search_lo, self.search_hi)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            tpos = np.where(u > 0, (hi - p) / u, np.inf)
            tneg = np.where(u < 0, (lo - p) / u, np.inf)
        t = np.minimum(tpos, tneg).min(axis=1)
        inside = np.all((p >= lo) & (p <= hi), axis=1)
        return np.asarray(np.where(inside, np.maximum(t, 0.0) + 1e-12, 0.0))

    def in_box_many(self, pts: Vec) -> Vec:
        lo, hi = self.box if self.box is not None else (self.search_lo, self.search_hi)
        pts = np.asarray(pts, float).reshape(-1, 2)
        return np.asarray(np.all((pts >= lo) & (pts <= hi), axis=1))

    def segments_free(self, a: Vec, b: Vec) -> Vec:
        """Exact: which segments a[i]-b[i] keep the planning radius from every capsule and
        stay in the box (for segments reached from the start or the goal, see the module)."""
        a = np.asarray(a, float).reshape(-1, 2)
        b = np.asarray(b, float).reshape(-1, 2)
        d = b - a
        ln = np.hypot(d[:, 0], d[:, 1])
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            u = np.where(ln[:, None] > 0, d / ln[:, None], np.array([1.0, 0.0]))
        ok = self.in_box_many(a) & self.in_box_many(b)
        if not self.n or not len(a):
            return ok
        # Short segments: one dense pass over the capsules of the cells their bounding box
        # covers (capsules are registered wide enough for that); long ones walk the grid.
        c0 = np.clip(np.floor((np.minimum(a, b) - self.glo) / self.cs).astype(int), 0, None)
        c1 = np.floor((np.maximum(a, b) - self.glo) / self.cs).astype(int)
        c1 = np.minimum(c1, [self.nx - 1, self.ny - 1])
        c0 = np.minimum(c0, c1)
        wx = c1[:, 0] - c0[:, 0] + 1
        wy = c1[:, 1] - c0[:, 1] + 1
        dense = (wx * wy <= DENSE_CELLS) & ok
        out = ok.copy()
        k = np.nonzero(dense)[0]
        if len(k):
            box, cx, cy = box_cells(c0[k], c1[k])
            cid = cx * self.ny + cy
            n_it = self.cell_start[cid + 1] - self.cell_start[cid]
            if n_it.any():
                row = np.repeat(k[box], n_it)
                it = self.cell_items[ranges(self.cell_start[cid], self.cell_start[cid + 1])]
                dist = _seg_seg_distance_rows(a[row], b[row], self.a[it], self.b[it])
                out[row[dist < self.rho[it]]] = False
        far = np.nonzero(ok & ~dense)[0]
        if len(far):
            free = self.free_length(a[far], u[far], ln[far] + 1e-12)
            pt = self.points_ok(a[far])
            out[far] = pt & (free >= ln[far])
        return out

    def segment_free(self, a: Sequence[float] | Vec, b: Sequence[float] | Vec) -> bool:
        return bool(self.segments_free(np.asarray(a, float), np.asarray(b, float))[0])

    def path_free(self, pts: Sequence[Vec]) -> bool:
        if len(pts) < 2:
            return False
        arr = np.asarray([np.asarray(p, float) for p in pts])
        return bool(np.all(self.segments_free(arr[:-1], arr[1:])))

    def points_ok(self, pts: Vec) -> Vec:
        """Which points keep the planning radius from every capsule (and are in the box)."""
        pts = np.asarray(pts, float).reshape(-1, 2)
        ok = self.in_box_many(pts)
        if not self.n:
            return ok
        cell = np.floor((pts - self.glo) / self.cs).astype(int)
        inside = (cell[:, 0] >= 0) & (cell[:, 0] < self.nx) & (cell[:, 1] >= 0)
        inside &= cell[:, 1] < self.ny
        k = np.nonzero(inside & ok)[0]
        cid = cell[k, 0] * self.ny + cell[k, 1]
        cnt = self.cell_start[cid + 1] - self.cell_start[cid]
        if cnt.any():
            row = np.repeat(k, cnt)
            it = self.cell_items[ranges(self.cell_start[cid], self.cell_start[cid + 1])]
            dist = _point_seg_distance_rows(pts[row], self.a[it], self.b[it])
            bad = row[dist < self.rho[it]]
            ok[bad] = False
        return ok

    def point_ok(self, p: Sequence[float] | Vec) -> bool:
        return bool(self.points_ok(np.asarray(p, float))[0])


def _capsule_intervals(p: Vec, u: Vec, a: Vec, e: Vec, ln: Vec, rho: Vec) -> tuple[Vec, Vec]:
    """Per row: the open interval of t where ``p + t u`` is within ``rho`` of the segment
    from ``a`` along unit ``e`` for ``ln`` (``lo > hi`` when the line misses the capsule).

    Exact: a capsule is convex, so the line meets it in one interval: in the segment's frame
    (along s, across h) the line is ``s = s0 + t su``, ``h = h0 + t hu``; the capsule is
    ``|h| < rho`` with ``0 <= s <= ln`` (the strip) or within ``rho`` of either end."""
    d0x = p[:, 0] - a[:, 0]
    d0y = p[:, 1] - a[:, 1]
    ex, ey = e[:, 0], e[:, 1]
    s0 = d0x * ex + d0y * ey
    h0 = d0y * ex - d0x * ey
    su = u[:, 0] * ex + u[:, 1] * ey
    hu = u[:, 1] * ex - u[:, 0] * ey
    r2 = rho * rho
    # End discs: in the frame, centres (0, 0) and (ln, 0).
    lo = np.full(len(p), np.inf)
    hi = np.full(len(p), -np.inf)
    for cx in (0.0, ln):
        wx = cx - s0
        sp = wx * su - h0 * hu  # t of the closest approach
        perp = wx * hu + h0 * su  # signed distance of the centre from the line
        g = r2 - perp * perp
        ok = g > 0
        hh = np.sqrt(np.where(ok, g, 0.0))
        lo = np.where(ok, np.minimum(lo, sp - hh), lo)
        hi = np.where(ok, np.maximum(hi, sp + hh), hi)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        inv_h = 1.0 / hu
        inv_s = 1.0 / su
        e1 = (-rho - h0) * inv_h
        e2 = (rho - h0) * inv_h
        c1 = -s0 * inv_s
        c2 = (ln - s0) * inv_s
    big = 1e300
    flat_h = np.abs(hu) < 1e-15
    in_h = np.abs(h0) < rho
    elo = np.where(flat_h, np.where(in_h, -big, big), np.minimum(e1, e2))
    ehi = np.where(flat_h, np.where(in_h, big, -big), np.maximum(e1, e2))
    flat_s = np.abs(su) < 1e-15
    in_s = (s0 >= 0) & (s0 <= ln)
    slo = np.where(flat_s, np.where(in_s, -big, big), np.minimum(c1, c2))
    shi = np.where(flat_s, np.where(in_s, big, -big), np.maximum(c1, c2))
    t1 = np.maximum(elo, slo)
    t2 = np.minimum(ehi, shi)
    ok = (ln > 0) & (t1 < t2)
    lo = np.where(ok, np.minimum(lo, t1), lo)
    hi = np.where(ok, np.maximum(hi, t2), hi)
    return lo, hi


def _point_seg_distance(x: Vec, a: Vec, b: Vec) -> Vec:
    d = b - a
    dd = (d**2).sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        t = np.where(dd > 0, ((x - a) * d).sum(axis=1) / dd, 0.0)
    t = np.clip(t, 0.0, 1.0)
    c = a + t[:, None] * d
    return np.asarray(np.hypot(x[0] - c[:, 0], x[1] - c[:, 1]))


def _point_seg_distance_rows(x: Vec, a: Vec, b: Vec) -> Vec:
    d = b - a
    dd = (d**2).sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        t = np.where(dd > 0, ((x - a) * d).sum(axis=1) / dd, 0.0)
    t = np.clip(t, 0.0, 1.0)
    c = a + t[:, None] * d
    return np.asarray(np.hypot(x[:, 0] - c[:, 0], x[:, 1] - c[:, 1]))


def _seg_seg_distance(p: Vec, q: Vec, a: Vec, b: Vec) -> Vec:
    """Distance from one segment p-q to each segment a[i]-b[i] (0 where they cross)."""
    d = np.minimum(_point_seg_distance(p, a, b), _point_seg_distance(q, a, b))
    pq = q - p
    dd = float(pq @ pq)
    for ends in (a, b):
        t = np.clip((ends - p) @ pq / dd, 0.0, 1.0) if dd > 0 else np.zeros(len(a))
        c = p + t[:, None] * pq
        d = np.minimum(d, np.hypot(*(ends - c).T))
    o1 = (b[:, 0] - a[:, 0]) * (p[1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (p[0] - a[:, 0])
    o2 = (b[:, 0] - a[:, 0]) * (q[1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (q[0] - a[:, 0])
    o3 = pq[0] * (a[:, 1] - p[1]) - pq[1] * (a[:, 0] - p[0])
    o4 = pq[0] * (b[:, 1] - p[1]) - pq[1] * (b[:, 0] - p[0])
    return np.asarray(np.where((o1 * o2 < 0) & (o3 * o4 < 0), 0.0, d))


def _seg_seg_distance_rows(p: Vec, q: Vec, a: Vec, b: Vec) -> Vec:
    """Per row: distance between segments p-q and a-b (0 where they cross)."""
    d = np.minimum(_point_seg_distance_rows(p, a, b), _point_seg_distance_rows(q, a, b))
    d = np.minimum(d, _point_seg_distance_rows(a, p, q))
    d = np.minimum(d, _point_seg_distance_rows(b, p, q))
    ex, ey = b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]
    fx, fy = q[:, 0] - p[:, 0], q[:, 1] - p[:, 1]
    o1 = ex * (p[:, 1] - a[:, 1]) - ey * (p[:, 0] - a[:, 0])
    o2 = ex * (q[:, 1] - a[:, 1]) - ey * (q[:, 0] - a[:, 0])
    o3 = fx * (a[:, 1] - p[:, 1]) - fy * (a[:, 0] - p[:, 0])
    o4 = fx * (b[:, 1] - p[:, 1]) - fy * (b[:, 0] - p[:, 0])
    return np.asarray(np.where((o1 * o2 < 0) & (o3 * o4 < 0), 0.0, d))


def box_cells(i0: Vec, i1: Vec) -> tuple[Vec, Vec, Vec]:
    """Every cell of the boxes of cells ``i0[k] .. i1[k]`` (inclusive): (box k, x, y)."""
    wx = i1[:, 0] - i0[:, 0] + 1
    wy = i1[:, 1] - i0[:, 1] + 1
    cnt = wx * wy
    box = np.repeat(np.arange(len(i0)), cnt)
    off = np.arange(int(cnt.sum())) - np.repeat(np.cumsum(cnt) - cnt, cnt)
    return box, i0[box, 0] + off // wy[box], i0[box, 1] + off % wy[box]
