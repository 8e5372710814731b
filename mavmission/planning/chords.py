"""Turn-aware search over exact tangent lines (2D), for few-turn routes through narrow gaps.

Most legs of a locally optimal polyline among discs are pinned by two contacts, so they lie
on a common tangent of two discs or on a tangent from the start or the goal (legs that touch
one disc only are approximated by a neighbouring bitangent and fixed by the local
optimisation afterwards). This search walks those lines: a state is (line, position,
direction); moving along a line is free up to its first obstacle (exact disc/line intervals,
computed once per line and cached), and a turn is a switch to another line at their
intersection point, costing ``turn_cost``. Pruning compares the incumbent with
``g + max(|x - goal|, to_goal(x), L* - length so far) + turn_cost`` (no turn on a goal tangent);
without ``to_goal`` that never overestimates (the optimal planner passes a grid geodesic,
which can, where a gap is narrower than a cell); the search order inflates it (weighted
A*), so it is an anytime search, not a proof of optimality. The candidate lines come from a
small set of discs near given guide paths, so nothing is quadratic in N; blocking is always
tested against *every* obstacle, and the returned path is re-checked exactly.
"""

from __future__ import annotations

import heapq
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from mavmission.planning.spatial import Obstacles

Vec = np.ndarray[Any, Any]

__all__ = ["chord_search", "near_guides"]
#: Heuristic weight of the search order (pruning always uses the admissible estimate).
WEIGHT = 1.5


def near_guides(obs: Obstacles, guides: list[list[Vec]], count: int) -> Vec:
    """Indices (into ``obs``'s sorted arrays) of the ``count`` discs nearest the guide paths."""
    if obs.n <= count:
        return np.arange(obs.n)
    best = np.min([obs.path_gaps(path)[0] for path in guides], axis=0)
    return np.sort(np.argsort(best, kind="stable")[:count])


def _tangent_lines(obs: Obstacles, ids: Vec, start: Vec, goal: Vec) -> tuple[Vec, Vec, Vec]:
    """Lines (point, unit direction, kind 0 = start, 1 = goal, 2 = bitangent)."""
    c = obs.c[ids]
    r = obs.r[ids] + obs.margin  # tangent to a slightly larger disc: clearance > planning radius
    pts, dirs, kinds, lens = [], [], [], []
    for kind, p in ((0, start), (1, goal)):
        rel = c - p
        d = np.hypot(rel[:, 0], rel[:, 1])
        ok = d > r
        base = np.arctan2(rel[ok, 1], rel[ok, 0])
        beta = np.arcsin(r[ok] / d[ok])
        for sgn in (1.0, -1.0):
            a = base + sgn * beta
            dirs.append(np.stack([np.cos(a), np.sin(a)], axis=1))
            pts.append(np.repeat(p[None, :], len(a), axis=0))
            kinds.append(np.full(len(a), kind))
            lens.append(np.sqrt(d[ok] ** 2 - r[ok] ** 2))
    m = len(ids)
    if m >= 2:
        i, j = np.triu_indices(m, 1)
        rel = c[j] - c[i]
        d = np.hypot(rel[:, 0], rel[:, 1])
        u = rel / np.maximum(d, 1e-300)[:, None]
        perp = np.stack([-u[:, 1], u[:, 0]], axis=1)
        for sg in (1.0, -1.0):
            with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
                rr = (r[i] - sg * r[j]) / d
            ok = (d > 0) & (np.abs(rr) < 1.0)
            if sg < 0:
                ok &= d > r[i] + r[j]
            for pm in (1.0, -1.0):
                k = np.nonzero(ok)[0]
                h = np.sqrt(1.0 - rr[k] ** 2)
                n = rr[k, None] * u[k] + pm * h[:, None] * perp[k]
                p1 = c[i[k]] + r[i[k], None] * n
                p2 = c[j[k]] + sg * r[j[k], None] * n
                dv = p2 - p1
                ln = np.hypot(dv[:, 0], dv[:, 1])
                good = ln > 1e-9
                pts.append(p1[good])
                dirs.append(dv[good] / ln[good, None])
                kinds.append(np.full(int(good.sum()), 2))
                lens.append(ln[good])
    if not pts:
        return np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0, int)
    P, U, K, L = (np.concatenate(x) for x in (pts, dirs, kinds, lens))
    # Keep only chords (tangent point to tangent point, or start/goal to tangent point) that
    # no selected disc blocks: a leg of an optimal path contains its chord.
    keep = np.ones(len(P), bool)
    r2 = obs.r2[ids]
    for s0 in range(0, len(P), 4096):
        sl = slice(s0, s0 + 4096)
        rel = c[None, :, :] - P[sl, None, :]
        t = np.clip((rel * U[sl, None, :]).sum(axis=2), 0.0, L[sl, None])
        d2 = ((rel - t[:, :, None] * U[sl, None, :]) ** 2).sum(axis=2)
        keep[sl] = np.all(d2 >= r2[None, :], axis=1)
    return P[keep], U[keep], K[keep]


