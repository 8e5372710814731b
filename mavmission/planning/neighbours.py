"""Neighbour queries and graph components without paying for scipy on small maps.

Importing ``scipy.spatial`` and ``scipy.sparse.csgraph`` costs about 0.3 s, more than
planning a map of a few dozen obstacles takes. Below :data:`SMALL_N` points these helpers
answer by brute force in numpy; above it they hand over to scipy's cKDTree and csgraph.
Both ways give the same answers in the same order: pairs sorted, ball queries sorted,
components labelled in order of their smallest node, breadth-first order visiting
neighbours by increasing index (what scipy does on a canonical CSR matrix).
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np

__all__ = ["SMALL_N", "Graph", "PointIndex", "components", "dilate8", "grid_component", "ranges"]

#: Up to this many points, brute force beats importing scipy.
SMALL_N = 1500


class PointIndex:
    """The part of ``scipy.spatial.cKDTree`` the planner uses."""

    def __init__(self, points: np.ndarray) -> None:
        self.points = np.asarray(points, dtype=float)
        self._tree: Any = None
        if len(self.points) > SMALL_N:
            from scipy.spatial import cKDTree

            self._tree = cKDTree(self.points)

    def query_pairs(self, r: float) -> np.ndarray:
        """All (i, j), i < j, at most ``r`` apart, as a (k, 2) int array sorted by (i, j)."""
        if self._tree is not None:
            pairs = np.asarray(self._tree.query_pairs(r, output_type="ndarray"), dtype=np.intp)
        else:
            p = self.points
            n = len(p)
            if n < 2:
                return np.zeros((0, 2), dtype=np.intp)
            # Sweep along x: only points within r in x are candidates, so the work grows
            # with the pairs found, not with n squared.
            order = np.argsort(p[:, 0], kind="stable")
            xs = p[order, 0]
            ends = np.searchsorted(xs, xs + r, side="right")
            counts = np.maximum(ends - np.arange(n) - 1, 0)
            first = np.repeat(np.arange(n), counts)
            offset = np.arange(len(first)) - np.repeat(np.cumsum(counts) - counts, counts)
            a, b = order[first], order[first + 1 + offset]
            d2 = np.zeros(len(first))
            for axis in range(p.shape[1]):
                delta = p[a, axis] - p[b, axis]
                d2 += delta * delta
            near = d2 <= r * r
            a, b = a[near], b[near]
            pairs = np.stack([np.minimum(a, b), np.maximum(a, b)], axis=1).astype(np.intp)
        if len(pairs) == 0:
            return np.zeros((0, 2), dtype=np.intp)
        order = np.lexsort((pairs[:, 1], pairs[:, 0]))
        return pairs[order]

    def query_ball_point(self, x: np.ndarray, r: float) -> list[int]:
        """Indices of the points within ``r`` of ``x``, sorted."""
        if self._tree is not None:
            return sorted(int(i) for i in self._tree.query_ball_point(x, r))
        d2 = ((self.points - np.asarray(x, dtype=float)) ** 2).sum(axis=1)
        return [int(i) for i in np.nonzero(d2 <= r * r)[0]]


def components(n: int, pairs: np.ndarray) -> np.ndarray:
    """Connected-component label of each of ``n`` nodes joined by undirected ``pairs``."""
    return Graph(n, pairs[:, 0], pairs[:, 1]).components()


class Graph:
    """An undirected graph on ``n`` nodes with edges (u[k], v[k])."""

    def __init__(self, n: int, u: np.ndarray, v: np.ndarray) -> None:
        self.n = n
        self.u = np.asarray(u, dtype=np.int64)
        self.v = np.asarray(v, dtype=np.int64)
        self._csr: Any = None
        self._adjacency: tuple[list[int], list[int]] | None = None

    def _scipy(self) -> Any:
        if self._csr is None:
            from scipy.sparse import coo_matrix

            data = np.ones(2 * len(self.u))
            rows, cols = np.r_[self.u, self.v], np.r_[self.v, self.u]
            self._csr = coo_matrix((data, (rows, cols)), shape=(self.n, self.n)).tocsr()
        return self._csr

    def components(self) -> np.ndarray:
        """Each node's component label, numbered in order of the component's smallest node."""
        if self.n > SMALL_N:
            from scipy.sparse.csgraph import connected_components

            return np.asarray(connected_components(self._scipy(), directed=False)[1])
        parent = list(range(self.n))

        def find(a: int) -> int:
            while parent[a] != a:
                parent[a] = parent[parent[a]]
                a = parent[a]
            return a

        for a, b in zip(self.u.tolist(), self.v.tolist(), strict=True):
            ra, rb = find(a), find(b)
            if ra != rb:
                parent[max(ra, rb)] = min(ra, rb)
        labels = np.empty(self.n, dtype=np.int32)
        names: dict[int, int] = {}
        for node in range(self.n):
            labels[node] = names.setdefault(find(node), len(names))
        return labels

    def _neighbours(self) -> tuple[list[int], list[int]]:
        if self._adjacency is None:
            src, dst = np.r_[self.u, self.v], np.r_[self.v, self.u]
            order = np.lexsort((dst, src))
            starts = np.searchsorted(src[order], np.arange(self.n + 1))
            self._adjacency = (dst[order].tolist(), starts.tolist())
        return self._adjacency

    def bfs(self, root: int) -> tuple[np.ndarray, np.ndarray]:
        """Breadth-first order from ``root`` and each node's predecessor (-9999 where none),
        as ``scipy.sparse.csgraph.breadth_first_order`` gives them."""
        if self.n > SMALL_N:
            from scipy.sparse.csgraph import breadth_first_order

            order, pred = breadth_first_order(
                self._scipy(), root, directed=False, return_predecessors=True
            )
            return np.asarray(order), np.asarray(pred)
        dst, starts = self._neighbours()
        pred = np.full(self.n, -9999, dtype=np.int32)
        seen = [False] * self.n
        seen[root] = True
        order = [root]
        queue = deque([root])
        while queue:
            node = queue.popleft()
            for nxt in dst[starts[node] : starts[node + 1]]:
                if not seen[nxt]:
                    seen[nxt] = True
                    pred[nxt] = node
                    order.append(nxt)
                    queue.append(nxt)
        return np.asarray(order, dtype=np.int32), pred


def grid_component(free: np.ndarray, cell: tuple[int, int]) -> np.ndarray:
    """The 8-connected component of True cells of the 2D ``free`` that holds ``cell``.

    What ``scipy.ndimage.label(free, np.ones((3, 3)))`` gives for that cell's label, without
    importing scipy.ndimage on 2D maps. Works on runs: each row's maximal runs of True are
    nodes; runs in adjacent rows that overlap or touch diagonally are joined; a breadth-first
    search from the cell's run collects the component.
    """
    free = np.asarray(free, bool)
    rows, width = free.shape
    out = np.zeros_like(free)
    if not free[cell]:
        return out
    edge = np.diff(np.pad(free, ((0, 0), (1, 1))).astype(np.int8), axis=1)
    run_row, run_start = np.nonzero(edge == 1)  # row-major: runs in order
    _, run_end = np.nonzero(edge == -1)  # exclusive ends, aligned with the starts
    stride = width + 2
    key_s = run_row * stride + run_start
    key_e = run_row * stride + run_end
    # Run b in the next row touches run a when b.start <= a.end and b.end >= a.start.
    below = (run_row + 1) * stride
    lo = np.searchsorted(key_e, below + run_start, side="left")
    hi = np.searchsorted(key_s, below + run_end, side="right")
    cnt = np.maximum(hi - lo, 0)
    a = np.repeat(np.arange(len(run_row)), cnt)
    b = np.repeat(lo, cnt) + np.arange(int(cnt.sum())) - np.repeat(np.cumsum(cnt) - cnt, cnt)
    src, dst = np.r_[a, b], np.r_[b, a]
    order = np.argsort(src, kind="stable")
    nbr = dst[order].tolist()
    first = np.searchsorted(src[order], np.arange(len(run_row) + 1)).tolist()
    i, j = cell
    root = int(np.searchsorted(key_s, i * stride + j, side="right")) - 1
    seen = {root}
    queue = deque([root])
    while queue:
        node = queue.popleft()
        for nxt in nbr[first[node] : first[node + 1]]:
            if nxt not in seen:
                seen.add(nxt)
                queue.append(nxt)
    mark = np.zeros((rows, width + 1), np.int32)
    members = np.fromiter(seen, dtype=np.int64)
    np.add.at(mark, (run_row[members], run_start[members]), 1)
    np.add.at(mark, (run_row[members], run_end[members]), -1)
    out[:, :] = np.cumsum(mark, axis=1)[:, :width] > 0
    return out


def dilate8(mask: np.ndarray) -> np.ndarray:
    """``mask`` grown by one cell in all 8 directions (``binary_dilation`` with a 3x3 square)."""
    mask = np.asarray(mask, bool)
    pad = np.pad(mask, 1)
    rows, cols = mask.shape
    out = np.zeros_like(mask)
    for dx in range(3):
        for dy in range(3):
            out |= pad[dx : dx + rows, dy : dy + cols]
    return out


def ranges(starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """Concatenation of ``arange(s, e)`` for every pair (the entries of CSR rows)."""
    cnt = ends - starts
    total = int(cnt.sum())
    if total == 0:
        return np.zeros(0, int)
    return np.asarray(np.repeat(starts - np.cumsum(cnt) + cnt, cnt) + np.arange(total))
