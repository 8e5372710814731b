"""Exact turn-penalised search over a set of free lines (2D): the few-turn route finder.

Most legs of a locally optimal polyline among discs lie on a line pinned by two contacts: a
common tangent of two discs, or a tangent from the start or the goal. Given such a set of
lines, each cut to its free run (the maximal obstacle-free interval around its tangent
chord, exact against every obstacle), the cheapest polyline that walks along runs and turns
only where two runs cross is a shortest-path problem on the crossings: moving along a run
costs its length, switching runs costs ``turn_cost``. It is solved here level by level (one
more turn per level, Bellman-Ford style) with vectorised prefix minima over the crossings
sorted along each run, so every level costs O(crossings) numpy work whatever the number of
paths, and the answer is exact for the line set (not a beam, not a grid).

The line set decides the quality: every free tangent from the start, the goal and the
contact discs of a few guide paths (the exact shortest path gives the homotopy classes that
matter, the incumbent another) to any disc. Lines and crossings that no path cheaper than
the incumbent can use are dropped before the search (distance through them plus the turns
they force, counted over the crossing graph).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from mavmission.planning.neighbours import ranges
from mavmission.planning.spatial import Obstacles, box_exit_distance

Vec = np.ndarray[Any, Any]

__all__ = ["LineSet", "fan_lines", "lane_search", "plan_lanes"]

#: Lines are kept this far (metres) from the discs they are tangent to, on top of the margin.
TANGENT_PAD = 1e-7
#: A disc this close (metres) to a guide path is one of its contacts.
CONTACT = 0.3


class LineSet:
    """Lines ``p + t u`` with one free run ``[lo, hi]`` each (start/goal lines contain t = 0)."""

    def __init__(self, p: Vec, u: Vec, kind: Vec, lo: Vec, hi: Vec) -> None:
        self.p, self.u, self.kind, self.lo, self.hi = p, u, kind, lo, hi

    def __len__(self) -> int:
        return len(self.p)

    def take(self, idx: Vec) -> LineSet:
        """The lines at ``idx`` (indices or a mask)."""
        return LineSet(self.p[idx], self.u[idx], self.kind[idx], self.lo[idx], self.hi[idx])

    @staticmethod
    def empty() -> LineSet:
        z = np.zeros((0, 2))
        return LineSet(z, z, np.zeros(0, int), np.zeros(0), np.zeros(0))

    @staticmethod
    def concat(parts: list[LineSet]) -> LineSet:
        return LineSet(*(np.concatenate([getattr(x, f) for x in parts]) for f in _FIELDS))


_FIELDS = ("p", "u", "kind", "lo", "hi")


def disc_lines(
    obs: Obstacles,
    ci: Vec,
    ri: float,
    kind: int,
    bins: int = 2048,
    skip: int = -1,
    nearest: int | None = None,
) -> LineSet:
    """Every free tangent line from one disc (``ri = 0``: from a point) to the other discs.

    A "tangent fan" sweeps the lines tangent to the disc in ``bins`` directions on both
    sides; every obstacle covers an angular interval of that fan, so one pass over the
    obstacles gives, per direction, the obstacles that can cut the line (and the free
    length, used to drop blocked chords early). Each surviving chord's free run is then
    computed exactly against the obstacles listed for its direction. O(N + bins) per disc.
    ``skip`` is the obstacle index of the disc itself.

    ``nearest``: use only the ``nearest`` obstacles (by centre distance), for dense maps
    where no free line reaches far: lines go to those discs only, and every run is cut
    where an obstacle left out could first touch it, so runs stay exact.
    """
    n = obs.n
    step = 2 * math.pi / bins
    others = np.ones(n, bool)
    if 0 <= skip < n:
        others[skip] = False
    oj = np.nonzero(others)[0]
    w = obs.c[oj] - ci
    d = np.hypot(w[:, 0], w[:, 1])
    ok = d > 1e-12
    oj, w, d = oj[ok], w[ok], d[ok]
    reach = math.inf  # runs are exact for |t| <= reach
    if nearest is not None and len(d) > nearest:
        cut = float(np.partition(d, nearest)[nearest])  # the closest centre left out
        near = d < cut
        # A left-out disc j touches the run only where |x - ci| >= cut - r_max, and
        # |x - ci| <= ri + pad + |t| on the run.
        reach = max(0.0, cut - float(obs.r.max()) - ri - 2 * TANGENT_PAD)
        oj, w, d = oj[near], w[near], d[near]
    phi = np.arctan2(w[:, 1], w[:, 0])
    rj = obs.r[oj]
    theta_k = step * np.arange(bins)
    cos_k, sin_k = np.cos(theta_k), np.sin(theta_k)
    csr: dict[int, tuple[Vec, Vec]] = {}
    free: dict[int, Vec] = {}
    for sig in (1, -1) if ri > 0 else (1,):
        lo_s = np.clip((sig * ri - rj) / d, -1.0, 1.0)
        hi_s = np.clip((sig * ri + rj) / d, -1.0, 1.0)
        a1, a2 = np.arcsin(lo_s), np.arcsin(hi_s)
        th_lo = np.concatenate([phi - a2, phi - math.pi + a1])
        th_hi = np.concatenate([phi - a1, phi - math.pi + a2])
        jj = np.concatenate([np.arange(len(oj)), np.arange(len(oj))])
        i0 = np.floor(th_lo / step).astype(np.int64)
        i1 = np.ceil(th_hi / step).astype(np.int64)
        cnt = np.maximum(0, i1 - i0 + 1)
        total = int(cnt.sum())
        ent_j = np.repeat(jj, cnt)
        ent_k = np.repeat(i0, cnt) + (np.arange(total) - np.repeat(np.cumsum(cnt) - cnt, cnt))
        ent_k = np.mod(ent_k, bins)
        # Exact hit distance of each listed obstacle on the bin's tangent ray.
        ck, sk = cos_k[ent_k], sin_k[ent_k]
        wx, wy = w[ent_j, 0], w[ent_j, 1]
        along = wx * ck + wy * sk
        perp = -wx * sk + wy * ck - sig * ri
        r_e = rj[ent_j]
        inside = np.abs(perp) < r_e
        hh = np.sqrt(np.maximum(0.0, r_e * r_e - perp * perp))
        hit = inside & (along + hh > 0)
        # Bin rays start on the disc: o = ci + sig * ri * n(theta).
        ox = ci[0] - sig * ri * sin_k
        oy = ci[1] + sig * ri * cos_k
        fr = _workspace_exit(obs, np.stack([ox, oy], axis=1), np.stack([cos_k, sin_k], axis=1))
        np.minimum.at(fr, ent_k[hit], np.maximum(0.0, (along - hh)[hit]))
        free[sig] = fr
        # Small integer keys sort by radix (bins <= 32767).
        order = np.argsort(ent_k.astype(np.int16 if bins < 32768 else np.int64), kind="stable")
        ks = ent_k[order]
        csr[sig] = (np.searchsorted(ks, np.arange(bins + 1)), oj[ent_j[order]])
    # Candidate tangent lines (point on this disc, direction) to every other disc.
    perp_w = np.stack([-w[:, 1], w[:, 0]], axis=1) / d[:, None]
    uw = w / d[:, None]
    P, U, L, J = [], [], [], []
    for sg in (1.0, -1.0) if ri > 0 else (1.0,):
        rr = (ri - sg * rj) / d
        good = np.abs(rr) < 1.0
        if sg < 0:
            good &= d > ri + rj
        k = np.nonzero(good)[0]
        h = np.sqrt(1.0 - rr[k] ** 2)
        for pm in (1.0, -1.0):
            nrm = rr[k, None] * uw[k] + pm * h[:, None] * perp_w[k]
            p1 = ci[None, :] + ri * nrm
            p2 = obs.c[oj[k]] + sg * (rj[k, None] + TANGENT_PAD) * nrm
            if ri > 0:
                p1 = ci[None, :] + (ri + TANGENT_PAD) * nrm
            dv = p2 - p1
            ln = np.hypot(dv[:, 0], dv[:, 1])
            gd = ln > 1e-9
            P.append(p1[gd])
            U.append(dv[gd] / ln[gd, None])
            L.append(ln[gd])
            J.append(oj[k[gd]])
    if not P:
        return LineSet.empty()
    p = np.concatenate(P)
    u = np.concatenate(U)
    length = np.concatenate(L)
    th = np.mod(np.arctan2(u[:, 1], u[:, 0]), 2 * math.pi)
    nth = np.stack([-np.sin(th), np.cos(th)], axis=1)
    side = np.where(((p - ci) * nth).sum(axis=1) >= 0, 1, -1) if ri > 0 else np.ones(len(p), int)
    kf = np.mod(np.floor(th / step).astype(np.int64), bins)
    kc = np.mod(kf + 1, bins)
    fr_f = np.where(side > 0, free[1][kf], free[-1 if ri > 0 else 1][kf])
    fr_c = np.where(side > 0, free[1][kc], free[-1 if ri > 0 else 1][kc])
    rj_line = obs.r[np.concatenate(J)]
    tol = np.sqrt(2.0 * rj_line * length * step) + 1e-6
    keep = np.maximum(fr_f, fr_c) >= length - tol
    p, u, length, side, th, kf = p[keep], u[keep], length[keep], side[keep], th[keep], kf[keep]
    if not len(p):
        return LineSet.empty()
    fwd = np.minimum(_run_limit(obs, p, u, side, kf, csr, ri > 0, forward=True), reach)
    kb = np.mod(np.floor(np.mod(th + math.pi, 2 * math.pi) / step).astype(np.int64), bins)
    back = np.minimum(_run_limit(obs, p, u, -side, kb, csr, ri > 0, forward=False), reach)
    good = (fwd >= length) & (back >= 0.0)
    lo = -back[good] + 1e-9
    hi = fwd[good] - 1e-9
    return LineSet(p[good], u[good], np.full(int(good.sum()), kind), lo, hi)


def _workspace_exit(obs: Obstacles, o: Vec, dirs: Vec) -> Vec:
    """Distance from each origin along its unit direction to the search box or the bounds."""
    out = box_exit_distance(o, dirs, obs.search_lo, obs.search_hi)
    if obs.A is not None and obs.b is not None:
        sp = dirs @ obs.A.T
        sl = obs.b[None, :] - o @ obs.A.T
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            tt = np.where(sp > 1e-15, sl / sp, np.inf)
        out = np.minimum(out, tt.min(axis=1))
    return np.asarray(np.maximum(out, 0.0))


def _run_limit(
    obs: Obstacles,
    p: Vec,
    u: Vec,
    side: Vec,
    kbin: Vec,
    csr: dict[int, tuple[Vec, Vec]],
    two_sided: bool,
    forward: bool,
) -> Vec:
    """Exact free length from ``p`` along ``+u`` (forward) or ``-u``, using the listed blockers."""
    m = len(p)
    dirs = u if forward else -u
    out = _workspace_exit(obs, p, dirs)
    for sig in (1, -1) if two_sided else (1,):
        sel = np.nonzero(side == sig)[0] if two_sided else np.arange(m)
        if not len(sel):
            continue
        starts, js = csr[sig]
        k = kbin[sel]
        # Blockers of the bins on both sides of the exact direction.
        k2 = np.mod(k + 1, len(starts) - 1)
        for kk in (k, k2):
            cnt = starts[kk + 1] - starts[kk]
            total = int(cnt.sum())
            if not total:
                continue
            li = np.repeat(sel, cnt)
            ent = np.repeat(starts[kk] - np.cumsum(cnt) + cnt, cnt) + np.arange(total)
            jb = js[ent]
            rel = obs.c[jb] - p[li]
            s_par = (rel * dirs[li]).sum(axis=1)
            d2 = (rel**2).sum(axis=1) - s_par * s_par
            r2 = obs.r2[jb]
            hit = d2 < r2
            hh = np.sqrt(np.maximum(0.0, r2 - d2))
            hit &= s_par + hh > 0
            np.minimum.at(out, li[hit], np.maximum(0.0, (s_par - hh)[hit]))
    return np.asarray(out)


def fan_lines(
    obs: Obstacles,
    ids: Vec,
    start: Vec,
    goal: Vec,
    bins: int = 2048,
    extra: Vec | None = None,
    nearest: int | None = None,
) -> LineSet:
    """Free tangent lines from the start, the goal and every disc in ``ids`` to any disc,
    and from every disc in ``extra`` to its ``nearest`` neighbours (see :func:`disc_lines`)."""
    parts = [disc_lines(obs, start, 0.0, 0, bins), disc_lines(obs, goal, 0.0, 1, bins)]
    for i in ids:
        parts.append(disc_lines(obs, obs.c[i], float(obs.r[i]), 2, bins, skip=int(i)))
    for i in extra if extra is not None else ():
        c, r = obs.c[i], float(obs.r[i])
        parts.append(disc_lines(obs, c, r, 2, bins, skip=int(i), nearest=nearest))
    lines = LineSet.concat(parts)
    if len(lines) > 1:
        # The same line found from both of its discs: keep one.
        th = np.mod(np.arctan2(lines.u[:, 1], lines.u[:, 0]), 2 * math.pi)
        off = lines.p[:, 1] * np.cos(th) - lines.p[:, 0] * np.sin(th)
        key = np.stack([np.round(th * 1e6), np.round(off * 1e5), lines.kind], axis=1)
        _, first = np.unique(key, axis=0, return_index=True)
        lines = lines.take(np.sort(first))
    return lines


def _crossings(
    lines: LineSet,
    start: Vec,
    goal: Vec,
    ub: float,
    tc: float,
    through: Callable[[Vec], Vec] | None = None,
    chunk: int = 1 << 21,
) -> tuple[Vec, Vec, Vec, Vec]:
    """Pairs (a, b) of lines whose runs cross, with the parameters (ta, tb) of the crossing.

    Crossings whose detour ``|start - x| + |x - goal| + turn_cost`` reaches ``ub`` are dropped.
    """
    m = len(lines)
    p, u, lo, hi = lines.p, lines.u, lines.lo, lines.hi
    px, py, ux, uy = p[:, 0], p[:, 1], u[:, 0], u[:, 1]
    q = px * uy - py * ux
    out_a, out_b, out_ta, out_tb = [], [], [], []
    # Rows in blocks; each block only meets the lines after its first row (pairs once).
    step = max(1, min(512, chunk // max(1, m)))
    for s0 in range(0, m, step):
        ia = np.arange(s0, min(m, s0 + step))
        cols = slice(s0, m)
        cr = np.outer(ux[ia], uy[cols]) - np.outer(uy[ia], ux[cols])
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            ta = (q[None, cols] - (np.outer(px[ia], uy[cols]) - np.outer(py[ia], ux[cols]))) / cr
            tb = ((np.outer(uy[ia], px[cols]) - np.outer(ux[ia], py[cols])) - q[ia, None]) / cr
        good = (np.abs(cr) > 1e-9) & (ia[:, None] < np.arange(s0, m)[None, :])
        ka = lines.kind[ia, None]
        good &= ~((ka == lines.kind[None, cols]) & (ka < 2))
        good &= (ta >= lo[ia, None]) & (ta <= hi[ia, None])
        good &= (tb >= lo[None, cols]) & (tb <= hi[None, cols])
        ra, rc = np.nonzero(good)
        if not len(ra):
            continue
        a = ia[ra]
        rb = rc + s0
        t_a = ta[ra, rc]
        x = p[a] + t_a[:, None] * u[a]
        kb = lines.kind[rb]
        ka_ = lines.kind[a]
        # Turns any path through this crossing makes: the crossing itself, one to get onto
        # the pair unless one is a start line, one to leave it unless one is a goal line.
        turns = 1 + ((ka_ != 0) & (kb != 0)) + ((ka_ != 1) & (kb != 1))
        detour = np.hypot(*(x - start).T) + np.hypot(*(x - goal).T)
        if through is not None:
            detour = np.maximum(detour, through(x))
        detour = detour + tc * turns
        keep = detour < ub - 1e-9
        out_a.append(a[keep])
        out_b.append(rb[keep])
        out_ta.append(t_a[keep])
        out_tb.append(tb[ra, rc][keep])
    if not out_a:
        z = np.zeros(0)
        return z.astype(int), z.astype(int), z, z
    return tuple(np.concatenate(v) for v in (out_a, out_b, out_ta, out_tb))  # type: ignore[return-value]


def _seg_prefix_min(seg: Vec, val: Vec) -> tuple[Vec, Vec]:
    """Prefix minimum of ``val`` within runs of equal ``seg`` (sorted): (min, argmin)."""
    n = len(val)
    if not n:
        return val.copy(), np.zeros(0, int)
    fin = np.isfinite(val)
    if not fin.any():
        return np.full(n, np.inf), np.full(n, -1)
    vmin = float(val[fin].min())
    vmax = float(val[fin].max())
    span = vmax - vmin + 1.0
    v = np.where(fin, val - vmin, span)  # finite values in [0, span - 1], "inf" = span
    big = 2.0 * span + 1.0
    # Later segments are shifted far down, so a running minimum never leaks across a boundary.
    rank = np.concatenate([[0], np.cumsum(seg[1:] != seg[:-1])])
    key = v - rank * big
    cm = np.minimum.accumulate(key)
    dec = cm + rank * big
    good = dec < span - 0.5
    pos = np.where(key == cm, np.arange(n), -1)
    arg = np.maximum.accumulate(pos)
    out = np.where(good, dec + vmin, np.inf)
    return out, np.where(good, arg, -1)


def prune_lines(
    lines: LineSet,
    start: Vec,
    goal: Vec,
    ub: float,
    tc: float,
    through: Callable[[Vec], Vec] | None = None,
    step: float = 1.0,
) -> LineSet:
    """Drop lines no path cheaper than ``ub`` can use (sampled along the run)."""
    m = len(lines)
    if not m or not math.isfinite(ub):
        return lines
    span = lines.hi - lines.lo
    ns = np.clip(np.ceil(span / step).astype(int) + 1, 2, 4096)
    li = np.repeat(np.arange(m), ns)
    off = np.arange(int(ns.sum())) - np.repeat(np.cumsum(ns) - ns, ns)
    t = lines.lo[li] + span[li] * off / (ns[li] - 1)
    x = lines.p[li] + t[:, None] * lines.u[li]
    est = np.hypot(*(x - start).T) + np.hypot(*(x - goal).T)
    if through is not None:
        est = np.maximum(est, through(x))
    low = np.full(m, np.inf)
    np.minimum.at(low, li, est)
    # A line through neither end needs a turn on and a turn off; an end line needs one turn.
    turns = np.where(lines.kind == 2, 2, 1)
    # Sampling can miss the minimum by up to half a step either side.
    keep = low - step + tc * turns < ub - 1e-9
    return lines.take(keep)


def _turn_price(tc: float, turns: Vec) -> Vec:
    """``tc x turns`` with an unreachable line (inf turns) priced inf even when tc = 0."""
    finite = np.isfinite(turns)
    return np.asarray(np.where(finite, tc * np.where(finite, turns, 0), np.inf))


def _turns_to(m: int, a: Vec, b: Vec, roots: Vec) -> Vec:
    """Fewest line changes from each line to one of ``roots`` (inf when none)."""
    dist = np.full(m, np.inf)
    if not len(roots):
        return dist
    src = np.concatenate([a, b])
    dst = np.concatenate([b, a])
    order = np.argsort(src, kind="stable")
    src, dst = src[order], dst[order]
    starts = np.searchsorted(src, np.arange(m + 1))
    dist[roots] = 0.0
    frontier = np.asarray(roots)
    level = 0.0
    while len(frontier):
        level += 1.0
        nb = dst[ranges(starts[frontier], starts[frontier + 1])]
        nb = np.unique(nb[~np.isfinite(dist[nb])])
        dist[nb] = level
        frontier = nb
    return dist


def lane_search(
    lines: LineSet,
    start: Vec,
    goal: Vec,
    tc: float,
    ub: float = math.inf,
    max_turns: int = 40,
    through: Callable[[Vec], Vec] | None = None,
) -> list[Vec] | None:
    """Cheapest start-goal polyline over ``lines`` costing less than ``ub``, or None.

    Exact for the line set: vertices only at crossings of two runs, legs along runs.
    """
    m = len(lines)
    if not m:
        return None
    kind = lines.kind
    a, b, ta, tb = _crossings(lines, start, goal, ub, tc, through)
    s_lines = np.nonzero(kind == 0)[0]
    g_lines = np.nonzero(kind == 1)[0]
    if len(a) and math.isfinite(ub):
        # A crossing is a turn from one line to the other: any path through it also pays the
        # fewest line changes from a start line to the first and from the second to a goal
        # line (breadth-first over the crossing graph).
        st = _turns_to(m, a, b, s_lines)
        gt = _turns_to(m, a, b, g_lines)
        x = lines.p[a] + ta[:, None] * lines.u[a]
        base = np.hypot(*(x - start).T) + np.hypot(*(x - goal).T)
        if through is not None:
            base = np.maximum(base, through(x))
        turns = 1 + np.minimum(st[a] + gt[b], st[b] + gt[a])
        keep = base + _turn_price(tc, turns) < ub - 1e-9
        a, b, ta, tb = a[keep], b[keep], ta[keep], tb[keep]
    nx = len(a)
    # Events: both ends of every crossing, plus the start on start lines and the goal on goal
    # lines (parameter 0 of their own line).
    ns, ng = len(s_lines), len(g_lines)
    ev_line = np.concatenate([a, b, s_lines, g_lines])
    ev_t = np.concatenate([ta, tb, np.zeros(ns), np.zeros(ng)])
    partner = np.concatenate([np.arange(nx, 2 * nx), np.arange(nx), np.full(ns + ng, -1)])
    ne = len(ev_line)
    if m < 32768:
        # By parameter, then (stable, radix on small ints) by line: same as a lexsort.
        o1 = np.argsort(ev_t, kind="stable")
        order = o1[np.argsort(ev_line[o1].astype(np.int16), kind="stable")]
    else:
        order = np.lexsort((ev_t, ev_line))
    rank_of = np.empty(ne, int)
    rank_of[order] = np.arange(ne)
    seg = ev_line[order]
    t_sorted = ev_t[order]
    partner_s = np.where(partner[order] >= 0, rank_of[np.maximum(partner[order], 0)], -1)
    line_lo = np.searchsorted(seg, np.arange(m), side="left")
    line_hi = np.searchsorted(seg, np.arange(m), side="right")
    is_start = np.zeros(ne, bool)
    is_start[rank_of[2 * nx : 2 * nx + ns]] = True
    is_goal_ev = np.zeros(ne, bool)
    is_goal_ev[rank_of[2 * nx + ns :]] = True
    xy = lines.p[seg] + t_sorted[:, None] * lines.u[seg]
    # Cost still to pay from an event: the distance, plus the fewest turns from its line to a
    # goal line over the crossing graph (breadth-first from the goal lines).
    hturns = _turns_to(m, a, b, g_lines)
    h_goal = np.hypot(*(goal[None, :] - xy).T) + _turn_price(tc, hturns[seg])
    lab = np.where(is_start, 0.0, np.inf)
    came = np.full(ne, -1)  # event whose arrival turned onto this one
    arr_from = np.full(ne, -1)  # event whose label the arrival at this one came from
    best = ub
    best_goal = -1
    active = np.unique(seg[is_start])
    level = 0
    while len(active) and level <= max_turns:
        level += 1
        idx = ranges(line_lo[active], line_hi[active])
        sg, ts, lb_ = seg[idx], t_sorted[idx], lab[idx]
        fwd, fa = _seg_prefix_min(sg, lb_ - ts)
        fwd = fwd + ts
        rv = np.arange(len(idx))[::-1]
        bwd_r, ba_r = _seg_prefix_min(sg[rv], (lb_ + ts)[rv])
        bwd = np.empty(len(idx))
        bwd[rv] = bwd_r - ts[rv]
        ba = np.full(len(idx), -1)
        ba[rv] = np.where(ba_r >= 0, rv[np.maximum(ba_r, 0)], -1)
        use_b = bwd < fwd
        arr = np.where(use_b, bwd, fwd)
        arg_local = np.where(use_b, ba, fa)
        arg = np.where(arg_local >= 0, idx[np.maximum(arg_local, 0)], -1)
        # Goal: arrive on a goal line at its parameter 0.
        gsel = np.nonzero(is_goal_ev[idx] & (arr < best - 1e-9))[0]
        if len(gsel):
            k = gsel[int(np.argmin(arr[gsel]))]
            best = float(arr[k])
            best_goal = int(idx[k])
            arr_from[best_goal] = int(arg[k])
        # Turn at a crossing onto the other line.
        src = np.nonzero((partner_s[idx] >= 0) & np.isfinite(arr))[0]
        tgt = partner_s[idx[src]]
        cand = arr[src] + tc
        better = (cand < lab[tgt] - 1e-12) & (cand + h_goal[tgt] < best - 1e-9)
        if not better.any():
            break
        src, tgt, cand = src[better], tgt[better], cand[better]
        lab[tgt] = cand
        came[tgt] = idx[src]
        arr_from[idx[src]] = arg[src]
        active = np.unique(seg[tgt])
    if best_goal < 0:
        return None
    pts_rev = [goal.copy()]
    e = best_goal
    for _ in range(4 * (max_turns + 2)):
        s = int(arr_from[e])  # event where the walk along this line began
        if s < 0:
            return None
        if is_start[s]:
            pts_rev.append(start.copy())
            return pts_rev[::-1]
        ln = int(seg[s])
        pts_rev.append(lines.p[ln] + t_sorted[s] * lines.u[ln])
        e = int(came[s])
        if e < 0:
            return None
    return None


def touched_discs(obs: Obstacles, guides: list[list[Vec]], tol: float, limit: int) -> Vec:
    """Discs within ``tol`` of a guide path (its contacts), at most ``limit``, spread evenly."""
    if not obs.n:
        return np.zeros(0, int)
    found: list[Vec] = []
    for path in guides:
        best, pos = obs.path_gaps(path)
        hit = np.nonzero(best < tol)[0]
        found.append(hit[np.argsort(pos[hit], kind="stable")])
    # Interleave the guides, then thin evenly along each to the limit.
    per = max(1, limit // max(1, len(found)))
    out: list[int] = []
    for hit in found:
        if len(hit) > per:
            hit = hit[np.linspace(0, len(hit) - 1, per).round().astype(int)]
        out.extend(int(x) for x in hit)
    return np.unique(np.asarray(out, dtype=int))


def best_lines(lines: LineSet, limit: int) -> LineSet:
    """All start and goal lines, and the ``limit`` interior lines with the longest runs."""
    inner = np.nonzero(lines.kind == 2)[0]
    if len(inner) <= limit:
        return lines
    span = lines.hi[inner] - lines.lo[inner]
    keep_in = inner[np.argsort(-span, kind="stable")[:limit]]
    keep = np.sort(np.concatenate([np.nonzero(lines.kind != 2)[0], keep_in]))
    return lines.take(keep)


def plan_lanes(
    obs: Obstacles,
    start: Vec,
    goal: Vec,
    tc: float,
    guides: list[list[Vec]],
    ub: float,
    max_discs: int = 60,
    max_lines: int = 2500,
    bins: int = 2048,
    through: Callable[[Vec], Vec] | None = None,
    band: tuple[float, int, int] | None = None,
) -> list[Vec] | None:
    """Few-turn route over the tangent lines of the guides' contact discs, or None.

    ``band = (tol, count, nearest)`` adds up to ``count`` more discs within ``tol`` of a
    guide (evenly thinned), with lines to their ``nearest`` neighbours only.
    """
    ids = touched_discs(obs, guides, CONTACT, max_discs)
    extra, nearest = None, None
    if band is not None:
        tol, count, nearest = band
        more = touched_discs(obs, guides, tol, count + len(ids))
        more = more[~np.isin(more, ids)]
        if len(more) > count:
            more = more[np.linspace(0, len(more) - 1, count).round().astype(int)]
        extra = more
    lines = fan_lines(obs, ids, start, goal, bins, extra, nearest)
    lines = best_lines(lines, max_lines)
    lines = prune_lines(lines, start, goal, ub, tc, through)
    return lane_search(lines, start, goal, tc, ub, through=through)