class _Lines:
    """Tangent lines with lazily computed free intervals against every obstacle."""

    def __init__(self, obs: Obstacles, p: Vec, u: Vec, kind: Vec) -> None:
        self.obs, self.p, self.u, self.kind = obs, p, u, kind
        self.free: dict[int, tuple[Vec, Vec]] = {}
        self.lo, self.hi = obs.search_lo, obs.search_hi

    def intervals(self, j: int) -> tuple[Vec, Vec]:
        """Free parameter intervals (sorted lo, hi) of line j inside the search box."""
        got = self.free.get(j)
        if got is not None:
            return got
        obs = self.obs
        p, u = self.p[j], self.u[j]
        tmin, tmax = -math.inf, math.inf
        for ax in range(2):
            if abs(u[ax]) < 1e-15:
                continue
            a = (self.lo[ax] - p[ax]) / u[ax]
            b = (self.hi[ax] - p[ax]) / u[ax]
            tmin, tmax = max(tmin, min(a, b)), min(tmax, max(a, b))
        if obs.A is not None and obs.b is not None:
            sp = obs.A @ u
            sl = obs.b - obs.A @ p
            for s_, l_ in zip(sp, sl, strict=True):
                if s_ > 1e-15:
                    tmax = min(tmax, l_ / s_)
                elif s_ < -1e-15:
                    tmin = max(tmin, l_ / s_)
        tmin, tmax = tmin + 1e-9, tmax - 1e-9
        if obs.n and tmax > tmin:
            rel = obs.c - p
            s = rel @ u
            d2 = (rel**2).sum(axis=1) - s * s
            hit = np.nonzero(d2 < obs.r2)[0]
            h = np.sqrt(obs.r2[hit] - d2[hit])
            bl, bh = s[hit] - h, s[hit] + h
            order = np.argsort(bl, kind="stable")
            bl, bh = bl[order], np.maximum.accumulate(bh[order])
            # gaps between merged blocked runs
            starts = np.maximum(np.concatenate([[tmin], bh]), tmin)
            ends = np.minimum(np.concatenate([bl, [tmax]]), tmax)
            keep2 = ends > starts
            flo, fhi = starts, ends
            got = (flo[keep2], fhi[keep2])
        else:
            got = (
                (np.array([tmin]), np.array([tmax])) if tmax > tmin else (np.zeros(0), np.zeros(0))
            )
        self.free[j] = got
        return got

    def slot(self, j: int, t: float) -> int:
        """Index of the free interval of line j that contains parameter t, or -1."""
        lo, hi = self.intervals(j)
        k = int(np.searchsorted(lo, t, side="right")) - 1
        if k < 0 or t > hi[k]:
            return -1
        return k


def chord_search(
    obs: Obstacles,
    start: Vec,
    goal: Vec,
    tc: float,
    ids: Vec,
    ub: float,
    deadline: float,
    max_pops: int = 20_000,
    to_goal: Callable[[Vec], Vec] | None = None,
    length_lb: float = 0.0,
) -> list[Vec] | None:
    """Cheapest polyline over tangent lines of discs ``ids`` with cost < ``ub``, or None."""
    p, u, kind = _tangent_lines(obs, ids, start, goal)
    if not len(p):
        return None
    lines = _Lines(obs, p, u, kind)
    is_goal = kind == 1
    # Expanded states: line, param, direction, g, parent (index into these lists).
    st_line: list[int] = []
    st_t: list[float] = []
    st_dir: list[int] = []
    st_g: list[float] = []
    st_par: list[int] = []
    st_turns: list[int] = []
    # Successors are kept in batches sorted by f; the heap holds one entry per batch (its
    # next element), so a pop costs O(log) whatever the number of crossings (lazy A*).
    batches: list[tuple[Vec, Vec, Vec, Vec, Vec, int]] = []  # f, line, t, dir, g, parent
    heap: list[tuple[float, int, int, int]] = []  # (f, tie, batch or -1 finish, index)
    tie = 0

    def add_batch(f: Vec, ln: Vec, t: Vec, dr: Vec, g: Vec, parent: int) -> None:
        nonlocal tie
        order = np.argsort(f, kind="stable")
        batches.append((f[order], ln[order], t[order], dr[order], g[order], parent))
        heapq.heappush(heap, (float(f[order[0]]), tie, len(batches) - 1, 0))
        tie += 1

    starts = np.nonzero(kind == 0)[0]
    if not len(starts):
        return None
    ns = len(starts)
    h0 = float(np.hypot(*(goal - start)))
    add_batch(
        np.full(2 * ns, h0),
        np.concatenate([starts, starts]),
        np.zeros(2 * ns),
        np.concatenate([np.ones(ns, int), -np.ones(ns, int)]),
        np.zeros(2 * ns),
        -1,
    )
    popped: dict[tuple[int, int, int], list[tuple[float, float]]] = {}
    pops = 0
    best_finish: int | None = None
    while heap and pops < max_pops:
        f, _, bi, idx = heapq.heappop(heap)
        if bi < 0:
            if f < ub - 1e-9:
                best_finish, ub = idx, f
            continue
        fb, lb_, tb, db, gb, parent = batches[bi]
        if idx + 1 < len(fb):
            heapq.heappush(heap, (float(fb[idx + 1]), tie, bi, idx + 1))
            tie += 1
        pops += 1
        if pops % 256 == 0 and time.monotonic() > deadline:
            break
        j, t, sgn, g = int(lb_[idx]), float(tb[idx]), int(db[idx]), float(gb[idx])
        k = lines.slot(j, t)
        if k < 0:
            continue
        key = (j, sgn, k)
        prev = popped.setdefault(key, [])
        if any(g1 + sgn * (t - t1) <= g + 1e-9 and sgn * (t - t1) >= -1e-12 for t1, g1 in prev):
            continue
        prev.append((t, g))
        s = len(st_line)
        st_line.append(j)
        st_t.append(t)
        st_dir.append(sgn)
        st_g.append(g)
        st_par.append(parent)
        turns = 0 if parent < 0 else st_turns[parent] + 1
        st_turns.append(turns)
        lo, hi = lines.intervals(j)
        end = float(hi[k]) if sgn > 0 else float(lo[k])
        if is_goal[j] and sgn * (0.0 - t) > 0 and sgn * (end - 0.0) >= 0:
            # The goal (parameter 0 of its own tangent line) lies ahead in this free run.
            fg = g + abs(t)
            if fg < ub - 1e-9:
                heapq.heappush(heap, (fg, tie, -1, s))
                tie += 1
        # Turns onto every other line crossing the free run ahead.
        pj, uj = p[j], u[j]
        cr = uj[0] * u[:, 1] - uj[1] * u[:, 0]
        dp = p - pj
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            a = (dp[:, 0] * u[:, 1] - dp[:, 1] * u[:, 0]) / cr
            b = (dp[:, 0] * uj[1] - dp[:, 1] * uj[0]) / cr
        ahead = (np.abs(cr) > 1e-9) & (sgn * (a - t) > 1e-9) & (sgn * (end - a) >= 0)
        cand = np.nonzero(ahead)[0]
        if not len(cand):
            continue
        x = pj[None, :] + a[cand, None] * uj[None, :]
        gn = g + np.abs(a[cand] - t) + tc
        # Remaining length >= L* - length so far (any start-goal path is >= L* long).
        hn = np.maximum(
            np.hypot(goal[0] - x[:, 0], goal[1] - x[:, 1]), length_lb - (gn - tc * (turns + 1))
        )
        if to_goal is not None:
            hn = np.maximum(hn, to_goal(x))
        hn = hn + np.where(is_goal[cand], 0.0, tc)
        fn = gn + hn
        ok = np.nonzero(fn < ub - 1e-9)[0]
        if not len(ok):
            continue
        c2 = cand[ok]
        m = len(c2)
        # Order by the inflated estimate (weighted A*: finds good routes before proving them).
        fw = gn[ok] + WEIGHT * hn[ok]
        add_batch(
            np.concatenate([fw, fw]),
            np.concatenate([c2, c2]),
            np.concatenate([b[c2], b[c2]]),
            np.concatenate([np.ones(m, int), -np.ones(m, int)]),
            np.concatenate([gn[ok], gn[ok]]),
            s,
        )
    if best_finish is None:
        return None
    out = [goal.copy()]
    s = best_finish
    while s >= 0:
        if st_par[s] < 0:
            out.append(start.copy())
        else:
            out.append(p[st_line[s]] + st_t[s] * u[st_line[s]])
        s = st_par[s]
    path = out[::-1]
    return path if obs.path_free(path) else None
